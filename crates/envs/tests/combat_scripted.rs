//! Scripted win rates under both rule sets (`combat.collisions`, `combat.enemy_ai`). Run with
//! `--nocapture` to see the measured rates; results/combat_rules.md has the full statistics.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{Collisions, CombatConfig, CombatOptions, EnemyAi, MapId, Script};
use evagen_envs::env_rng;

/// How an episode's actions are chosen.
#[derive(Clone, Copy, Debug)]
enum Player {
    Random,
    Scripted(Script),
}

/// SMAClite's rules (the defaults).
const SMACLITE: (Collisions, EnemyAi) = (Collisions::Orca, EnemyAi::Auto);
/// This suite's first rules.
const PUSH: (Collisions, EnemyAi) = (Collisions::Push, EnemyAi::Retarget);

/// (win rate, mean length) of `player` over `episodes` seeded episodes of `map`'s clean (CBC)
/// preset under `rules`.
fn play(map: MapId, rules: (Collisions, EnemyAi), player: Player, episodes: u64) -> (f64, f64) {
    let script = match player {
        Player::Scripted(s) => s,
        Player::Random => Script::default(),
    };
    let options = CombatOptions { collisions: rules.0, enemy_ai: rules.1, script };
    let mut run = Runner::new(CombatConfig { options, ..CombatConfig::clean(map) });
    let mut rng = env_rng(99, 0);
    let (mut wins, mut steps) = (0, 0);
    for seed in 0..episodes {
        run.reset(seed);
        loop {
            match player {
                Player::Random => run.random(&mut rng),
                Player::Scripted(_) => run.scripted(&mut rng),
            }
            let out = run.step();
            if let Some(m) = out.metrics {
                wins += usize::from(m.success);
                steps += m.length as usize;
                break;
            }
        }
    }
    let (rate, length) = (wins as f64 / episodes as f64, steps as f64 / episodes as f64);
    println!(
        "{:>9} {rules:?} {:<28} win rate {rate:.3}, length {length:.1}",
        map.name(),
        format!("{player:?}")
    );
    (rate, length)
}

#[test]
fn under_the_first_rules_focus_fire_wins_3m_and_8m_and_kiting_wins_2m_vs_1z() {
    use MapId::{EightMarines, ThreeMarines, TwoMarinesVsZealot};
    let focus = Player::Scripted(Script::FocusFire);
    assert!(play(ThreeMarines, PUSH, focus, 200).0 >= 0.8);
    // The built-in enemy reacts every tick, the agents every 8: 8m is a closer fight (measured
    // 0.885 over these 200 episodes).
    assert!(play(EightMarines, PUSH, focus, 200).0 >= 0.8);
    assert!(play(TwoMarinesVsZealot, PUSH, Player::Scripted(Script::Kite), 200).0 >= 0.8);
    assert!(play(TwoMarinesVsZealot, PUSH, focus, 200).0 <= 0.2);
    // Pushing lets the rear enemies shove the front line into range: standing agents are
    // overrun in 16 steps on 3m and on 8m alike.
    let stand = Player::Scripted(Script::StandStill);
    for map in [ThreeMarines, EightMarines] {
        let (rate, length) = play(map, PUSH, stand, 50);
        assert!(rate == 0.0 && (15.0..17.5).contains(&length), "{length}");
    }
}

#[test]
fn under_smaclites_rules_holding_fire_groups_lose_and_attacking_the_nearest_wins_8m() {
    use MapId::{EightMarines, ThreeMarines, TwoMarinesVsZealot};
    // Firing enemies hold their ground and the rear ones walk around them: standing agents
    // last longer than under pushing, and longer on 8m than on 3m.
    let stand = Player::Scripted(Script::StandStill);
    let (rate_3m, stand_3m) = play(ThreeMarines, SMACLITE, stand, 50);
    let (rate_8m, stand_8m) = play(EightMarines, SMACLITE, stand, 50);
    assert!(rate_3m == 0.0 && rate_8m == 0.0);
    assert!(stand_3m > 18.0 && stand_8m > stand_3m + 2.0, "{stand_3m} {stand_8m}");
    // Focus fire holds its agents back until the enemy engages and loses both marine maps;
    // attacking the nearest enemy wins 8m (measured 0.99 over 100 episodes).
    assert!(play(ThreeMarines, SMACLITE, Player::Scripted(Script::FocusFire), 100).0 <= 0.1);
    assert!(play(EightMarines, SMACLITE, Player::Scripted(Script::AttackNearest), 100).0 >= 0.8);
    // 2m_vs_1z keeps the zealot that turns on its attacker (EnemyAi::Auto): kiting wins.
    assert!(play(TwoMarinesVsZealot, SMACLITE, Player::Scripted(Script::Kite), 100).0 >= 0.8);
    for map in [ThreeMarines, EightMarines, TwoMarinesVsZealot] {
        assert!(play(map, SMACLITE, Player::Random, 100).0 <= 0.05);
    }
}

#[test]
fn under_smaclites_targeting_the_zealot_is_never_kited() {
    let rules = (Collisions::Orca, EnemyAi::AttackMove);
    let (rate, _) = play(MapId::TwoMarinesVsZealot, rules, Player::Scripted(Script::Kite), 100);
    assert!(rate <= 0.05, "{rate}");
}

//! Scripted statistics under SMAClite's rules against SMAClite's own: attacking the nearest
//! enemy wins 3m and loses 8m (SMAClite: 100% and 0%), standing agents last 18 and 22 steps
//! (SMAClite's recorded episodes), and kiting wins 2m_vs_1z only under the presets' default
//! enemy there (`retarget`). Run with `--nocapture` for the rates; results/combat_rules.md has
//! 200-episode statistics of every policy.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{CombatConfig, CombatOptions, EnemyAi, MapInfo, Script};
use evagen_envs::env_rng;

/// (win rate, mean length) of `script` (`None`: random legal actions) over `episodes` seeded
/// episodes of `map`'s CBC preset under `enemy_ai`.
fn play(map: &str, enemy_ai: EnemyAi, script: Option<Script>, episodes: u64) -> (f64, f64) {
    let config = CombatConfig::preset(MapInfo::built_in(map).unwrap(), "CBC").unwrap();
    let options = CombatOptions { enemy_ai, script: script.unwrap_or_default(), ..config.options };
    let mut run = Runner::new(CombatConfig { options, ..config });
    let mut rng = env_rng(99, 0);
    let (mut wins, mut steps) = (0, 0);
    for seed in 0..episodes {
        run.reset(seed);
        loop {
            match script {
                None => run.random(&mut rng),
                Some(_) => run.scripted(&mut rng),
            }
            if let Some(m) = run.step().metrics {
                wins += usize::from(m.success);
                steps += m.length as usize;
                break;
            }
        }
    }
    let (rate, length) = (wins as f64 / episodes as f64, steps as f64 / episodes as f64);
    println!("{map:>9} {enemy_ai:?} {:<22} win rate {rate:.3}, length {length:.1}", format!("{script:?}"));
    (rate, length)
}

#[test]
fn attacking_the_nearest_enemy_wins_3m_and_loses_8m_as_in_smaclite() {
    let nearest = Some(Script::AttackNearest);
    assert_eq!(play("3m", EnemyAi::AttackMove, nearest, 20).0, 1.0);
    assert_eq!(play("8m", EnemyAi::AttackMove, nearest, 20).0, 0.0);
    // Standing agents are overrun in SMAClite's recorded 18 and 22 steps.
    assert_eq!(play("3m", EnemyAi::AttackMove, Some(Script::StandStill), 10), (0.0, 18.0));
    assert_eq!(play("8m", EnemyAi::AttackMove, Some(Script::StandStill), 10), (0.0, 22.0));
    for map in ["3m", "8m", "2s3z"] {
        assert_eq!(play(map, EnemyAi::AttackMove, None, 20).0, 0.0, "{map}: random play wins nothing");
    }
}

#[test]
fn kiting_wins_2m_vs_1z_only_against_a_zealot_that_turns_on_its_attacker() {
    let kite = Some(Script::Kite);
    assert!(play("2m_vs_1z", EnemyAi::Auto, kite, 20).0 >= 0.9, "the presets' default");
    assert_eq!(play("2m_vs_1z", EnemyAi::AttackMove, kite, 20).0, 0.0, "SMAClite's zealot chases the runner");
}

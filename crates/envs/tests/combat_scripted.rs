//! Scripted win rates: focus fire wins 3m and 8m, kiting wins 2m_vs_1z, random play rarely
//! wins anything. Run with `--nocapture` to see the measured rates.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{CombatConfig, MapId, Script};
use evagen_envs::env_rng;

/// How an episode's actions are chosen.
#[derive(Clone, Copy, Debug)]
enum Player {
    Random,
    Scripted(Script),
}

/// Win rate of `player` over `episodes` seeded episodes of `map`'s clean (CBC) preset.
fn win_rate(map: MapId, player: Player, episodes: u64) -> f64 {
    let mut config = CombatConfig::clean(map);
    if let Player::Scripted(script) = player {
        config.script = script;
    }
    let mut run = Runner::new(config);
    let mut rng = env_rng(99, 0);
    let mut wins = 0;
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
                break;
            }
        }
    }
    let rate = wins as f64 / episodes as f64;
    let who = format!("{player:?}");
    println!("win rate {:>9} {who:<22} {rate:.3} ({wins}/{episodes})", map.name());
    rate
}

#[test]
fn focus_fire_wins_3m_and_8m_random_rarely_does() {
    use MapId::{EightMarines, ThreeMarines};
    let focus_3m = win_rate(ThreeMarines, Player::Scripted(Script::FocusFire), 200);
    let focus_8m = win_rate(EightMarines, Player::Scripted(Script::FocusFire), 200);
    let random_3m = win_rate(ThreeMarines, Player::Random, 200);
    let random_8m = win_rate(EightMarines, Player::Random, 100);
    assert!(focus_3m >= 0.8, "{focus_3m}");
    // The built-in enemy reacts every tick, the agents every 8: 8m is a closer fight (measured
    // 0.885 over these 200 episodes).
    assert!(focus_8m >= 0.8, "{focus_8m}");
    assert!(random_3m <= 0.05 && random_8m <= 0.05, "{random_3m} {random_8m}");
}

#[test]
fn kiting_wins_2m_vs_1z_and_standing_still_does_not() {
    let map = MapId::TwoMarinesVsZealot;
    let kite = win_rate(map, Player::Scripted(Script::Kite), 200);
    let stand = win_rate(map, Player::Scripted(Script::FocusFire), 200);
    let random = win_rate(map, Player::Random, 200);
    assert!(kite >= 0.8, "{kite}");
    assert!(stand <= 0.2, "{stand}");
    assert!(random <= 0.05, "{random}");
}

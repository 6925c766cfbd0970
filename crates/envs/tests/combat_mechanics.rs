//! SMAClite's unit mechanics worked out by hand on small battles (`research/smaclite.md` §7–8):
//! shields before armour and no minimum damage, damage bonuses, healing bought with energy,
//! splash, the colossus beam, and regeneration.

use evagen_envs::combat::json;
use evagen_envs::combat::world::{Command, TICK};
use evagen_envs::combat::{EnemyAi, MapInfo, World};
use evagen_envs::env_rng;
use serde_json::json;

/// A battle on open ground with one unit per `(faction, TYPE, x, y)`, each standing exactly at
/// its point; enemies stand still.
fn battle(units: &[(&str, &str, f64, f64)]) -> World {
    let groups: Vec<_> =
        units.iter().map(|&(f, t, x, y)| json!({"x": x, "y": y, "faction": f, "units": {t: 1}})).collect();
    let count = |f: &str| units.iter().filter(|u| u.0 == f).count();
    let map = json!({
        "name": "mechanics", "num_allied_units": count("ALLY"), "num_enemy_units": count("ENEMY"),
        "groups": groups, "attack_point": [16, 16], "terrain": vec!["_".repeat(32); 32],
        "ally_has_shields": false, "enemy_has_shields": false, "num_unit_types": 0, "episode_limit": 100,
    });
    let map =
        MapInfo::from_json("mechanics", &json::parse("mechanics", &map.to_string()).unwrap(), None).unwrap();
    let mut w = World::new(map, 0, EnemyAi::AttackMove);
    w.reset(0, &mut env_rng(0, 0));
    for (u, &(f, _, x, y)) in w.units.iter_mut().zip(units) {
        assert_eq!(u.pos, [x as f32, y as f32], "a lone unit stands on its group's point");
        if f == "ENEMY" {
            u.command = Command::Stop;
        }
    }
    w
}

/// Ticks `w` until `until` holds (at most `max` ticks); returns the ticks taken and the reward.
fn run(w: &mut World, max: usize, until: impl Fn(&World) -> bool) -> (usize, f64) {
    let mut reward = 0.0;
    for t in 1..=max {
        reward += w.tick();
        if until(w) {
            return (t, reward);
        }
    }
    panic!("not reached in {max} ticks");
}

#[test]
fn hits_go_to_the_shield_then_through_armour_with_no_minimum() {
    // A marine (6 damage, every ⌈16 · 0.61⌉ = 10 ticks) shoots a standing zealot (50 shield,
    // 100 hp, armour 1) from 5 away. Eight shots take 48 shield; the ninth takes the last 2 and
    // 4 − 1 = 3 hp; the 97 hp left need 20 shots of 5 (the last does 2). Every hit restarts the
    // 10 s shield delay, so the shield never comes back.
    let mut w = battle(&[("ALLY", "MARINE", 10.0, 16.0), ("ENEMY", "ZEALOT", 15.0, 16.0)]);
    w.command_agents(&[6]);
    let mut shots = Vec::new();
    let mut reward = 0.0;
    for t in 1..=300 {
        let before = (w.units[1].hp, w.units[1].shield);
        reward += w.tick();
        let z = &w.units[1];
        if (z.hp, z.shield) != before {
            // 10 s, less a tick if the zealot's own step came after the shot.
            assert!([10.0, 10.0 - TICK].contains(&z.shield_cooldown), "a hit restarts the shield delay");
            shots.push((t, before.0 - z.hp, before.1 - z.shield));
        }
        if !z.alive {
            break;
        }
    }
    assert_eq!(shots.len(), 29);
    assert!(
        shots.iter().enumerate().all(|(k, s)| s.0 == 1 + 10 * k),
        "every 10 ticks from the first: {shots:?}"
    );
    assert!(shots[..8].iter().all(|s| (s.1, s.2) == (0.0, 6.0)));
    assert_eq!((shots[8].1, shots[8].2), (3.0, 2.0));
    assert!(shots[9..28].iter().all(|s| (s.1, s.2) == (5.0, 0.0)));
    assert_eq!((shots[28].1, shots[28].2), (2.0, 0.0));
    // The reward is the health and shield removed, plus 10 for the kill.
    assert_eq!(reward, 150.0 + 10.0);
    // No minimum: 6 on 5.5 shield leaves 0.5, which armour 1 stops entirely.
    let mut w = battle(&[("ALLY", "MARINE", 10.0, 16.0), ("ENEMY", "ZEALOT", 15.0, 16.0)]);
    w.units[1].shield = 5.5;
    w.command_agents(&[6]);
    let (_, reward) = run(&mut w, 1, |_| true);
    assert_eq!((w.units[1].hp, w.units[1].shield, reward), (100.0, 0.0, 5.5));
    // Damage to agents pays nothing: the zealot's 2 × 8 on a marine.
    let mut w = battle(&[("ALLY", "MARINE", 10.0, 16.0), ("ENEMY", "ZEALOT", 10.9, 16.0)]);
    w.units[1].command = Command::AttackMove(w.attack_point);
    w.command_agents(&[1]);
    let (_, reward) = run(&mut w, 1, |_| true);
    assert_eq!((w.units[0].hp, reward), (45.0 - 16.0, 0.0));
}

#[test]
fn bonuses_add_damage_against_an_attribute() {
    // A stalker: 13, +5 against ARMORED. On a marauder (armoured, armour 1): 18 − 1 = 17; on a
    // zealot (light): 13, all to the shield; on a spine crawler (armoured, armour 2): 16.
    for (enemy, hp, shield) in [
        ("MARAUDER", 125.0 - 17.0, 0.0),
        ("ZEALOT", 100.0, 50.0 - 13.0),
        ("SPINE_CRAWLER", 300.0 - 16.0, 0.0),
    ] {
        let mut w = battle(&[("ALLY", "STALKER", 10.0, 16.0), ("ENEMY", enemy, 15.0, 16.0)]);
        w.command_agents(&[6]);
        run(&mut w, 1, |_| true);
        // The spine crawler regenerates 0.38 hp a second once hurt, if its step came after.
        let regen = if enemy == "SPINE_CRAWLER" { 0.38 / 16.0 } else { 0.0 };
        let u = &w.units[1];
        assert!((u.hp == hp || u.hp == hp + regen) && u.shield == shield, "{enemy}: {} {}", u.hp, u.shield);
    }
}

#[test]
fn medivacs_heal_with_energy_and_need_five_to_start() {
    // 9 hp per second (0.5625 a tick) bought at 3 hp per energy; energy regenerates 0.5625 a
    // second (0.03515625 a tick) before the heal.
    let units =
        [("ALLY", "MEDIVAC", 10.0, 16.0), ("ALLY", "MARINE", 11.5, 16.0), ("ENEMY", "MARINE", 30.0, 16.0)];
    let mut w = battle(&units);
    w.units[1].hp = 30.0;
    w.command_agents(&[6 + 1, 1]);
    let (mut energy, mut available, mut hp) = (50.0f64, 0.0f64, 30.0f64);
    for _ in 0..16 {
        w.tick();
        energy += 0.5625 / 16.0;
        if available < 0.5625 {
            energy -= 1.0;
            available += 3.0;
        }
        available -= 0.5625;
        hp += 0.5625;
        assert_eq!((w.units[0].energy, w.units[0].healing_available, w.units[1].hp), (energy, available, hp));
    }
    assert_eq!(w.units[1].hp, 39.0);
    // Healed to full, the medivac drops its target.
    run(&mut w, 20, |w| w.units[1].hp == 45.0);
    w.tick();
    assert_eq!(w.units[0].target, None);
    // With under 5 energy it never starts.
    let mut w = battle(&units);
    w.units[1].hp = 30.0;
    w.units[0].energy = 4.0;
    w.command_agents(&[6 + 1, 1]);
    w.tick();
    assert_eq!((w.units[1].hp, w.units[0].target), (30.0, None));
}

#[test]
fn a_baneling_explodes_on_every_enemy_within_its_splash() {
    // Splash 2.2 + the victim's radius (0.375) around the baneling: the zerglings 0.5 and 1.5
    // away die (35 hp < 80), the one 3.5 away is untouched, and so is the agents' own zergling.
    let mut w = battle(&[
        ("ALLY", "BANELING", 10.0, 16.0),
        ("ALLY", "ZERGLING", 10.0, 17.0),
        ("ENEMY", "ZERGLING", 10.5, 16.0),
        ("ENEMY", "ZERGLING", 8.5, 16.0),
        ("ENEMY", "ZERGLING", 13.5, 16.0),
    ]);
    w.command_agents(&[6, 1]);
    let (_, reward) = run(&mut w, 1, |_| true);
    let alive: Vec<bool> = w.units.iter().map(|u| u.alive).collect();
    assert_eq!(alive, [false, true, false, false, true], "the baneling dies with its victims");
    assert_eq!(reward, 2.0 * (35.0 + 10.0));
    assert_eq!((w.units[1].hp, w.units[4].hp), (35.0, 35.0));
    // An enemy baneling's own hp is paid to the agents when it blows up on them.
    let mut w = battle(&[("ALLY", "ZERGLING", 10.0, 16.0), ("ENEMY", "BANELING", 10.8, 16.0)]);
    w.units[1].command = Command::AttackMove(w.attack_point);
    w.command_agents(&[1]);
    let (_, reward) = run(&mut w, 1, |_| true);
    assert_eq!((w.units[0].alive, w.units[1].alive, reward), (false, false, 30.0));
}

#[test]
fn the_colossus_beam_crosses_the_line_of_fire() {
    // Firing east at a zergling 5 away: the beam is 2.8 long north–south and 0.3 thick. A
    // zergling 0.8 north of the target is hit, one 0.9 behind it is not; each hit is
    // 2 × (10 + 5 against LIGHT).
    let mut w = battle(&[
        ("ALLY", "COLOSSUS", 10.0, 16.0),
        ("ENEMY", "ZERGLING", 15.0, 16.0),
        ("ENEMY", "ZERGLING", 15.0, 16.8),
        ("ENEMY", "ZERGLING", 15.9, 16.0),
    ]);
    w.command_agents(&[6]);
    let (_, reward) = run(&mut w, 1, |_| true);
    assert_eq!(reward, 2.0 * 30.0);
    // Hurt zerglings regenerate 0.38 hp a second, if their step came after the shot.
    let hp: Vec<f64> = w.units[1..].iter().map(|u| u.hp).collect();
    assert!(hp[..2].iter().all(|&h| h == 5.0 || h == 5.0 + 0.38 / 16.0), "{hp:?}");
    assert_eq!(hp[2], 35.0);
}

#[test]
fn health_and_shields_regenerate() {
    // Zerglings regenerate 0.38 hp a second, added each tick up to their maximum.
    let mut w = battle(&[("ALLY", "ZERGLING", 10.0, 16.0), ("ENEMY", "ZEALOT", 25.0, 16.0)]);
    w.units[0].hp = 20.0;
    w.units[1].shield = 40.0;
    w.units[1].shield_cooldown = 10.0;
    w.command_agents(&[1]);
    let mut hp = 20.0f64;
    for t in 1..=240 {
        w.tick();
        hp = (hp + 0.38 / 16.0).min(35.0);
        assert_eq!(w.units[0].hp, hp, "tick {t}");
        // The zealot's shield waits 10 s (160 ticks of 1/16 s), then returns 2 a second.
        let shield = if t < 160 { 40.0 } else { (40.0 + 0.125 * (t - 159) as f64).min(50.0) };
        assert_eq!(w.units[1].shield, shield, "tick {t}");
        assert_eq!(w.units[1].shield_cooldown, (10.0 - t as f64 * TICK).max(0.0));
    }
}

//! SMAClite, tick for tick: episodes recorded from SMAClite's own code (38 episodes on 3m, 8m,
//! 2m_vs_1z, 2s3z, MMM, 2s_vs_1sc, bane_vs_bane and 2c_vs_64zg; `tests/fixtures/README.md`)
//! replayed freely from reset on their seeds and actions, by the simulator and by every preset
//! with its stressors off; and SMAClite's shuffle stream against the recorded orders.

mod combat_support;

use std::io::Read;
use std::sync::OnceLock;

use combat_support::Runner;

use evagen_envs::combat::replay::{self, Fixture};
use evagen_envs::combat::rng::Pcg64;
use evagen_envs::combat::{CombatConfig, CombatOptions, EnemyAi, MapInfo, Script, presets};

/// The vendored fixture, parsed once.
fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/smaclite_trajectories.json.gz");
        let bytes = std::fs::read(path).expect("the vendored fixture");
        let mut text = String::new();
        flate2::read::GzDecoder::new(bytes.as_slice()).read_to_string(&mut text).expect("gzip");
        let f = replay::parse(&text).expect("a smaclite-trajectories/1 file");
        assert_eq!(f.format, "smaclite-trajectories/1");
        f
    })
}

#[test]
fn every_recorded_episode_replays_bit_for_bit_from_reset() {
    let f = fixture();
    assert_eq!(f.episodes.len(), 38);
    let ticks = replay::replay_all(f).unwrap_or_else(|m| panic!("first mismatch: {m}"));
    assert_eq!(ticks, 12_024, "every recorded tick was compared");
}

#[test]
fn the_pcg64_shuffle_draws_every_recorded_order() {
    // Independently of the simulation: each tick shuffles the units alive at its start, in
    // SMAClite's placement order, with the stream seeded at reset.
    let mut ticks = 0;
    for (k, e) in fixture().episodes.iter().enumerate() {
        let mut smaclite_id = vec![0; e.units.len()];
        for u in &e.units {
            smaclite_id[u.uid] = u.smaclite_id;
        }
        let mut rng = Pcg64::from_seed(e.reset_seed);
        for (s, step) in e.steps.iter().enumerate() {
            for (t, tick) in step.ticks.iter().enumerate() {
                let mut live = tick.order.clone();
                live.sort_by_key(|&uid| smaclite_id[uid]);
                rng.shuffle(&mut live);
                assert_eq!(live, tick.order, "episode {k} step {s} tick {t}");
                ticks += 1;
            }
        }
    }
    assert_eq!(ticks, 12_024);
}

#[test]
fn a_changed_record_is_reported_at_its_first_difference() {
    let e = &fixture().episodes[23];
    // A unit's hp in one tick.
    let mut changed = e.clone();
    let tick = &mut changed.steps[20].ticks[5];
    let (uid, row) = tick.units.iter().enumerate().find_map(|(u, r)| r.clone().map(|r| (u, r))).unwrap();
    let mut row = row;
    row[8] = row[8].map(|hp| hp + 1.0);
    tick.units[uid] = Some(row);
    let m = replay::replay(23, &changed).expect_err("a changed hp must be found");
    assert_eq!(
        (m.episode, m.step, m.tick, m.unit, m.field.as_str()),
        (23, Some(20), Some(5), Some(uid), "hp")
    );
    assert!(m.to_string().starts_with(&format!("episode 23, step 20, tick 5, unit {uid}: hp is ")), "{m}");
    // One observation entry after a step.
    let mut changed = e.clone();
    changed.steps[7].obs[1][3] += 0.5;
    let m = replay::replay(23, &changed).expect_err("a changed observation must be found");
    assert_eq!((m.step, m.tick, m.unit, m.field.as_str()), (Some(7), None, Some(1), "obs[3]"));
    // The shuffle stream of another seed.
    let mut changed = e.clone();
    changed.reset_seed += 1;
    let m = replay::replay(23, &changed).expect_err("another seed shuffles otherwise");
    assert_eq!((m.step, m.tick, m.field.as_str()), (Some(0), Some(0), "order"));
}

#[test]
fn every_preset_with_its_stressors_off_is_smaclite_on_the_recorded_episodes() {
    // The env layer (presets, reward, views, limits) adds nothing once its stressors are off:
    // each preset of each recorded map plays SMAClite's episodes step for step.
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (k, e) in fixture().episodes.iter().enumerate() {
        let map = MapInfo::from_json("map_json", &e.map_json, None).unwrap();
        for preset in presets() {
            let config = CombatConfig::preset(map.clone(), preset).unwrap().without_stressors();
            let options = CombatOptions { enemy_ai: EnemyAi::AttackMove, ..config.options };
            let mut run = Runner::new(CombatConfig { options, episode_limit: e.episode_limit, ..config });
            run.reset(e.reset_seed);
            let at = |step: &str| format!("episode {k} {preset} {step}");
            let flat_obs = |o: &[Vec<f32>]| o.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&run.obs), flat_obs(&e.reset.obs), "{}", at("reset obs"));
            assert_eq!(bits(&run.state), bits(&e.reset.state), "{}", at("reset state"));
            for (t, step) in e.steps.iter().enumerate() {
                let mask: Vec<bool> = step.avail.iter().flatten().map(|&b| b == 1).collect();
                assert_eq!(run.avail, mask, "{}", at(&format!("step {t} avail")));
                run.actions.copy_from_slice(&step.actions);
                let out = run.step();
                let want = (step.reward as f32, step.done, step.truncated);
                assert_eq!((out.reward, out.terminated, out.truncated), want, "{}", at(&format!("step {t}")));
                assert_eq!(bits(&run.obs), flat_obs(&step.obs), "{}", at(&format!("step {t} obs")));
                assert_eq!(bits(&run.state), bits(&step.state), "{}", at(&format!("step {t} state")));
                assert_eq!(out.metrics.map(|m| m.success), out.done().then_some(step.won), "{}", at("won"));
            }
        }
    }
}

#[test]
fn the_attack_nearest_script_is_the_policy_the_recorded_episodes_were_played_with() {
    // Every step of the recorded "nearest" episodes: the script picks the recorded actions
    // (so its statistics here compare with SMAClite's on the same policy).
    let (mut steps, mut differ) = (0, Vec::new());
    for (k, e) in fixture().episodes.iter().enumerate().filter(|(_, e)| e.policy == "nearest") {
        let map = MapInfo::from_json("map_json", &e.map_json, None).unwrap();
        let mut config = CombatConfig::smaclite(map);
        config.options.script = Script::AttackNearest;
        let mut run = Runner::new(config);
        run.reset(e.reset_seed);
        let mut rng = evagen_envs::env_rng(0, 0);
        for (t, step) in e.steps.iter().enumerate() {
            run.scripted(&mut rng);
            steps += 1;
            if run.actions != step.actions {
                differ.push(format!(
                    "episode {k} ({}) step {t}: {:?} vs {:?}",
                    e.map, run.actions, step.actions
                ));
            }
            run.actions.copy_from_slice(&step.actions);
            run.step();
        }
    }
    assert!(differ.is_empty(), "{} of {steps} steps differ:\n{}", differ.len(), differ.join("\n"));
}

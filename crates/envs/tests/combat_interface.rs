//! SMAClite's interface on the combat envs: masks, observation and state against the true
//! state, last actions, rewards, termination, truncation at SMAC's limit, metrics, seeding and
//! rendering. (The replay of SMAClite's own episodes checks every value bit for bit; these
//! check the meaning.)

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{
    ATTACK_0, CombatConfig, CombatOptions, DIRECTIONS, METRICS, MOVE_NORTH, MapInfo, NOOP, STOP, Script,
};
use evagen_envs::{EnvRng, EpisodeMetrics, MultiAgentEnv, env_rng};

const MAPS: [&str; 5] = ["2m_vs_1z", "3m", "8m", "2s3z", "MMM"];

fn metric(m: &EpisodeMetrics, name: &str) -> f32 {
    m.extra[METRICS.iter().position(|&n| n == name).expect("metric name")]
}

/// Runs `episodes` random-play episodes of `map`'s CBC preset, calling `check` after the reset
/// and after every step.
fn random_play(map: &str, episodes: u64, mut check: impl FnMut(&Runner)) {
    let mut run = Runner::preset(map, "CBC");
    let mut rng = env_rng(map.len() as u64, 3);
    for seed in 0..episodes {
        run.reset(seed);
        check(&run);
        loop {
            run.random(&mut rng);
            let done = run.step().done();
            check(&run);
            if done {
                break;
            }
        }
    }
}

#[test]
fn masks_observations_and_state_encode_the_true_state() {
    let mut walls = 0;
    for map in MAPS {
        let (mut dead, mut attack, mut blocked) = (0, 0, 0);
        random_play(map, 6, |run| {
            let (w, l, na) = (run.env.world(), *run.env.layout(), run.n_actions());
            let dist = |a: usize, b: usize| {
                let (p, q) = (w.units[a].pos, w.units[b].pos);
                f64::from(q[0] - p[0]).hypot(f64::from(q[1] - p[1]))
            };
            for (i, mask) in run.avail.chunks_exact(na).enumerate() {
                let ui = w.agent(i);
                let me = &w.units[ui];
                let o = run.obs_of(i);
                if !me.alive {
                    dead += 1;
                    assert!(mask[NOOP] && mask[1..].iter().all(|&m| !m), "dead agent {i}: {mask:?}");
                    assert!(o.iter().all(|&x| x == 0.0), "dead agent {i} sees something");
                    assert!(run.state[l.state_ally_row(i)].iter().all(|&x| x == 0.0));
                    continue;
                }
                assert!(!mask[NOOP] && mask[STOP], "live agent {i}");
                for (d, dir) in DIRECTIONS.iter().enumerate() {
                    let ok =
                        w.map.terrain.pathable(f64::from(me.pos[0]) + dir[0], f64::from(me.pos[1]) + dir[1]);
                    blocked += usize::from(!ok);
                    assert_eq!(mask[MOVE_NORTH + d], ok, "agent {i} move {d} at {:?}", me.pos);
                    assert_eq!(o[d], f32::from(u8::from(ok)));
                }
                if !w.ty(ui).heals() {
                    for (j, &e) in w.slot_units.iter().enumerate() {
                        let e = usize::from(e);
                        let d = dist(ui, e);
                        // Away from the float32 boundary, the mask is "alive and within 6".
                        if (d - 6.0).abs() > 1e-4 {
                            let ok = w.units[e].alive && d <= 6.0;
                            attack += usize::from(ok);
                            assert_eq!(mask[ATTACK_0 + j], ok, "agent {i} attack {j}");
                        }
                        let row = &o[l.enemy_row(j)];
                        if w.units[e].alive && d < 9.0 - 1e-4 {
                            assert!((row[1] - (d / 9.0) as f32).abs() < 1e-6, "{row:?}");
                            assert_eq!(row[4], (w.units[e].hp / w.ty(e).hp) as f32);
                        } else if d > 9.0 + 1e-4 || !w.units[e].alive {
                            assert!(row.iter().all(|&x| x == 0.0), "unseen enemy {j}: {row:?}");
                        }
                    }
                }
                let st = &run.state[l.state_ally_row(i)];
                assert_eq!(st[0], (me.hp / w.ty(ui).hp) as f32);
                assert_eq!(st[2], ((f64::from(me.pos[0]) - 16.0) / 32.0) as f32);
                let last = &run.state[l.state_last_action(i)];
                assert!(
                    last.iter().filter(|&&x| x == 1.0).count() <= 1
                        && last.iter().all(|&x| x == 0.0 || x == 1.0)
                );
            }
        });
        assert!(dead > 0 && attack > 0, "{map}: masks not exercised ({dead} dead, {attack} attacks)");
        walls += blocked;
    }
    assert!(walls > 0, "no move was ever blocked");
}

#[test]
fn the_state_records_last_actions_from_zero() {
    let mut run = Runner::preset("3m", "CBC");
    run.reset(4);
    let l = *run.env.layout();
    for i in 0..3 {
        assert!(
            run.state[l.state_last_action(i)].iter().all(|&x| x == 0.0),
            "no action before the first step"
        );
    }
    let actions = [STOP, MOVE_NORTH, MOVE_NORTH + 2];
    run.actions.copy_from_slice(&actions);
    run.step();
    for (i, &a) in actions.iter().enumerate() {
        let one_hot = &run.state[l.state_last_action(i)];
        assert!(
            one_hot.iter().enumerate().all(|(k, &x)| x == f32::from(u8::from(k == a))),
            "agent {i}: {one_hot:?}"
        );
    }
    // A reset clears them (SMAClite keeps them; replaying an episode from its seed needs this).
    run.reset(4);
    assert!((0..3).all(|i| run.state[l.state_last_action(i)].iter().all(|&x| x == 0.0)));
}

#[test]
fn a_move_walks_on_for_the_whole_step() {
    // SMAClite's move has no arrival test: a marine walks 3.15 × 0.5 = 1.575 towards a point 2
    // away; a stalker (4.13) overshoots it by 0.065.
    for (map, speed) in [("2m_vs_1z", 3.15f32), ("2s_vs_1sc", 4.13)] {
        let mut run = Runner::preset(map, "CBC");
        run.reset(0);
        let w = run.env.world();
        let start = w.units[w.agent(0)].pos;
        run.actions.fill(STOP);
        run.actions[0] = MOVE_NORTH;
        run.step();
        let w = run.env.world();
        let end = w.units[w.agent(0)].pos;
        let moved = end[1] - start[1];
        assert!(
            (moved - speed * 0.5).abs() < 1e-4 && (end[0] - start[0]).abs() < 1e-6,
            "{map}: {start:?} → {end:?}, {moved}"
        );
    }
}

/// Plays one scripted episode of `config` from `seed`; returns (rewards, final metrics).
fn scripted_episode(config: CombatConfig, seed: u64, rng: &mut EnvRng) -> (Vec<f32>, EpisodeMetrics) {
    let mut run = Runner::new(config);
    run.reset(seed);
    let mut rewards = Vec::new();
    loop {
        run.scripted(rng);
        let out = run.step();
        rewards.push(out.reward);
        assert!(!(out.terminated && out.truncated));
        if let Some(m) = out.metrics {
            assert!(out.done());
            return (rewards, m);
        }
        assert!(!out.done());
    }
}

fn with_script(map: &str, preset: &str, script: Script) -> CombatConfig {
    let config = CombatConfig::preset(MapInfo::built_in(map).unwrap(), preset).unwrap();
    CombatConfig { options: CombatOptions { script, ..config.options }, ..config }
}

#[test]
fn the_sparse_reward_pays_200_on_the_winning_step_only() {
    let mut rng = env_rng(1, 1);
    let (mut won, mut lost) = (0, 0);
    for seed in 0..12 {
        for (map, script) in
            [("3m", Script::AttackNearest), ("8m", Script::FocusFire), ("2m_vs_1z", Script::Kite)]
        {
            let (rewards, m) = scripted_episode(with_script(map, "CBC", script), seed, &mut rng);
            let (last, rest) = rewards.split_last().unwrap();
            assert!(rest.iter().all(|&r| r == 0.0), "{rewards:?}");
            let n = MapInfo::built_in(map).unwrap().n_enemies as f32;
            if m.success {
                won += 1;
                assert_eq!((*last, m.episode_return, metric(&m, "task_return")), (200.0, 200.0, 200.0));
                assert_eq!(metric(&m, "enemies_killed"), n);
            } else {
                lost += 1;
                assert_eq!(*last, 0.0);
                assert!(metric(&m, "enemies_killed") < n);
            }
            assert_eq!(metric(&m, "decoy_return"), 0.0);
            assert_eq!(m.length as usize, rewards.len());
        }
    }
    assert!(won > 0 && lost > 0, "both outcomes exercised: {won} won, {lost} lost");
}

#[test]
fn the_dense_reward_is_smaclites_and_sums_to_20_on_a_win() {
    // SMAClite: (shield and hp removed from enemies + 10 per kill + 200 on a win) over
    // max_reward / 20, with max_reward = n·10 + 200 + the enemies' full health and shields.
    let mut rng = env_rng(2, 2);
    let mut wins = 0;
    for (map, script, full) in [("3m", Script::AttackNearest, 45.0), ("2s3z", Script::AttackNearest, 130.0)] {
        let config = with_script(map, "dense", script);
        let n = config.map.n_enemies as f32;
        let scale =
            20.0 / (n * 10.0 + 200.0 + if map == "3m" { n * full } else { 2.0 * 160.0 + 3.0 * 150.0 });
        for seed in 0..6 {
            let (rewards, m) = scripted_episode(config.clone(), seed, &mut rng);
            assert!(rewards.iter().all(|&r| r >= 0.0), "SMAClite's reward is never negative");
            let earned = metric(&m, "damage_dealt")
                + 10.0 * metric(&m, "enemies_killed")
                + if m.success { 200.0 } else { 0.0 };
            assert!(
                (m.episode_return - earned * scale).abs() < 1e-3,
                "{} vs {}",
                m.episode_return,
                earned * scale
            );
            if m.success {
                wins += 1;
                assert!((m.episode_return - 20.0).abs() < 1e-3, "{}", m.episode_return);
            }
        }
    }
    assert!(wins > 0);
}

#[test]
fn smacs_limit_truncates_and_metrics_come_once() {
    // Standing agents on 2s_vs_1sc outlast the limit: the spine crawler cannot reach them.
    let mut run = Runner::preset("2s_vs_1sc", "CBC");
    run.reset(0);
    let limit = run.env.spec().episode_limit;
    assert_eq!(limit, 300);
    for t in 1..=limit {
        let na = run.n_actions();
        for (i, a) in run.actions.iter_mut().enumerate() {
            *a = if run.avail[i * na + STOP] { STOP } else { NOOP };
        }
        let out = run.step();
        assert!(!out.terminated, "step {t}");
        assert_eq!((out.truncated, out.metrics.is_some()), (t == limit, t == limit), "step {t}");
        if let Some(m) = out.metrics {
            assert!(!m.success && m.length as usize == limit && m.episode_return == 0.0);
            assert_eq!(metric(&m, "allies_alive"), 2.0);
        }
    }
}

#[test]
fn a_lost_battle_terminates_without_success() {
    // Standing still against the zealot loses both marines.
    let mut run = Runner::preset("2m_vs_1z", "CBC");
    run.reset(3);
    let m = loop {
        let na = run.n_actions();
        for (i, a) in run.actions.iter_mut().enumerate() {
            *a = if run.avail[i * na + STOP] { STOP } else { NOOP };
        }
        let out = run.step();
        if out.done() {
            assert!(out.terminated && !out.truncated);
            break out.metrics.unwrap();
        }
    };
    assert!(!m.success);
    assert_eq!((metric(&m, "allies_alive"), metric(&m, "damage_taken")), (0.0, 90.0));
}

#[test]
fn episodes_replay_from_their_seed() {
    for preset in ["FULL", "DPD", "dense"] {
        for map in MAPS {
            let trace = |seed: u64| {
                let mut run = Runner::preset(map, preset);
                let mut rng = env_rng(7, 7);
                run.reset(seed);
                let mut out = run.obs.clone();
                for _ in 0..30 {
                    run.random(&mut rng);
                    let r = run.step();
                    out.extend_from_slice(&run.obs);
                    out.extend_from_slice(&run.state);
                    out.push(r.reward);
                    if r.done() {
                        break;
                    }
                }
                out
            };
            assert!(trace(5) == trace(5), "{map}/{preset}: same seed, same episode");
            // SMAClite's only randomness is the order units act in within a tick, which often
            // changes nothing; the stressors draw their own.
            if preset != "dense" {
                assert!(trace(5) != trace(6), "{map}/{preset}: another seed, another episode");
            }
        }
    }
}

#[test]
fn render_draws_the_battle_and_writes_a_gif() {
    let mut run = Runner::preset("3m", "CBC");
    run.reset(0);
    let mut rng = env_rng(0, 0);
    let mut frames = vec![run.env.render()];
    let mut fired = false;
    for _ in 0..14 {
        run.scripted(&mut rng);
        run.step();
        fired |= run.env.world().units.iter().any(|u| u.fired_at.is_some());
        frames.push(run.env.render());
    }
    assert!(fired, "the armies met within 14 steps");
    let img = &frames[0];
    assert_eq!(img.dimensions(), (640, 640), "20 px per map unit");
    let at = |p: [f32; 2]| img.get_pixel((p[0] * 20.0) as u32, ((32.0 - p[1]) * 20.0) as u32).0;
    let w0 = evagen_envs::combat::World::new(
        MapInfo::built_in("3m").unwrap(),
        0,
        evagen_envs::combat::EnemyAi::AttackMove,
    );
    let (a, e) = (at(w0.units[0].pos), at(w0.units[3].pos));
    assert!(a[2] > a[0] + 100 && e[0] > e[2] + 100, "ally {a:?} enemy {e:?}");
    // Cliffs (y < 8) are darker than the ground.
    let sum = |c: [u8; 3]| c.iter().map(|&v| u32::from(v)).sum::<u32>();
    assert!(sum(at([16.0, 4.0])) < sum(at([2.0, 10.0])));
    assert_ne!(frames[0], frames[14]);
    let path = std::env::temp_dir().join(format!("evagen_combat_{}.gif", std::process::id()));
    evagen_envs::render::write_gif(&path, &frames, 100).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(bytes.starts_with(b"GIF89a") && bytes.len() > 1000);
}

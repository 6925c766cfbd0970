//! SMAC's interface on the combat envs: dimensions, masks, observation and state layouts,
//! rewards, termination, metrics, seeding and rendering.

mod combat_support;

use combat_support::Runner;
use evagen_envs::combat::{
    ATTACK_0, CombatConfig, CombatOptions, DIRECTIONS, MAP_SIZE, METRICS, MOVE_AMOUNT, MOVE_NORTH, MapId,
    NOOP, RewardMode, STOP, Script, Team,
};
use evagen_envs::{EnvRng, EpisodeMetrics, MultiAgentEnv, env_rng, make_env};

const MAPS: [MapId; 3] = MapId::ALL;

fn metric(m: &EpisodeMetrics, name: &str) -> f32 {
    m.extra[METRICS.iter().position(|&n| n == name).expect("metric name")]
}

#[test]
fn dimensions_equal_smacs() {
    // docs/specs.md §2.3–2.5: (obs, state, actions, limit) of oxwhirl SMAC with its defaults.
    let smac = [("2m_vs_1z", 16, 26, 7, 150), ("3m", 30, 48, 9, 60), ("8m", 80, 168, 14, 120)];
    for (map, obs, state, actions, limit) in smac {
        for preset in ["CBC", "OCC-L", "NOI-L", "DPD", "dense"] {
            let s = make_env(&format!("{map}/{preset}")).unwrap().spec().clone();
            assert_eq!(
                (s.obs_dim, s.state_dim, s.n_actions, s.episode_limit),
                (obs, state, actions, limit),
                "{map}/{preset}"
            );
        }
    }
    // Ten decoys add ten enemy slots: 5 (+1 shield) obs features, 3 (+1 shield) + 1 decoy flag
    // state features and one action each.
    let decoys = [
        ("2m_vs_1z", 4 + 11 * 6 + 5 + 1, 2 * 4 + 11 * 5 + 2 * 17, 17),
        ("3m", 4 + 13 * 5 + 2 * 5 + 1, 3 * 4 + 13 * 4 + 3 * 19, 19),
        ("8m", 4 + 18 * 5 + 7 * 5 + 1, 8 * 4 + 18 * 4 + 8 * 24, 24),
    ];
    for (map, obs, state, actions) in decoys {
        for preset in ["DEC-L", "FULL"] {
            let s = make_env(&format!("{map}/{preset}")).unwrap().spec().clone();
            assert_eq!((s.obs_dim, s.state_dim, s.n_actions), (obs, state, actions), "{map}/{preset}");
        }
    }
}

/// Runs `episodes` random-play episodes of `map`'s CBC preset, calling `check` after the reset
/// and after every step.
fn random_play(map: MapId, episodes: u64, mut check: impl FnMut(&Runner)) {
    let mut run = Runner::new(CombatConfig::clean(map));
    let mut rng = env_rng(map as u64, 3);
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
fn masks_follow_smac_rules() {
    for map in MAPS {
        let terrain = map.scenario().terrain;
        let (mut dead_seen, mut attack_seen, mut blocked_seen) = (0, 0, 0);
        random_play(map, 20, |run| {
            let na = run.n_actions();
            let units = run.env.units();
            for (i, mask) in run.avail.chunks_exact(na).enumerate() {
                let me = &units[i];
                if !me.alive() {
                    dead_seen += 1;
                    assert!(mask[NOOP] && mask[1..].iter().all(|&m| !m), "dead agent {i}: {mask:?}");
                    assert!(run.obs_of(i).iter().all(|&x| x == 0.0), "dead agent {i} sees something");
                    continue;
                }
                assert!(!mask[NOOP] && mask[STOP], "live agent {i}");
                for (d, dir) in DIRECTIONS.iter().enumerate() {
                    let ok = terrain.pathable(me.pos + *dir * (MOVE_AMOUNT / 2.0));
                    blocked_seen += usize::from(!ok);
                    assert_eq!(mask[MOVE_NORTH + d], ok, "agent {i} move {d} at {:?}", me.pos);
                }
                for (j, &u) in run.env.slots().iter().enumerate() {
                    let e = &units[usize::from(u)];
                    let ok = e.alive() && me.pos.dist(e.pos) <= 6.0;
                    attack_seen += usize::from(ok);
                    assert_eq!(mask[ATTACK_0 + j], ok, "agent {i} attack {j}");
                }
            }
        });
        assert!(dead_seen > 0 && attack_seen > 0 && blocked_seen > 0, "{map:?}: masks not exercised");
    }
}

#[test]
fn observations_and_state_encode_the_true_state() {
    for map in MAPS {
        random_play(map, 10, |run| {
            let (units, l, na) = (run.env.units(), *run.env.layout(), run.n_actions());
            let shield = map == MapId::TwoMarinesVsZealot;
            let rel = |me: usize, u: usize| {
                let (a, b) = (&units[me], &units[u]);
                let d = a.pos.dist(b.pos);
                let s = b.stats();
                let mut row =
                    vec![d / 9.0, (b.pos.x - a.pos.x) / 9.0, (b.pos.y - a.pos.y) / 9.0, b.hp / s.hp];
                if s.shield > 0.0 {
                    row.push(b.shield / s.shield);
                }
                (d < 9.0 && b.alive()).then_some(row)
            };
            for (i, me) in units[..l.n_agents].iter().enumerate() {
                let o = run.obs_of(i);
                if !me.alive() {
                    continue;
                }
                let mask = &run.avail[i * na..(i + 1) * na];
                let flags: Vec<f32> = (0..4).map(|d| f32::from(mask[MOVE_NORTH + d])).collect();
                assert_eq!(&o[..4], &flags[..]);
                for j in 0..l.n_enemy_slots {
                    let mut want = vec![0.0; 5 + usize::from(shield)];
                    if let Some(row) = rel(i, usize::from(run.env.slots()[j])) {
                        want[0] = f32::from(mask[ATTACK_0 + j]);
                        want[1..].copy_from_slice(&row);
                    }
                    assert_close(&o[l.enemy_row(j)], &want, "enemy row");
                }
                for (k, a) in (0..l.n_agents).filter(|&a| a != i).enumerate() {
                    let mut want = vec![0.0; 5];
                    if let Some(row) = rel(i, a) {
                        want[0] = 1.0;
                        want[1..].copy_from_slice(&row);
                    }
                    assert_close(&o[l.ally_row(k)], &want, "ally row");
                }
                assert_close(&o[l.own()], &[me.hp / 45.0], "own health");
            }
            let centred = |v: f32| (v - MAP_SIZE / 2.0) / MAP_SIZE;
            for (i, u) in units[..l.n_agents].iter().enumerate() {
                let want = if u.alive() {
                    vec![u.hp / 45.0, f32::from(u.cooldown) / 12.0, centred(u.pos.x), centred(u.pos.y)]
                } else {
                    vec![0.0; 4]
                };
                assert_close(&run.state[l.state_ally_row(i)], &want, "state ally row");
                let last = &run.state[l.state_last_action(i)];
                assert!(
                    last.iter().filter(|&&x| x == 1.0).count() <= 1
                        && last.iter().all(|&x| x == 0.0 || x == 1.0)
                );
            }
            for (j, &u) in run.env.slots().iter().enumerate() {
                let e = &units[usize::from(u)];
                let s = e.stats();
                let mut want = vec![0.0; 3 + usize::from(shield)];
                if e.alive() {
                    want[..3].copy_from_slice(&[e.hp / s.hp, centred(e.pos.x), centred(e.pos.y)]);
                    if shield {
                        want[3] = e.shield / s.shield;
                    }
                }
                assert_close(&run.state[l.state_enemy_row(j)], &want, "state enemy row");
            }
        });
    }
}

fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-5), "{what}: got {got:?}, want {want:?}");
}

#[test]
fn the_state_records_last_actions() {
    let mut run = Runner::new(CombatConfig::clean(MapId::ThreeMarines));
    run.reset(4);
    let l = *run.env.layout();
    for i in 0..3 {
        assert!(
            run.state[l.state_last_action(i)].iter().all(|&x| x == 0.0),
            "no action before the first step"
        );
    }
    run.actions.copy_from_slice(&[STOP, MOVE_NORTH, MOVE_NORTH + 2]);
    run.step();
    for (i, &a) in [STOP, MOVE_NORTH, MOVE_NORTH + 2].iter().enumerate() {
        let one_hot = &run.state[l.state_last_action(i)];
        assert!(one_hot.iter().enumerate().all(|(k, &x)| x == f32::from(k == a)), "agent {i}: {one_hot:?}");
    }
}

#[test]
fn moves_go_two_units_in_their_direction_over_time() {
    // One step walks 3.15 × 0.5 = 1.575 towards the move target 2 away (SMAC `move_amount`).
    let mut run = Runner::new(CombatConfig::clean(MapId::TwoMarinesVsZealot));
    run.reset(0);
    let start = [run.env.units()[0].pos, run.env.units()[1].pos];
    run.actions.copy_from_slice(&[MOVE_NORTH + 3, MOVE_NORTH + 2]); // west, east
    run.step();
    let (a, b) = (run.env.units()[0].pos, run.env.units()[1].pos);
    assert!((start[0].x - a.x - 1.575).abs() < 1e-4 && (a.y - start[0].y).abs() < 1e-6, "{a:?}");
    assert!((b.x - start[1].x - 1.575).abs() < 1e-4, "{b:?}");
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

#[test]
fn sparse_reward_pays_200_on_the_winning_step_only() {
    let mut rng = env_rng(1, 1);
    let (mut won, mut lost) = (0, 0);
    for seed in 0..20 {
        for map in [MapId::ThreeMarines, MapId::EightMarines] {
            // Attacking the nearest enemy wins 8m and loses 3m most of the time (SMAClite's rules).
            let options = CombatOptions { script: Script::AttackNearest, ..CombatOptions::default() };
            let (rewards, m) =
                scripted_episode(CombatConfig { options, ..CombatConfig::clean(map) }, seed, &mut rng);
            let (last, rest) = rewards.split_last().unwrap();
            assert!(rest.iter().all(|&r| r == 0.0), "{rewards:?}");
            let n = map.scenario().n_enemies as f32;
            if m.success {
                won += 1;
                assert_eq!((*last, m.episode_return, metric(&m, "task_return")), (200.0, 200.0, 200.0));
                assert_eq!(metric(&m, "enemies_killed"), n);
                assert_eq!(metric(&m, "damage_dealt"), 45.0 * n);
                assert!(metric(&m, "allies_alive") >= 1.0);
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
fn dense_reward_is_smacs_and_sums_to_20_on_a_perfect_win() {
    // max_reward = n·10 + 200 + n·45; a win that kills everything earns exactly max_reward.
    let mut rng = env_rng(2, 2);
    let mut wins = 0;
    for map in [MapId::ThreeMarines, MapId::EightMarines] {
        let config = CombatConfig {
            reward: RewardMode::Dense,
            options: CombatOptions { script: Script::AttackNearest, ..CombatOptions::default() },
            ..CombatConfig::clean(map)
        };
        for seed in 0..10 {
            let (rewards, m) = scripted_episode(config, seed, &mut rng);
            assert!(rewards.iter().all(|&r| r >= 0.0));
            let n = map.scenario().n_enemies as f32;
            let scale = 20.0 / (n * 10.0 + 200.0 + n * 45.0);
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
                assert!((m.episode_return - 20.0).abs() < 1e-3);
            }
        }
    }
    assert!(wins > 0);
}

#[test]
fn a_timeout_truncates_and_reports_metrics_once() {
    // Three steps are too few for the armies (14 apart) to fight.
    let config = CombatConfig { episode_limit: 3, ..CombatConfig::clean(MapId::ThreeMarines) };
    let mut run = Runner::new(config);
    run.reset(0);
    run.actions.fill(STOP);
    for t in 1..=3 {
        let out = run.step();
        assert!(!out.terminated);
        assert_eq!(out.truncated, t == 3);
        assert_eq!(out.metrics.is_some(), t == 3);
        if let Some(m) = out.metrics {
            assert!(!m.success && m.length == 3 && m.episode_return == 0.0);
            assert_eq!(metric(&m, "allies_alive"), 3.0);
        }
    }
}

#[test]
fn a_lost_battle_terminates_without_success() {
    // Standing still against the zealot loses both marines.
    let mut run = Runner::new(CombatConfig::clean(MapId::TwoMarinesVsZealot));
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
    assert!(
        run.env.units()[2].alive() && run.env.units()[..2].iter().all(|u| u.team == Team::Ally && !u.alive())
    );
}

#[test]
fn episodes_replay_from_their_seed() {
    for preset in ["FULL", "DPD"] {
        for map in MAPS {
            let config = CombatConfig::preset(map, preset).unwrap();
            let trace = |seed: u64| {
                let mut run = Runner::new(config);
                let mut rng = env_rng(7, 7);
                run.reset(seed);
                let mut out = run.obs.clone();
                for _ in 0..40 {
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
            assert_eq!(trace(5), trace(5), "{map:?}/{preset}: same seed, same episode");
            assert_ne!(trace(5), trace(6), "{map:?}/{preset}: another seed, another episode");
        }
    }
}

#[test]
fn render_draws_the_battle_and_writes_a_gif() {
    let mut run = Runner::new(CombatConfig::clean(MapId::ThreeMarines));
    run.reset(0);
    let mut rng = env_rng(0, 0);
    let mut frames = vec![run.env.render()];
    let mut fired = false;
    for _ in 0..12 {
        run.scripted(&mut rng);
        run.step();
        fired |= run.env.units().iter().any(|u| u.fired_at.is_some());
        frames.push(run.env.render());
    }
    assert!(fired, "the armies met within 12 steps");
    let img = &frames[0];
    assert_eq!(img.dimensions(), (640, 640), "20 px per map unit");
    let at = |x: f32, y: f32| img.get_pixel((x * 20.0) as u32, ((32.0 - y) * 20.0) as u32).0;
    let (ally, enemy) =
        (run_start(MapId::ThreeMarines, Team::Ally), run_start(MapId::ThreeMarines, Team::Enemy));
    let (a, e) = (at(ally.0, ally.1), at(enemy.0, enemy.1));
    assert!(a[2] > a[0] + 100 && e[0] > e[2] + 100, "ally {a:?} enemy {e:?}");
    // Cliffs (y < 8) are darker than the ground.
    let (cliff, ground) = (at(16.0, 4.0), at(2.0, 10.0));
    assert!(
        cliff.iter().map(|&c| u32::from(c)).sum::<u32>() < ground.iter().map(|&c| u32::from(c)).sum::<u32>()
    );
    assert_ne!(frames[0], frames[12]);
    let path = std::env::temp_dir().join(format!("evagen_combat_{}.gif", std::process::id()));
    evagen_envs::render::write_gif(&path, &frames, 100).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(bytes.starts_with(b"GIF89a") && bytes.len() > 1000);
}

/// Where the first unit of `team` spawns on `map`.
fn run_start(map: MapId, team: Team) -> (f32, f32) {
    let mut run = Runner::new(CombatConfig::clean(map));
    run.reset(0);
    let u = run.env.units().iter().find(|u| u.team == team).unwrap();
    (u.pos.x, u.pos.y)
}

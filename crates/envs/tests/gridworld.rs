//! GridWorld rules, layouts, stressors and the scripted solver (issue: GridWorld suite).

use evagen_envs::env::random_legal_actions;
use evagen_envs::gridworld::{DoorRegime, GRID, GridConfig, GridWorld, Layout, Task, idx};
use evagen_envs::{CountKey, MultiAgentEnv, VecEnv, Views, env_rng, make_env, registry};
use rand::RngCore;

const UP: usize = 0;
const DOWN: usize = 1;
const LEFT: usize = 2;
const RIGHT: usize = 3;

/// An env with its own buffers, for driving by hand.
struct Driver {
    env: Box<dyn MultiAgentEnv>,
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<bool>,
}

impl Driver {
    fn new(env: Box<dyn MultiAgentEnv>, seed: u64) -> Self {
        let s = env.spec().clone();
        let mut d = Driver {
            env,
            obs: vec![0.0; s.n_agents * s.obs_dim],
            state: vec![0.0; s.state_dim],
            avail: vec![false; s.n_agents * s.n_actions],
        };
        d.env.reset(seed, Views { obs: &mut d.obs, state: &mut d.state, avail: &mut d.avail });
        d
    }
    fn named(name: &str, seed: u64) -> Self {
        Self::new(make_env(name).unwrap(), seed)
    }
    fn step(&mut self, actions: &[usize]) -> evagen_envs::StepOutcome {
        self.env.step(actions, Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail })
    }
    fn agent_obs(&self, i: usize) -> &[f32] {
        let od = self.env.spec().obs_dim;
        &self.obs[i * od..(i + 1) * od]
    }
    /// Moves agent `mover` by `path` while the others push LEFT (into the west wall eventually).
    fn walk(&mut self, mover: usize, path: &[(usize, usize)]) {
        let n = self.env.spec().n_agents;
        for &(action, times) in path {
            for _ in 0..times {
                let actions: Vec<usize> = (0..n).map(|i| if i == mover { action } else { LEFT }).collect();
                assert!(!self.step(&actions).done());
            }
        }
    }
}

fn cells(layout: &Layout) -> Vec<(usize, usize)> {
    (0..GRID).flat_map(|x| (0..GRID).map(move |y| (x, y))).filter(|&c| layout.walls[idx(c)]).collect()
}

#[test]
fn pass_layout_matches_mace() {
    let l = Layout::new(Task::Pass);
    let door: Vec<_> = (12..=18).map(|x| (x, 15)).collect();
    let expected_walls: Vec<_> = (0..GRID).map(|x| (x, 15)).filter(|c| !door.contains(c)).collect();
    assert_eq!(cells(&l), expected_walls);
    assert_eq!(l.doors.len(), 1);
    assert_eq!(l.doors[0].cells, door);
    assert_eq!(l.switches, vec![(3, 24), (24, 3)]);
    assert_eq!(l.starts, vec![(4, 4), (3, 3)]);
}

#[test]
fn secretroom_and_multiroom_layouts_match_mace() {
    for task in [Task::SecretRoom, Task::MultiRoom] {
        let l = Layout::new(task);
        let mut door_cells: Vec<(usize, usize)> =
            [4, 5, 6, 14, 15, 16, 24, 25, 26].iter().map(|&x| (x, 15)).collect();
        if task == Task::MultiRoom {
            door_cells.extend([(10, 21), (10, 22), (10, 23), (20, 21), (20, 22), (20, 23)]);
        }
        let mut expected: Vec<_> = (0..GRID)
            .flat_map(|x| (0..GRID).map(move |y| (x, y)))
            .filter(|&(x, y)| y == 15 || ((x == 10 || x == 20) && y >= 15))
            .filter(|c| !door_cells.contains(c))
            .collect();
        expected.sort();
        assert_eq!(cells(&l), expected, "{task:?} walls");
        assert_eq!(l.switches, vec![(24, 6), (5, 24), (15, 24), (25, 24)], "{task:?} switches");
        let mut got_doors: Vec<_> = l.doors.iter().flat_map(|d| d.cells.clone()).collect();
        got_doors.sort();
        door_cells.sort();
        assert_eq!(got_doors, door_cells, "{task:?} doors");
    }
    assert_eq!(Layout::new(Task::SecretRoom).starts, vec![(4, 4), (3, 3)]);
    assert_eq!(Layout::new(Task::MultiRoom).starts, vec![(3, 3), (5, 3), (3, 5)]);
    // MultiRoom door rules (docs/specs.md §1.4): door0←s0, door1←s3, door2←s1, door3←s2, door4←s2.
    let rules: Vec<u8> = Layout::new(Task::MultiRoom).doors.iter().map(|d| d.opened_by).collect();
    assert_eq!(rules, vec![1, 8, 2, 4, 4]);
    let rules: Vec<u8> = Layout::new(Task::SecretRoom).doors.iter().map(|d| d.opened_by).collect();
    assert_eq!(rules, vec![1 | 2, 1 | 4, 1 | 8]);
}

#[test]
fn targets_match_mace_success_tests() {
    let (p, s, m) = (Layout::new(Task::Pass), Layout::new(Task::SecretRoom), Layout::new(Task::MultiRoom));
    assert!(p.in_target((0, 16)) && !p.in_target((29, 15)));
    assert!(s.in_target((9, 16)) && !s.in_target((11, 16)) && !s.in_target((5, 14)));
    assert!(
        m.in_target((11, 16))
            && m.in_target((19, 29))
            && !m.in_target((10, 16))
            && !m.in_target((20, 16))
            && !m.in_target((5, 20))
    );
}

#[test]
fn scripted_solver_solves_every_preset_for_20_seeds() {
    for name in registry::names()
        .into_iter()
        .filter(|n| n.starts_with("pass/") || n.starts_with("secretroom/") || n.starts_with("multiroom/"))
    {
        let mut lengths = Vec::new();
        for seed in 0..20 {
            let mut d = Driver::named(&name, seed);
            let n = d.env.spec().n_agents;
            let mut rng = env_rng(seed, 0);
            let mut actions = vec![0; n];
            let metrics = loop {
                d.env.scripted_actions(&mut rng, &mut actions);
                if let Some(m) = d.step(&actions).metrics {
                    break m;
                }
            };
            assert!(metrics.success, "{name} seed {seed}: scripted solver failed ({metrics:?})");
            lengths.push(metrics.length);
        }
        println!("{name}: scripted solver solved 20/20, lengths {lengths:?}");
    }
}

#[test]
fn random_policy_almost_never_solves_hold_presets() {
    for name in ["pass/GUD", "pass/TCB", "pass/mace", "secretroom/TCB", "multiroom/TCB"] {
        let envs = (0..16).map(|_| make_env(name).unwrap()).collect();
        let mut venv = VecEnv::new(envs, 4, 1);
        let s = venv.spec().clone();
        let mut rng = env_rng(4, 1);
        let mut actions = vec![0; 16 * s.n_agents];
        let (mut episodes, mut wins) = (0, 0);
        while episodes < 160 {
            random_legal_actions(venv.avail(), s.n_actions, &mut rng, &mut actions);
            for ep in venv.step(&actions) {
                episodes += 1;
                wins += usize::from(ep.metrics.success);
            }
        }
        println!("{name}: random policy solved {wins}/{episodes}");
        assert!(wins * 50 <= episodes, "{name}: random policy solved {wins}/{episodes}");
    }
}

#[test]
fn hold_door_closes_the_step_after_the_switch_is_left() {
    // Agent 1 walks from (3,3) to (23,3), within radius 1 of the left switch (24,3).
    for (name, stays_open) in [("pass/mace", false), ("pass/GUD", false), ("pass/CAT", true)] {
        let mut d = Driver::named(name, 0);
        assert_eq!(d.agent_obs(0)[2], 0.0, "{name}: door starts closed");
        d.walk(1, &[(DOWN, 19)]);
        assert_eq!(d.agent_obs(0)[2], 0.0, "{name}: (22,3) is out of the switch radius");
        d.walk(1, &[(DOWN, 1)]);
        assert_eq!(d.agent_obs(0)[2], 1.0, "{name}: switch on opens the door on the same step");
        d.walk(1, &[(UP, 1)]);
        assert_eq!(d.agent_obs(0)[2], if stays_open { 1.0 } else { 0.0 }, "{name}: after leaving the switch");
    }
    let d = Driver::named("pass/CRB", 0);
    assert_eq!(d.agent_obs(0)[2], 1.0, "open regime: the door is open from the start");
}

#[test]
fn closed_door_blocks_and_open_door_passes() {
    // Agent 0 walks from (4,4) to (15,14), then tries to step into the door cell (15,15).
    for (name, passes) in [("pass/mace", false), ("pass/CRB", true)] {
        let mut d = Driver::named(name, 0);
        d.walk(0, &[(DOWN, 11), (RIGHT, 10)]);
        d.walk(0, &[(RIGHT, 1)]);
        let y = d.state[1] * GRID as f32;
        assert_eq!(y.round() as usize, if passes { 15 } else { 14 }, "{name}");
    }
}

#[test]
fn sigma_zero_gives_exact_coordinates() {
    let mut d = Driver::named("pass/CRB", 3);
    let mut rng = env_rng(1, 1);
    let mut actions = vec![0; 2];
    for _ in 0..500 {
        random_legal_actions(&d.avail.clone(), 4, &mut rng, &mut actions);
        d.step(&actions);
        for i in 0..2 {
            assert_eq!(d.agent_obs(i)[..2], d.state[2 * i..2 * i + 2], "agent {i}");
        }
    }
}

/// E[e] and E[e²] of e = clip(t + N(0, σ²), 0, 1) − t, by the midpoint rule over ±8σ.
fn clipped_error_moments(t: f64, sigma: f64) -> (f64, f64) {
    let n = 4000;
    let h = 16.0 * sigma / n as f64;
    let (mut m1, mut m2) = (0.0, 0.0);
    for k in 0..n {
        let x = -8.0 * sigma + (k as f64 + 0.5) * h;
        let density = (-0.5 * (x / sigma).powi(2)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        let e = (t + x).clamp(0.0, 1.0) - t;
        m1 += e * density * h;
        m2 += e * e * density * h;
    }
    (m1, m2)
}

#[test]
fn drift_has_the_configured_std_and_stays_clipped() {
    assert_eq!(GridConfig::preset(Task::Pass, "PFS").unwrap().sigma, 0.3);
    for sigma in [0.05f32, 0.3] {
        let config = GridConfig {
            task: Task::Pass,
            doors: DoorRegime::Open,
            sigma,
            dummy_ratio: 0.0,
            coins: 0,
            trigger_flag: true,
        };
        let mut d = Driver::new(Box::new(GridWorld::new("pass/test", config).unwrap()), 8);
        let mut rng = env_rng(2, 2);
        let mut actions = vec![0; 2];
        let (mut sum, mut sum_sq, mut count) = (0.0f64, 0.0f64, 0usize);
        let (mut want_sum, mut want_sum_sq) = (0.0f64, 0.0f64);
        let moments: Vec<(f64, f64)> =
            (0..=GRID).map(|c| clipped_error_moments(c as f64 / GRID as f64, f64::from(sigma))).collect();
        for _ in 0..20_000 {
            random_legal_actions(&d.avail.clone(), 4, &mut rng, &mut actions);
            d.step(&actions);
            for i in 0..2 {
                for k in 0..2 {
                    let (seen, truth) = (d.agent_obs(i)[k], d.state[2 * i + k]);
                    assert!((0.0..=1.0).contains(&seen), "observations are clipped to [0, 1]");
                    // σ = 0.05: coordinates far from the borders (clipping negligible); σ = 0.3:
                    // every coordinate, against the clipped normal's moments.
                    if sigma > 0.1 || (truth - 0.5).abs() <= 0.5 - 4.0 * sigma {
                        let e = f64::from(seen - truth);
                        let (m1, m2) = moments[(truth * GRID as f32).round() as usize];
                        sum += e;
                        sum_sq += e * e;
                        want_sum += m1;
                        want_sum_sq += m2;
                        count += 1;
                    }
                }
            }
        }
        let mean = sum / count as f64;
        let (want_mean, want_sq) = (want_sum / count as f64, want_sum_sq / count as f64);
        let (std, want_std) =
            ((sum_sq / count as f64 - mean * mean).sqrt(), (want_sq - want_mean * want_mean).sqrt());
        assert!(count > 10_000, "{count} samples");
        assert!((std - want_std).abs() < 0.03 * want_std, "σ = {sigma}: std {std} vs {want_std}");
        assert!(
            (mean - want_mean).abs() < 0.05 * f64::from(sigma),
            "σ = {sigma}: mean {mean} vs {want_mean}"
        );
        if sigma < 0.1 {
            assert!(
                (want_std - f64::from(sigma)).abs() < 1e-3,
                "far from the borders clipping is negligible"
            );
        }
    }
}

#[test]
fn coins_pay_once_and_disappear() {
    let mut d = Driver::named("pass/VMD", 5);
    let mut rng = env_rng(6, 6);
    let mut actions = vec![0; 2];
    let coins_left = |d: &Driver| d.state[d.state.len() - 2];
    let mut collected_total = 0.0;
    for _ in 0..299 {
        let before = coins_left(&d);
        random_legal_actions(&d.avail.clone(), 4, &mut rng, &mut actions);
        let out = d.step(&actions);
        let taken = ((before - coins_left(&d)) * 50.0).round();
        assert!(taken >= 0.0, "coins never come back within an episode");
        assert!((out.reward - 0.1 * taken).abs() < 1e-5, "reward {} for {taken} coins", out.reward);
        collected_total += taken;
        if let Some(m) = out.metrics {
            assert_eq!(m.extra[2], collected_total);
        }
    }
    assert!(collected_total > 0.0, "a 300-step random walk from the start collects some coins");
    // Coins stay low-value: a config whose coins could reach the success reward is refused.
    let config = GridConfig::preset(Task::Pass, "VMD").unwrap();
    assert_eq!(config.coins, 50);
    let too_many = GridConfig { coins: 1000, ..config };
    let err = GridWorld::new("pass/x", too_many).unwrap_err().to_string();
    assert!(err.contains("success reward"), "{err}");
}

#[test]
fn coins_are_placed_per_seed_on_free_cells_away_from_triggers() {
    let env = |seed| {
        let mut e = GridWorld::new("pass/TCB", GridConfig::preset(Task::Pass, "TCB").unwrap()).unwrap();
        let s = e.spec().clone();
        let (mut o, mut st, mut a) =
            (vec![0.0; s.n_agents * s.obs_dim], vec![0.0; s.state_dim], vec![false; 8]);
        e.reset(seed, Views { obs: &mut o, state: &mut st, avail: &mut a });
        e
    };
    let grid = |e: &GridWorld| {
        (0..GRID).flat_map(|x| (0..GRID).map(move |y| (x, y))).filter(|&c| e.coin_at(c)).collect::<Vec<_>>()
    };
    let (a, b, a2) = (env(1), env(2), env(1));
    assert_eq!(grid(&a).len(), 50);
    assert_eq!(grid(&a), grid(&a2), "same seed, same coins");
    assert_ne!(grid(&a), grid(&b), "different seeds, different coins");
    for c in grid(&a) {
        assert!(a.passable(c) && !a.layout().doors[0].cells.contains(&c), "coin on a wall or door at {c:?}");
        for &t in a.layout().switches.iter().chain(a.dummies()) {
            assert!(t.0.abs_diff(c.0) > 1 || t.1.abs_diff(c.1) > 1, "coin {c:?} adjacent to trigger {t:?}");
        }
    }
}

#[test]
fn dummy_triggers_open_nothing_and_alias_real_switches() {
    let config = GridConfig::preset(Task::Pass, "CAT").unwrap();
    assert_eq!(config.n_dummies(2), 1, "D = 0.5 of 2 switches");
    assert_eq!(GridConfig { dummy_ratio: 0.1, ..config.clone() }.n_dummies(2), 1, "at least one when D > 0");
    assert_eq!(GridConfig::preset(Task::SecretRoom, "TCB").unwrap().n_dummies(4), 2);
    let env = GridWorld::new("pass/CAT", config).unwrap();
    assert_eq!(env.dummies(), &[(26, 5)]);
    let mut d = Driver::new(Box::new(env), 0);
    let flag = 3;
    assert_eq!(d.agent_obs(0)[flag], 0.0);
    // Agent 0 walks from (4,4) via (4,5) to (26,5), onto the dummy, keeping 2 cells from the real
    // switch (24,3): flag on, door (latch regime) still closed.
    d.walk(0, &[(RIGHT, 1), (DOWN, 20)]);
    assert_eq!(d.agent_obs(0)[flag], 0.0, "(24,5) is within radius 1 of no trigger");
    d.walk(0, &[(DOWN, 1)]);
    assert_eq!(d.agent_obs(0)[flag], 1.0, "(25,5) is within radius 1 of the dummy");
    d.walk(0, &[(DOWN, 1)]);
    assert_eq!(d.agent_obs(0)[flag], 1.0, "on the dummy");
    assert_eq!(d.agent_obs(0)[2], 0.0, "a dummy opens nothing");
    // Then to (24,4), next to the real switch (24,3): the same flag, and the door latches open.
    d.walk(0, &[(UP, 2), (LEFT, 1)]);
    assert_eq!(d.agent_obs(0)[flag], 1.0, "real switch sets the same flag");
    assert_eq!(d.agent_obs(0)[2], 1.0, "a real switch opens the door");
    // With D = 0 the flag still reflects real switches; the `mace` preset has no flag.
    assert_eq!(make_env("pass/CRB").unwrap().spec().obs_dim, 4);
    assert_eq!(make_env("pass/TCB").unwrap().spec().obs_dim, 4);
    assert_eq!(make_env("pass/mace").unwrap().spec().obs_dim, 3);
}

#[test]
fn same_seed_same_trajectory_and_env_indices_get_distinct_streams() {
    let run = |seed: u64| {
        let envs = (0..2).map(|_| make_env("secretroom/TCB").unwrap()).collect();
        let mut venv = VecEnv::new(envs, seed, 1);
        let mut rng = env_rng(seed, 99);
        let mut actions = vec![0; 4];
        let mut trace = Vec::new();
        for _ in 0..400 {
            random_legal_actions(venv.avail(), 4, &mut rng, &mut actions);
            venv.step(&actions);
            trace.extend_from_slice(venv.obs());
            trace.extend(venv.reward());
        }
        trace
    };
    let (a, b) = (run(7), run(7));
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "same seed must replay bit-identically"
    );
    assert_ne!(a, run(8), "a different run seed changes the trajectory");
    // Within one VecEnv the two envs start from identical positions but get distinct noise.
    let envs = (0..2).map(|_| make_env("pass/PFS").unwrap()).collect();
    let venv = VecEnv::new(envs, 7, 1);
    let od = venv.spec().obs_dim * 2;
    assert_ne!(venv.obs()[..od], venv.obs()[od..2 * od], "env indices must draw distinct streams");
    assert_ne!(venv.episode_seed(0), venv.episode_seed(1));
}

#[test]
fn parallel_stepping_matches_serial() {
    let run = |threads| {
        let envs = (0..8).map(|_| make_env("multiroom/TCB").unwrap()).collect();
        let mut venv = VecEnv::new(envs, 5, threads);
        let mut rng = env_rng(5, 5);
        let mut actions = vec![0; 24];
        let mut trace = Vec::new();
        for _ in 0..350 {
            random_legal_actions(venv.avail(), 4, &mut rng, &mut actions);
            let done = venv.step(&actions).len();
            trace.extend_from_slice(venv.obs());
            trace.push(done as f32);
        }
        trace
    };
    assert_eq!(run(1), run(2));
}

/// A vector env computes count keys only when asked ([`VecEnv::counting`]), and then they are
/// each env's own keys for the observations to act on, across auto-resets.
#[test]
fn count_keys_are_computed_only_when_asked() {
    let build = || (0..3).map(|_| make_env("pass/TCB").unwrap()).collect::<Vec<_>>();
    let plain = VecEnv::new(build(), 2, 1);
    assert!(plain.count_keys().is_none() && plain.final_count_keys().is_none(), "off by default");
    let mut venv = VecEnv::new(build(), 2, 1).counting();
    let mut twins = build();
    let spec = venv.spec().clone();
    let (mut obs, mut state, mut avail) = (
        vec![0.0; spec.n_agents * spec.obs_dim],
        vec![0.0; spec.state_dim],
        vec![false; spec.n_agents * spec.n_actions],
    );
    for (k, twin) in twins.iter_mut().enumerate() {
        twin.reset(venv.episode_seed(k), Views { obs: &mut obs, state: &mut state, avail: &mut avail });
    }
    let mut rng = env_rng(3, 0);
    let mut ended = 0;
    for _ in 0..700 {
        let mut actions = vec![0; 3 * spec.n_agents];
        for a in actions.iter_mut() {
            *a = (rng.next_u64() % spec.n_actions as u64) as usize;
        }
        venv.step(&actions);
        for (k, twin) in twins.iter_mut().enumerate() {
            let n = spec.n_agents;
            let out = twin.step(
                &actions[k * n..(k + 1) * n],
                Views { obs: &mut obs, state: &mut state, avail: &mut avail },
            );
            if out.done() {
                ended += 1;
                twin.reset(
                    venv.episode_seed(k),
                    Views { obs: &mut obs, state: &mut state, avail: &mut avail },
                );
            }
            let mut keys = vec![CountKey::default(); n];
            assert!(twin.count_keys(&mut keys));
            assert_eq!(keys, venv.count_keys().unwrap()[k * n..(k + 1) * n], "env {k}");
        }
    }
    assert!(ended >= 3, "episodes ended and were reset: {ended}");
}

//! UAV-MEC checks of issue 11: latency accounting on a hand-made scenario, arrival statistics,
//! bursts, message delivery, and the heuristic against random play on every map.

use evagen_envs::rollout::{FixedPolicy, play_episode};
use evagen_envs::uavmec::tasks::{Bursts, Class, Task};
use evagen_envs::uavmec::world::{UAV_CPU_HZ, World};
use evagen_envs::uavmec::{MapId, MapSpec, UavMecConfig, UavMecEnv};
use evagen_envs::{MultiAgentEnv, Views, env_rng, make_env};

/// Urban base with one UAV above one static user and no arrivals.
fn lone_pair() -> World {
    let base = UavMecConfig::preset(MapId::Urban, "base").unwrap();
    let spec = MapSpec { n_uavs: 1, n_users: 1, mean_speed: 0.0, speed_std: 0.0, ..base.spec };
    let mut world = World::new(UavMecConfig { spec, arrival_rate: 0.0, ..base });
    world.reset(7);
    (world.uavs[0].x, world.uavs[0].y) = (500.0, 500.0);
    (world.users[0].x, world.users[0].y) = (550.0, 500.0);
    world
}

fn ls_task(arrival: f64, deadline: f64) -> Task {
    Task { class: Class::Ls, user: 0, bits: 1e5, cycles: 5e7, arrival, deadline, ready: arrival, work: 1e5 }
}

/// The rate the lone user gets on the whole 2 MHz in the link state of the last slot.
fn lone_rate(world: &World) -> f64 {
    world.radio.rate(world.radio.uav_bandwidth_hz, world.radio.path_loss_db(50.0, 100.0, world.los[0]))
}

#[test]
fn latency_is_upload_plus_queueing_plus_compute() {
    // One LS task alone: upload 1e5 bits at the link's rate, then 5e7 cycles at 10 GHz (5 ms).
    let mut world = lone_pair();
    world.users[0].uplink.push(ls_task(0.2, 0.3)).unwrap();
    world.step(&[0], &[true]);
    let want = 1e5 / lone_rate(&world) + 5e7 / UAV_CPU_HZ;
    assert_eq!((world.tally.done, world.tally.failed), ([1, 0], [0, 0]));
    assert!((world.tally.latency - want).abs() < 1e-12, "{} vs {want}", world.tally.latency);

    // Two LS tasks arriving together: the second waits for the first's upload and computes
    // after it uploads (the CPU is free by then), so its latency adds one upload.
    let mut world = lone_pair();
    world.users[0].uplink.push(ls_task(0.2, 0.3)).unwrap();
    world.users[0].uplink.push(ls_task(0.2, 0.31)).unwrap();
    world.step(&[0], &[true]);
    let upload = 1e5 / lone_rate(&world);
    let want = (upload + 5e7 / UAV_CPU_HZ) + (2.0 * upload + 5e7 / UAV_CPU_HZ);
    assert_eq!(world.tally.done, [2, 0]);
    assert!((world.tally.latency - want).abs() < 1e-12, "{} vs {want}", world.tally.latency);
}

#[test]
fn a_deadline_at_the_completion_time_is_met_and_a_hair_earlier_is_missed() {
    let exact = |world: &World| 0.2 + 1e5 / lone_rate(world) + 5e7 / UAV_CPU_HZ;
    // The link state of the slot is drawn in the step; a dry run with the same seed finds it.
    let mut dry = lone_pair();
    dry.step(&[0], &[true]);
    let deadline = exact(&dry);
    let mut world = lone_pair();
    world.users[0].uplink.push(ls_task(0.2, deadline)).unwrap();
    world.step(&[0], &[true]);
    assert_eq!((world.tally.done, world.tally.failed), ([1, 0], [0, 0]));
    let mut world = lone_pair();
    world.users[0].uplink.push(ls_task(0.2, deadline - 1e-9)).unwrap();
    world.step(&[0], &[true]);
    assert_eq!((world.tally.done, world.tally.failed), ([0, 0], [1, 0]));
}

#[test]
fn ls_preempts_an_lt_upload() {
    let mut world = lone_pair();
    let lt = Task { class: Class::Lt, bits: 4e7, cycles: 1e9, deadline: 9.0, work: 4e7, ..ls_task(0.0, 9.0) };
    world.users[0].uplink.push(lt).unwrap();
    world.users[0].uplink.push(ls_task(0.2, 0.3)).unwrap();
    world.step(&[0], &[true]);
    let want = 1e5 / lone_rate(&world) + 5e7 / UAV_CPU_HZ;
    assert_eq!(world.tally.done, [1, 0], "the LS task is done, the 40 Mbit LT upload is not");
    assert!((world.tally.latency - want).abs() < 1e-12, "LS never waited: {}", world.tally.latency);
}

#[test]
fn an_unserved_ls_task_expires_and_is_counted() {
    let mut world = lone_pair();
    world.users[0].uplink.push(ls_task(0.2, 0.3)).unwrap();
    world.step(&[0], &[false]);
    assert_eq!((world.tally.done, world.tally.failed), ([0, 0], [1, 0]));
    assert_eq!(world.ls_failures, vec![1]);
}

/// Plays `slots` random slots of `name`, calling `each` with the env after every one.
fn play(name: &str, slots: usize, mut each: impl FnMut(&UavMecEnv)) {
    let map = MapId::ALL.iter().copied().find(|m| name.starts_with(m.name())).unwrap();
    let config = UavMecConfig::preset(map, name.split_once('/').unwrap().1).unwrap();
    let mut env = UavMecEnv::new(name, config).unwrap();
    let spec = env.spec().clone();
    let (mut obs, mut state, mut avail) = (
        vec![0.0; spec.n_agents * spec.obs_dim],
        vec![0.0; spec.state_dim],
        vec![false; spec.n_agents * spec.n_actions],
    );
    let mut rng = env_rng(11, 0);
    let mut actions = vec![0; spec.n_agents];
    let mut episode = 0;
    env.reset(episode, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
    for _ in 0..slots {
        evagen_envs::env::random_legal_actions(&avail, spec.n_actions, &mut rng, &mut actions);
        let out = env.step(&actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        each(&env);
        if out.done() {
            episode += 1;
            env.reset(episode, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        }
    }
}

#[test]
fn arrivals_match_lambda_and_the_ls_share_rho() {
    for name in ["urban/qos", "dense/load"] {
        let (mut ls, mut ls_slots, mut all, mut all_slots, mut before) = (0u64, 0u64, 0u64, 0u64, 0u64);
        play(name, 2000, |env| {
            let w = env.world();
            ls += w.users.iter().map(|u| u64::from(u.ls_arrivals)).sum::<u64>();
            ls_slots += w.users.len() as u64;
            // Arrivals are the growth of the generated count (the last slot's settling aside).
            let generated: u64 = w.tally.generated.iter().sum();
            if w.slot < w.config.episode_limit {
                all += generated - if w.slot == 1 { 0 } else { before };
                all_slots += w.users.len() as u64;
            }
            before = generated;
        });
        let c = preset(name);
        let (ls_rate, rate) = (ls as f64 / ls_slots as f64, all as f64 / all_slots as f64);
        assert!((rate - c.arrival_rate).abs() < 0.02 * c.arrival_rate, "{name}: λ {rate}");
        assert!((ls_rate / rate - c.ls_share).abs() < 0.01, "{name}: ρ {}", ls_rate / rate);
    }
}

fn preset(name: &str) -> UavMecConfig {
    let (map, variant) = name.split_once('/').unwrap();
    let map = MapId::ALL.iter().copied().find(|m| m.name() == map).unwrap();
    UavMecConfig::preset(map, variant).unwrap()
}

#[test]
fn every_task_generated_is_done_or_failed_and_the_rates_are_the_counts() {
    for name in ["urban/base", "emergency/critical", "dense/extreme"] {
        play(name, 100, |env| {
            let t = &env.world().tally;
            let queued: u64 = env
                .world()
                .users
                .iter()
                .map(|u| (u.uplink.tasks().len() + u.local.tasks().len()) as u64)
                .sum::<u64>()
                + env.world().uavs.iter().map(|u| u.cpu.tasks().len() as u64).sum::<u64>();
            let generated: u64 = t.generated.iter().sum();
            let left: u64 = t.done.iter().sum::<u64>() + t.failed.iter().sum::<u64>();
            if env.world().slot < 100 {
                assert_eq!(generated, left + queued, "{name}");
            }
        });
        let mut env = make_env(name).unwrap();
        let m = play_episode(env.as_mut(), 3, FixedPolicy::Random, |_| {});
        let (sr_ls, vr_ls) = (m.extra[1], m.extra[3]);
        assert!((sr_ls + vr_ls - 1.0).abs() < 1e-6, "{name}: SR_LS + VR_LS = 1");
        assert!((0.0..=1.0).contains(&m.extra[0]) && m.length == 100);
    }
}

#[test]
fn bursts_raise_the_ls_rate_by_their_factor() {
    let (mut on, mut on_slots, mut off, mut off_slots) = (0u64, 0u64, 0u64, 0u64);
    play("emergency/base", 4000, |env| {
        let w = env.world();
        for user in &w.users {
            if w.burst_on[user.group] {
                (on, on_slots) = (on + u64::from(user.ls_arrivals), on_slots + 1);
            } else {
                (off, off_slots) = (off + u64::from(user.ls_arrivals), off_slots + 1);
            }
        }
    });
    let c = preset("emergency/base");
    let (on_rate, off_rate) = (on as f64 / on_slots as f64, off as f64 / off_slots as f64);
    let base = c.arrival_rate * c.ls_share;
    assert!((on_rate / off_rate - Bursts::FACTOR).abs() < 0.3, "ON/OFF {on_rate}/{off_rate}");
    assert!((off_rate - base * Bursts::multiplier(false)).abs() < 0.03 * base, "{off_rate}");
    let share = on_slots as f64 / (on_slots + off_slots) as f64;
    assert!((share - Bursts::on_share()).abs() < 0.05, "ON share {share}");
}

#[test]
fn messages_arrive_with_probability_one_minus_p() {
    for name in ["urban/base", "emergency/critical"] {
        let (mut fresh, mut links) = (0u64, 0u64);
        play(name, 3000, |env| {
            let m = env.world().uavs.len();
            for i in 0..m {
                for j in (0..m).filter(|&j| j != i) {
                    fresh += u64::from(env.perception().delivered(i, j));
                    links += 1;
                }
            }
        });
        let want = 1.0 - preset(name).message_loss;
        let got = fresh as f64 / links as f64;
        assert!((got - want).abs() < 0.01, "{name}: delivered {got} vs {want}");
    }
}

/// The heuristic (toward the LS demand of the users nearest, admit everything admissible)
/// beats random play on SR and VR_LS on every map's base variant, over the same 8 episodes.
#[test]
fn the_heuristic_beats_random_on_every_map() {
    for name in ["urban/base", "emergency/base", "dense/base"] {
        let mean = |policy| {
            let (mut sr, mut vr) = (0.0, 0.0);
            for seed in 0..8 {
                let mut env = make_env(name).unwrap();
                let m = play_episode(env.as_mut(), seed, policy, |_| {});
                (sr, vr) = (sr + m.extra[0] / 8.0, vr + m.extra[3] / 8.0);
            }
            (sr, vr)
        };
        let (heuristic, random) = (mean(FixedPolicy::Scripted), mean(FixedPolicy::Random));
        assert!(
            heuristic.0 > random.0 + 0.05 && heuristic.1 < random.1 - 0.1,
            "{name}: {heuristic:?} vs {random:?}"
        );
    }
}

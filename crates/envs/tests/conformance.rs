//! `MultiAgentEnv` conformance, run over every registered preset: buffer sizes match the spec,
//! masks allow at least one action, `terminated` and `truncated` are never both set, metrics
//! come exactly once per episode, observations are finite, and 10k random steps never panic.

use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env, registry};

const STEPS: usize = 10_000;

/// Random steps of env `name` with step limit `limit`: [`STEPS`], except on SMAClite's combat
/// maps beyond the paper's three (up to 66 units, up to 40 times slower a step; the replay of
/// SMAClite's own episodes covers their rules), which run until two episodes can have ended.
fn steps(name: &str, limit: usize) -> usize {
    let paper = ["2m_vs_1z/", "3m/", "8m/"].iter().any(|m| name.starts_with(m));
    if evagen_envs::combat::handles(name) && !paper { STEPS.min(2 * limit + 2) } else { STEPS }
}

#[test]
fn every_preset_conforms() {
    for name in registry::names() {
        let mut env = make_env(&name).unwrap();
        let spec = env.spec().clone();
        assert!(
            spec.n_agents > 0 && spec.obs_dim > 0 && spec.state_dim > 0 && spec.n_actions > 0,
            "{name}: {spec:?}"
        );
        assert!(
            env.metric_names().len() <= evagen_envs::EpisodeMetrics::MAX_EXTRA,
            "{name}: too many metrics"
        );
        let (n, a) = (spec.n_agents, spec.n_actions);
        // Sentinels reveal any slot an env forgets to write.
        let mut obs = vec![f32::NAN; n * spec.obs_dim];
        let mut state = vec![f32::NAN; spec.state_dim];
        let mut avail = vec![false; n * a];
        env.reset(11, evagen_envs::Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        let mut rng = env_rng(5, 0);
        let mut actions = vec![0; n];
        let (mut episodes, mut steps_in_episode, mut ret) = (0, 0u32, 0.0f32);
        for t in 0..steps(&name, spec.episode_limit) {
            assert!(obs.iter().chain(&state).all(|v| v.is_finite()), "{name} step {t}: non-finite obs/state");
            for (i, mask) in avail.chunks_exact(a).enumerate() {
                assert!(mask.iter().any(|&ok| ok), "{name} step {t}: agent {i} has no legal action");
            }
            random_legal_actions(&avail, a, &mut rng, &mut actions);
            let out = env
                .step(&actions, evagen_envs::Views { obs: &mut obs, state: &mut state, avail: &mut avail });
            steps_in_episode += 1;
            ret += out.reward;
            assert!(!(out.terminated && out.truncated), "{name} step {t}: terminated and truncated");
            assert_eq!(
                out.metrics.is_some(),
                out.done(),
                "{name} step {t}: metrics must come exactly at episode end"
            );
            assert!(steps_in_episode as usize <= spec.episode_limit, "{name}: episode exceeded its limit");
            if let Some(m) = out.metrics {
                assert_eq!(m.length, steps_in_episode, "{name}: episode length");
                assert!(
                    (m.episode_return - ret).abs() <= 1e-3 * ret.abs().max(1.0),
                    "{name}: return {} vs summed {ret}",
                    m.episode_return
                );
                assert_eq!(m.success, out.terminated && m.success, "{name}: success on a truncated episode");
                episodes += 1;
                steps_in_episode = 0;
                ret = 0.0;
                env.reset(
                    t as u64,
                    evagen_envs::Views { obs: &mut obs, state: &mut state, avail: &mut avail },
                );
            }
        }
        assert!(episodes > 0, "{name}: no episode ended");
    }
}

#[test]
fn vec_env_buffers_match_spec_and_auto_reset() {
    for name in registry::names() {
        let envs = (0..3).map(|_| make_env(&name).unwrap()).collect();
        let mut venv = VecEnv::new(envs, 1, 1);
        let s = venv.spec().clone();
        assert_eq!(venv.obs().len(), 3 * s.n_agents * s.obs_dim, "{name}");
        assert_eq!(venv.state().len(), 3 * s.state_dim, "{name}");
        assert_eq!(venv.avail().len(), 3 * s.n_agents * s.n_actions, "{name}");
        let mut rng = env_rng(2, 0);
        let mut actions = vec![0; 3 * s.n_agents];
        let mut finished = 0;
        for _ in 0..(s.episode_limit + 1) {
            random_legal_actions(venv.avail(), s.n_actions, &mut rng, &mut actions);
            let seeds: Vec<u64> = (0..3).map(|k| venv.episode_seed(k)).collect();
            let ended = venv.step(&actions).to_vec();
            for ep in ended {
                assert_eq!(ep.seed, seeds[ep.env], "{name}: finished episode reports its own seed");
                assert_ne!(venv.episode_seed(ep.env), ep.seed, "{name}: auto-reset draws a new seed");
                finished += 1;
            }
        }
        assert!(finished >= 3, "{name}: every env must end an episode within limit + 1 steps");
    }
}

#[test]
fn an_episode_is_a_function_of_its_seed_alone() {
    for name in registry::names() {
        let (mut fresh, mut used) = (make_env(&name).unwrap(), make_env(&name).unwrap());
        let s = fresh.spec().clone();
        let buffers = || {
            (vec![0.0; s.n_agents * s.obs_dim], vec![0.0; s.state_dim], vec![false; s.n_agents * s.n_actions])
        };
        let ((mut o1, mut s1, mut a1), (mut o2, mut s2, mut a2)) = (buffers(), buffers());
        let mut rng = env_rng(4, 0);
        let mut actions = vec![0; s.n_agents];
        used.reset(99, evagen_envs::Views { obs: &mut o2, state: &mut s2, avail: &mut a2 });
        for _ in 0..5 {
            random_legal_actions(&a2, s.n_actions, &mut rng, &mut actions);
            used.step(&actions, evagen_envs::Views { obs: &mut o2, state: &mut s2, avail: &mut a2 });
        }
        fresh.reset(7, evagen_envs::Views { obs: &mut o1, state: &mut s1, avail: &mut a1 });
        used.reset(7, evagen_envs::Views { obs: &mut o2, state: &mut s2, avail: &mut a2 });
        for t in 0..20 {
            assert!(
                o1 == o2 && s1 == s2 && a1 == a2,
                "{name} step {t}: the earlier episode leaks into this one"
            );
            random_legal_actions(&a1, s.n_actions, &mut rng, &mut actions);
            let r1 =
                fresh.step(&actions, evagen_envs::Views { obs: &mut o1, state: &mut s1, avail: &mut a1 });
            let r2 = used.step(&actions, evagen_envs::Views { obs: &mut o2, state: &mut s2, avail: &mut a2 });
            assert_eq!(r1, r2, "{name} step {t}");
            if r1.done() {
                break;
            }
        }
    }
}

#[test]
fn reseed_plays_the_episodes_of_a_fresh_vec_env() {
    for name in ["pass/TCB", "3m/FULL", "urban/base"] {
        let build = || (0..2).map(|_| make_env(name).unwrap()).collect::<Vec<_>>();
        let mut reused = VecEnv::new(build(), 1, 1);
        let s = reused.spec().clone();
        let mut rng = env_rng(3, 0);
        let mut actions = vec![0; 2 * s.n_agents];
        for _ in 0..7 {
            random_legal_actions(reused.avail(), s.n_actions, &mut rng, &mut actions);
            reused.step(&actions);
        }
        let obs_ptr = reused.obs().as_ptr();
        reused.reseed(9);
        let mut fresh = VecEnv::new(build(), 9, 1);
        assert_eq!(reused.obs().as_ptr(), obs_ptr, "{name}: reseed keeps the buffers");
        for _ in 0..(s.episode_limit + 1) {
            assert_eq!(reused.obs(), fresh.obs(), "{name}");
            assert_eq!(reused.state(), fresh.state(), "{name}");
            assert_eq!(reused.avail(), fresh.avail(), "{name}");
            assert_eq!(
                (0..2).map(|k| reused.episode_seed(k)).collect::<Vec<_>>(),
                (0..2).map(|k| fresh.episode_seed(k)).collect::<Vec<_>>()
            );
            random_legal_actions(fresh.avail(), s.n_actions, &mut rng, &mut actions);
            let a = reused.step(&actions).to_vec();
            assert_eq!(a, fresh.step(&actions), "{name}");
        }
    }
}

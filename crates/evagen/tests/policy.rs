//! `Policy`: a trained run acting on observations from outside plays exactly the episodes
//! `evaluate` plays, recurrent or not, and refuses malformed batches.

use std::path::PathBuf;

use evagen::envs::{EpisodeMetrics, VecEnv, make_env_with};
use evagen::policy::Policy;
use evagen::run::{self, RunOptions, Silent};
use evagen::{Config, EvalPolicy};

/// The scratch directory of test run `name`.
fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("evagen-policy-{}-{name}", std::process::id()))
}

/// A tiny run of `algo` on `env` trained in [`scratch`]`(name)`; its run directory.
fn trained(name: &str, algo: &str, env: &str, extra: &[&str]) -> PathBuf {
    let out = scratch(name);
    let _ = std::fs::remove_dir_all(&out);
    let sets: Vec<String> = [&format!("algo={algo}"), &format!("env={env}"), "n_envs=4", "rollout_len=50"]
        .into_iter()
        .chain(["steps=400", "eval_episodes=2", "ppo.epochs=2"])
        .chain(extra.iter().copied())
        .map(String::from)
        .collect();
    let config = Config::resolve(&[], &sets).unwrap();
    run::train(config, &out, &RunOptions::default(), &mut Silent).unwrap().dir
}

/// `evaluate`'s loop driven from outside: the policy acts on a vector env of the eval seed.
fn play(policy: &mut Policy, episodes: usize, how: EvalPolicy) -> Vec<EpisodeMetrics> {
    let c = policy.config().clone();
    let envs = (0..episodes).map(|_| make_env_with(&c.env, &c.env_options()).unwrap()).collect();
    let mut venv = VecEnv::new(envs, policy.eval_seed(), 1);
    let mut results: Vec<Option<EpisodeMetrics>> = vec![None; episodes];
    let mut starts = vec![false; episodes];
    policy.reset();
    while results.iter().any(Option::is_none) {
        let actions = policy.act(venv.obs(), venv.avail(), Some(&starts), how).unwrap().to_vec();
        starts.fill(false);
        for f in venv.step(&actions) {
            results[f.env].get_or_insert(f.metrics);
            starts[f.env] = true;
        }
    }
    results.into_iter().flatten().collect()
}

#[test]
fn a_loaded_policy_plays_the_evaluation_episodes() {
    for (name, algo, env, extra) in [
        ("mlp", "mappo", "urban/base", &[][..]),
        ("gru", "mappo", "pass/VMD", &["network.gru=true"][..]),
        ("eva", "eva-gen", "pass/VMD", &["eva.belief=sample"][..]),
    ] {
        let dir = trained(name, algo, env, extra);
        let mut policy = Policy::load(&dir, None).unwrap();
        assert_eq!(policy.env_steps(), 400);
        for how in [EvalPolicy::Greedy, EvalPolicy::Sample] {
            let opts = run::EvalOptions { episodes: Some(5), policy: Some(how), ..Default::default() };
            let (_, _, expected) = run::evaluate(&dir, &opts).unwrap();
            let results = play(&mut policy, 5, how);
            let mean = |f: &dyn Fn(&EpisodeMetrics) -> f32| results.iter().map(f).sum::<f32>() / 5.0;
            assert_eq!(expected.mean_return, mean(&|m| m.episode_return), "{name} {how:?}");
            assert_eq!(expected.mean_length, mean(&|m| m.length as f32), "{name} {how:?}");
            assert_eq!(expected.success_rate, mean(&|m| f32::from(u8::from(m.success))), "{name} {how:?}");
            assert!(
                results.iter().any(|m| m.episode_return != results[0].episode_return),
                "{name}: episodes differ"
            );
        }
        std::fs::remove_dir_all(scratch(name)).unwrap();
    }
}

#[test]
fn malformed_batches_and_runs_are_refused() {
    let dir = trained("bad", "mappo", "3m/CBC", &[]);
    let mut policy = Policy::load(&dir, None).unwrap();
    let (n, od, a) = (3, policy.spec().obs_dim, policy.spec().n_actions);
    let (obs, avail) = (vec![0.0; 2 * n * od], vec![true; 2 * n * a]);
    let err = |r: Result<&[usize], evagen::Error>| r.map(|_| ()).unwrap_err().to_string();
    let m = err(policy.act(&obs[1..], &avail, None, EvalPolicy::Greedy));
    assert!(m.contains("observations") && m.contains("[E × 3 × 30]"), "{m}");
    let m = err(policy.act(&obs, &avail[1..], None, EvalPolicy::Greedy));
    assert!(m.contains("expected [2 × 3 × 9]"), "{m}");
    let mut masked = avail.clone();
    masked[a * 4..a * 5].fill(false);
    let m = err(policy.act(&obs, &masked, None, EvalPolicy::Greedy));
    assert!(m.contains("agent 1 of env 1 has no legal action"), "{m}");
    assert_eq!(policy.act(&obs, &avail, None, EvalPolicy::Greedy).unwrap().len(), 2 * n);
    let m = err(policy.act(&obs[..n * od], &avail[..n * a], None, EvalPolicy::Greedy));
    assert!(m.contains("acts for 2; reset it"), "{m}");
    let m = err(policy.act(&obs, &avail, Some(&[true]), EvalPolicy::Greedy));
    assert!(m.contains("episode starts"), "{m}");
    let m = Policy::load(&dir, Some(7)).err().unwrap().to_string();
    assert!(m.contains("has no checkpoint at that step; it has: 0, 400"), "{m}");
    let m = Policy::load(&dir.join("missing"), None).err().unwrap().to_string();
    assert!(m.contains("not a run directory"), "{m}");
    std::fs::remove_dir_all(scratch("bad")).unwrap();
}

//! Criterion benchmark: one vectorised step of 64 envs under random legal actions (auto-resets
//! included), for each GridWorld task's TCB preset and for combat maps (the paper's, clean and
//! fully stressed, and SMAClite's 2s3z and 27m_vs_30m); throughput in agent-steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env};

const ENVS: usize = 64;

fn bench_presets(c: &mut Criterion, group_name: &str, names: &[&str]) {
    let mut group = c.benchmark_group(group_name);
    for &name in names {
        let envs = (0..ENVS).map(|_| make_env(name).unwrap()).collect();
        let mut venv = VecEnv::new(envs, 0, 1);
        let spec = venv.spec().clone();
        let mut rng = env_rng(0, 1);
        let mut actions = vec![0; ENVS * spec.n_agents];
        group.throughput(Throughput::Elements((ENVS * spec.n_agents) as u64));
        group.bench_function(name, |b| {
            b.iter(|| {
                random_legal_actions(venv.avail(), spec.n_actions, &mut rng, &mut actions);
                venv.step(&actions).len()
            })
        });
    }
    group.finish();
}

fn gridworld(c: &mut Criterion) {
    bench_presets(c, "gridworld_step_64", &["pass/TCB", "secretroom/TCB", "multiroom/TCB"]);
}

fn combat(c: &mut Criterion) {
    let names = ["2m_vs_1z/CBC", "3m/CBC", "3m/FULL", "8m/CBC", "8m/FULL", "2s3z/CBC", "27m_vs_30m/CBC"];
    bench_presets(c, "combat_step_64", &names);
}

criterion_group!(benches, gridworld, combat);
criterion_main!(benches);

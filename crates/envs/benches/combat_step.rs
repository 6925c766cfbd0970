//! Criterion benchmark: one vectorised step of 64 combat envs under random legal actions, for
//! the clean and the fully stressed presets; throughput in agent-steps (auto-resets included).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env};

const ENVS: usize = 64;

fn combat_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("combat_vec_env_step_64");
    for name in ["2m_vs_1z/CBC", "2m_vs_1z/FULL", "3m/CBC", "3m/FULL", "8m/CBC", "8m/FULL"] {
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

criterion_group!(benches, combat_step);
criterion_main!(benches);

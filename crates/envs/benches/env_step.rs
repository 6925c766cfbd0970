//! Criterion benchmark: one vectorised step of 64 envs of each GridWorld task's TCB preset
//! under random legal actions; throughput in agent-steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env};

const ENVS: usize = 64;

fn env_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("vec_env_step_64");
    for name in ["pass/TCB", "secretroom/TCB", "multiroom/TCB"] {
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

criterion_group!(benches, env_step);
criterion_main!(benches);

//! MACE's intrinsic rewards, step by step, against the official code
//! (`tests/fixtures/mace_intrinsic_rewards.json`, recorded from SigmaBM/MACE; provenance in
//! `tests/fixtures/README.md`, every field in `mace_intrinsic_rewards.md`). The recorded
//! trajectories are replayed through `evagen::bonus::Mace`, and every recorded term must
//! match: float32 bit-exact where the operation order is MACE's, else within 1e-5 relative.

use evagen::bonus::hindsight::{obs_key, sample_key, z_bin};
use evagen::bonus::{Mace, MaceConfig};
use evagen::envs::{CountKey, EnvSpec};
use serde_json::Value;

const T: usize = 300;
const E: usize = 2;
const N: usize = 2;
const GRID: u32 = 30;

fn fixture() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/mace_intrinsic_rewards.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read fixture {path}: {e}"));
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn f32s(v: &Value) -> Vec<f32> {
    match v {
        Value::Array(a) => a.iter().flat_map(f32s).collect(),
        x => vec![x.as_f64().expect("a number") as f32],
    }
}

fn ints(v: &Value) -> Vec<i64> {
    match v {
        Value::Array(a) => a.iter().flat_map(ints).collect(),
        x => vec![x.as_i64().expect("an integer")],
    }
}

/// `[thread][t]` fixture rows → our `[t][env]` order (one agent's column).
fn by_step<X: Copy>(per_thread: &[X], steps: usize) -> Vec<X> {
    (0..steps * E).map(|s| per_thread[(s % E) * steps + s / E]).collect()
}

fn key([x, y, door]: [i64; 3]) -> CountKey {
    CountKey { cell: x as u32 * GRID + y as u32, flags: door as u32 }
}

fn exact(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let bad: Vec<usize> = (0..got.len()).filter(|&k| got[k].to_bits() != want[k].to_bits()).collect();
    assert!(
        bad.is_empty(),
        "{what}: {} of {} differ, first at {}: {} vs {}",
        bad.len(),
        got.len(),
        bad[0],
        got[bad[0]],
        want[bad[0]]
    );
}

fn close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= 1e-5 * w.abs().max(1.0), "{what}[{k}]: {g} vs {w}");
    }
}

/// One agent's column of a `[T' × E × N]` field.
fn column<X: Copy>(field: &[X], agent: usize) -> Vec<X> {
    field.iter().skip(agent).step_by(N).copied().collect()
}

#[test]
fn mace_bonus_matches_the_official_code_term_by_term() {
    let data = fixture();
    for scenario in data["scenarios"].as_array().unwrap() {
        let name = scenario["name"].as_str().unwrap();
        let c = &scenario["config"];
        let config = MaceConfig::default();
        assert_eq!(
            (c["self_coef"].as_f64(), c["other_coef"].as_f64(), c["ir_coef"].as_f64()),
            (Some(config.self_coef), Some(config.other_coef), Some(config.ir_coef)),
        );
        assert_eq!(c["hdd_count_window"].as_u64(), Some(config.window as u64));
        assert_eq!(c["discrete_nbins"].as_u64(), Some(config.novelty_bins as u64));
        let spec = EnvSpec {
            name: "pass/mace".into(),
            n_agents: N,
            obs_dim: 3,
            state_dim: 8,
            n_actions: 4,
            episode_limit: 300,
        };
        let gamma = c["gamma"].as_f64().unwrap() as f32;
        let mut mace = Mace::new(&config, &spec, E, T, gamma, true, 0).unwrap();
        for rollout in scenario["rollouts"].as_array().unwrap() {
            let r = rollout["rollout"].as_u64().unwrap() as usize;
            let at = |what: &str| format!("{name} rollout {r}: {what}");
            let agents = rollout["agents"].as_array().unwrap();
            // Replay the trajectory: keys of every observation, terminal observations, masks.
            let obs: Vec<Vec<i64>> = agents.iter().map(|a| ints(&a["obs"])).collect();
            let key_at = |t: usize, e: usize, i: usize| {
                let o = &obs[i][(e * (T + 1) + t) * 3..][..3];
                key([o[0], o[1], o[2]])
            };
            let mask = ints(&agents[0]["mask"]);
            let done: Vec<bool> = (0..T * E).map(|s| mask[(s % E) * (T + 1) + s / E + 1] == 0).collect();
            let mut finals = vec![CountKey::default(); T * E * N];
            for end in rollout["terminal_obs"].as_array().unwrap() {
                let (e, t) = (end[0].as_u64().unwrap() as usize, end[1].as_u64().unwrap() as usize);
                assert!(done[t * E + e], "{}", at("a terminal observation where no episode ended"));
                for i in 0..N {
                    let o = ints(&end[2 + i]);
                    finals[(t * E + e) * N + i] = key([o[0], o[1], o[2]]);
                }
            }
            let row = |t: usize| -> Vec<CountKey> { (0..E * N).map(|k| key_at(t, k / N, k % N)).collect() };
            mace.begin(&row(0));
            for t in 0..T {
                mace.step(t, &row(t + 1), &finals[t * E * N..(t + 1) * E * N], &done[t * E..(t + 1) * E]);
            }
            let interleave = |field: &str, steps: usize| -> Vec<f32> {
                let cols: Vec<Vec<f32>> = agents.iter().map(|a| by_step(&f32s(&a[field]), steps)).collect();
                (0..steps * E * N).map(|k| cols[k % N][k / N]).collect()
            };
            let actions: Vec<usize> = {
                let cols: Vec<Vec<i64>> = agents.iter().map(|a| by_step(&ints(&a["action"]), T)).collect();
                (0..T * E * N).map(|k| cols[k % N][k / N] as usize).collect()
            };
            let log_probs = interleave("log_prob", T);
            let ext = interleave("ext_reward", T);
            let mut rewards = ext.clone();
            mace.add_rewards(&actions, &log_probs, &done, &mut rewards);
            let terms = mace.terms().clone();

            // 1. Visit counts (the env sum, and the table used for novelty) and novelty.
            let vc = &rollout["visit_counts"];
            let (env_sum, used) = (ints(&vc["env_sum"]), ints(&vc["used"]));
            for i in 0..N {
                for cell in 0..GRID * GRID {
                    let k = i * 900 + cell as usize;
                    let last = (0..E).filter(|&e| key_at(T, e, i).cell == cell).count() as i64;
                    assert_eq!(i64::from(mace.visits(i, cell)), env_sum[k], "{}", at("summed visit count"));
                    assert_eq!(i64::from(mace.visits(i, cell)) - last, used[k], "{}", at("used visit count"));
                }
            }
            for (j, nov) in rollout["novelty"].as_array().unwrap().iter().enumerate() {
                let count: Vec<i64> = column(&terms.count, j).iter().map(|&c| i64::from(c)).collect();
                assert_eq!(count, by_step(&ints(&nov["count"]), T + 1), "{}", at("counts"));
                exact(&column(&terms.novelty, j), &by_step(&f32s(&nov["u"]), T + 1), &at("novelty u"));
            }
            // 2. Bins.
            for (j, disc) in rollout["disc"].as_array().unwrap().iter().enumerate() {
                exact(mace.bins(j).bounds(), &f32s(&disc["bounds_after"]), &at("bin bounds"));
                exact(&column(&terms.discretised, j), &by_step(&f32s(&disc["dnovel"]), T + 1), &at("dnovel"));
            }
            // 3–5. Per pair: z, z_h, z-bins, the table slot, p and weights; then per agent.
            for (i, agent) in agents.iter().enumerate() {
                for other in agent["others"].as_array().unwrap() {
                    let j = other["j"].as_u64().unwrap() as usize;
                    let p = mace.pair(i, j);
                    exact(&column(&terms.z, j), &by_step(&f32s(&other["z"]), T + 1), &at("z"));
                    exact(&column(&terms.z_h, j), &by_step(&f32s(&other["z_h"]), T + 1), &at("z_h"));
                    let zbin: Vec<i64> =
                        column(&terms.z_h, j)[..T * E].iter().map(|&z| z_bin(z, 30, 90.0) as i64).collect();
                    assert_eq!(zbin, by_step(&ints(&other["zbin"]), T), "{}", at("z bins"));
                    let slot = &other["table_slot"];
                    let mut want: Vec<(u64, u32)> = slot["entries"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|en| {
                            let v = ints(en);
                            let o = obs_key(key([v[1], v[2], v[3]]).cell, v[3] as u32, v[4] as usize);
                            (sample_key(o, v[0] as usize), v[5] as u32)
                        })
                        .collect();
                    want.sort_unstable();
                    let s = slot["slot"].as_u64().unwrap() as usize;
                    assert_eq!(mace.table(i, j).slot(s), &want[..], "{}", at("count table slot"));
                    let pairs = &terms.p[p * T * E..(p + 1) * T * E];
                    exact(pairs, &by_step(&f32s(&other["p"]), T), &at("p(a|o,z)"));
                    close(
                        &terms.weight[p * T * E..(p + 1) * T * E],
                        &by_step(&f32s(&other["weight"]), T),
                        &at("weight"),
                    );
                }
                close(&column(&terms.hindsight, i), &by_step(&f32s(&agent["hdd_adv"]), T), &at("hdd_adv"));
                exact(&column(&terms.r_novelty, i), &by_step(&f32s(&agent["r_nov"]), T), &at("r_nov"));
                close(&column(&terms.r_hindsight, i), &by_step(&f32s(&agent["r_hin"]), T), &at("r_hin"));
                let int: Vec<f32> =
                    column(&rewards, i).iter().zip(column(&ext, i)).map(|(r, x)| r - x).collect();
                close(&int, &by_step(&f32s(&agent["int_reward"]), T), &at("int_reward"));
                close(&column(&rewards, i), &by_step(&f32s(&agent["total_reward"]), T), &at("total reward"));
            }
        }
        let fs = &scenario["final_state"];
        for i in 0..N {
            for j in (0..N).filter(|&j| j != i) {
                assert_eq!(
                    mace.table(i, j).next_slot() as i64,
                    ints(&fs["hdd_widx"])[i],
                    "{name}: next slot"
                );
            }
        }
        for (j, b) in fs["disc_bounds"].as_array().unwrap().iter().enumerate() {
            exact(mace.bins(j).bounds(), &f32s(b), &format!("{name}: final bounds"));
        }
    }
}

/// Through a real vector env: every reset, every step and every final observation of an
/// episode that ends is one visit (MACE's env-side counts), and the rollout's observations
/// are the env's.
#[test]
fn visits_through_the_vector_env_count_resets_steps_and_final_cells() {
    use evagen::envs::env::random_legal_actions;
    use evagen::envs::{EnvRng, VecEnv, make_env};
    use rand::SeedableRng;

    let (envs, steps) = (3, 320);
    let venv_envs = (0..envs).map(|_| make_env("pass/mace").unwrap()).collect();
    let mut venv = VecEnv::new(venv_envs, 7, 1).counting();
    let spec = venv.spec().clone();
    let mut mace = Mace::new(&MaceConfig::default(), &spec, envs, steps, 0.99, true, 0).unwrap();
    let mut rng = EnvRng::seed_from_u64(1);
    let mut actions = vec![0; envs * spec.n_agents];
    let mut ended = 0;
    mace.begin_rollout(&venv);
    let mut cells = vec![0u32; 900 * spec.n_agents];
    let mut count = |keys: &[CountKey]| {
        for (k, key) in keys.iter().enumerate() {
            cells[(k % spec.n_agents) * 900 + key.cell as usize] += 1;
        }
    };
    count(venv.count_keys().unwrap());
    for t in 0..steps {
        random_legal_actions(venv.avail(), spec.n_actions, &mut rng, &mut actions);
        let finished = venv.step(&actions).len();
        ended += finished;
        for e in (0..envs).filter(|&e| venv.truncated()[e] || venv.terminated()[e]) {
            count(&venv.final_count_keys().unwrap()[e * spec.n_agents..(e + 1) * spec.n_agents]);
        }
        count(venv.count_keys().unwrap());
        mace.after_step(t, &venv);
    }
    assert_eq!(ended, envs, "every env hit its 300-step limit once");
    for i in 0..spec.n_agents {
        let total: u32 = (0..900).map(|c| mace.visits(i, c)).sum();
        assert_eq!(total as usize, envs * (1 + steps + 1), "a reset, {steps} steps and one final cell");
        for c in 0..900u32 {
            assert_eq!(mace.visits(i, c), cells[i * 900 + c as usize]);
        }
    }
}

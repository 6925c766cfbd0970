//! Each `<task>/mace` preset reproduces MACE's own GridWorld trajectories exactly
//! (`tests/fixtures/mace_gridworld_trajectories.json`, recorded from MACE's code; provenance in
//! `tests/fixtures/README.md`): every observation, reward, `done` and truncation.

use evagen_envs::{Views, make_env};
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/mace_gridworld_trajectories.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read fixture {path}: {e}"));
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32))
        .collect()
}

fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-5, "{what}: got {got:?}, want {want:?}");
    }
}

#[test]
fn mace_presets_reproduce_mace_trajectories() {
    let data = fixture();
    let mut checked_steps = 0;
    for (task, episodes) in data["tasks"].as_object().unwrap() {
        let mut env = make_env(&format!("{task}/mace")).unwrap();
        let spec = env.spec().clone();
        let (mut obs, mut state, mut avail) = (
            vec![0.0; spec.n_agents * spec.obs_dim],
            vec![0.0; spec.state_dim],
            vec![false; spec.n_agents * spec.n_actions],
        );
        for (e, episode) in episodes.as_array().unwrap().iter().enumerate() {
            let kind = episode["kind"].as_str().unwrap();
            env.reset(e as u64, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
            assert_close(&obs, &floats(&episode["obs"]), &format!("{task} ep {e} ({kind}) reset obs"));
            for (t, step) in episode["steps"].as_array().unwrap().iter().enumerate() {
                let actions: Vec<usize> =
                    step["a"].as_array().unwrap().iter().map(|a| a.as_u64().unwrap() as usize).collect();
                let out = env.step(&actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
                let what = format!("{task} ep {e} ({kind}) step {t}");
                assert_close(&obs, &floats(&step["obs"]), &what);
                for r in step["r"].as_array().unwrap() {
                    assert_eq!(out.reward, r.as_f64().unwrap() as f32, "{what}: reward");
                }
                assert_eq!(out.done(), step["done"].as_bool().unwrap(), "{what}: done");
                assert_eq!(out.truncated, step["truncated"].as_bool().unwrap(), "{what}: truncated");
                checked_steps += 1;
            }
        }
    }
    assert!(checked_steps > 4000, "fixture too small: {checked_steps} steps");
}

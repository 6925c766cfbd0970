//! A shared actor-critic trunk (`network.shared_trunk`): the fused path, whose acting pass reads
//! the values off the actor's own forward, and burn's autodiff, which runs the trunk again for
//! them, see the same first rollout and update. A wrong value (a mixed-up row, a stale hidden
//! state) moves the advantages, the returns and so every loss term.

mod common;

use evagen::{Config, Trainer};

fn first_losses(extra: &[&str]) -> [f32; 4] {
    let mut sets: Vec<String> =
        ["algo=ippo", "network.shared_trunk=true", "n_envs=4", "rollout_len=40", "ppo.minibatches=1"]
            .map(String::from)
            .to_vec();
    sets.extend(extra.iter().map(|s| s.to_string()));
    let config = Config::resolve(&[], &sets).expect("valid config");
    let mut trainer = Trainer::new(config, common::corridor(false)).expect("trainer");
    let l = trainer.iterate().expect("finite losses").losses;
    [l.policy, l.value, l.entropy, l.grad_norm]
}

#[test]
fn fused_and_autodiff_paths_agree_on_a_shared_trunk() {
    let hidden_heads = ["network.gru=true", "network.chunk_len=10", "network.head_hidden=8"];
    for gru in [&[][..], &["network.gru=true", "network.chunk_len=10"], &hidden_heads] {
        let fused = first_losses(gru);
        let autodiff = first_losses(&[gru, &["fused=false"]].concat());
        eprintln!("{gru:?}: fused {fused:?}, autodiff {autodiff:?}");
        for (a, b) in fused.iter().zip(&autodiff) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                "{gru:?}: fused {fused:?} vs autodiff {autodiff:?}"
            );
        }
    }
}

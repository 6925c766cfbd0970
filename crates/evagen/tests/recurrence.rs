//! The update recomputes exactly the log-probabilities the policy acted with: in the only
//! minibatch of a one-epoch, one-minibatch update the parameters are still the acting ones, so the PPO ratio is 1 for
//! every sample (approx KL 0, nothing clipped). With a GRU this holds only if the stored
//! hidden states, the chunked BPTT and the resets at episode starts (the corridor's episodes
//! end inside every chunk) reproduce the acting pass. Measured: |KL| = 0 on the fused path and
//! 2e-9 on burn's autodiff; 3.5e-4 when the update ignores episode starts, 3.4e-4 when acting
//! never resets the state (both breaks tried by hand).

mod common;

use evagen::{Config, Trainer};

fn first_update_kl(extra: &[&str]) -> (f32, f32) {
    let mut sets: Vec<String> =
        ["algo=mappo", "n_envs=4", "rollout_len=40", "ppo.epochs=1", "ppo.minibatches=1", "ppo.lr=3e-3"]
            .map(String::from)
            .to_vec();
    sets.extend(extra.iter().map(|s| s.to_string()));
    let config = Config::resolve(&[], &sets).expect("valid config");
    let mut trainer = Trainer::new(config, common::corridor(false)).expect("trainer");
    // A few updates first, so that the policy is far from uniform and a wrong hidden state
    // shows in its log-probabilities.
    for _ in 0..8 {
        trainer.iterate().expect("finite losses");
    }
    let losses = trainer.iterate().expect("finite losses").losses;
    eprintln!("{extra:?}: approx KL {} clip fraction {}", losses.approx_kl, losses.clip_frac);
    (losses.approx_kl, losses.clip_frac)
}

#[test]
fn the_first_minibatch_recomputes_the_acting_log_probabilities() {
    for extra in [
        &[][..],
        &["network.gru=true", "network.chunk_len=10"],
        &["network.gru=true", "network.chunk_len=10", "network.shared_actor=false"],
        &["network.gru=true", "network.chunk_len=10", "fused=false"],
        // One trunk and GRU for both heads: the acting pass gave the logits and the values.
        &["algo=ippo", "network.shared_trunk=true", "network.gru=true", "network.chunk_len=10"],
        &[
            "algo=ippo",
            "network.shared_trunk=true",
            "network.gru=true",
            "network.chunk_len=10",
            "fused=false",
        ],
    ] {
        let (kl, clipped) = first_update_kl(extra);
        assert!(kl.abs() < 1e-6, "{extra:?}: approx KL {kl} after acting with the same parameters");
        assert_eq!(clipped, 0.0, "{extra:?}");
    }
}

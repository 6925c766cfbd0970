//! Memory budgets: what a run's buffers will take, checked against this machine's memory before
//! they are allocated, so that a huge `n_envs` or episode count is an error that names the
//! figure instead of an allocator abort.

use crate::envs::EnvSpec;
use crate::error::Error;

/// Bytes of the per-env buffers of `envs` envs of `spec` (observations, state, masks, their
/// final copies for bootstrapping, and the env itself, counted at 4 KiB): a lower bound.
pub fn env_bytes(spec: &EnvSpec, envs: usize) -> u64 {
    let floats = spec.n_agents * (spec.obs_dim + spec.n_actions) + spec.state_dim;
    (envs as u64).saturating_mul(3 * 4 * floats as u64 + 4096)
}

/// Bytes of a rollout of `samples` agent-steps whose rows hold `floats_per_sample` values,
/// counted twice (the rollout and the update's working copies).
pub fn rollout_bytes(samples: usize, floats_per_sample: usize) -> u64 {
    (samples as u64).saturating_mul(floats_per_sample as u64).saturating_mul(2 * 4)
}

/// `MemAvailable` and `MemTotal` of `/proc/meminfo`, in bytes (`None` where it cannot be read).
fn machine_memory() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024)
    };
    Some((field("MemAvailable:")?, field("MemTotal:")?))
}

/// Refuses `needs` bytes for `what` when they exceed the memory available now (unchecked where
/// the machine does not say).
pub fn check(what: impl FnOnce() -> String, needs: u64) -> Result<(), Error> {
    match machine_memory() {
        Some((available, total)) if needs > available => {
            Err(Error::TooLarge { what: what(), needs, available, total })
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_beyond_the_machine_is_refused_with_its_figures() {
        let e = check(|| "n_envs = 10^12".into(), u64::MAX).unwrap_err().to_string();
        assert!(e.contains("n_envs = 10^12") && e.contains("GiB available"), "{e}");
        check(|| unreachable!(), 1 << 20).unwrap();
        let spec = EnvSpec {
            name: "x".into(),
            n_agents: 2,
            obs_dim: 10,
            state_dim: 5,
            n_actions: 4,
            episode_limit: 10,
        };
        assert_eq!(env_bytes(&spec, 2), 2 * (12 * 33 + 4096));
        assert_eq!(rollout_bytes(usize::MAX, 8), u64::MAX, "saturates, never wraps");
    }
}

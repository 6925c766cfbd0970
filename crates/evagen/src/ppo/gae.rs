//! Generalised advantage estimation (Schulman et al. 2016) over `[T × E × N]` rollouts, and
//! MAPPO's running value normaliser.

use serde::{Deserialize, Serialize};

/// The rollout quantities GAE reads, all flat `[T × E × N]` unless noted.
pub struct GaeInput<'a> {
    /// Rewards of each step.
    pub rewards: &'a [f32],
    /// V(s_t) (de-normalised).
    pub values: &'a [f32],
    /// V of the final observation where an episode was truncated at `t` (else unused).
    pub bootstrap: &'a [f32],
    /// V(s_T) after the last step, `[E × N]`.
    pub last_values: &'a [f32],
    /// Episode reached a terminal state at `t`, `[T × E]`: no bootstrapping.
    pub terminated: &'a [bool],
    /// Episode hit its time limit at `t`, `[T × E]`: bootstrap from `bootstrap`.
    pub truncated: &'a [bool],
    /// Number of envs E.
    pub n_envs: usize,
    /// Number of agents N.
    pub n_agents: usize,
}

/// Writes advantages and returns (`advantage + value`), both `[T × E × N]`.
///
/// `δ_t = r_t + γ·V_next − V(s_t)` with `V_next = 0` on termination, the final observation's
/// value on truncation and `V(s_{t+1})` otherwise; `A_t = δ_t + γλ·A_{t+1}` within an episode.
pub fn gae(input: &GaeInput<'_>, gamma: f32, lambda: f32, adv: &mut [f32], returns: &mut [f32]) {
    let en = input.n_envs * input.n_agents;
    let steps = input.rewards.len() / en;
    for col in 0..en {
        let e = col / input.n_agents;
        let mut next_adv = 0.0;
        for t in (0..steps).rev() {
            let k = t * en + col;
            let (term, trunc) =
                (input.terminated[t * input.n_envs + e], input.truncated[t * input.n_envs + e]);
            let next_value = if term {
                0.0
            } else if trunc {
                input.bootstrap[k]
            } else if t + 1 == steps {
                input.last_values[col]
            } else {
                input.values[k + en]
            };
            let carry = if term || trunc { 0.0 } else { gamma * lambda * next_adv };
            let delta = input.rewards[k] + gamma * next_value - input.values[k];
            adv[k] = delta + carry;
            returns[k] = adv[k] + input.values[k];
            next_adv = adv[k];
        }
    }
}

/// Running mean and variance of value targets (MAPPO's `ValueNorm`: debiased EMAs of the mean
/// and the mean square, variance clamped at 1e-2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValueNorm {
    beta: f64,
    mean: f64,
    mean_sq: f64,
    debias: f64,
}

impl ValueNorm {
    /// A normaliser with EMA weight `beta` (MAPPO: 0.99999).
    pub fn new(beta: f64) -> Self {
        ValueNorm { beta, mean: 0.0, mean_sq: 0.0, debias: 0.0 }
    }

    /// Folds a batch of targets into the running statistics.
    pub fn update(&mut self, batch: &[f32]) {
        if batch.is_empty() {
            return;
        }
        let n = batch.len() as f64;
        let mean = batch.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        let mean_sq = batch.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() / n;
        let b = self.beta;
        self.mean = b * self.mean + (1.0 - b) * mean;
        self.mean_sq = b * self.mean_sq + (1.0 - b) * mean_sq;
        self.debias = b * self.debias + (1.0 - b);
    }

    /// Debiased (mean, variance).
    pub fn stats(&self) -> (f64, f64) {
        let d = self.debias.max(1e-5);
        let mean = self.mean / d;
        let var = (self.mean_sq / d - mean * mean).max(1e-2);
        (mean, var)
    }

    /// `(x − mean) / std`.
    pub fn normalize(&self, x: f32) -> f32 {
        let (mean, var) = self.stats();
        ((f64::from(x) - mean) / var.sqrt()) as f32
    }

    /// `x · std + mean`.
    pub fn denormalize(&self, x: f32) -> f32 {
        let (mean, var) = self.stats();
        (f64::from(x) * var.sqrt() + mean) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn gae_by_hand_with_termination_truncation_and_rollout_end() {
        // One env, one agent, T = 4, γ = 0.5, λ = 0.5 (γλ = 0.25).
        // t=0: r=1, V=2, continues.  t=1: r=0, V=1, truncated, V(final)=4.
        // t=2: r=3, V=1, terminated.  t=3: r=1, V=2, rollout ends, V(s_T)=6.
        let input = GaeInput {
            rewards: &[1.0, 0.0, 3.0, 1.0],
            values: &[2.0, 1.0, 1.0, 2.0],
            bootstrap: &[0.0, 4.0, 99.0, 0.0],
            last_values: &[6.0],
            terminated: &[false, false, true, false],
            truncated: &[false, true, false, false],
            n_envs: 1,
            n_agents: 1,
        };
        let (mut adv, mut ret) = ([0.0; 4], [0.0; 4]);
        gae(&input, 0.5, 0.5, &mut adv, &mut ret);
        // t=3: δ = 1 + 0.5·6 − 2 = 2.        A = 2.
        // t=2: δ = 3 + 0 − 1 = 2 (no bootstrap, no carry).  A = 2.
        // t=1: δ = 0 + 0.5·4 − 1 = 1 (bootstrap, no carry). A = 1.
        // t=0: δ = 1 + 0.5·1 − 2 = −0.5.     A = −0.5 + 0.25·1 = −0.25.
        let want = [-0.25, 1.0, 2.0, 2.0];
        for t in 0..4 {
            assert!(close(adv[t], want[t]), "t={t}: {adv:?}");
            assert!(close(ret[t], want[t] + input.values[t]), "t={t}: {ret:?}");
        }
    }

    #[test]
    fn gae_keeps_envs_and_agents_apart_and_reduces_to_discounted_returns() {
        // λ = 1, V = 0: returns are discounted reward sums. E = 2, N = 2, T = 2, γ = 0.9.
        // Layout [T × E × N]: index (t·2 + e)·2 + i.
        let rewards = [1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 5.0, 0.0];
        let input = GaeInput {
            rewards: &rewards,
            values: &[0.0; 8],
            bootstrap: &[0.0; 8],
            last_values: &[10.0, 0.0, 0.0, 0.0],
            terminated: &[false, false, false, true],
            truncated: &[false; 4],
            n_envs: 2,
            n_agents: 2,
        };
        let (mut adv, mut ret) = ([0.0; 8], [0.0; 8]);
        gae(&input, 0.9, 1.0, &mut adv, &mut ret);
        // env0 agent0: r=[1,1], V_T=10 → t1: 1 + 9 = 10, t0: 1 + 0.9·10 = 10.
        // env0 agent1: r=[2,1], V_T=0  → t1: 1, t0: 2 + 0.9 = 2.9.
        // env1 agent0: r=[0,5], terminated at t1 → t1: 5, t0: 4.5.  agent1: all 0.
        let want = [10.0, 2.9, 4.5, 0.0, 10.0, 1.0, 5.0, 0.0];
        for k in 0..8 {
            assert!(close(ret[k], want[k]), "k={k}: {ret:?}");
        }
    }

    #[test]
    fn value_norm_by_hand() {
        let mut vn = ValueNorm::new(0.5);
        vn.update(&[1.0, 3.0]); // batch mean 2, mean square 5.
        // Debiased after one update: exactly the batch statistics: mean 2, var 5 − 4 = 1.
        let (m, v) = vn.stats();
        assert!((m - 2.0).abs() < 1e-12 && (v - 1.0).abs() < 1e-12);
        vn.update(&[6.0, 6.0]); // mean 6, mean square 36.
        // EMAs: mean 0.5·(0.5·2) + 0.5·6 = 3.5, sq 0.5·2.5 + 18 = 19.25, debias 0.75.
        let (m, v) = vn.stats();
        assert!((m - 3.5 / 0.75).abs() < 1e-9);
        assert!((v - (19.25 / 0.75 - (3.5f64 / 0.75).powi(2))).abs() < 1e-9);
        let x = vn.normalize(5.0);
        assert!((vn.denormalize(x) - 5.0).abs() < 1e-5);
        // The variance floor.
        let mut flat = ValueNorm::new(0.9);
        flat.update(&[4.0, 4.0]);
        assert_eq!(flat.stats().1, 1e-2);
        assert!(close(flat.normalize(5.0), 10.0));
    }
}

//! Rollout storage: flat `[T × E × N]` buffers, allocated once per run.

use super::gae::{GaeInput, gae};

/// Sizes of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Steps per rollout T.
    pub steps: usize,
    /// Parallel envs E.
    pub envs: usize,
    /// Agents N.
    pub agents: usize,
    /// Actor input features.
    pub actor_in: usize,
    /// Critic input features.
    pub critic_in: usize,
    /// Actions per agent.
    pub actions: usize,
    /// GRU width (0 without a GRU).
    pub hidden: usize,
}

impl Dims {
    /// Number of samples T·E·N.
    pub fn samples(&self) -> usize {
        self.steps * self.envs * self.agents
    }
}

/// One rollout. Per-sample buffers are `[T × E × N (× features)]`, per-step ones `[T × E]`.
pub struct Rollout {
    /// Sizes.
    pub dims: Dims,
    /// Actor inputs (perceived observation, messages, agent id).
    pub actor_in: Vec<f32>,
    /// Critic inputs.
    pub critic_in: Vec<f32>,
    /// Available-action masks.
    pub avail: Vec<bool>,
    /// Actions taken.
    pub actions: Vec<usize>,
    /// Log-probabilities of the actions under the behaviour policy.
    pub log_probs: Vec<f32>,
    /// V(s_t), de-normalised.
    pub values: Vec<f32>,
    /// Rewards: the team reward per agent, plus any bonus.
    pub rewards: Vec<f32>,
    /// Episode terminated at this step, `[T × E]`.
    pub terminated: Vec<bool>,
    /// Episode truncated at this step, `[T × E]`.
    pub truncated: Vec<bool>,
    /// This step is the first of an episode (recurrent state resets), `[T × E]`.
    pub starts: Vec<bool>,
    /// V(final observation) where truncated.
    pub bootstrap: Vec<f32>,
    /// V(s_T), `[E × N]`.
    pub last_values: Vec<f32>,
    /// Actor GRU state entering each step, `[T × E × N × H]`.
    pub actor_h: Vec<f32>,
    /// Critic GRU state entering each step, `[T × E × N × H]`.
    pub critic_h: Vec<f32>,
    /// GAE advantages.
    pub advantages: Vec<f32>,
    /// Returns (value targets), de-normalised.
    pub returns: Vec<f32>,
    /// Per-sample weights of the surrogate and the value loss.
    pub weights: Vec<f32>,
}

impl Rollout {
    /// Zeroed buffers of size `dims`.
    pub fn new(dims: Dims) -> Self {
        let s = dims.samples();
        let te = dims.steps * dims.envs;
        Rollout {
            dims,
            actor_in: vec![0.0; s * dims.actor_in],
            critic_in: vec![0.0; s * dims.critic_in],
            avail: vec![false; s * dims.actions],
            actions: vec![0; s],
            log_probs: vec![0.0; s],
            values: vec![0.0; s],
            rewards: vec![0.0; s],
            terminated: vec![false; te],
            truncated: vec![false; te],
            starts: vec![false; te],
            bootstrap: vec![0.0; s],
            last_values: vec![0.0; dims.envs * dims.agents],
            actor_h: vec![0.0; s * dims.hidden],
            critic_h: vec![0.0; s * dims.hidden],
            advantages: vec![0.0; s],
            returns: vec![0.0; s],
            weights: vec![1.0; s],
        }
    }

    /// Flat sample index of step `t`, env `e`, agent `i`.
    pub fn index(&self, t: usize, e: usize, i: usize) -> usize {
        (t * self.dims.envs + e) * self.dims.agents + i
    }

    /// Computes `advantages` and `returns` with GAE(γ, λ).
    pub fn compute_advantages(&mut self, gamma: f32, lambda: f32) {
        let input = GaeInput {
            rewards: &self.rewards,
            values: &self.values,
            bootstrap: &self.bootstrap,
            last_values: &self.last_values,
            terminated: &self.terminated,
            truncated: &self.truncated,
            n_envs: self.dims.envs,
            n_agents: self.dims.agents,
        };
        gae(&input, gamma, lambda, &mut self.advantages, &mut self.returns);
    }

    /// Normalises advantages to zero mean and unit standard deviation over the rollout.
    pub fn normalize_advantages(&mut self) {
        let n = self.advantages.len() as f64;
        let mean = self.advantages.iter().map(|&a| f64::from(a)).sum::<f64>() / n;
        let var = self.advantages.iter().map(|&a| (f64::from(a) - mean).powi(2)).sum::<f64>() / n;
        let std = var.sqrt() + 1e-5;
        for a in &mut self.advantages {
            *a = ((f64::from(*a) - mean) / std) as f32;
        }
    }
}

//! The component slots of the PPO core (DESIGN.md, "Components"): each is a trait with a
//! "none" implementation; the algorithms of the paper are choices of implementations
//! ([`crate::recipe`]).
//!
//! Adding an implementation: implement the slot's trait here (or in a module of its own), add
//! a variant to the slot's kind enum in [`crate::recipe`], map it in `Recipe::components`, and
//! add the algorithm's row to [`crate::recipe::RECIPES`]. The trainer calls every slot on every
//! rollout and minibatch, so nothing else changes.

use burn::tensor::Tensor;

use crate::envs::EnvSpec;
use crate::ppo::{MiniBatch, Rollout};

/// What the critic sees.
pub trait CriticInput: Send {
    /// Length of one agent's critic input.
    fn dim(&self, spec: &EnvSpec) -> usize;
    /// Writes agent `agent`'s critic input from one env's observations `[N × obs_dim]` and
    /// global state.
    fn write(&self, spec: &EnvSpec, obs: &[f32], state: &[f32], agent: usize, out: &mut [f32]);
}

/// Writes the one-hot agent id into `out` (`out.len() == n_agents`).
pub fn write_one_hot(agent: usize, out: &mut [f32]) {
    out.fill(0.0);
    out[agent] = 1.0;
}

/// The agent's local observation and its id (IPPO: a decentralised critic).
pub struct LocalObs;

impl CriticInput for LocalObs {
    fn dim(&self, spec: &EnvSpec) -> usize {
        spec.obs_dim + spec.n_agents
    }
    fn write(&self, spec: &EnvSpec, obs: &[f32], _state: &[f32], agent: usize, out: &mut [f32]) {
        let od = spec.obs_dim;
        out[..od].copy_from_slice(&obs[agent * od..(agent + 1) * od]);
        write_one_hot(agent, &mut out[od..]);
    }
}

/// The global state and the agent's id (MAPPO: an agent-specific centralised critic).
pub struct GlobalState;

impl CriticInput for GlobalState {
    fn dim(&self, spec: &EnvSpec) -> usize {
        spec.state_dim + spec.n_agents
    }
    fn write(&self, spec: &EnvSpec, _obs: &[f32], state: &[f32], agent: usize, out: &mut [f32]) {
        out[..spec.state_dim].copy_from_slice(state);
        write_one_hot(agent, &mut out[spec.state_dim..]);
    }
}

/// The global state alone (EVA-Gen: the input of φ(s), shared by every agent).
pub struct State;

impl CriticInput for State {
    fn dim(&self, spec: &EnvSpec) -> usize {
        spec.state_dim
    }
    fn write(&self, _spec: &EnvSpec, _obs: &[f32], state: &[f32], _agent: usize, out: &mut [f32]) {
        out.copy_from_slice(state);
    }
}

/// Turns an agent's observation into the features its actor sees.
pub trait Perception: Send {
    /// Length of the features of one agent.
    fn dim(&self, spec: &EnvSpec) -> usize;
    /// Writes the features of one agent's observation `obs` (`obs_dim` values).
    fn perceive(&mut self, obs: &[f32], out: &mut [f32]);
}

/// The observation itself.
pub struct Identity;

impl Perception for Identity {
    fn dim(&self, spec: &EnvSpec) -> usize {
        spec.obs_dim
    }
    fn perceive(&mut self, obs: &[f32], out: &mut [f32]) {
        out.copy_from_slice(obs);
    }
}

/// Exchanges messages between the agents of one env.
pub trait Messenger: Send {
    /// Length of the message input of one agent.
    fn dim(&self, spec: &EnvSpec) -> usize;
    /// From one env's features `[N × feature_dim]`, writes every agent's received messages
    /// `[N × dim]`.
    fn exchange(&mut self, features: &[f32], out: &mut [f32]);
}

/// No communication.
pub struct NoMessages;

impl Messenger for NoMessages {
    fn dim(&self, _spec: &EnvSpec) -> usize {
        0
    }
    fn exchange(&mut self, _features: &[f32], _out: &mut [f32]) {}
}

/// Intrinsic reward added to a rollout before GAE.
pub trait Bonus: Send {
    /// Adds the bonus to `rollout.rewards`.
    fn add(&mut self, rollout: &mut Rollout);
}

/// No intrinsic reward.
pub struct NoBonus;

impl Bonus for NoBonus {
    fn add(&mut self, _rollout: &mut Rollout) {}
}

/// An extra loss term added to the PPO loss of each minibatch.
pub trait AuxLoss: Send {
    /// The term for `batch`, or `None` for nothing.
    fn loss(&self, batch: &MiniBatch) -> Option<Tensor<1>>;
}

/// No auxiliary loss.
pub struct NoAuxLoss;

impl AuxLoss for NoAuxLoss {
    fn loss(&self, _batch: &MiniBatch) -> Option<Tensor<1>> {
        None
    }
}

/// Per-sample weights of the clipped surrogate.
pub trait SampleWeighting: Send {
    /// Writes `rollout.weights`.
    fn weigh(&mut self, rollout: &mut Rollout);
}

/// Every sample weighs 1.
pub struct Uniform;

impl SampleWeighting for Uniform {
    fn weigh(&mut self, rollout: &mut Rollout) {
        rollout.weights.fill(1.0);
    }
}

/// One implementation per slot, as a recipe chose them.
pub struct Components {
    /// Critic input.
    pub critic: Box<dyn CriticInput>,
    /// Perception.
    pub perception: Box<dyn Perception>,
    /// Messenger.
    pub messenger: Box<dyn Messenger>,
    /// Intrinsic reward.
    pub bonus: Box<dyn Bonus>,
    /// Auxiliary loss.
    pub aux: Box<dyn AuxLoss>,
    /// Sample weighting.
    pub weighting: Box<dyn SampleWeighting>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn critic_inputs_carry_obs_or_state_and_the_agent_id() {
        let spec = EnvSpec {
            name: "t".into(),
            n_agents: 2,
            obs_dim: 2,
            state_dim: 3,
            n_actions: 4,
            episode_limit: 10,
        };
        let (obs, state) = ([1.0, 2.0, 3.0, 4.0], [7.0, 8.0, 9.0]);
        let mut out = vec![0.0; LocalObs.dim(&spec)];
        LocalObs.write(&spec, &obs, &state, 1, &mut out);
        assert_eq!(out, [3.0, 4.0, 0.0, 1.0]);
        let mut out = vec![0.0; GlobalState.dim(&spec)];
        GlobalState.write(&spec, &obs, &state, 0, &mut out);
        assert_eq!(out, [7.0, 8.0, 9.0, 1.0, 0.0]);
    }
}

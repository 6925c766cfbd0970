//! What the critic sees: the per-agent critic inputs of IPPO, MAPPO and EVA-Gen, a choice of
//! every recipe ([`crate::recipe`]). Everything else an algorithm adds to PPO is an
//! [`crate::extension::Extension`].

use crate::envs::EnvSpec;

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

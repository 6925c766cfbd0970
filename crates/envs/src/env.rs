//! The environment interface: [`EnvSpec`], [`MultiAgentEnv`], the values a step returns and
//! [`EnvError`], the error of building an environment.

use crate::seeding::EnvRng;

/// Static description of an environment: sizes of every buffer it writes.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct EnvSpec {
    /// Registry name, e.g. `pass/GUD`.
    pub name: String,
    /// Number of agents N.
    pub n_agents: usize,
    /// Length of one agent's observation.
    pub obs_dim: usize,
    /// Length of the global state (for centralised critics).
    pub state_dim: usize,
    /// Number of discrete actions per agent.
    pub n_actions: usize,
    /// Step limit after which an episode is truncated.
    pub episode_limit: usize,
}

/// Caller-owned output buffers for one environment.
///
/// `obs` is `[N × obs_dim]`, `state` is `[state_dim]`, `avail` is `[N × n_actions]`
/// (true = the action is legal).
pub struct Views<'a> {
    /// Per-agent observations, agent-major.
    pub obs: &'a mut [f32],
    /// Global state.
    pub state: &'a mut [f32],
    /// Per-agent available-action masks, agent-major.
    pub avail: &'a mut [bool],
}

/// Typed statistics of one finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeMetrics {
    /// Whether the task was solved (GridWorld: all agents in the target; combat: won).
    pub success: bool,
    /// Team return: the sum of the shared reward over the episode.
    pub episode_return: f32,
    /// Number of steps taken.
    pub length: u32,
    /// Suite-specific values, named by [`MultiAgentEnv::metric_names`].
    pub extra: [f32; EpisodeMetrics::MAX_EXTRA],
}

impl EpisodeMetrics {
    /// Capacity of [`EpisodeMetrics::extra`].
    pub const MAX_EXTRA: usize = 8;
}

/// A discrete key of one agent's situation for count-based exploration (MACE's visit counts
/// and hindsight tables): the agent's exact cell and the discrete flags it observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CountKey {
    /// The agent's exact position as one index (GridWorld: `x · 30 + y`, x the row).
    pub cell: u32,
    /// The discrete features of its observation, one bit each (GridWorld: the door flags).
    pub flags: u32,
}

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// Shared team reward of this step.
    pub reward: f32,
    /// The episode ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// The episode hit its step limit (bootstrap from the final observation).
    pub truncated: bool,
    /// Present exactly on the step that ends an episode.
    pub metrics: Option<EpisodeMetrics>,
}

impl StepOutcome {
    /// Whether the episode ended on this step.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A cooperative multi-agent environment with a shared team reward.
///
/// Implementations must not allocate in [`MultiAgentEnv::step`]; every buffer is caller-owned.
pub trait MultiAgentEnv: Send {
    /// Buffer sizes and limits.
    fn spec(&self) -> &EnvSpec;

    /// Names of the values in [`EpisodeMetrics::extra`], in order.
    fn metric_names(&self) -> &'static [&'static str];

    /// Starts an episode whose randomness is fully determined by `seed`, and writes the first views.
    fn reset(&mut self, seed: u64, out: Views<'_>);

    /// Applies one action per agent (each legal under the last mask) and writes the next views.
    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome;

    /// Writes each agent's [`CountKey`] into `out` (`[N]`) and returns true; returns false,
    /// leaving `out` alone, if the env has no discrete cells (count-based exploration then
    /// hashes the observation instead).
    fn count_keys(&self, _out: &mut [CountKey]) -> bool {
        false
    }

    /// Probability that a message between agents is lost on the env's own links (UAV-MEC's p);
    /// methods that learn to communicate fold it into their channel. 0 unless an env has links.
    fn message_loss(&self) -> f64 {
        0.0
    }

    /// A privileged scripted policy (it may read the true state), for tests and rendering.
    fn scripted_actions(&mut self, rng: &mut EnvRng, actions: &mut [usize]);

    /// The current frame as an RGB image.
    fn render(&self) -> image::RgbImage;

    /// What the colours of [`Self::render`]'s frames mean, as (name, RGB) pairs for a legend.
    fn legend(&self) -> &'static [(&'static str, [u8; 3])] {
        &[]
    }
}

/// Writes a uniformly random legal action for every agent, given the `[N × n_actions]` masks.
///
/// Agents with no legal action (which a conforming env never produces) get action 0.
pub fn random_legal_actions(avail: &[bool], n_actions: usize, rng: &mut EnvRng, actions: &mut [usize]) {
    use rand::Rng;
    for (agent, mask) in actions.iter_mut().zip(avail.chunks_exact(n_actions)) {
        let legal = mask.iter().filter(|&&ok| ok).count();
        *agent = match legal {
            0 => 0,
            l if l == n_actions => rng.random_range(0..n_actions),
            l => {
                let pick = rng.random_range(0..l);
                mask.iter().enumerate().filter(|(_, ok)| **ok).nth(pick).map_or(0, |(a, _)| a)
            }
        };
    }
}

/// Errors of environment construction.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The name matches no registered environment.
    #[error("unknown environment `{name}`{}; valid names: {}", suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default(), valid.join(", "))]
    UnknownEnv {
        /// The name asked for.
        name: String,
        /// The nearest valid name, if any is close.
        suggestion: Option<String>,
        /// Every valid name.
        valid: Vec<String>,
    },
    /// The options describe an environment that cannot be built.
    #[error("invalid environment configuration: {0}")]
    InvalidConfig(String),
    /// A data file (a map or unit definition) is unreadable or malformed.
    #[error("{file}: {field}: {problem}")]
    File {
        /// The file (a path, or the name of a file built into the crate).
        file: String,
        /// The field at fault, e.g. `groups[1].units`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

//! Multi-agent environments for evagen: MACE GridWorld, SMAC-style combat and UAV-MEC.
//!
//! Every environment implements [`MultiAgentEnv`]: it writes per-agent observations, the global
//! state and per-agent available-action masks into caller-owned flat buffers, and returns the
//! shared team reward with separate `terminated` / `truncated` flags. [`VecEnv`] steps many
//! environments in lockstep with auto-reset; [`registry`] builds any environment from a name
//! such as `pass/GUD`.

pub mod combat;
pub mod env;
pub mod gridworld;
pub mod registry;
pub mod render;
pub mod rollout;
pub mod seeding;
pub mod uavmec;
pub mod vec_env;

pub use env::{CountKey, EnvError, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
pub use registry::{EnvInfo, EnvOptions, make_env, make_env_with};
pub use seeding::{EnvRng, derive_seed, env_rng};
pub use vec_env::{FinishedEpisode, VecEnv};

//! evagen: EVA-Gen and its baselines as recipes over one PPO core.
//!
//! The environments live in [`envs`] (the `evagen-envs` crate).

pub use evagen_envs as envs;

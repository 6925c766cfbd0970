//! evagen: EVA-Gen and its baselines as recipes over one PPO core.
//!
//! - [`nn`]: the networks (MLP, LayerNorm, GRU) on burn, and their fused CPU twin;
//! - [`model`]: the actor and its critic (plain or EVA-Gen's latent one);
//! - [`ppo`]: rollout storage, GAE, value normalisation, the clipped loss;
//! - [`components`], [`extension`] and [`recipe`]: critic inputs, the batched hooks an
//!   algorithm adds to PPO, and the table of algorithms;
//! - [`eva`], [`bonus`], [`cmimc`], [`explaboff`]: EVA-Gen, MACE's bonus and the CMiMC and
//!   ExplabOff baselines, with [`mi`], their mutual-information estimators;
//! - [`config`], [`trainer`], [`checkpoint`], [`run`]: the experiment runner; [`sweep`]: grids
//!   of runs addressed by index (local pools, SLURM arrays); [`policy`]: a trained run acting on
//!   observations from outside (the Python package's `evagen.Policy`).
//!
//! The environments live in [`envs`] (the `evagen-envs` crate).
//!
//! Cargo features (all opt-in; the default build is pure Rust on burn's Flex CPU backend):
//! `x86-v4` (AVX-512 matrix kernels for Flex), `cuda` and `wgpu` (GPU backends, chosen at run
//! time with the config key `device = "cuda"` / `"wgpu"`).

#![warn(missing_docs)]

pub use evagen_envs as envs;

pub mod bonus;
pub mod checkpoint;
pub mod cmimc;
pub mod components;
pub mod config;
pub mod device;
pub mod error;
pub mod eva;
pub mod explaboff;
pub mod extension;
pub mod memory;
pub mod mi;
pub mod model;
pub mod nn;
pub mod policy;
pub mod ppo;
pub mod recipe;
pub mod run;
pub mod statistics;
pub mod sweep;
pub mod trainer;

pub use config::{Config, EvalPolicy};
pub use error::Error;
pub use recipe::{RECIPES, Recipe};
pub use trainer::Trainer;

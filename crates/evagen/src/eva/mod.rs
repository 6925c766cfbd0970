//! The building blocks of EVA-Gen (method.md; the paper's Eqs. 11–23) that do not depend on
//! the network library: the diffusion schedule and DDIM coefficients, value-weighted sampling,
//! the message channel, and risk-sensitive rectification weights.

pub mod channel;
pub mod rectification;
pub mod schedule;
pub mod weighted;

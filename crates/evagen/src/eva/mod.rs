//! The building blocks of EVA-Gen (docs/method.md; the paper's Eqs. 11–23).
//!
//! Framework-free: the diffusion schedule and DDIM coefficients ([`schedule`]), value-weighted
//! sampling ([`weighted`]), the message channel ([`channel`]) and risk-sensitive rectification
//! weights ([`rectification`]). On burn: the latent state encoder, critic head and its EMA copy
//! ([`latent`]), value sensitivity by autodiff ([`sensitivity`]), the conditional denoiser and
//! its DDIM sampler ([`denoiser`]) and the Gaussian VIB messages ([`vib`]). Wired together: the
//! `[eva]` config table ([`config`]) and the learner beside the PPO core ([`learner`]).

pub mod channel;
pub mod config;
pub mod denoiser;
pub mod fused_acting;
pub mod latent;
pub mod learner;
pub mod moments;
pub mod rectification;
pub mod schedule;
pub mod sensitivity;
pub mod twin;
pub mod vib;
pub mod weighted;

use crate::error::Error;

/// `Err(InvalidInput)` unless `dims == want`.
fn expect_dims(what: &'static str, dims: [usize; 2], want: [usize; 2]) -> Result<(), Error> {
    if dims == want {
        Ok(())
    } else {
        Err(Error::InvalidInput { what, reason: format!("shape {dims:?}, expected {want:?}") })
    }
}

/// `Err(InvalidValue)` for config key `key` unless `ok`.
fn check(ok: bool, key: &str, value: impl std::fmt::Display, reason: &str) -> Result<(), Error> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        })
    }
}

/// Host `f32` values of a tensor.
#[cfg(test)]
fn values<const D: usize>(t: burn::tensor::Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec().expect("f32 tensor")
}

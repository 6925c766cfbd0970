//! The latent state and the centralised critic (docs/method.md, Eq. 3 and its decision): a state
//! encoder φ(s) → z ∈ R^d whose output feeds the critic head V_ω(z), both trained by the value
//! loss, and an exponential moving average (EMA) copy of φ whose slowly moving output is the
//! diffusion model's target, so the belief target does not chase a moving encoder.

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use super::check;
use crate::error::Error;
use crate::nn::{Init, Net, NetConfig};

/// Shape of the latent encoder and critic head.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatentConfig {
    /// Latent width d.
    pub dim: usize,
    /// EMA rate τ of the target encoder: target ← (1 − τ)·target + τ·online.
    pub ema_tau: f64,
    /// Hidden layers of V_ω (at least 1: a linear head would make ∇z V, so g, constant).
    pub head_layers: usize,
    /// Hidden layers and width of φ; V_ω has the same width.
    pub net: NetConfig,
}

impl Default for LatentConfig {
    /// d = 32, τ = 0.005 (docs/method.md), a one-layer head, the default network shape.
    fn default() -> Self {
        LatentConfig { dim: 32, ema_tau: 0.005, head_layers: 1, net: NetConfig::default() }
    }
}

impl LatentConfig {
    /// Checks d ≥ 1, τ ∈ (0, 1], a hidden head layer and a feed-forward network.
    pub fn validate(&self) -> Result<(), Error> {
        check(self.dim >= 1, "eva.latent_dim", self.dim, "must be at least 1")?;
        check(
            self.head_layers >= 1,
            "eva.head_layers",
            self.head_layers,
            "must be at least 1 (a linear V_ω has a constant gradient, so g(z) would carry no information)",
        )?;
        check(self.ema_tau > 0.0 && self.ema_tau <= 1.0, "eva.ema_tau", self.ema_tau, "must be in (0, 1]")?;
        check(!self.net.gru, "eva.latent.gru", self.net.gru, "the latent encoder is feed-forward")
    }
}

/// φ(s) → z and V_ω(z).
#[derive(Module, Debug)]
pub struct LatentCritic {
    /// The state encoder φ.
    pub encoder: Net,
    /// The critic head V_ω.
    pub head: Net,
}

impl LatentCritic {
    /// φ: `state_dim` → d and V_ω: d → 1, for a validated config.
    ///
    /// The head never normalises its input (whatever `c.net.input_norm` says): a LayerNorm on z
    /// would make V invariant to z → a·z + b·1, so ∇_z V, and with it g(z), would always miss
    /// those two directions.
    pub fn new(init: &mut Init<'_>, state_dim: usize, c: &LatentConfig) -> Result<Self, Error> {
        c.validate()?;
        check(state_dim >= 1, "state_dim", state_dim, "must be at least 1")?;
        Ok(LatentCritic {
            encoder: Net::new(init, 1, state_dim, c.dim, 1.0, &c.net),
            head: Net::new(
                init,
                1,
                c.dim,
                1,
                1.0,
                &NetConfig { input_norm: false, layers: c.head_layers, ..c.net.clone() },
            ),
        })
    }

    /// z = φ(s) for states `[B, state_dim]` → `[B, d]`.
    pub fn encode(&self, states: Tensor<2>) -> Tensor<2> {
        self.encoder.forward_rows(states)
    }

    /// V_ω(z) for latents `[B, d]` → `[B]`.
    pub fn value(&self, z: Tensor<2>) -> Tensor<1> {
        let rows = z.dims()[0];
        self.head.forward_rows(z).reshape([rows])
    }
}

/// An EMA copy of a module (Polyak averaging), on the plain (non-autodiff) device.
#[derive(Debug, Clone)]
pub struct Ema<M> {
    target: M,
    tau: f32,
}

impl<M: Module> Ema<M> {
    /// A copy of `online` that moves towards it at rate `tau` ∈ (0, 1].
    pub fn new(online: &M, tau: f64) -> Result<Self, Error> {
        check(tau > 0.0 && tau <= 1.0, "eva.ema_tau", tau, "must be in (0, 1]")?;
        Ok(Ema { target: online.valid(), tau: tau as f32 })
    }

    /// The averaged module.
    pub fn target(&self) -> &M {
        &self.target
    }

    /// Replaces the averaged module (restoring a checkpoint).
    pub fn set_target(&mut self, target: M) {
        self.target = target;
    }

    /// target ← (1 − τ)·target + τ·online, parameter by parameter.
    ///
    /// `online` must be the module this EMA was made from (or one with the same parameter ids);
    /// a parameter of the target with no counterpart is an error and leaves the target as it was.
    pub fn update(&mut self, online: &M) -> Result<(), Error> {
        let mut collect = Collect(HashMap::new());
        online.visit(&mut collect);
        let mut blend = Blend { online: collect.0, tau: self.tau, missing: None };
        let updated = self.target.clone().map(&mut blend);
        if let Some(id) = blend.missing {
            return Err(Error::InvalidInput {
                what: "EMA online module",
                reason: format!("it has no parameter {id} of the target"),
            });
        }
        self.target = updated;
        Ok(())
    }
}

/// Flattened plain copies of a module's float parameters.
struct Collect(HashMap<ParamId, Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().inner();
        let n = t.shape().num_elements();
        self.0.insert(param.id, t.reshape([n]));
    }
}

/// Blends each parameter with its online counterpart.
struct Blend {
    online: HashMap<ParamId, Tensor<1>>,
    tau: f32,
    missing: Option<ParamId>,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let tensor = match self.online.get(&id) {
            Some(src) => tensor.clone() * (1.0 - self.tau) + src.clone().reshape(tensor.shape()) * self.tau,
            None => {
                self.missing = Some(id);
                tensor
            }
        };
        Param::from_mapped_value(id, tensor, mapper)
    }
}

#[cfg(test)]
mod tests {
    use super::super::values;
    use super::*;
    use crate::envs::EnvRng;
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;

    fn model(device: &Device, seed: u64) -> LatentCritic {
        let mut rng = EnvRng::seed_from_u64(seed);
        let c = LatentConfig {
            dim: 4,
            net: NetConfig { hidden: 8, ..NetConfig::default() },
            ..LatentConfig::default()
        };
        LatentCritic::new(&mut Init::new(&mut rng, device), 3, &c).unwrap()
    }

    #[test]
    fn encoder_and_head_shapes_and_config_errors() {
        let device = Device::flex();
        let m = model(&device, 1);
        let s =
            Tensor::<2>::from_data(TensorData::new(vec![0.1f32, -0.2, 0.3, 1.0, 0.0, -1.0], [2, 3]), &device);
        let z = m.encode(s);
        assert_eq!(z.dims(), [2, 4]);
        // The default config LayerNorms inputs, but not the head's: V sees the scale of z.
        let (v, scaled) = (values(m.value(z.clone())), values(m.value(z * 2.0 + 1.0)));
        assert_eq!(v.len(), 2);
        assert!(v.iter().zip(&scaled).all(|(a, b)| (a - b).abs() > 1e-6), "{v:?} vs {scaled:?}");
        let bad = LatentConfig { ema_tau: 0.0, ..LatentConfig::default() };
        assert!(matches!(bad.validate(), Err(Error::InvalidValue { key, .. }) if key == "eva.ema_tau"));
        let bad = LatentConfig { dim: 0, ..LatentConfig::default() };
        assert!(bad.validate().is_err());
        let bad = LatentConfig { head_layers: 0, ..LatentConfig::default() };
        assert!(matches!(bad.validate(), Err(Error::InvalidValue { key, .. }) if key == "eva.head_layers"));
    }

    #[test]
    fn ema_moves_each_parameter_by_tau_towards_the_online_module() {
        let device = Device::flex().autodiff();
        let first = model(&device, 2);
        let mut ema = Ema::new(&first, 0.25).unwrap();
        // A different online module with the same parameter ids (same construction order).
        let second = model(&device, 3);
        let s = Tensor::<2>::from_data(TensorData::new(vec![0.4f32, -0.7, 0.2], [1, 3]), &device);
        ema.update(&second).unwrap();
        let mut want = Collect(HashMap::new());
        first.visit(&mut want);
        let mut online = Collect(HashMap::new());
        second.visit(&mut online);
        let mut got = Collect(HashMap::new());
        ema.target().visit(&mut got);
        assert_eq!(got.0.len(), want.0.len());
        for (id, t) in &got.0 {
            let (a, b, g) = (values(want.0[id].clone()), values(online.0[id].clone()), values(t.clone()));
            for ((a, b), g) in a.iter().zip(&b).zip(&g) {
                assert!((g - (0.75 * a + 0.25 * b)).abs() < 1e-6, "{g} vs {a}, {b}");
            }
        }
        // Repeated updates converge to the online module.
        for _ in 0..200 {
            ema.update(&second).unwrap();
        }
        let a = values(ema.target().encode(s.clone().inner()));
        let b = values(second.encode(s));
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        assert!(Ema::new(&first, 1.5).is_err());
    }
}

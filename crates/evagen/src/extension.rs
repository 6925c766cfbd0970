//! The PPO core's one extension mechanism: batched hooks over the whole vector env and the
//! whole rollout. An algorithm is a critic input ([`crate::components`]) plus one
//! [`Extension`] ([`crate::recipe`]); the trainer calls every hook at its place in an
//! iteration and never asks which algorithm runs.
//!
//! An iteration: for each env step, [`Extension::perceive`] writes the actor inputs of every
//! agent of every env; after the rollout, [`Extension::before_advantages`] (intrinsic rewards),
//! GAE, then [`Extension::after_advantages`] (sample weights, weighted minibatch sampling,
//! the extension's own learning); in the update, [`Extension::aux_loss`] and
//! [`Extension::input_gradients`] per minibatch and [`Extension::after_optimizer_step`] after
//! each step; [`Extension::column_values`] at the end; [`Extension::state`] and
//! [`Extension::restore`] carry what it trains through checkpoints. Every hook but the first
//! two defaults to doing nothing.
//!
//! Adding an algorithm: implement the hooks it needs (in a module of its own), add a variant to
//! [`crate::recipe::ExtensionKind`] and its row to [`crate::recipe::RECIPES`].

use burn::module::Module;
use burn::tensor::Tensor;

use crate::components::write_one_hot;
use crate::envs::{EnvRng, EnvSpec};
use crate::error::Error;
use crate::eva::learner::{EvaGen, EvaStats};
use crate::model::{ActorCritic, Critic};
use crate::ppo::{MiniBatch, Rollout};

/// What [`Extension::after_advantages`] hands back to the update.
#[derive(Debug, Default)]
pub struct AfterAdvantages {
    /// Per-sample weights to draw the PPO minibatches by (with replacement); `None`: shuffle.
    pub sampling: Option<Vec<f32>>,
    /// EVA-Gen's per-iteration means (`train.csv`'s `eva/` columns).
    pub eva: Option<EvaStats>,
}

/// Batched hooks of one algorithm (see the module docs).
pub trait Extension: Send {
    /// Width of one agent's actor input.
    fn actor_dim(&self) -> usize;

    /// Writes the actor inputs `[E × N × Fa]` of one env step from the observations
    /// `[E × N × obs_dim]` and states `[E × state_dim]`. `record` is the rollout row of this
    /// step's first agent while collecting (`None` while evaluating); `rng` the stream for any
    /// randomness (the action stream while training, a fixed one while evaluating).
    fn perceive(
        &mut self,
        obs: &[f32],
        state: &[f32],
        out: &mut [f32],
        record: Option<usize>,
        rng: &mut EnvRng,
    );

    /// After the rollout, before GAE: may add intrinsic rewards to `rollout.rewards`.
    fn before_advantages(&mut self, _rollout: &mut Rollout) -> Result<(), Error> {
        Ok(())
    }

    /// After GAE: may write `rollout.weights` (the per-sample loss weights) and learn.
    fn after_advantages(
        &mut self,
        _critic: &Critic,
        _rollout: &mut Rollout,
    ) -> Result<AfterAdvantages, Error> {
        Ok(AfterAdvantages::default())
    }

    /// Whether [`Self::aux_loss`] adds a term (the fused learner has none, so an extension
    /// with one trains on burn's autodiff).
    fn has_aux_loss(&self) -> bool {
        false
    }

    /// An extra term of one minibatch's loss.
    fn aux_loss(&self, _mb: &MiniBatch) -> Option<Tensor<1>> {
        None
    }

    /// Whether [`Self::input_gradients`] wants the PPO loss's gradient with respect to the
    /// actor inputs (an extension whose perception is trained through the policy).
    fn wants_input_gradients(&self) -> bool {
        false
    }

    /// After each minibatch's PPO gradient, before the optimizer step: row r of the minibatch
    /// is rollout sample `samples[r]` (a sample drawn twice has two rows) and `d_input
    /// [rows × actor_dim]` the gradient of the minibatch's mean PPO loss with respect to its
    /// actor input. The extension may rewrite `rollout.actor_in` (the inputs of its updated
    /// perception) for the minibatches that follow. Only called when
    /// [`Self::wants_input_gradients`].
    fn input_gradients(
        &mut self,
        _samples: &[usize],
        _d_input: &[f32],
        _rollout: &mut Rollout,
    ) -> Result<(), Error> {
        Ok(())
    }

    /// Names of the extension's own `train.csv` columns (after every other column).
    fn columns(&self) -> &'static [&'static str] {
        &[]
    }

    /// This iteration's values of [`Self::columns`] (`None`: nothing to report yet), read once
    /// at the end of every iteration.
    fn column_values(&mut self) -> Vec<Option<f32>> {
        Vec::new()
    }

    /// After every optimizer step of the actor-critic.
    fn after_optimizer_step(&mut self, _model: &ActorCritic) -> Result<(), Error> {
        Ok(())
    }

    /// Runs the extension's own per-step networks on the fused CPU kernels from now on.
    fn enable_fused(&mut self) {}

    /// What a checkpoint must hold of the extension (`None`: nothing).
    fn state(&self) -> Result<Option<Vec<u8>>, String> {
        Ok(None)
    }

    /// Restores [`Self::state`]'s bytes (`None`: the checkpoint has no such section); the
    /// error says what is wrong with the checkpoint.
    fn restore(&mut self, _bytes: Option<&[u8]>) -> Result<(), String> {
        Ok(())
    }

    /// Matmul FLOPs per decision of the extension's own acting work, if it has any.
    fn flops_per_decision(&self) -> Option<u64> {
        None
    }
}

/// Plain PPO's actor input: the agent's observation and its one-hot id.
#[derive(Debug, Clone)]
pub struct Observation {
    obs_dim: usize,
    n_agents: usize,
}

impl Observation {
    /// For the agents of `spec`.
    pub fn new(spec: &EnvSpec) -> Self {
        Observation { obs_dim: spec.obs_dim, n_agents: spec.n_agents }
    }
}

impl Extension for Observation {
    fn actor_dim(&self) -> usize {
        self.obs_dim + self.n_agents
    }

    fn perceive(
        &mut self,
        obs: &[f32],
        _state: &[f32],
        out: &mut [f32],
        _record: Option<usize>,
        _rng: &mut EnvRng,
    ) {
        let (od, width) = (self.obs_dim, self.actor_dim());
        for (k, (row, o)) in out.chunks_exact_mut(width).zip(obs.chunks_exact(od)).enumerate() {
            row[..od].copy_from_slice(o);
            write_one_hot(k % self.n_agents, &mut row[od..]);
        }
    }
}

impl Extension for EvaGen {
    fn actor_dim(&self) -> usize {
        EvaGen::actor_dim(self)
    }

    fn perceive(
        &mut self,
        obs: &[f32],
        state: &[f32],
        out: &mut [f32],
        record: Option<usize>,
        rng: &mut EnvRng,
    ) {
        EvaGen::perceive(self, obs, state, out, record, rng);
    }

    fn after_advantages(&mut self, critic: &Critic, rollout: &mut Rollout) -> Result<AfterAdvantages, Error> {
        let Critic::Latent(critic) = critic else {
            return Err(Error::InvalidInput {
                what: "EVA-Gen critic",
                reason: "EVA-Gen needs the latent critic".into(),
            });
        };
        let (w, stats) = self.learn(&critic.valid(), rollout)?;
        Ok(AfterAdvantages { sampling: w, eva: Some(stats) })
    }

    fn after_optimizer_step(&mut self, model: &ActorCritic) -> Result<(), Error> {
        match &model.critic {
            Critic::Latent(critic) => self.track(&critic.encoder),
            Critic::Plain(_) | Critic::Head(_) => Ok(()),
        }
    }

    fn enable_fused(&mut self) {
        self.enable_fused_acting();
    }

    fn state(&self) -> Result<Option<Vec<u8>>, String> {
        self.to_bytes().map(Some)
    }

    fn restore(&mut self, bytes: Option<&[u8]>) -> Result<(), String> {
        let bytes = bytes.ok_or("it holds no EVA-Gen learner state")?;
        EvaGen::restore(self, bytes).map_err(|e| format!("unreadable EVA-Gen learner state: {e}"))
    }

    fn flops_per_decision(&self) -> Option<u64> {
        Some(EvaGen::flops_per_decision(self))
    }
}

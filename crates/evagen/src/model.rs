//! The learner's model: the actor and its critic — a plain [`Net`], EVA-Gen's latent critic
//! V_ω(φ(s)), or a value head on the actor's trunk — and the PPO loss of a minibatch under them
//! (burn's autodiff path).

use burn::module::Module;
use burn::tensor::Tensor;

use crate::error::Error;
use crate::eva::latent::{LatentConfig, LatentCritic};
use crate::nn::{Head, Init, Net, NetConfig, Recurrence};
use crate::ppo::MiniBatch;
use crate::ppo::loss::{LossCoefs, LossTerms};

/// A value network: a plain [`Net`] on the critic input, EVA-Gen's V_ω(φ(s)), or a value
/// head on the actor's features (`network.shared_trunk`).
// One critic per run, so the size of the larger variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum Critic {
    /// One network on the critic input (feed-forward or recurrent).
    Plain(Net),
    /// The latent encoder φ and the head V_ω (feed-forward).
    Latent(LatentCritic),
    /// A value head on the actor's trunk: the critic input is the actor's.
    Head(Head),
}

impl Critic {
    /// The networks of their own that compute a value, in order: a plain critic's one net, the
    /// latent critic's encoder then head, none for a head on the actor's trunk.
    pub fn nets(&self) -> Vec<&Net> {
        match self {
            Critic::Plain(net) => vec![net],
            Critic::Latent(c) => vec![&c.encoder, &c.head],
            Critic::Head(_) => Vec::new(),
        }
    }

    /// The value head on the actor's trunk, if the critic is one.
    pub fn value_head(&self) -> Option<&Head> {
        match self {
            Critic::Head(head) => Some(head),
            Critic::Plain(_) | Critic::Latent(_) => None,
        }
    }

    /// Matrix-multiply FLOPs of one input row (see [`Net::matmul_flops_per_row`]); a head on
    /// the actor's trunk counts only itself.
    pub fn matmul_flops_per_row(&self) -> u64 {
        match self {
            Critic::Plain(net) => net.matmul_flops_per_row(),
            Critic::Latent(c) => c.encoder.matmul_flops_per_row() + c.head.matmul_flops_per_row(),
            Critic::Head(head) => head.flops_per_row(),
        }
    }
}

/// The actor (logits over actions) and the critic (one value) trained together.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Policy network.
    pub actor: Net,
    /// Value network (a plain critic's input carries the agent id).
    pub critic: Critic,
}

impl ActorCritic {
    /// Builds both networks; the actor has `n_agents` groups unless `c.shared_actor`, a plain
    /// critic unless `c.shared_critic`. With `latent` the critic is a [`LatentCritic`] on the
    /// `critic_in`-wide state; with `c.shared_trunk` a value head on the actor's trunk (the
    /// config's validation makes sure the critic input is the actor's).
    pub fn new(
        init: &mut Init<'_>,
        n_agents: usize,
        actor_in: usize,
        critic_in: usize,
        n_actions: usize,
        c: &NetConfig,
        latent: Option<&LatentConfig>,
    ) -> Result<Self, Error> {
        let actor_groups = if c.shared_actor { 1 } else { n_agents };
        let actor = Net::new(init, actor_groups, actor_in, n_actions, 0.01, c);
        let critic = match latent {
            Some(l) => Critic::Latent(LatentCritic::new(init, critic_in, l)?),
            None if c.shared_trunk => {
                if critic_in != actor_in {
                    return Err(Error::InvalidValue {
                        key: "network.shared_trunk".into(),
                        value: "true".into(),
                        reason: format!("the critic's {critic_in} inputs are not the actor's {actor_in}"),
                    });
                }
                Critic::Head(actor.second_head(init, 1, 1.0))
            }
            None => {
                let groups = if c.shared_critic { 1 } else { n_agents };
                Critic::Plain(Net::new(init, groups, critic_in, 1, 1.0, c))
            }
        };
        Ok(ActorCritic { actor, critic })
    }

    /// Values `[N, L·B, 1]` of agent-major critic inputs `[N, L·B, F]`, as [`Net::forward`].
    pub fn values(&self, x: Tensor<3>, rec: Option<Recurrence>) -> (Tensor<3>, Option<Tensor<3>>) {
        match &self.critic {
            Critic::Plain(net) => net.forward(x, rec),
            Critic::Latent(c) => {
                let [n, rows, f] = x.dims();
                (c.value(c.encode(x.reshape([n * rows, f]))).reshape([n, rows, 1]), None)
            }
            Critic::Head(head) => {
                let (_, values, h) = self.actor.forward_with(head, x, rec);
                (values, h)
            }
        }
    }

    /// The PPO loss terms of `mb` under this model.
    pub fn loss(&self, mb: &MiniBatch, coefs: &LossCoefs) -> LossTerms {
        let (actor_rec, critic_rec) = match &mb.recurrence {
            Some((a, c)) => (Some(a.clone()), Some(c.clone())),
            None => (None, None),
        };
        let (logits, values) = match &self.critic {
            Critic::Head(head) => {
                let (logits, values, _) = self.actor.forward_with(head, mb.actor_in.clone(), actor_rec);
                (logits, values)
            }
            Critic::Plain(_) | Critic::Latent(_) => {
                let (logits, _) = self.actor.forward(mb.actor_in.clone(), actor_rec);
                (logits, self.values(mb.critic_in.clone(), critic_rec).0)
            }
        };
        mb.loss(logits, values, coefs)
    }
}

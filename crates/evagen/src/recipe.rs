//! Algorithms as recipes: one choice per component slot ([`crate::components`]).
//!
//! [`RECIPES`] is the single table of every algorithm. Later algorithms (MACE, CMiMC,
//! ExplabOff) add a variant to a slot's kind enum, its implementation in `components`, and a
//! row here.
//!
//! EVA-Gen's perception, messages and sample weights are batched over every agent of every env
//! (one DDIM call per denoising step for the whole vector env), so they do not fit the
//! per-agent slots: an EVA-Gen row keeps those slots at "none" and names its three switchable
//! components in the `eva` column ([`EvaKinds`], run by [`crate::eva::learner::EvaGen`]); each
//! ablation swaps exactly one of them (method.md, "Ablations").

use crate::components::{
    Components, GlobalState, Identity, LocalObs, NoAuxLoss, NoBonus, NoMessages, State, Uniform,
};
use crate::error::Error;

/// Critic input choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CriticKind {
    /// Local observation + agent id (IPPO).
    LocalObs,
    /// Global state + agent id (MAPPO).
    GlobalState,
    /// V_ω(φ(s)) on the global state through the latent z (EVA-Gen).
    Latent,
}

/// Perception choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerceptionKind {
    /// The observation itself.
    Identity,
}

/// Messenger choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessengerKind {
    /// No messages.
    None,
}

/// Intrinsic-reward choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BonusKind {
    /// No bonus.
    None,
}

/// Auxiliary-loss choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuxKind {
    /// No auxiliary loss.
    None,
}

/// Sample-weighting choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightingKind {
    /// All weights 1.
    Uniform,
}

/// How EVA-Gen weighs samples for diffusion training and PPO minibatches (Backward Flow).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SamplingKind {
    /// w(z) = clip(g / mean g, w_min, w_max)^α (Eq. 12).
    ValueWeighted,
    /// w ≡ 1 (w/o BF).
    Uniform,
}

/// EVA-Gen's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CibKind {
    /// Gaussian VIB messages, −log p(y|u) + β KL (Eqs. 16–19).
    Bottleneck,
    /// w/o CIB (method.md "Ablations"): the encoder's mean with the same bits, no sampling
    /// noise, no KL and no value target; trained end to end by the diffusion loss through the
    /// condition it feeds (straight-through quantisation).
    Deterministic,
}

/// EVA-Gen's PPO sample weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RectifyKind {
    /// ρ = clip(1/w, ρ_min, ρ_max)(1 − tanh(λσ̄)), mean 1 (Eq. 22).
    RiskSensitive,
    /// ρ ≡ 1 (w/o RSR).
    None,
}

/// The three components the EVA-Gen ablations switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvaKinds {
    /// Backward Flow's sampling weights.
    pub sampling: SamplingKind,
    /// The messenger.
    pub messages: CibKind,
    /// Risk-sensitive rectification.
    pub rectify: RectifyKind,
}

const EVA: EvaKinds = EvaKinds {
    sampling: SamplingKind::ValueWeighted,
    messages: CibKind::Bottleneck,
    rectify: RectifyKind::RiskSensitive,
};

/// One algorithm: a name and a choice for every slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recipe {
    /// The `algo` name in configs and on the command line.
    pub name: &'static str,
    /// Critic input.
    pub critic: CriticKind,
    /// Perception.
    pub perception: PerceptionKind,
    /// Messenger.
    pub messenger: MessengerKind,
    /// Intrinsic reward.
    pub bonus: BonusKind,
    /// Auxiliary loss.
    pub aux: AuxKind,
    /// Sample weighting.
    pub weighting: WeightingKind,
    /// EVA-Gen's components (`None`: not EVA-Gen).
    pub eva: Option<EvaKinds>,
}

use AuxKind as A;
use BonusKind as B;
use CriticKind as C;
use MessengerKind as M;
use PerceptionKind as P;
use WeightingKind as W;

/// Every algorithm, one row each.
#[rustfmt::skip]
pub const RECIPES: &[Recipe] = &[
    //        name                      critic            perception               messenger           bonus           aux           weighting              eva
    Recipe { name: "ippo",           critic: C::LocalObs,    perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: None },
    Recipe { name: "mappo",          critic: C::GlobalState, perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: None },
    Recipe { name: "eva-gen",        critic: C::Latent,      perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: Some(EVA) },
    Recipe { name: "eva-gen-wo-bf",  critic: C::Latent,      perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: Some(EvaKinds { sampling: SamplingKind::Uniform, ..EVA }) },
    Recipe { name: "eva-gen-wo-cib", critic: C::Latent,      perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: Some(EvaKinds { messages: CibKind::Deterministic, ..EVA }) },
    Recipe { name: "eva-gen-wo-rsr", critic: C::Latent,      perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform, eva: Some(EvaKinds { rectify: RectifyKind::None, ..EVA }) },
];

impl Recipe {
    /// The recipe called `name`, or an error listing the valid names.
    pub fn by_name(name: &str) -> Result<Recipe, Error> {
        RECIPES.iter().find(|r| r.name == name).copied().ok_or_else(|| {
            let valid: Vec<String> = RECIPES.iter().map(|r| r.name.to_string()).collect();
            Error::UnknownAlgo {
                name: name.to_string(),
                suggestion: crate::error::nearest(name, &valid),
                valid,
            }
        })
    }

    /// IPPO: independent PPO with parameter sharing and a local-observation critic.
    pub fn ippo() -> Recipe {
        RECIPES[0]
    }

    /// MAPPO: PPO with parameter sharing and a global-state critic.
    pub fn mappo() -> Recipe {
        RECIPES[1]
    }

    /// Fresh component implementations for this recipe.
    pub fn components(&self) -> Components {
        Components {
            critic: match self.critic {
                C::LocalObs => Box::new(LocalObs),
                C::GlobalState => Box::new(GlobalState),
                C::Latent => Box::new(State),
            },
            perception: match self.perception {
                P::Identity => Box::new(Identity),
            },
            messenger: match self.messenger {
                M::None => Box::new(NoMessages),
            },
            bonus: match self.bonus {
                B::None => Box::new(NoBonus),
            },
            aux: match self.aux {
                A::None => Box::new(NoAuxLoss),
            },
            weighting: match self.weighting {
                W::Uniform => Box::new(Uniform),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_recipes_and_unknown_names() {
        assert_eq!(Recipe::ippo().name, "ippo");
        assert_eq!(Recipe::mappo().critic, CriticKind::GlobalState);
        assert_eq!(Recipe::by_name("mappo").unwrap(), Recipe::mappo());
        let full = Recipe::by_name("eva-gen").unwrap().eva.unwrap();
        for (name, differs) in [("eva-gen-wo-bf", 0), ("eva-gen-wo-cib", 1), ("eva-gen-wo-rsr", 2)] {
            let a = Recipe::by_name(name).unwrap().eva.unwrap();
            let same = [a.sampling == full.sampling, a.messages == full.messages, a.rectify == full.rectify];
            assert_eq!(same.iter().filter(|&&s| !s).count(), 1, "{name} swaps one component");
            assert!(!same[differs], "{name}");
        }
        let msg = Recipe::by_name("mapo").unwrap_err().to_string();
        assert!(msg.contains("`mapo`") && msg.contains("mappo"), "{msg}");
    }
}

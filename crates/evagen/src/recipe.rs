//! Algorithms as recipes: a critic input ([`crate::components`]), an extension of the PPO
//! core ([`crate::extension`]) and an exploration bonus ([`crate::bonus`]).
//!
//! [`RECIPES`] is the single table of every algorithm; a new one adds a variant to
//! [`ExtensionKind`], its [`crate::extension::Extension`], and a row here. EVA-Gen's extension
//! names its three switchable components ([`EvaKinds`], run by
//! [`crate::eva::learner::EvaGen`]); each ablation swaps exactly one of them (docs/method.md,
//! "Ablations").

use crate::bonus::BonusKind;
use crate::components::{CriticInput, GlobalState, LocalObs, State};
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
    /// w/o CIB (docs/method.md "Ablations"): the encoder's mean with the same bits, no sampling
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

/// What an algorithm adds to PPO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtensionKind {
    /// Nothing: the actor sees its observation and id ([`crate::extension::Observation`]).
    Observation,
    /// EVA-Gen with these components.
    EvaGen(EvaKinds),
    /// CMiMC's local and collaborative views with their MI term ([`crate::cmimc`]).
    Cmimc,
    /// ExplabOff's MI bonus on superior and inferior experience ([`crate::explaboff`]).
    ExplabOff,
}

/// One algorithm: a name, a critic input, an extension and a bonus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recipe {
    /// The `algo` name in configs and on the command line.
    pub name: &'static str,
    /// Critic input.
    pub critic: CriticKind,
    /// What it adds to PPO.
    pub extension: ExtensionKind,
    /// Its own intrinsic reward (a run's `bonus` key can add one to any recipe).
    pub bonus: BonusKind,
}

use BonusKind as B;
use CriticKind as C;
use ExtensionKind as X;

/// Every algorithm, one row each.
#[rustfmt::skip]
pub const RECIPES: &[Recipe] = &[
    Recipe { name: "ippo",           critic: C::LocalObs,    bonus: B::None, extension: X::Observation },
    Recipe { name: "mappo",          critic: C::GlobalState, bonus: B::None, extension: X::Observation },
    Recipe { name: "mace",           critic: C::LocalObs,    bonus: B::Mace, extension: X::Observation },
    Recipe { name: "eva-gen",        critic: C::Latent,      bonus: B::None, extension: X::EvaGen(EVA) },
    Recipe { name: "eva-gen-wo-bf",  critic: C::Latent,      bonus: B::None, extension: X::EvaGen(EvaKinds { sampling: SamplingKind::Uniform, ..EVA }) },
    Recipe { name: "eva-gen-wo-cib", critic: C::Latent,      bonus: B::None, extension: X::EvaGen(EvaKinds { messages: CibKind::Deterministic, ..EVA }) },
    Recipe { name: "eva-gen-wo-rsr", critic: C::Latent,      bonus: B::None, extension: X::EvaGen(EvaKinds { rectify: RectifyKind::None, ..EVA }) },
    Recipe { name: "cmimc",          critic: C::GlobalState, bonus: B::None, extension: X::Cmimc },
    Recipe { name: "explaboff",      critic: C::GlobalState, bonus: B::None, extension: X::ExplabOff },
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

    /// MACE: independent PPO (no parameter sharing with `configs/mace.toml`) with MACE's
    /// novelty-sharing and hindsight bonus.
    pub fn mace() -> Recipe {
        RECIPES[2]
    }

    /// EVA-Gen's components, for the EVA-Gen recipes.
    pub fn eva(&self) -> Option<EvaKinds> {
        match self.extension {
            ExtensionKind::EvaGen(kinds) => Some(kinds),
            _ => None,
        }
    }

    /// A fresh critic input of this recipe.
    pub fn critic_input(&self) -> Box<dyn CriticInput> {
        match self.critic {
            C::LocalObs => Box::new(LocalObs),
            C::GlobalState => Box::new(GlobalState),
            C::Latent => Box::new(State),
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
        assert_eq!((Recipe::mace().name, Recipe::mace().bonus), ("mace", BonusKind::Mace));
        assert_eq!(Recipe::mace().critic, Recipe::ippo().critic);
        let full = Recipe::by_name("eva-gen").unwrap().eva().unwrap();
        for (name, differs) in [("eva-gen-wo-bf", 0), ("eva-gen-wo-cib", 1), ("eva-gen-wo-rsr", 2)] {
            let a = Recipe::by_name(name).unwrap().eva().unwrap();
            let same = [a.sampling == full.sampling, a.messages == full.messages, a.rectify == full.rectify];
            assert_eq!(same.iter().filter(|&&s| !s).count(), 1, "{name} swaps one component");
            assert!(!same[differs], "{name}");
        }
        let msg = Recipe::by_name("mapo").unwrap_err().to_string();
        assert!(msg.contains("`mapo`") && msg.contains("mappo"), "{msg}");
    }
}

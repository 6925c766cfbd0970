//! Algorithms as recipes: one choice per component slot ([`crate::components`]).
//!
//! [`RECIPES`] is the single table of every algorithm. Later algorithms (MACE, CMiMC,
//! ExplabOff, EVA-Gen and its ablations) add a variant to a slot's kind enum, its
//! implementation in `components`, and a row here.

use crate::components::{
    Components, GlobalState, Identity, LocalObs, NoAuxLoss, NoBonus, NoMessages, Uniform,
};
use crate::error::Error;

/// Critic input choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CriticKind {
    /// Local observation + agent id (IPPO).
    LocalObs,
    /// Global state + agent id (MAPPO).
    GlobalState,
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
    //        name             critic            perception    messenger  bonus    aux      weighting
    Recipe { name: "ippo",  critic: C::LocalObs,    perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform },
    Recipe { name: "mappo", critic: C::GlobalState, perception: P::Identity, messenger: M::None, bonus: B::None, aux: A::None, weighting: W::Uniform },
];

impl Recipe {
    /// The recipe called `name`, or an error listing the valid names.
    pub fn by_name(name: &str) -> Result<Recipe, Error> {
        RECIPES.iter().find(|r| r.name == name).copied().ok_or_else(|| {
            let valid: Vec<String> = RECIPES.iter().map(|r| r.name.to_string()).collect();
            Error::UnknownAlgo {
                name: name.to_string(),
                suggestion: crate::config::nearest(name, &valid),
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
        let msg = Recipe::by_name("mapo").unwrap_err().to_string();
        assert!(msg.contains("`mapo`") && msg.contains("mappo"), "{msg}");
    }
}

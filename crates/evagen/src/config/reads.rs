//! Which tables of a config a run reads: a run without EVA-Gen never reads `[eva]` (CMiMC only
//! its channel keys), one without MACE's bonus never `[mace]`, `[cmimc]` and `[explaboff]` are
//! their recipes' own, `[combat]` is read by combat envs only. A key set where nothing reads it
//! is refused, and two configs that differ only where nothing reads them define the same run.

use super::Config;
use crate::bonus::BonusKind;
use crate::error::Error;
use crate::recipe::{ExtensionKind, Recipe};

/// Who reads a table, for the error of a key set where nothing does.
fn reader(table: &str) -> &'static str {
    match table {
        "eva" => {
            "the eva-gen recipes (cmimc: only the channel keys eva.msg_dim, eva.msg_bits, eva.bandwidth_bits, eva.drop_prob, eva.noise_std)"
        }
        "mace" => "runs with MACE's bonus (algo mace, or bonus = \"mace\")",
        "cmimc" => "the cmimc recipe",
        "explaboff" => "the explaboff recipe",
        _ => "combat envs",
    }
}

impl Config {
    /// This config with every table (or key) this run never reads at its default: two configs
    /// whose canonical forms are equal define the same run.
    pub fn canonical(&self) -> Config {
        let (mut c, d) = (self.clone(), Config::default());
        let Ok(recipe) = Recipe::by_name(&self.algo) else { return c };
        let cmimc = recipe.extension == ExtensionKind::Cmimc;
        if recipe.eva().is_none() {
            let e = &self.eva;
            c.eva = d.eva.clone();
            if cmimc {
                (c.eva.msg_dim, c.eva.msg_bits, c.eva.bandwidth_bits) =
                    (e.msg_dim, e.msg_bits, e.bandwidth_bits);
                (c.eva.drop_prob, c.eva.noise_std) = (e.drop_prob, e.noise_std);
            }
        }
        if self.bonus().is_ok_and(|b| b != BonusKind::Mace) {
            c.mace = d.mace.clone();
        }
        if !cmimc {
            c.cmimc = d.cmimc.clone();
        }
        if recipe.extension != ExtensionKind::ExplabOff {
            c.explaboff = d.explaboff.clone();
        }
        if !crate::envs::combat::handles(&self.env) {
            c.combat = d.combat;
        }
        c
    }

    /// Refuses keys changed from `base` that this run never reads, so that no setting is
    /// ignored without a word.
    pub(super) fn check_read(&self, base: &Config) -> Result<(), Error> {
        let unread = self.canonical().differences(self);
        let unread_key = |k: &str| unread.iter().any(|d| d.split(':').next() == Some(k));
        for change in base.differences(self) {
            let key = change.split(':').next().unwrap_or_default();
            if unread_key(key) {
                let table = key.split('.').next().unwrap_or_default();
                // Env options depend on the env alone (commands without a run read them too).
                let this = if table == "combat" {
                    format!("{} is not one", self.env)
                } else {
                    format!("this run is {} on {}", self.algo, self.env)
                };
                return Err(Error::InvalidValue {
                    key: key.into(),
                    value: change.rsplit(" → ").next().unwrap_or_default().into(),
                    reason: format!("only {} read it, and {this}: it would be ignored", reader(table)),
                });
            }
        }
        Ok(())
    }
}

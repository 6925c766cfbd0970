//! What an iteration reports: loss means, episode summaries and where the time went.

use serde::Serialize;

use crate::bonus::BonusStats;
use crate::envs::EpisodeMetrics;
use crate::eva::learner::EvaStats;

/// Means of the loss terms over one update's minibatches.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LossStats {
    /// Clipped surrogate loss.
    pub policy: f32,
    /// Value loss.
    pub value: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// KL(old‖new) estimate.
    pub approx_kl: f32,
    /// Fraction of clipped ratios.
    pub clip_frac: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
}

/// Aggregate of finished episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSummary {
    /// Number of episodes.
    pub episodes: usize,
    /// Fraction that succeeded (SR).
    pub success_rate: f32,
    /// Mean team return (ER).
    pub mean_return: f32,
    /// Mean length.
    pub mean_length: f32,
    /// Means of the env's own metrics, by name (in the env's order; a JSON object).
    #[serde(serialize_with = "as_map")]
    pub metrics: Vec<(String, f32)>,
    /// Every episode, in env order (evaluations only; empty for training episodes).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_episode: Vec<EpisodeRecord>,
}

/// One evaluation episode: the seed that replays it and its metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// The seed it was reset with.
    pub seed: u64,
    /// Whether it succeeded.
    pub success: bool,
    /// Its team return.
    #[serde(rename = "return")]
    pub episode_return: f32,
    /// Its length in steps.
    pub length: u32,
    /// The env's own metrics, by name (a JSON object).
    #[serde(serialize_with = "as_map")]
    pub metrics: Vec<(String, f32)>,
}

impl EpisodeRecord {
    /// The record of an episode of `seed` with `metrics`, its extras named by `names`.
    pub(crate) fn new(seed: u64, m: &EpisodeMetrics, names: &[&str]) -> EpisodeRecord {
        EpisodeRecord {
            seed,
            success: m.success,
            episode_return: m.episode_return,
            length: m.length,
            metrics: names.iter().zip(&m.extra).map(|(n, v)| (n.to_string(), *v)).collect(),
        }
    }
}

fn as_map<S: serde::Serializer>(pairs: &[(String, f32)], s: S) -> Result<S::Ok, S::Error> {
    s.collect_map(pairs.iter().map(|(k, v)| (k, v)))
}

impl EpisodeSummary {
    pub(crate) fn of(episodes: &[EpisodeMetrics], names: &[&str]) -> Option<EpisodeSummary> {
        if episodes.is_empty() {
            return None;
        }
        let n = episodes.len() as f32;
        let mean = |f: &dyn Fn(&EpisodeMetrics) -> f32| episodes.iter().map(f).sum::<f32>() / n;
        Some(EpisodeSummary {
            episodes: episodes.len(),
            success_rate: mean(&|m| f32::from(u8::from(m.success))),
            mean_return: mean(&|m| m.episode_return),
            mean_length: mean(&|m| m.length as f32),
            metrics: names
                .iter()
                .enumerate()
                .map(|(k, name)| (name.to_string(), mean(&|m| m.extra[k])))
                .collect(),
            per_episode: Vec::new(),
        })
    }
}

/// Wall seconds of one iteration, by phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Stepping the training envs.
    pub env_s: f64,
    /// Acting: building inputs, network forwards, sampling, storing the rollout (EVA-Gen's
    /// belief sampling excluded).
    pub act_s: f64,
    /// The extension's perceive hook while acting (EVA-Gen: messages and beliefs).
    pub belief_s: f64,
    /// The bonus, the extension's before-advantages hook (intrinsic rewards) and GAE.
    pub advantage_s: f64,
    /// The extension's after-advantages hook (EVA-Gen's learner: sample weights, diffusion
    /// model, messenger).
    pub eva_learn_s: f64,
    /// The PPO update.
    pub update_s: f64,
}

impl Timing {
    /// Seconds collecting the rollout (env stepping, acting and belief sampling).
    pub fn rollout_s(&self) -> f64 {
        self.env_s + self.act_s + self.belief_s
    }

    /// Adds `other`'s seconds.
    pub fn add(&mut self, other: &Timing) {
        self.env_s += other.env_s;
        self.act_s += other.act_s;
        self.belief_s += other.belief_s;
        self.advantage_s += other.advantage_s;
        self.eva_learn_s += other.eva_learn_s;
        self.update_s += other.update_s;
    }
}

/// What one training iteration did.
#[derive(Debug, Clone)]
pub struct IterStats {
    /// Env steps after it.
    pub env_steps: u64,
    /// Iterations done after it.
    pub iteration: u64,
    /// Training episodes that ended during its rollout.
    pub train: Option<EpisodeSummary>,
    /// Loss terms of its update.
    pub losses: LossStats,
    /// Where its wall time went.
    pub timing: Timing,
    /// EVA-Gen's means (EVA-Gen recipes only).
    pub eva: Option<EvaStats>,
    /// The rollout's reward means, extrinsic and intrinsic (runs with a bonus only).
    pub bonus: Option<BonusStats>,
    /// The extension's own columns' values ([`crate::extension::Extension::columns`]).
    pub extension: Vec<Option<f32>>,
}

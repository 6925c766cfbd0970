//! The EVA-Gen paper's SMAC stressors (Table 2): occlusion σ, observation noise D and decoys C.
//!
//! - **Occlusion σ**: each enemy and ally row of an agent's observation that would be visible
//!   is dropped (left all zero, so its visible/attackable flag is cleared too) independently
//!   with probability σ. The authors' SMAC code zeroes whole enemy rows (`obs_dropout_p`) and
//!   ally rows (`comm_dropout_p`) the same way (authors_code.md §2A). Action masks are the game's
//!   truth and are not occluded.
//! - **Noise D**: N(0, D²) is added to every continuous feature the agent sees (distances,
//!   relative positions, health and shield fractions), clipped back to the feature's range.
//!   Binary flags are left alone. The global state (the critics' input) stays clean.
//! - **Decoys C**: C extra units on the enemy side ([`super::Team::Decoy`]), of the enemies' type,
//!   standing at random pathable points. They never fight, never count for victory and appear
//!   in observations exactly like enemies; their slots are shuffled among the real enemies'
//!   at every reset. Damage dealt to them pays a small dense reward whose total over all decoys
//!   is a fixed share (< 1) of the win reward; decoys do not regenerate shields, so the total
//!   is a hard bound.
//!
//! Perception noise draws from its own random stream, so occlusion and noise never change the
//! simulated battle.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::geom::Vec2;
use super::maps::{MAP_SIZE, Terrain};
use super::units::Unit;
use crate::seeding::EnvRng;

/// The per-observation stressors: occlusion and noise.
#[derive(Debug, Clone)]
pub struct Perception {
    /// Probability σ that a visible row is dropped.
    occlusion: f32,
    /// N(0, D²), or `None` when D = 0.
    noise: Option<Normal<f32>>,
}

impl Perception {
    /// Rows dropped with probability `occlusion`; features perturbed with std `noise` (0 = off).
    ///
    /// # Panics
    /// If `noise` is negative or not finite (the config is validated before this).
    pub fn new(occlusion: f32, noise: f32) -> Self {
        Perception {
            occlusion,
            noise: (noise > 0.0).then(|| Normal::new(0.0, noise).expect("noise std is finite")),
        }
    }

    /// Whether the next visible row is dropped.
    pub fn occluded(&self, rng: &mut EnvRng) -> bool {
        self.occlusion > 0.0 && rng.random::<f32>() < self.occlusion
    }

    /// `x` plus noise, clipped to `[lo, hi]`.
    pub fn perturb(&self, rng: &mut EnvRng, x: f32, lo: f32, hi: f32) -> f32 {
        match &self.noise {
            Some(n) => (x + n.sample(rng)).clamp(lo, hi),
            None => x,
        }
    }
}

/// A uniformly random point where a unit of `radius` stands fully on pathable ground without
/// touching any of the units `placed`.
pub(super) fn decoy_position(terrain: Terrain, radius: f32, placed: &[Unit], rng: &mut EnvRng) -> Vec2 {
    let fits = |p: Vec2| {
        [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (0.0, 0.0)]
            .iter()
            .all(|&(dx, dy)| terrain.pathable(p + Vec2::new(dx, dy) * radius))
            && placed.iter().all(|u| p.dist(u.pos) > radius + u.stats().radius)
    };
    // At least half of every map is pathable and the units cover under a tenth of it, so 64
    // tries fail with probability < 2⁻³².
    (0..64)
        .map(|_| Vec2::new(rng.random::<f32>(), rng.random::<f32>()) * MAP_SIZE)
        .find(|&p| fits(p))
        .unwrap_or(Vec2::new(MAP_SIZE / 2.0, MAP_SIZE / 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::combat::{Team, UnitKind};
    use crate::seeding::env_rng;

    #[test]
    fn decoys_stand_on_pathable_ground_all_over_the_map() {
        let mut rng = env_rng(9, 0);
        for terrain in [Terrain::Band, Terrain::Octagon] {
            let (mut lo, mut hi) = (Vec2::new(32.0, 32.0), Vec2::default());
            for _ in 0..2000 {
                let placed = [Unit::new(UnitKind::Zealot, Team::Enemy, Vec2::new(16.0, 16.0))];
                let p = decoy_position(terrain, 0.5, &placed, &mut rng);
                assert!(terrain.pathable(p + Vec2::new(0.5, 0.0)) && terrain.pathable(p));
                assert!(p.dist(placed[0].pos) > 1.0, "{p:?} touches the placed unit");
                lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
            assert!(hi.x - lo.x > 20.0 && hi.y - lo.y > 14.0, "{terrain:?} {lo:?} {hi:?}");
        }
    }

    #[test]
    fn clean_perception_changes_nothing() {
        let p = Perception::new(0.0, 0.0);
        let mut rng = env_rng(1, 0);
        assert!(!(0..100).any(|_| p.occluded(&mut rng)));
        assert_eq!(p.perturb(&mut rng, 0.3, 0.0, 1.0), 0.3);
        let noisy = Perception::new(0.0, 10.0);
        let x = noisy.perturb(&mut rng, 0.3, -1.0, 1.0);
        assert!((-1.0..=1.0).contains(&x) && x != 0.3);
    }
}

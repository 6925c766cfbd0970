//! The EVA-Gen paper's SMAC stressors (Table 2), layered on SMAClite: occlusion σ,
//! observation noise D and decoys C. With all of them off an env is SMAClite.
//!
//! - **Occlusion σ**: each enemy and agent row of an agent's observation that it sees is
//!   dropped (left all zero, so its visible/attackable flag is cleared too) independently with
//!   probability σ. The authors' SMAC code zeroes whole enemy rows (`obs_dropout_p`) and ally
//!   rows (`comm_dropout_p`) the same way (authors_code.md §2A). Action masks are the game's
//!   truth and are not occluded.
//! - **Noise D**: N(0, D²) is added to every continuous feature an agent sees (distances,
//!   relative positions, health and shield fractions), clipped back to the feature's range.
//!   Flags and unit-type one-hots are left alone. The global state stays clean.
//! - **Decoys C**: C extra units on the enemy side (`World`'s decoys), of the enemies' types in
//!   turn, standing at random pathable points. They never fight, never count for victory and
//!   appear in observations exactly like enemies; their slots are shuffled among the real
//!   enemies' at every reset. Damage dealt to them pays a small dense reward whose total over
//!   all decoys is a fixed share (< 1) of the win reward; decoys do not regenerate, so the
//!   total is a hard bound.
//!
//! Perception draws from its own random stream, so occlusion and noise never change the battle.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::encode::Layout;
use super::map::MapInfo;
use super::world::Unit;
use crate::seeding::EnvRng;

/// The per-observation stressors: occlusion and noise.
#[derive(Debug, Clone)]
pub struct Perception {
    /// Probability σ that a seen row is dropped.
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

    /// Whether it changes anything.
    pub fn is_off(&self) -> bool {
        self.occlusion == 0.0 && self.noise.is_none()
    }

    /// Applies occlusion and noise to the observations `obs` (`[N × obs_dim]`) of which `seen`
    /// (`[N × n_rows]`) marks the rows each agent sees; `alive[i]` says whether agent i lives.
    pub fn apply(
        &self,
        layout: &Layout,
        obs: &mut [f32],
        seen: &[bool],
        alive: impl Fn(usize) -> bool,
        rng: &mut EnvRng,
    ) {
        if self.is_off() {
            return;
        }
        let rows = layout.n_rows();
        for (i, (o, seen)) in obs.chunks_exact_mut(layout.obs_dim).zip(seen.chunks_exact(rows)).enumerate() {
            if !alive(i) {
                continue;
            }
            for (k, _) in seen.iter().enumerate().filter(|(_, s)| **s) {
                let row = &mut o[layout.row(k)];
                if self.occlusion > 0.0 && rng.random::<f32>() < self.occlusion {
                    row.fill(0.0);
                    continue;
                }
                let shields = if k < layout.n_enemy_slots { layout.enemy_shield } else { layout.ally_shield };
                self.perturb_row(row, shields, rng);
            }
            let own = layout.own().start;
            o[own] = self.perturb(rng, o[own], 0.0, 1.0);
            if layout.ally_shield {
                o[own + 1] = self.perturb(rng, o[own + 1], 0.0, 1.0);
            }
        }
    }

    /// Noise on a seen row's continuous features: distance, dx, dy, hp and shield.
    fn perturb_row(&self, row: &mut [f32], shields: bool, rng: &mut EnvRng) {
        row[1] = self.perturb(rng, row[1], 0.0, 1.0);
        row[2] = self.perturb(rng, row[2], -1.0, 1.0);
        row[3] = self.perturb(rng, row[3], -1.0, 1.0);
        row[4] = self.perturb(rng, row[4], 0.0, 1.0);
        if shields {
            row[5] = self.perturb(rng, row[5], 0.0, 1.0);
        }
    }

    /// `x` plus noise, clipped to `[lo, hi]`.
    fn perturb(&self, rng: &mut EnvRng, x: f32, lo: f32, hi: f32) -> f32 {
        match &self.noise {
            Some(n) => (x + n.sample(rng)).clamp(lo, hi),
            None => x,
        }
    }
}

/// A uniformly random point where a unit of `radius` stands fully on `map`'s pathable ground
/// without touching any of the units `placed`.
pub fn decoy_position(map: &MapInfo, radius: f64, placed: &[Unit], rng: &mut EnvRng) -> [f32; 2] {
    let fits = |x: f64, y: f64| {
        [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (0.0, 0.0)]
            .iter()
            .all(|&(dx, dy)| map.terrain.pathable(x + dx * radius, y + dy * radius))
            && placed.iter().all(|u| {
                let (ux, uy) = (f64::from(u.pos[0]), f64::from(u.pos[1]));
                (x - ux).hypot(y - uy) > radius + map.types[usize::from(u.kind)].radius
            })
    };
    // Every shipped map is at least a third pathable and its units cover a small part of it,
    // so 256 tries all fail with negligible probability; the centre is the fallback.
    let (w, h) = (map.width as f64, map.height as f64);
    (0..256)
        .map(|_| (rng.random::<f64>() * w, rng.random::<f64>() * h))
        .find(|&(x, y)| fits(x, y))
        .map_or([(w / 2.0) as f32, (h / 2.0) as f32], |(x, y)| [x as f32, y as f32])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::env_rng;

    #[test]
    fn decoys_stand_on_pathable_ground_all_over_the_map() {
        let mut rng = env_rng(9, 0);
        for name in ["3m", "2m_vs_1z", "corridor"] {
            let map = MapInfo::built_in(name).unwrap();
            let (mut lo, mut hi) = ([32.0f32; 2], [0.0f32; 2]);
            for _ in 0..2000 {
                let p = decoy_position(&map, 0.5, &[], &mut rng);
                assert!(map.terrain.pathable(f64::from(p[0]) + 0.5, f64::from(p[1])), "{name} {p:?}");
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            assert!(hi[0] - lo[0] > 14.0 && hi[1] - lo[1] > 14.0, "{name} {lo:?} {hi:?}");
        }
    }
}

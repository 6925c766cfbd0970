//! Separation: overlapping units pushed apart after a tick's moves.
//!
//! With [`super::Collisions::Push`] this is the whole collision model, SMAX's rule
//! (`smax_env.py::_push_units_away`): one pass, half the overlap each, all pushes computed from
//! the same positions and summed, so the result does not depend on the order of the pairs.
//! After ORCA it removes what ORCA's least-violation fallback leaves in a jam: first the unit that
//! moves this tick takes all of an overlap with one that stands (a firing unit holds its ground),
//! then, if the movers cannot clear the jam, every unit gives way; both move each pair at once
//! (Gauss–Seidel), which settles a jam in fewer passes. Pairs are found by sweep and prune:
//! units are kept sorted by x and only pairs closer in x than the largest contact distance are
//! tested.

use super::geom::{Vec2, sort_nearly_sorted};
use super::maps::Terrain;
use super::orca::Body;
use super::units::Unit;

/// Overlap (map units) that separation after ORCA leaves alone: rounding leaves pairs just
/// pushed apart a hair inside contact.
const OVERLAP_SLACK: f32 = 1e-4;
/// Most passes after ORCA's moves in one tick in which standing units hold.
const HOLDING_PASSES: usize = 4;
/// Most further passes, in which every unit gives way, for a jam the first ones leave.
const JAM_PASSES: usize = 64;

/// How one pass parts overlapping units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Rule {
    /// Every unit takes half, pushes summed from the same positions.
    Push,
    /// After ORCA: a unit that stands holds; pairs are moved at once.
    Hold,
    /// After ORCA, in a jam: every unit gives way; pairs are moved at once.
    Jam,
}

/// The separation's buffers (allocated once, for the unit count).
#[derive(Debug, Clone)]
pub(super) struct Separation {
    /// Unit indices sorted by x.
    by_x: Vec<u8>,
    /// Per-unit push of a [`Rule::Push`] pass.
    push: Vec<Vec2>,
    /// Largest centre distance at which two units touch.
    max_contact: f32,
}

impl Separation {
    /// Buffers for `n` units, no two of which touch beyond `max_contact`.
    pub(super) fn new(n: usize, max_contact: f32) -> Self {
        Separation { by_x: (0..n as u8).collect(), push: vec![Vec2::default(); n], max_contact }
    }

    /// Forgets the last tick's order (an episode then depends on its seed only).
    pub(super) fn reset(&mut self) {
        for (k, i) in self.by_x.iter_mut().enumerate() {
            *i = k as u8;
        }
    }

    /// The passes after ORCA's moves: movers make room; if a jam leaves them none, standing
    /// units give way too. `bodies[i].pref` tells whether unit i moves this tick.
    pub(super) fn after_orca(&mut self, units: &mut [Unit], bodies: &[Body], terrain: Terrain) {
        let _ = (0..HOLDING_PASSES).all(|_| self.pass(units, bodies, terrain, Rule::Hold))
            && (0..JAM_PASSES).all(|_| self.pass(units, bodies, terrain, Rule::Jam));
    }

    /// One pass over every overlapping pair of live units by `rule`; returns whether it moved
    /// anything. Moves slide along unpathable cells.
    pub(super) fn pass(&mut self, units: &mut [Unit], bodies: &[Body], terrain: Terrain, rule: Rule) -> bool {
        let (by_x, push) = (&mut self.by_x, &mut self.push);
        let held = |i: usize| rule == Rule::Hold && bodies[i].pref == Vec2::default();
        // After ORCA, rounding leaves pairs just pushed apart a hair inside contact: ignore that.
        let slack = if rule == Rule::Push { 0.0 } else { OVERLAP_SLACK };
        sort_nearly_sorted(by_x, |i| units[usize::from(i)].pos.x);
        push.fill(Vec2::default());
        let mut pushed = false;
        for (a, &i) in by_x.iter().enumerate() {
            let i = usize::from(i);
            if !units[i].alive() {
                continue;
            }
            for &j in &by_x[a + 1..] {
                let j = usize::from(j);
                if units[j].pos.x - units[i].pos.x >= self.max_contact {
                    break;
                }
                let (lo, hi) = (i.min(j), i.max(j));
                let d = units[hi].pos - units[lo].pos;
                let contact = units[lo].stats().radius + units[hi].stats().radius;
                let tolerated = contact - slack;
                if !units[j].alive() || d.len_sq() >= tolerated * tolerated {
                    continue;
                }
                let (share_lo, share_hi) = match (held(lo), held(hi)) {
                    (false, false) => (0.5, 0.5),
                    (true, false) => (0.0, 1.0),
                    (false, true) => (1.0, 0.0),
                    (true, true) => continue,
                };
                let l = d.len();
                // Coincident units separate along x, the lower index to the west.
                let normal = if l > 1e-6 { d * (1.0 / l) } else { Vec2::new(1.0, 0.0) };
                let (to_lo, to_hi) =
                    (normal * (-(contact - l) * share_lo), normal * ((contact - l) * share_hi));
                if rule == Rule::Push {
                    push[lo] = push[lo] + to_lo;
                    push[hi] = push[hi] + to_hi;
                } else {
                    units[lo].pos = terrain.slide(units[lo].pos, units[lo].pos + to_lo);
                    units[hi].pos = terrain.slide(units[hi].pos, units[hi].pos + to_hi);
                    pushed = true;
                }
            }
        }
        for (u, &p) in units.iter_mut().zip(push.iter()) {
            if p != Vec2::default() {
                u.pos = terrain.slide(u.pos, u.pos + p);
                pushed = true;
            }
        }
        pushed
    }
}

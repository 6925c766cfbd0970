//! SMAClite's neighbour queries (`rvo2/neighbour_finder.py`, `research/smaclite.md` §9) and
//! its circle test (`util › point_inside_circle`, §7.4).
//!
//! SMAClite keeps one scikit-learn KD-tree per plane for the agents, the enemies and all units,
//! built from the positions at the start of each tick. A query returns, plane by plane in
//! [`Plane::QUERY_ORDER`], the members within the radius (`dx² + dy² ≤ r²` in float64) in
//! ascending id: the order of a KD-tree of one leaf, which scikit-learn's trees are up to 80
//! points per plane (leaf size 40). Above that SMAClite returns the tree's traversal order,
//! which this does not reproduce; no shipped map comes near (2c_vs_64zg has 66 units).

use super::map::Faction;
use super::num::pow2;
use super::unit_type::Plane;
use super::world::World;

/// Which units a query searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finder {
    /// The live agents.
    Agents,
    /// The live enemies (decoys included).
    Enemies,
    /// Every live unit.
    All,
}

/// Which planes a querying unit searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planes {
    /// Every plane.
    All,
    /// Its own plane only (ORCA).
    Own,
    /// The planes it can attack, and the colossus plane (target picking).
    Targets,
}

/// SMAClite's KD-trees: per finder and plane, the live members in id order, and where the
/// units stood when the trees were last built.
///
/// The trees are rebuilt at reset and at the end of every tick. Until units move in a tick's
/// game steps, their positions are the trees'; so the membership lists change only when units
/// leave the game, and the positions at the tick's start are kept only on maps whose units
/// query after moving (splash and beams).
#[derive(Debug, Clone, Default)]
pub struct Trees {
    /// `members[finder][plane]`: unit indices.
    members: [[Vec<u16>; 3]; 3],
    /// Positions at the tick's start (when tracked).
    start: Vec<[f32; 2]>,
    /// Whether `start` is kept (a map with splash or beam units).
    track_start: bool,
    /// Whether units may have moved since the tick's start (queries then read `start`).
    moved: bool,
}

impl Trees {
    /// Room for `n` units everywhere; `track_start`: keep the positions of each tick's start.
    pub fn new(n: usize, track_start: bool) -> Self {
        Trees {
            members: std::array::from_fn(|_| std::array::from_fn(|_| Vec::with_capacity(n))),
            start: Vec::with_capacity(n),
            track_start,
            moved: false,
        }
    }

    /// Rebuilds the membership lists from `w`'s live units.
    pub fn rebuild(&mut self, w: &World) {
        for list in self.members.iter_mut().flatten() {
            list.clear();
        }
        let [agents, enemies, all] = &mut self.members;
        for (j, u) in w.units.iter().enumerate() {
            if u.alive {
                let plane = w.map.types[usize::from(u.kind)].plane as usize;
                let side = if u.faction == Faction::Ally { &mut *agents } else { &mut *enemies };
                side[plane].push(j as u16);
                all[plane].push(j as u16);
            }
        }
    }

    /// Keeps the positions of the tick's start (if tracked).
    pub fn start_tick(&mut self, w: &World) {
        self.moved = false;
        if self.track_start {
            self.start.clear();
            self.start.extend(w.units.iter().map(|u| u.pos));
        }
    }

    /// Marks the start of the game steps: queries then read the tick's start positions (kept
    /// on maps whose units query after moving).
    pub fn start_moves(&mut self) {
        self.moved = self.track_start;
    }

    /// Marks the end of the game steps: queries read the current positions again.
    pub fn end_moves(&mut self) {
        self.moved = false;
    }
}

/// Writes to `out` (cleared first) the (unit, distance) pairs of `finder` within `radius` of
/// `at`, for a query by unit `querier` searching `planes`, in SMAClite's order, against the
/// trees' positions: the current ones until the tick's game steps move units, then those of the
/// tick's start.
pub fn query(
    w: &World,
    finder: Finder,
    querier: usize,
    at: [f32; 2],
    radius: f64,
    planes: Planes,
    out: &mut Vec<(u16, f64)>,
) {
    out.clear();
    let moved = w.trees.moved.then_some(&w.trees.start);
    let q = w.ty(querier);
    let r2 = radius * radius;
    let (qx, qy) = (f64::from(at[0]), f64::from(at[1]));
    for plane in Plane::QUERY_ORDER {
        let searched = match planes {
            Planes::All => true,
            Planes::Own => q.plane == plane,
            Planes::Targets => q.can_target(plane) || plane == Plane::Colossus,
        };
        if !searched {
            continue;
        }
        for &j in &w.trees.members[finder as usize][plane as usize] {
            let p = match moved {
                Some(start) => start[usize::from(j)],
                None => w.units[usize::from(j)].pos,
            };
            let (dx, dy) = (qx - f64::from(p[0]), qy - f64::from(p[1]));
            let d2 = dx * dx + dy * dy;
            if d2 <= r2 {
                out.push((j, d2.sqrt()));
            }
        }
    }
}

/// SMAClite's `point_inside_circle(p, c, r)` for two float32 positions: the float32 offsets
/// are compared with `r` rounded to float32 (numpy's array-to-scalar comparison), then their
/// float32 sum, then their float32 squared length with `r²`.
pub fn point_inside_circle(p: [f32; 2], c: [f32; 2], r: f64) -> bool {
    let (ax, ay) = ((p[0] - c[0]).abs(), (p[1] - c[1]).abs());
    let rf = r as f32;
    if ax > rf || ay > rf {
        return false;
    }
    if f64::from(ax + ay) <= r {
        return true;
    }
    f64::from(ax * ax + ay * ay) <= pow2(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_test_is_smaclites_float32_one() {
        assert!(point_inside_circle([0.0, 0.0], [3.0, 4.0], 5.0));
        assert!(!point_inside_circle([0.0, 0.0], [3.0, 4.0], 4.999));
        assert!(point_inside_circle([1.0, 1.0], [1.5, 1.0], 0.5));
        // f32(0.1) lies above 0.1: the float32 sum and square are tested against 0.1 itself.
        assert!(!point_inside_circle([0.1, 0.0], [0.0, 0.0], 0.1));
        assert!(point_inside_circle([0.1, 0.0], [0.0, 0.0], 0.1f32 as f64));
    }
}

//! ORCA, optimal reciprocal collision avoidance (van den Berg, Guy, Lin & Manocha, "Reciprocal
//! n-Body Collision Avoidance", ISRR 2011), with the parameters SMAClite steers its units by
//! (`smaclite/env/rvo2/rvo2.py`, its port of the RVO2 library; docs/specs.md §2.9):
//!
//! - a unit that wants to move (a non-zero preferred velocity) takes the velocity closest to the
//!   preferred one, within its top speed, that avoids every neighbour for the time horizon
//!   [`TIME_HORIZON`] (1 s); a unit that wants to stand (firing, stopped) keeps a zero velocity,
//!   and the others go around it;
//! - each neighbour gives a half-plane of allowed velocities (an ORCA line); a moving neighbour is
//!   trusted to take half of the avoidance, a standing one none (SMAClite's `multiplier`);
//! - units already in contact are steered apart within one tick;
//! - when the half-planes leave no velocity within the top speed, the velocity that violates
//!   them least is taken (RVO2's third linear program).
//!
//! One departure, on purpose: SMAClite looks for neighbours within r_self + r_max of a unit's
//! centre, so a unit reacts only once it touches another and may overlap it for a tick (by up to
//! a tick's travel, 0.2 map units for marines) before the contact case steers it out. Here the
//! neighbourhood reaches [`LOOKAHEAD_TICKS`] ticks of both units' top speeds further, which keeps
//! units from overlapping, and lets a unit start around a standing one before it bumps into it
//! (a unit walking straight at a standing one would otherwise stop at contact). The price is
//! that a unit closing on another slows down over its last few tenths of a map unit: a zealot
//! walking up to a standing marine takes 2 ticks longer than at full speed. Cliff edges are left
//! to the world's sliding moves (SMAClite adds ORCA lines for them).

use super::geom::{Vec2, sort_nearly_sorted};

/// Time horizon τ of the velocity obstacles, in seconds (SMAClite `TAU = 1`).
pub const TIME_HORIZON: f32 = 1.0;
/// Ticks of travel at both units' top speeds within which a neighbour is taken into account
/// (one is enough to see every collision of the next tick).
pub const LOOKAHEAD_TICKS: f32 = 1.0;
/// Below this, two line directions count as parallel (RVO2 `RVO_EPSILON`).
const EPSILON: f32 = 1e-5;

/// A unit as the solver sees it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Body {
    /// Centre.
    pub pos: Vec2,
    /// Velocity during the last tick.
    pub vel: Vec2,
    /// Velocity it wants this tick (zero: it stands).
    pub pref: Vec2,
    /// Collision radius.
    pub radius: f32,
    /// Top speed.
    pub max_speed: f32,
    /// Whether it takes up room (it is alive).
    pub solid: bool,
}

impl Body {
    /// Whether it wants to move this tick.
    pub(super) fn moving(&self) -> bool {
        self.solid && self.pref != Vec2::default()
    }
}

/// A half-plane of velocities: those on the left of the line through `point` along `dir` (a
/// unit vector).
#[derive(Debug, Clone, Copy, Default)]
struct Line {
    point: Vec2,
    dir: Vec2,
}

impl Line {
    /// How far `v` lies on the forbidden (right) side of the line; ≤ 0 when allowed.
    fn violation(&self, v: Vec2) -> f32 {
        self.dir.cross(self.point - v)
    }
}

/// The ORCA line of `me` with respect to `other` for a tick of `dt` seconds; `away` is the
/// direction `me` leaves in when the two coincide.
fn constraint(me: &Body, other: &Body, dt: f32, away: Vec2) -> Line {
    let inv_tau = 1.0 / TIME_HORIZON;
    let rel_pos = other.pos - me.pos;
    // A neighbour that stands this tick will have no velocity, whatever it had (SMAClite takes
    // its last velocity, so a unit walks into one that has just stopped to fire).
    let other_vel = if other.moving() { other.vel } else { Vec2::default() };
    let rel_vel = me.vel - other_vel;
    let dist_sq = rel_pos.len_sq();
    let r = me.radius + other.radius;
    let r_sq = r * r;
    let (dir, u) = if dist_sq > r_sq {
        // `w`: from the centre of the velocity obstacle's cut-off circle to the relative velocity.
        let w = rel_vel - rel_pos * inv_tau;
        let w_len_sq = w.len_sq();
        let dot = w.dot(rel_pos);
        if dot < 0.0 && dot * dot > r_sq * w_len_sq {
            // Nearest to the cut-off circle.
            let w_len = w_len_sq.sqrt();
            let unit_w = w * (1.0 / w_len);
            (Vec2::new(unit_w.y, -unit_w.x), unit_w * (r * inv_tau - w_len))
        } else {
            // Nearest to one of the cone's legs.
            let leg = (dist_sq - r_sq).sqrt();
            let dir = if rel_pos.cross(w) > 0.0 {
                Vec2::new(rel_pos.x * leg - rel_pos.y * r, rel_pos.x * r + rel_pos.y * leg)
            } else {
                -Vec2::new(rel_pos.x * leg + rel_pos.y * r, -rel_pos.x * r + rel_pos.y * leg)
            } * (1.0 / dist_sq);
            (dir, dir * rel_vel.dot(dir) - rel_vel)
        }
    } else {
        // In contact: the cut-off circle of one tick, so that they part within it.
        let inv_dt = 1.0 / dt;
        let w = rel_vel - rel_pos * inv_dt;
        let w_len = w.len();
        let unit_w = if w_len > EPSILON { w * (1.0 / w_len) } else { away };
        (Vec2::new(unit_w.y, -unit_w.x), unit_w * (r * inv_dt - w_len))
    };
    let share = if other.moving() { 0.5 } else { 1.0 };
    Line { point: me.vel + u * share, dir }
}

/// RVO2's `linearProgram1`: the best velocity on line `no` within speed `max` that satisfies
/// lines `..no`, or `None` if there is none. With `along` the goal is the direction `pref`
/// (a unit vector), else the point `pref`.
fn on_line(lines: &[Line], no: usize, max: f32, pref: Vec2, along: bool) -> Option<Vec2> {
    let line = lines[no];
    let dot = line.point.dot(line.dir);
    let discriminant = dot * dot + max * max - line.point.len_sq();
    if discriminant < 0.0 {
        // The speed circle misses the line.
        return None;
    }
    let root = discriminant.sqrt();
    let (mut left, mut right) = (-dot - root, -dot + root);
    for other in &lines[..no] {
        let denominator = line.dir.cross(other.dir);
        let numerator = other.dir.cross(line.point - other.point);
        if denominator.abs() <= EPSILON {
            // Parallel: either all of this line is allowed by `other`, or none of it.
            if numerator < 0.0 {
                return None;
            }
            continue;
        }
        let t = numerator / denominator;
        if denominator >= 0.0 {
            right = right.min(t);
        } else {
            left = left.max(t);
        }
        if left > right {
            return None;
        }
    }
    let t = if along {
        if pref.dot(line.dir) > 0.0 { right } else { left }
    } else {
        line.dir.dot(pref - line.point).clamp(left, right)
    };
    Some(line.point + line.dir * t)
}

/// RVO2's `linearProgram2`: the velocity within speed `max` nearest to `pref` (or, with
/// `along`, furthest in the unit direction `pref`) that satisfies every line, built up line by
/// line in `result`. Returns how many lines it satisfied before one proved infeasible.
fn solve(lines: &[Line], max: f32, pref: Vec2, along: bool, result: &mut Vec2) -> usize {
    *result = if along {
        pref * max
    } else if pref.len_sq() > max * max {
        pref.unit() * max
    } else {
        pref
    };
    for i in 0..lines.len() {
        if lines[i].violation(*result) > 0.0 {
            match on_line(lines, i, max, pref, along) {
                Some(v) => *result = v,
                None => return i,
            }
        }
    }
    lines.len()
}

/// RVO2's `linearProgram3`: when lines `failed..` cannot all be met, the velocity that
/// minimises the largest violation, starting from `result`.
fn least_violation(lines: &[Line], failed: usize, max: f32, projected: &mut Vec<Line>, result: &mut Vec2) {
    let mut distance = 0.0;
    for i in failed..lines.len() {
        let line = lines[i];
        if line.violation(*result) <= distance {
            continue;
        }
        projected.clear();
        for other in &lines[..i] {
            let determinant = line.dir.cross(other.dir);
            let point = if determinant.abs() <= EPSILON {
                if line.dir.dot(other.dir) > 0.0 {
                    // Same direction: `other` does not bound the violation of `line`.
                    continue;
                }
                (line.point + other.point) * 0.5
            } else {
                line.point + line.dir * (other.dir.cross(line.point - other.point) / determinant)
            };
            projected.push(Line { point, dir: (other.dir - line.dir).unit() });
        }
        let before = *result;
        if solve(projected, max, Vec2::new(-line.dir.y, line.dir.x), true, result) < projected.len() {
            // Only float error can get here; keep the previous velocity.
            *result = before;
        }
        distance = line.violation(*result);
    }
}

/// The solver's buffers, kept between ticks and episodes (allocated once, for the unit count).
#[derive(Debug, Clone)]
pub(super) struct Orca {
    /// The ORCA lines of the unit being solved.
    lines: Vec<Line>,
    /// Scratch lines of [`least_violation`].
    projected: Vec<Line>,
    /// Body indices sorted by x, to find neighbours.
    by_x: Vec<u8>,
}

impl Orca {
    /// Buffers for `n` bodies.
    pub(super) fn new(n: usize) -> Self {
        Orca { lines: Vec::with_capacity(n), projected: Vec::with_capacity(n), by_x: (0..n as u8).collect() }
    }

    /// Forgets the last tick's order (an episode then depends on its seed only).
    pub(super) fn reset(&mut self) {
        for (k, i) in self.by_x.iter_mut().enumerate() {
            *i = k as u8;
        }
    }

    /// Writes into `out` every body's velocity for the next tick of `dt` seconds: zero for a body
    /// that stands or is not solid, the ORCA velocity for one that moves. `max_radius` and
    /// `max_speed` bound every body's radius and top speed.
    pub(super) fn velocities(
        &mut self,
        bodies: &[Body],
        dt: f32,
        max_radius: f32,
        max_speed: f32,
        out: &mut [Vec2],
    ) {
        let n = bodies.len();
        assert_eq!(self.by_x.len(), n, "ORCA buffers are for {} bodies", self.by_x.len());
        sort_nearly_sorted(&mut self.by_x, |i| bodies[usize::from(i)].pos.x);
        for k in 0..n {
            let i = usize::from(self.by_x[k]);
            let me = &bodies[i];
            if !me.moving() {
                out[i] = Vec2::default();
                continue;
            }
            let reach = me.radius + max_radius + LOOKAHEAD_TICKS * dt * (me.max_speed + max_speed);
            self.lines.clear();
            for m in (0..k).rev() {
                if !self.add_neighbour(bodies, i, usize::from(self.by_x[m]), reach, dt) {
                    break;
                }
            }
            for m in k + 1..n {
                if !self.add_neighbour(bodies, i, usize::from(self.by_x[m]), reach, dt) {
                    break;
                }
            }
            let mut v = Vec2::default();
            let met = solve(&self.lines, me.max_speed, me.pref, false, &mut v);
            if met < self.lines.len() {
                least_violation(&self.lines, met, me.max_speed, &mut self.projected, &mut v);
            }
            out[i] = v;
        }
    }

    /// Adds the ORCA line of body `j` for body `i` if `j` is solid and within `reach`; returns
    /// false once `j` is further than `reach` along x (so are all after it in that direction).
    fn add_neighbour(&mut self, bodies: &[Body], i: usize, j: usize, reach: f32, dt: f32) -> bool {
        let (me, other) = (&bodies[i], &bodies[j]);
        if (other.pos.x - me.pos.x).abs() > reach {
            return false;
        }
        if other.solid && (other.pos - me.pos).len_sq() <= reach * reach {
            let away = Vec2::new(if i < j { -1.0 } else { 1.0 }, 0.0);
            self.lines.push(constraint(me, other, dt, away));
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 1.0 / 16.0;

    fn marine(x: f32, y: f32) -> Body {
        Body { pos: Vec2::new(x, y), radius: 0.375, max_speed: 3.15, solid: true, ..Body::default() }
    }

    /// Runs `ticks` ticks where each body heads for its goal at top speed (standing once
    /// there); returns the smallest gap between two bodies' edges seen after any tick.
    fn simulate(bodies: &mut [Body], goals: &[Option<Vec2>], ticks: usize) -> f32 {
        let mut orca = Orca::new(bodies.len());
        let mut v = vec![Vec2::default(); bodies.len()];
        let mut min_gap = f32::INFINITY;
        for _ in 0..ticks {
            for (b, g) in bodies.iter_mut().zip(goals) {
                b.pref = match g {
                    Some(g) if g.dist(b.pos) > b.max_speed * DT => (*g - b.pos).unit() * b.max_speed,
                    Some(g) => (*g - b.pos) * (1.0 / DT),
                    None => Vec2::default(),
                };
            }
            orca.velocities(bodies, DT, 0.375, 3.15, &mut v);
            for (b, &v) in bodies.iter_mut().zip(&v) {
                assert!(v.len() <= b.max_speed * 1.0001, "{v:?} is faster than {}", b.max_speed);
                b.pos = b.pos + v * DT;
                b.vel = v;
            }
            for i in 0..bodies.len() {
                for j in 0..i {
                    let gap = bodies[i].pos.dist(bodies[j].pos) - bodies[i].radius - bodies[j].radius;
                    min_gap = min_gap.min(gap);
                }
            }
        }
        min_gap
    }

    #[test]
    fn a_lone_unit_keeps_its_preferred_velocity_capped_at_its_speed() {
        let mut orca = Orca::new(1);
        let mut b = marine(10.0, 10.0);
        let mut out = [Vec2::default()];
        b.pref = Vec2::new(1.0, 2.0);
        orca.velocities(&[b], DT, 0.375, 3.15, &mut out);
        assert_eq!(out[0], b.pref);
        b.pref = Vec2::new(30.0, 40.0);
        orca.velocities(&[b], DT, 0.375, 3.15, &mut out);
        assert!((out[0] - Vec2::new(1.89, 2.52)).len() < 1e-5, "{:?}", out[0]);
    }

    #[test]
    fn head_on_units_pass_each_other_without_overlap() {
        let mut bodies = [marine(10.0, 16.0), marine(16.0, 16.0)];
        let goals = [Some(Vec2::new(16.0, 16.0)), Some(Vec2::new(10.0, 16.0))];
        let gap = simulate(&mut bodies, &goals, 64);
        assert!(gap >= -1e-4, "they overlapped by {}", -gap);
        // Both got past each other and reached their goals (a 6-unit walk takes 31 ticks alone).
        for (b, g) in bodies.iter().zip(goals) {
            assert!(b.pos.dist(g.unwrap()) < 0.05, "{:?}", b.pos);
        }
    }

    #[test]
    fn a_unit_walks_around_a_standing_one_to_its_goal() {
        let mut bodies = [marine(12.0, 16.0), marine(14.0, 16.0)];
        let goals = [Some(Vec2::new(16.0, 16.0)), None];
        let gap = simulate(&mut bodies, &goals, 48);
        assert!(gap >= -1e-4, "they overlapped by {}", -gap);
        assert!(bodies[0].pos.dist(Vec2::new(16.0, 16.0)) < 0.05, "{:?}", bodies[0].pos);
        // The standing unit was never pushed.
        assert_eq!(bodies[1].pos, Vec2::new(14.0, 16.0));
    }

    #[test]
    fn a_crowd_crossing_through_itself_never_overlaps() {
        // Two columns of four swap sides through each other.
        let mut bodies: Vec<Body> =
            (0..8).map(|k| marine(if k < 4 { 10.0 } else { 16.0 }, 14.5 + (k % 4) as f32)).collect();
        let goals: Vec<_> = bodies.iter().map(|b| Some(Vec2::new(26.0 - b.pos.x, b.pos.y))).collect();
        let gap = simulate(&mut bodies, &goals, 200);
        assert!(gap >= -1e-3, "they overlapped by {}", -gap);
        for (b, g) in bodies.iter().zip(&goals) {
            assert!(b.pos.dist(g.unwrap()) < 0.5, "{:?} vs {g:?}", b.pos);
        }
    }

    #[test]
    fn in_a_jam_the_least_violating_velocities_keep_overlaps_small() {
        // A 3 × 3 block walks at a standing unit and a point just past it: they jam, the
        // half-planes leave no room, and the fallback lets units press into each other a
        // little (the world then separates them).
        let mut bodies: Vec<Body> = vec![marine(14.0, 16.0)];
        bodies.extend((0..9).map(|k| marine(10.0 + 0.8 * (k % 3) as f32, 15.2 + 0.8 * (k / 3) as f32)));
        let goals: Vec<_> = (0..10).map(|k| (k > 0).then_some(Vec2::new(14.5, 16.0))).collect();
        let gap = simulate(&mut bodies, &goals, 200);
        assert!((-0.1..-1e-3).contains(&gap), "they overlapped by {}", -gap);
    }

    #[test]
    fn units_in_contact_part_within_a_tick_and_dead_ones_are_ignored() {
        let mut orca = Orca::new(3);
        let mut bodies = [marine(10.0, 16.0), marine(10.5, 16.0), marine(10.2, 16.0)];
        bodies[2].solid = false;
        bodies[0].pref = Vec2::new(0.0, 1.0);
        let mut out = [Vec2::default(); 3];
        orca.velocities(&bodies, DT, 0.375, 3.15, &mut out);
        // Body 1 stands: body 0 alone must open the 0.25 overlap in 1/16 s: 4 units/s west,
        // beyond its top speed, so it takes the least violating velocity: due west at 3.15.
        assert!((out[0] - Vec2::new(-3.15, 0.0)).len() < 1e-3, "{:?}", out[0]);
        assert_eq!(out[1], Vec2::default());
        assert_eq!(out[2], Vec2::default());
    }
}

//! Step 6 of a tick: ORCA collision avoidance, SMAClite's numpy port of RVO2 (van den Berg et
//! al. 2011; `rvo2/rvo2.py › compute_new_velocity`, `research/smaclite.md` §10), with numpy's
//! float32/float64 arithmetic ([`super::num`]).
//!
//! Each live unit that wants to move gets half-planes of safe velocities: one per obstacle edge
//! it could reach within τ = 1 s ([`super::walls`]), one per unit of its plane within
//! `r_max + r` of its centre (touching or overlapping; not sorted, no cap), a moving neighbour
//! taking half the avoidance and a standing one none. Three linear programs pick the velocity
//! nearest the preferred one. A unit that wants to stand returns its zero velocity untouched:
//! it is never pushed.

use super::neighbours::{Finder, Planes, query};
use super::num::{Num, Vec2n, pow2};
use super::unit_type::Plane;
use super::walls;
use super::world::World;

/// ORCA's time horizon for units, τ = 1 s (`INV_TIME_HORIZON = 1 / TAU`).
const INV_TIME_HORIZON: f64 = 1.0;
/// The inverse time step used once two units overlap (a literal 16 in SMAClite).
const INV_TIME_STEP: f64 = 16.0;
/// Tolerance of the linear programs.
const EPSILON: f64 = 1e-5;

/// A half-plane of velocities: those to the left of `dir` through `point`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Line {
    /// Direction (unit length).
    pub dir: Vec2n,
    /// A point on the boundary.
    pub point: Vec2n,
}

/// ORCA's buffers, kept between ticks so a tick allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct Lines {
    /// Obstacle lines, then unit lines.
    lines: Vec<Line>,
    /// LP3's projected lines.
    projected: Vec<Line>,
    /// The neighbour query's result.
    neighbours: Vec<(u16, f64)>,
}

impl Lines {
    /// Buffers for `n` units.
    pub fn with_capacity(n: usize) -> Self {
        Lines {
            lines: Vec::with_capacity(n + 64),
            projected: Vec::with_capacity(n + 64),
            neighbours: Vec::with_capacity(n),
        }
    }
}

/// Sets `next_velocity` of every live unit (`NumpyVelocityUpdater.compute_new_velocities`).
pub fn new_velocities(w: &mut World) {
    let mut buf = std::mem::take(&mut w.lines);
    for i in 0..w.units.len() {
        if w.units[i].alive {
            w.units[i].next_velocity = new_velocity(w, i, &mut buf);
        }
    }
    w.lines = buf;
}

/// ORCA's velocity for unit `i`.
fn new_velocity(w: &World, i: usize, buf: &mut Lines) -> Vec2n {
    let u = &w.units[i];
    let t = w.ty(i);
    if !u.pref.any() {
        return u.pref;
    }
    buf.lines.clear();
    if t.plane == Plane::Ground {
        let range = t.radius + t.speed;
        for o in w.obstacles.iter().filter(|o| o.within_range(u.pos, range)) {
            walls::obstacle_lines(u, t.radius, o, &mut buf.lines);
        }
    }
    let n_obstacle = buf.lines.len();
    query(w, Finder::All, i, u.pos, w.max_radius + t.radius, Planes::Own, &mut buf.neighbours);
    for &(j, dist) in &buf.neighbours {
        let other = &w.units[usize::from(j)];
        if usize::from(j) == i || other.hp == 0.0 {
            continue;
        }
        let rr = (t.radius + w.ty(usize::from(j)).radius, w.combined_radius_sq(i, usize::from(j)));
        buf.lines.push(unit_line(
            u.pos_n(),
            u.velocity,
            other.pos_n(),
            other.velocity,
            rr,
            dist,
            other.pref.any(),
        ));
    }
    let speed = (t.speed, t.speed_sq);
    let (done, result) = lp2(&buf.lines, speed, u.pref, false);
    if done < buf.lines.len() {
        lp3(&buf.lines, n_obstacle, done, speed, result, &mut buf.projected)
    } else {
        result
    }
}

/// The half-plane one neighbour imposes on a unit at `pos` moving at `vel`: the neighbour at
/// `other_pos`, moving at `other_vel`, at KD distance `dist`, with `(rr, rr2)` their combined
/// radius and its square.
fn unit_line(
    pos: Vec2n,
    vel: Vec2n,
    other_pos: Vec2n,
    other_vel: Vec2n,
    (rr, rr2): (f64, f64),
    dist: f64,
    other_moves: bool,
) -> Line {
    let q = other_pos - pos;
    let w0 = vel - other_vel;
    // SMAClite squares the KD-tree's rounded distance.
    let d2 = pow2(dist);
    let mult = Num::f64(if other_moves { 0.5 } else { 1.0 });
    let (dir, du) = if d2 > rr2 {
        let w = w0 - q.scale(Num::f64(INV_TIME_HORIZON));
        let wl2 = w.dot(w);
        let d1 = w.dot(q);
        if d1.v < 0.0 && d1.squared() > rr2 * wl2.v {
            // Projection on the cut-off circle.
            let wl = wl2.sqrt();
            let uw = w.div_scalar(wl);
            (Vec2n::of(uw.ey(), -uw.ex()), uw.scale(Num::f64(rr * INV_TIME_HORIZON) - wl))
        } else {
            // Projection on a leg.
            let leg = Num::f64((d2 - rr2).sqrt());
            let (qx, qy, rn, d2n) = (q.ex(), q.ey(), Num::f64(rr), Num::f64(d2));
            let dir = if q.det(w).v > 0.0 {
                Vec2n::of(qx * leg - qy * rn, qx * rn + qy * leg).div_scalar(d2n)
            } else {
                Vec2n::of(-qx * leg - qy * rn, qx * rn - qy * leg).div_scalar(d2n)
            };
            (dir, dir.scale(w0.dot(dir)) - w0)
        }
    } else {
        // Overlapping: resolve within one tick.
        let w = w0 - q.scale(Num::f64(INV_TIME_STEP));
        let wl = w.norm();
        let uw = w.div_scalar(wl);
        (Vec2n::of(uw.ey(), -uw.ex()), uw.scale(Num::f64(rr * INV_TIME_STEP) - wl))
    };
    Line { dir, point: vel + du.scale(mult) }
}

/// `linear_program_1`: the best point on line `i` within speed √`vmax2` and left of lines
/// `0..i`, nearest `opt` (or furthest along `opt` with `direction`); `None` if infeasible.
fn lp1(lines: &[Line], i: usize, vmax2: f64, opt: Vec2n, direction: bool) -> Option<Vec2n> {
    let l = lines[i];
    let dp = l.point.dot(l.dir);
    let disc = Num::f64(dp.squared() + vmax2) - l.point.dot(l.point);
    if disc.v < 0.0 {
        return None;
    }
    let sd = disc.sqrt();
    let mut t_left = -dp - sd;
    let mut t_right = -dp + sd;
    for m in &lines[..i] {
        let den = l.dir.det(m.dir);
        let num = m.dir.det(l.point - m.point);
        if den.abs().v < EPSILON {
            if num.v < 0.0 {
                return None;
            }
            continue;
        }
        let t = num / den;
        if den.v >= 0.0 {
            t_right = t_right.py_min(t);
        } else {
            t_left = t_left.py_max(t);
        }
        if t_left.v > t_right.v {
            return None;
        }
    }
    let along = |t: Num| l.point + l.dir.scale(t);
    if direction {
        return Some(if opt.dot(l.dir).v > 0.0 { along(t_right) } else { along(t_left) });
    }
    let t = l.dir.dot(opt - l.point);
    Some(if t.v < t_left.v {
        along(t_left)
    } else if t.v > t_right.v {
        along(t_right)
    } else {
        along(t)
    })
}

/// `linear_program_2` with speed limit `vmax` (and `vmax ** 2`): satisfies the lines in order;
/// returns how many it satisfied (all, or the index of the first infeasible one) and the
/// velocity so far.
fn lp2(lines: &[Line], (vmax, vmax2): (f64, f64), opt: Vec2n, direction: bool) -> (usize, Vec2n) {
    let mut result = if direction {
        opt.scale(Num::f64(vmax))
    } else if opt.dot(opt).v > vmax2 {
        opt.normalize().scale(Num::f64(vmax))
    } else {
        opt
    };
    for (i, l) in lines.iter().enumerate() {
        if l.dir.det(l.point - result).v <= 0.0 {
            continue;
        }
        match lp1(lines, i, vmax2, opt, direction) {
            Some(r) => result = r,
            None => return (i, result),
        }
    }
    (lines.len(), result)
}

/// `linear_program_3`: from the first infeasible line on, the velocity that violates the unit
/// lines least (the obstacle lines stay hard).
fn lp3(
    lines: &[Line],
    n_obstacle: usize,
    begin: usize,
    vmax: (f64, f64),
    mut result: Vec2n,
    projected: &mut Vec<Line>,
) -> Vec2n {
    let mut distance = Num::f64(0.0);
    for i in begin..lines.len() {
        let l = lines[i];
        if l.dir.det(l.point - result).v <= distance.v {
            continue;
        }
        projected.clear();
        projected.extend_from_slice(&lines[..n_obstacle]);
        for m in &lines[n_obstacle..i] {
            let det = l.dir.det(m.dir);
            let point = if det.abs().v <= EPSILON {
                if l.dir.dot(m.dir).v > 0.0 {
                    continue;
                }
                (l.point + m.point).scale(Num::f64(0.5))
            } else {
                l.point + l.dir.scale(m.dir.det(l.point - m.point) / det)
            };
            projected.push(Line { dir: (m.dir - l.dir).normalize(), point });
        }
        let before = result;
        let (done, r) = lp2(projected, vmax, Vec2n::of(-l.dir.ey(), l.dir.ex()), true);
        result = if done < projected.len() { before } else { r };
        distance = l.dir.det(l.point - result);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_free_unit_keeps_its_preferred_velocity_capped_at_its_speed() {
        let opt = Vec2n::f64(3.0, 4.0);
        assert_eq!(lp2(&[], (10.0, 100.0), opt, false), (0, opt));
        let (_, capped) = lp2(&[], (2.5, 6.25), opt, false);
        assert!((capped.x - 1.5).abs() < 1e-12 && (capped.y - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_unit_walking_into_a_standing_one_turns_aside() {
        // Marines 0.8 apart (contact 0.75) on the x axis; the first walks east at 3.15.
        let line = unit_line(
            Vec2n::f32(10.0, 10.0),
            Vec2n::f32(3.15, 0.0),
            Vec2n::f32(10.8, 10.0),
            Vec2n::f32(0.0, 0.0),
            (0.75, pow2(0.75)),
            0.8,
            false,
        );
        let (_, v) = lp2(&[line], (3.15, pow2(3.15)), Vec2n::f32(3.15, 0.0), false);
        assert!(v.x < 3.15 && v.x * v.x + v.y * v.y <= 3.15 * 3.15 + 1e-9, "{v:?}");
        // The velocity found lies in the half-plane.
        assert!(line.dir.det(line.point - v).v <= 1e-12);
    }
}

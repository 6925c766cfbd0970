//! ORCA's half-planes for obstacle edges (the first loop of SMAClite's
//! `rvo2/rvo2.py › compute_new_velocity`, RVO2's `computeNewVelocity`; `research/smaclite.md`
//! §10 step 1), τ = 1 s. Obstacle vertices are integers (numpy int64: float64 here, exactly).
//!
//! SMAClite's bug is kept: the line through a leg or the cut-off edge is offset by
//! `r · (−dir.y)` on **both** coordinates (it meant `r · (−dir.y, dir.x)` but built a 0-d
//! array), §16.3.

use super::num::{Num, Vec2n, pow2};
use super::orca::Line;
use super::terrain::Obstacle;
use super::world::Unit;

/// "Already covered" tolerance.
const COVERED: f64 = -1e-5;

/// Appends the lines of obstacle `o`'s edges that face a unit `u` of radius `r` to `lines`,
/// which holds the lines of the obstacles before it.
pub fn obstacle_lines(u: &Unit, r: f64, o: &Obstacle, lines: &mut Vec<Line>) {
    let pos = u.pos_n();
    let vel = u.velocity;
    let rn = Num::f64(r);
    let rsq = pow2(r);
    let point = |k: usize| Vec2n::f64(o.points[k][0], o.points[k][1]);
    let dir = |k: usize| Vec2n::f64(o.dirs[k][0], o.dirs[k][1]);
    for i in 0..4 {
        let (v1, v2) = (point(i), point((i + 1) % 4));
        // Only edges the unit is strictly outside of (`left_of`).
        let outside = (v1 - pos).det(v2 - v1).v < 0.0;
        if !outside {
            continue;
        }
        let q1 = v1 - pos;
        let q2 = v2 - pos;
        // `lines` holds only obstacle lines so far (unit lines come after all obstacles).
        let covered = lines.iter().any(|l| {
            (q1 - l.point).det(l.dir).v - r >= COVERED && (q2 - l.point).det(l.dir).v - r >= COVERED
        });
        if covered {
            continue;
        }
        let s1 = q1.dot(q1).v;
        let s2 = q2.dot(q2).v;
        let edge = v2 - v1;
        let s = (-q1).dot(edge) / edge.dot(edge);
        let off = -q1 - edge.scale(s);
        let s_line = off.dot(off).v;
        let zero = Vec2n::ZERO;
        // Collisions (the unit already overlaps the edge).
        if s.v < 0.0 && s1 < rsq {
            lines.push(Line { point: zero, dir: Vec2n::f64(-q1.y, q1.x).normalize() });
            continue;
        } else if s.v > 1.0 && s2 <= rsq {
            if q2.det(dir((i + 1) % 4)).v < 0.0 {
                continue;
            }
            lines.push(Line { point: zero, dir: Vec2n::f64(-q2.y, q2.x).normalize() });
            continue;
        } else if s.v > 0.0 && s.v < 1.0 && s_line <= rsq {
            lines.push(Line { point: zero, dir: -dir(i) });
            continue;
        }
        // The legs of the velocity obstacle, from one vertex ("same vertex") or two.
        let legs = |q: Vec2n, dist_sq: f64| {
            let leg = Num::f64((dist_sq - rsq).sqrt());
            let (qx, qy, d) = (q.ex(), q.ey(), Num::f64(dist_sq));
            let left = Vec2n::of(qx * leg - qy * rn, qx * rn + qy * leg).div_scalar(d);
            let right = Vec2n::of(qx * leg + qy * rn, -qx * rn + qy * leg).div_scalar(d);
            (left, right)
        };
        let (mut i1, mut i2) = (i, (i + 1) % 4);
        let (same, mut left, mut right) = if s.v < 0.0 && s_line <= rsq {
            i2 = i1;
            let (l, r) = legs(q1, s1);
            (true, l, r)
        } else if s.v > 1.0 && s_line <= rsq {
            i1 = i2;
            let (l, r) = legs(q2, s2);
            (true, l, r)
        } else {
            (false, legs(q1, s1).0, legs(q2, s2).1)
        };
        // A leg pointing into the neighbouring edge is replaced by that edge ("foreign").
        let entering = dir((i + 3) % 4);
        let left_foreign = left.det(-entering).v >= 0.0;
        if left_foreign {
            left = -entering;
        }
        let right_foreign = right.det(dir(i2)).v <= 0.0;
        if right_foreign {
            right = dir(i2);
        }
        let lc = (point(i1) - pos).scale(Num::f64(1.0));
        let rc = (point(i2) - pos).scale(Num::f64(1.0));
        let cv = rc - lc;
        let t = if same { Num::f64(0.5) } else { (vel - lc).dot(cv) / cv.dot(cv) };
        let t_left = (vel - lc).dot(left);
        let t_right = (vel - rc).dot(right);
        let cut_off = |base: Vec2n| {
            let uw = (vel - base).normalize();
            Line { dir: Vec2n::of(uw.ey(), -uw.ex()), point: base + uw.scale(rn) }
        };
        if (t.v < 0.0 && t_left.v < 0.0) || (same && t_left.v < 0.0 && t_right.v < 0.0) {
            lines.push(cut_off(lc));
            continue;
        } else if t.v > 1.0 && t_right.v < 0.0 {
            lines.push(cut_off(rc));
            continue;
        }
        let dist_to = |p: Vec2n| {
            let d = vel - p;
            d.dot(d).v
        };
        let d_cut = if t.v < 0.0 || t.v > 1.0 || same { f64::INFINITY } else { dist_to(lc + cv.scale(t)) };
        let d_left = if t_left.v < 0.0 { f64::INFINITY } else { dist_to(lc + left.scale(t_left)) };
        let d_right = if t_right.v < 0.0 { f64::INFINITY } else { dist_to(rc + right.scale(t_right)) };
        // SMAClite's offset: `r · (−dir.y)` on both coordinates.
        let offset = |base: Vec2n, d: Vec2n| Line { dir: d, point: base.add_scalar(rn * -d.ey()) };
        if d_cut <= d_left && d_cut <= d_right {
            lines.push(offset(lc, -dir(i1)));
        } else if d_left <= d_right {
            if !left_foreign {
                lines.push(offset(lc, left));
            }
        } else if !right_foreign {
            lines.push(offset(rc, -right));
        }
    }
}

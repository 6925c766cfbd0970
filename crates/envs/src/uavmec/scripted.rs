//! The heuristic policy of issue 11's check: each UAV flies toward the LS-demand-weighted
//! centroid of the users it is the nearest UAV to (one Lloyd step of a weighted coverage
//! problem, so the fleet spreads over the demand), and admits every admissible user slot — the
//! slots are already ordered LS-first. It reads the true state (the burst states, every
//! position), as a privileged script may.

use super::encode::{K_ADMIT, Perception};
use super::tasks::Bursts;
use super::world::{N_MOVES, UAV_SPEED, World, inside, moved};

/// Writes one action per UAV.
pub fn heuristic(world: &World, perception: &Perception, actions: &mut [usize]) {
    let config = &world.config;
    for (u, action) in actions.iter_mut().enumerate() {
        let (mut sx, mut sy, mut total) = (0.0, 0.0, 0.0);
        for (i, user) in world.users.iter().enumerate() {
            let nearest =
                (0..world.uavs.len()).min_by(|&a, &b| world.distance(a, i).total_cmp(&world.distance(b, i)));
            if nearest != Some(u) {
                continue;
            }
            let burst = if config.spec.bursts { Bursts::multiplier(world.burst_on[user.group]) } else { 1.0 };
            let weight = config.ls_share * burst * f64::from(config.ls.value + config.ls.violation_cost)
                + (1.0 - config.ls_share) * f64::from(config.lt.value);
            (sx, sy, total) = (sx + weight * user.x, sy + weight * user.y, total + weight);
        }
        let uav = &world.uavs[u];
        let target = if total > 0.0 { (sx / total, sy / total) } else { (uav.x, uav.y) };
        let movement = if (target.0 - uav.x).hypot(target.1 - uav.y) < UAV_SPEED / 2.0 {
            0
        } else {
            (0..N_MOVES)
                .filter(|&m| {
                    let (x, y) = moved(uav.x, uav.y, m);
                    inside(x, y)
                })
                .min_by(|&a, &b| {
                    let d = |m| {
                        let (x, y) = moved(uav.x, uav.y, m);
                        (x - target.0).hypot(y - target.1)
                    };
                    d(a).total_cmp(&d(b))
                })
                .unwrap_or(0)
        };
        *action = (movement << K_ADMIT) | perception.admissible(world, u);
    }
}

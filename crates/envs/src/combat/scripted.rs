//! Privileged scripted policies (they read the true state) for tests, rendering and baselines.
//!
//! All only ever pick legal actions and ignore decoys (they know which units are real).

use super::encode::{ATTACK_0, DIRECTIONS, Layout, MOVE_NORTH, NOOP, SIGHT_RANGE, STOP};
use super::world::{STEP_MUL, TICK, Unit, World};

/// Which scripted policy [`crate::MultiAgentEnv::scripted_actions`] runs (`combat.script`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Script {
    /// Agents attack real enemies in focus order, the weakest (health + shield) first, ties to
    /// the one nearest the team's centre, each taking the first it may attack that the shots
    /// already assigned this step do not kill. An agent that may attack nothing holds until
    /// an enemy engages, then walks towards the first enemy in focus order.
    FocusFire,
    /// Focus fire, but an agent first walks away from a shorter-ranged enemy that is about to
    /// reach it (kiting). On 2m_vs_1z the zealot then turns on the other marine (under
    /// [`super::EnemyAi::Retarget`]), which shoots it meanwhile; on the marine maps this is
    /// plain focus fire.
    #[default]
    Kite,
    /// Every agent attacks the nearest enemy it may attack (ties to the lower slot), or else
    /// takes the legal move pointing most towards the centroid of the live enemies (the first of
    /// north, south, east, west on ties; stop without one). A medivac heals the agent it may heal
    /// with the lowest health fraction below 1 (ties to the nearer, then the lower index), else
    /// walks towards the other agents' centroid while it is more than 2 away. This is the
    /// "attack nearest" policy SMAClite's recorded episodes were played with.
    AttackNearest,
    /// Every agent stops, every step: the enemy comes and wins.
    StandStill,
}

/// What a scripted policy reads of a battle: the true units and the agents' last masks.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scene<'a> {
    /// The battle.
    pub world: &'a World,
    /// The agents' masks, `[N × n_actions]`.
    pub avail: &'a [bool],
    /// Sizes of the agents' actions.
    pub layout: &'a Layout,
}

/// Euclidean distance between two units.
fn dist(a: &Unit, b: &Unit) -> f64 {
    (f64::from(a.pos[0]) - f64::from(b.pos[0])).hypot(f64::from(a.pos[1]) - f64::from(b.pos[1]))
}

impl<'a> Scene<'a> {
    /// Unit `i`.
    fn unit(&self, i: usize) -> &'a Unit {
        &self.world.units[i]
    }

    /// The unit of agent `k`.
    fn agent(&self, k: usize) -> usize {
        usize::from(self.world.agent_units[k])
    }

    /// The unit behind enemy slot `j`.
    fn slot(&self, j: usize) -> usize {
        usize::from(self.world.slot_units[j])
    }

    /// Live real enemies (unit indices).
    fn enemies(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.world.units.len()).filter(|&j| {
            let u = self.unit(j);
            u.alive && !u.is_agent() && !u.decoy
        })
    }

    /// How far unit `i` walks in one agent step.
    fn step_travel(&self, i: usize) -> f64 {
        self.world.ty(i).speed * TICK * STEP_MUL as f64
    }

    /// Agent `k`'s mask.
    fn mask(&self, k: usize) -> &'a [bool] {
        let na = self.layout.n_actions;
        &self.avail[k * na..(k + 1) * na]
    }
}

/// The legal move of `mask` with the highest `score` of its direction, the first of north,
/// south, east, west on ties; `None` if no move is legal.
fn best_move(mask: &[bool], score: impl Fn([f64; 2]) -> f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (d, &dir) in DIRECTIONS.iter().enumerate().filter(|&(d, _)| mask[MOVE_NORTH + d]) {
        let v = score(dir);
        if best.is_none_or(|b| v > b.1) {
            best = Some((d, v));
        }
    }
    best.map(|(d, _)| MOVE_NORTH + d)
}

/// The legal move of `mask` pointing most towards `target` from `me`.
fn move_towards(mask: &[bool], me: &Unit, target: [f64; 2]) -> Option<usize> {
    let v = [target[0] - f64::from(me.pos[0]), target[1] - f64::from(me.pos[1])];
    best_move(mask, |dir| dir[0] * v[0] + dir[1] * v[1])
}

/// The centroid of units `of`, if any.
fn centroid(scene: &Scene<'_>, of: impl Iterator<Item = usize>) -> Option<[f64; 2]> {
    let (mut sum, mut n) = ([0.0, 0.0], 0.0);
    for j in of {
        let p = scene.unit(j).pos;
        sum = [sum[0] + f64::from(p[0]), sum[1] + f64::from(p[1])];
        n += 1.0;
    }
    (n > 0.0).then(|| [sum[0] / n, sum[1] / n])
}

/// The shorter-ranged enemy agent unit `i` should get away from now, if any ([`Script::Kite`]):
/// the nearest one if it could reach the agent within about a step (sooner if it hunts it).
fn danger(scene: &Scene<'_>, i: usize) -> Option<usize> {
    let me = scene.unit(i);
    let w = scene.world;
    let t = w.ty(i);
    scene
        .enemies()
        .filter(|&e| w.ty(e).attack_range < t.attack_range)
        .min_by(|&a, &b| dist(me, scene.unit(a)).total_cmp(&dist(me, scene.unit(b))))
        .filter(|&e| {
            let hunted = if scene.unit(e).target == Some(i as u16) { 0.5 } else { 0.0 };
            let reach = w.ty(e).attack_range + w.ty(e).radius + t.radius;
            dist(me, scene.unit(e)) < reach + scene.step_travel(e) + hunted
        })
}

/// The move that takes agent `k` (unit `i`) away from unit `from`, preferring open ground.
fn retreat(scene: &Scene<'_>, k: usize, i: usize, from: usize) -> Option<usize> {
    let me = scene.unit(i);
    let travel = scene.step_travel(i);
    let (x, y) = (f64::from(me.pos[0]), f64::from(me.pos[1]));
    let f = scene.unit(from);
    let (fx, fy) = (f64::from(f.pos[0]), f64::from(f.pos[1]));
    let terrain = &scene.world.map.terrain;
    best_move(scene.mask(k), |d| {
        let (nx, ny) = (x + d[0] * travel, y + d[1] * travel);
        // How far one could keep running this way (up to 6).
        let room = (1..=6)
            .take_while(|&s| terrain.pathable(nx + d[0] * s as f64, ny + d[1] * s as f64))
            .count() as f64;
        (nx - fx).hypot(ny - fy) + 0.5 * room
    })
}

/// Health and shield one shot of unit `a` would remove from unit `t` (ignoring overkill).
fn hit_value(w: &World, a: usize, t: usize) -> f64 {
    let (at, tt) = (w.ty(a), w.ty(t));
    let damage = at.damage_against(tt);
    let per_hit = if w.units[t].shield >= damage { damage } else { damage - tt.armor };
    per_hit * f64::from(at.attacks)
}

/// Writes the scripted action of every agent.
pub(super) fn act(scene: &Scene<'_>, script: Script, actions: &mut [usize]) {
    match script {
        Script::FocusFire => focus_fire(scene, false, actions),
        Script::Kite => focus_fire(scene, true, actions),
        Script::AttackNearest => attack_nearest(scene, actions),
        Script::StandStill => each_live_agent(scene, actions, |_, _, _, _| STOP),
    }
}

/// Writes `decide(k, unit index, unit, mask)` for every live agent k and the no-op for the dead.
fn each_live_agent<'a>(
    scene: &Scene<'a>,
    actions: &mut [usize],
    mut decide: impl FnMut(usize, usize, &'a Unit, &'a [bool]) -> usize,
) {
    for (k, action) in actions.iter_mut().enumerate() {
        let i = scene.agent(k);
        let me = &scene.world.units[i];
        *action = if me.alive { decide(k, i, me, scene.mask(k)) } else { NOOP };
    }
}

/// [`Script::AttackNearest`].
fn attack_nearest(scene: &Scene<'_>, actions: &mut [usize]) {
    let w = scene.world;
    each_live_agent(scene, actions, |_, i, me, mask| {
        let nearest = |targets: &mut dyn Iterator<Item = (usize, usize)>| {
            let mut best: Option<(usize, (f64, f64))> = None;
            for (slot, j) in targets.filter(|&(slot, _)| mask[ATTACK_0 + slot]) {
                let key =
                    (if w.ty(i).heals() { w.units[j].hp / w.ty(j).hp } else { 0.0 }, dist(me, scene.unit(j)));
                if best.is_none_or(|b| key < b.1) {
                    best = Some((slot, key));
                }
            }
            best.map(|b| ATTACK_0 + b.0)
        };
        if w.ty(i).heals() {
            let hurt = &mut (0..scene.layout.n_agents)
                .map(|a| (a, scene.agent(a)))
                .filter(|&(_, j)| w.units[j].hp < w.ty(j).hp);
            let others =
                (0..scene.layout.n_agents).map(|a| scene.agent(a)).filter(|&j| j != i && scene.unit(j).alive);
            let far = centroid(scene, others)
                .filter(|c| (c[0] - f64::from(me.pos[0])).hypot(c[1] - f64::from(me.pos[1])) > 2.0);
            nearest(hurt).or_else(|| far.and_then(|c| move_towards(mask, me, c))).unwrap_or(STOP)
        } else {
            let real = &mut (0..scene.layout.n_enemy_slots)
                .map(|j| (j, scene.slot(j)))
                .filter(|&(_, u)| !scene.unit(u).decoy);
            nearest(real)
                .or_else(|| centroid(scene, scene.enemies()).and_then(|c| move_towards(mask, me, c)))
                .unwrap_or(STOP)
        }
    });
}

/// [`Script::FocusFire`], or [`Script::Kite`] with `kite`.
fn focus_fire(scene: &Scene<'_>, kite: bool, actions: &mut [usize]) {
    let w = scene.world;
    let layout = scene.layout;
    let live: Vec<usize> =
        (0..layout.n_agents).map(|k| scene.agent(k)).filter(|&i| scene.unit(i).alive).collect();
    let n_live = live.len().max(1) as f64;
    let centre = live.iter().fold([0.0, 0.0], |c, &i| {
        [c[0] + f64::from(scene.unit(i).pos[0]) / n_live, c[1] + f64::from(scene.unit(i).pos[1]) / n_live]
    });
    let health = |j: usize| scene.unit(j).hp + scene.unit(j).shield;
    let from_centre = |j: usize| {
        (f64::from(scene.unit(j).pos[0]) - centre[0]).hypot(f64::from(scene.unit(j).pos[1]) - centre[1])
    };
    // Live real enemies in focus order (slots): weakest first, then nearest the team's centre.
    let mut order: Vec<usize> =
        (0..layout.n_enemy_slots).filter(|&j| scene.enemies().any(|e| e == scene.slot(j))).collect();
    order.sort_by(|&a, &b| {
        let key = |j: usize| (health(scene.slot(j)), from_centre(scene.slot(j)));
        key(a).partial_cmp(&key(b)).expect("finite")
    });
    // Health each target still has after the shots assigned so far this step.
    let mut left: Vec<f64> = (0..layout.n_enemy_slots).map(|j| health(scene.slot(j))).collect();
    // The fight is on once some enemy has a target: then idle agents walk in to help.
    let fighting = scene.enemies().any(|e| scene.unit(e).target.is_some());
    each_live_agent(scene, actions, |k, i, me, mask| {
        let escape = kite.then(|| danger(scene, i).and_then(|from| retreat(scene, k, i, from)));
        if let Some(m) = escape.flatten() {
            return m;
        }
        let targets = || order.iter().copied().filter(|&j| mask[ATTACK_0 + j]);
        // Shots are spread so that no target is shot past its death this step; an agent whose
        // weapon stays cold this step, or that finds every target covered, takes the first.
        let fires = me.cooldown <= STEP_MUL as f64 * TICK;
        let uncovered = targets().find(|&j| fires && left[j] > 0.0);
        if let Some(j) = uncovered.or_else(|| targets().next()) {
            if fires {
                left[j] -= hit_value(w, i, scene.slot(j));
            }
            return ATTACK_0 + j;
        }
        // Before the fight, hold: the attack-moving enemies walk into the agents' range, which
        // exceeds their acquisition range. Enemies out of sight are walked to.
        let focus = order.first().map(|&j| scene.slot(j));
        let approach = focus.filter(|&e| fighting || dist(me, scene.unit(e)) >= SIGHT_RANGE).and_then(|e| {
            let p = scene.unit(e).pos;
            move_towards(mask, me, [f64::from(p[0]), f64::from(p[1])])
        });
        approach.unwrap_or(STOP)
    });
}

//! The simulation: units, their commands and the SMAClite-style game tick.
//!
//! One tick (1/16 s) follows SMAClite's `__world_step` (`smaclite/env/smaclite.py`):
//! 1. enemies on attack-move pick targets ([`super::ai`], by the [`EnemyAi`] rule);
//! 2. every unit turns its command into a preferred velocity, standing still when its attack
//!    target is within weapon reach (`unit_command.py`);
//! 3. with [`Collisions::Orca`] (SMAClite's), ORCA turns the preferred velocities into ones that
//!    keep units apart ([`super::orca`]) and units move; with [`Collisions::Push`] (SMAX's
//!    simple rule), units move. Either way a move slides along unpathable cells, and
//!    overlapping units are then pushed apart ([`super::separation`]);
//! 4. in a freshly shuffled order (SMAClite shuffles too), every fighting unit counts its
//!    weapon and shield timers down and fires if its target is in reach and its weapon is ready;
//!    the weapon's cooldown then restarts with SMAX's random jitter (optional; SMAX bases it on
//!    pysc2's notes on SC2's randomness).
//!
//! Damage (`unit.py::take_damage`): each hit goes to the shield first; what is left, less
//! armour (never below 0.5), goes to health. A hit stops shield regeneration for 10 s.

use rand::Rng;
use rand::seq::SliceRandom;

use super::geom::Vec2;
use super::maps::Scenario;
use super::orca::{Body, Orca};
use super::separation::{Rule, Separation};
use super::units::{Command, Team, Unit};
use super::units::{MAX_JITTER_TICKS, MIN_JITTER_TICKS, SHIELD_REGEN_PER_TICK, TICK};
use super::{Collisions, CombatOptions, EnemyAi, ai, stressors};
use crate::seeding::EnvRng;

/// Velocity that takes a unit at `from` towards `to` at `speed`, arriving exactly.
fn towards(from: Vec2, to: Vec2, speed: f32) -> Vec2 {
    let d = to - from;
    let l = d.len();
    if l <= speed * TICK { d * (1.0 / TICK) } else { d * (speed / l) }
}

/// Every unit of one scenario: allies, then real enemies, then decoys.
#[derive(Debug, Clone)]
pub(super) struct World {
    /// All units, in the fixed order allies, enemies, decoys.
    pub(super) units: Vec<Unit>,
    /// The scenario being played.
    pub(super) scenario: Scenario,
    /// Where the enemies attack-move to in this episode.
    pub(super) attack_point: Vec2,
    /// Health and shield each team has lost since the reset, by [`Team::index`].
    pub(super) damage_taken: [f32; 3],
    /// Spawn positions of allies (sorted as SMAC sorts them) and enemies.
    spawn: Vec<Vec2>,
    /// Indices of the fighting units, reshuffled every tick.
    order: Vec<u8>,
    /// Per-unit velocity of the current tick.
    velocity: Vec<Vec2>,
    /// Separation of overlapping units.
    separation: Separation,
    /// Whether weapon cooldowns get SMAX's random jitter.
    jitter: bool,
    /// Collision model and enemy targeting.
    collisions: Collisions,
    /// Enemy targeting rule.
    enemy_ai: EnemyAi,
    /// Every unit as ORCA sees it, with its velocity of the last tick.
    bodies: Vec<Body>,
    /// ORCA's buffers.
    orca: Orca,
}

impl World {
    /// A world for `scenario` with `n_decoys` decoys (units are placed by [`World::reset`]);
    /// `jitter` turns on the random weapon-cooldown jitter; `options` picks the rules (an
    /// unresolved [`EnemyAi::Auto`] plays attack-move).
    pub(super) fn new(scenario: Scenario, n_decoys: usize, jitter: bool, options: CombatOptions) -> Self {
        let (na, ne) = (scenario.n_allies, scenario.n_enemies);
        let mut spawn = vec![Vec2::default(); na + ne];
        scenario.ally_spawn.place(scenario.ally.stats().radius, false, &mut spawn[..na]);
        scenario.enemy_spawn.place(scenario.enemy.stats().radius, true, &mut spawn[na..]);
        // SMAC `init_units` numbers the agents sorted by (unit type, x, y).
        spawn[..na].sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let units = (0..na + ne + n_decoys)
            .map(|i| {
                let (kind, team) = match i {
                    i if i < na => (scenario.ally, Team::Ally),
                    i if i < na + ne => (scenario.enemy, Team::Enemy),
                    _ => (scenario.enemy, Team::Decoy),
                };
                Unit::new(kind, team, Vec2::default())
            })
            .collect::<Vec<_>>();
        let n = units.len();
        assert!(n <= usize::from(u8::MAX), "unit indices must fit in u8");
        World {
            units,
            scenario,
            attack_point: Vec2::default(),
            damage_taken: [0.0; 3],
            spawn,
            order: (0..(na + ne) as u8).collect(),
            velocity: vec![Vec2::default(); n],
            separation: Separation::new(
                n,
                2.0 * scenario.ally.stats().radius.max(scenario.enemy.stats().radius),
            ),
            jitter,
            collisions: options.collisions,
            enemy_ai: options.enemy_ai,
            bodies: vec![Body::default(); n],
            orca: Orca::new(n),
        }
    }

    /// Number of agents.
    pub(super) fn n_allies(&self) -> usize {
        self.scenario.n_allies
    }

    /// Places every unit at full health for a new episode.
    pub(super) fn reset(&mut self, rng: &mut EnvRng) {
        self.attack_point = self.scenario.attack.draw(rng);
        self.damage_taken = [0.0; 3];
        // Orders restart from the identity so an episode depends on its seed only.
        for (k, o) in self.order.iter_mut().enumerate() {
            *o = k as u8;
        }
        self.separation.reset();
        self.orca.reset();
        let terrain = self.scenario.terrain;
        for i in 0..self.units.len() {
            let u = self.units[i];
            let pos = match self.spawn.get(i) {
                Some(&p) => p,
                None => stressors::decoy_position(terrain, u.stats().radius, &self.units[..i], rng),
            };
            self.units[i] = Unit::new(u.kind, u.team, pos);
            if u.team == Team::Enemy {
                self.units[i].command = Command::AttackMove(self.attack_point);
            }
        }
        for (b, u) in self.bodies.iter_mut().zip(&self.units) {
            let s = u.stats();
            *b = Body { radius: s.radius, max_speed: s.speed, ..Body::default() };
        }
    }

    /// Clears the per-step rendering record.
    pub(super) fn begin_step(&mut self) {
        for u in &mut self.units {
            u.fired_at = None;
        }
    }

    /// Number of live units of `team`.
    pub(super) fn alive(&self, team: Team) -> usize {
        self.units.iter().filter(|u| u.team == team && u.alive()).count()
    }

    /// Total health plus shield of `team`'s live units.
    pub(super) fn health(&self, team: Team) -> f32 {
        self.units.iter().filter(|u| u.team == team).map(Unit::health).sum()
    }

    /// Advances the world by one tick.
    pub(super) fn tick(&mut self, rng: &mut EnvRng) {
        match self.enemy_ai {
            EnemyAi::AttackMove | EnemyAi::Auto => ai::attack_move(&mut self.units, self.scenario.n_allies),
            EnemyAi::Retarget => ai::retarget(&mut self.units, self.scenario.n_allies),
        }
        for u in &mut self.units {
            u.hit_by = None;
        }
        self.plan();
        match self.collisions {
            Collisions::Orca => {
                if !self.avoid() {
                    // Nobody moves: nothing can come to overlap.
                    return self.fire(rng);
                }
                self.advance();
                self.separation.after_orca(&mut self.units, &self.bodies, self.scenario.terrain);
            }
            Collisions::Push => {
                self.advance();
                self.separation.pass(&mut self.units, &self.bodies, self.scenario.terrain, Rule::Push);
            }
        }
        self.fire(rng);
    }

    /// Timers and attacks of every fighting unit, in a fresh shuffled order.
    fn fire(&mut self, rng: &mut EnvRng) {
        self.order.shuffle(rng);
        for k in 0..self.order.len() {
            self.update_and_fire(usize::from(self.order[k]), rng);
        }
    }

    /// Sets every unit's velocity for this tick and whether it stands to attack.
    fn plan(&mut self) {
        for i in 0..self.units.len() {
            let u = self.units[i];
            let s = u.stats();
            let mut in_reach = false;
            let v = if !u.alive() {
                Vec2::default()
            } else if let Some(t) = u.attack_target() {
                let target = self.units[usize::from(t)];
                if !target.alive() {
                    // SC2 units idle once their target dies; Marine_RL never auto-acquires.
                    // (An attack-moving enemy never gets here: the AI drops dead targets.)
                    if matches!(u.command, Command::Attack(_)) {
                        self.units[i].command = Command::Idle;
                    }
                    Vec2::default()
                } else if u.pos.dist(target.pos) <= s.reach(target.stats().radius) {
                    in_reach = true;
                    Vec2::default()
                } else {
                    towards(u.pos, target.pos, s.speed)
                }
            } else {
                match u.command {
                    Command::Move(p) | Command::AttackMove(p) => towards(u.pos, p, s.speed),
                    Command::Idle | Command::Attack(_) => Vec2::default(),
                }
            };
            self.units[i].in_reach = in_reach;
            self.velocity[i] = v;
        }
    }

    /// Replaces the preferred velocities by ORCA's; returns whether any unit wants to move.
    fn avoid(&mut self) -> bool {
        for ((b, u), &pref) in self.bodies.iter_mut().zip(&self.units).zip(&self.velocity) {
            b.pos = u.pos;
            b.pref = pref;
            b.solid = u.alive();
        }
        if !self.bodies.iter().any(Body::moving) {
            for b in &mut self.bodies {
                b.vel = Vec2::default();
            }
            return false;
        }
        let (a, e) = (self.scenario.ally.stats(), self.scenario.enemy.stats());
        let (max_radius, max_speed) = (a.radius.max(e.radius), a.speed.max(e.speed));
        self.orca.velocities(&self.bodies, TICK, max_radius, max_speed, &mut self.velocity);
        true
    }

    /// Moves every live unit by its velocity, sliding along unpathable cells, and keeps the
    /// velocity it really had for ORCA's next tick.
    fn advance(&mut self) {
        let terrain = self.scenario.terrain;
        for ((u, &v), b) in self.units.iter_mut().zip(&self.velocity).zip(&mut self.bodies) {
            if v == Vec2::default() {
                b.vel = v;
            } else if u.alive() {
                let to = terrain.slide(u.pos, u.pos + v * TICK);
                b.vel = (to - u.pos) * (1.0 / TICK);
                u.pos = to;
            }
        }
    }

    /// One unit's timers and attack (SMAClite `Unit.game_step` and `AttackUnitCommand.execute`).
    fn update_and_fire(&mut self, i: usize, rng: &mut EnvRng) {
        let u = &mut self.units[i];
        if !u.alive() {
            return;
        }
        let s = u.stats();
        u.cooldown = u.cooldown.saturating_sub(1);
        if u.shield_delay > 0 {
            u.shield_delay -= 1;
        } else {
            u.shield = (u.shield + SHIELD_REGEN_PER_TICK).min(s.shield);
        }
        let Some(t) = u.attack_target().filter(|_| u.in_reach && u.cooldown == 0) else {
            return;
        };
        let jitter = if self.jitter { rng.random_range(MIN_JITTER_TICKS..MAX_JITTER_TICKS) } else { 0.0 };
        u.cooldown = s.period_ticks(jitter);
        u.fired_at = Some(t);
        let target = &mut self.units[usize::from(t)];
        target.hit_by = Some(i as u8);
        let dealt: f32 = (0..s.attacks).map(|_| target.take_hit(s.damage)).sum();
        self.damage_taken[target.team.index()] += dealt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::combat::maps::{AttackPoint, MapId, Spawn};
    use crate::combat::units::{SHIELD_DELAY_TICKS, UnitKind};
    use crate::seeding::env_rng;
    use rand::Rng;

    /// A 2m_vs_1z-shaped world with custom spawns.
    fn duel(allies: &'static [Vec2], enemy: UnitKind, enemies: &'static [Vec2]) -> World {
        let mut s = MapId::TwoMarinesVsZealot.scenario();
        s.n_allies = allies.len();
        s.ally_spawn = Spawn::Points(allies);
        s.enemy = enemy;
        s.n_enemies = enemies.len();
        s.enemy_spawn = Spawn::Points(enemies);
        s.attack = AttackPoint::Fixed(enemies[0]);
        let mut w = World::new(s, 0, false, CombatOptions::default());
        w.reset(&mut env_rng(0, 0));
        w
    }

    /// Ticks until `unit` dies; returns the tick it died on (1-based).
    fn ticks_until_dead(w: &mut World, unit: usize, max: usize) -> usize {
        let mut rng = env_rng(1, 0);
        for t in 1..=max {
            w.tick(&mut rng);
            if !w.units[unit].alive() {
                return t;
            }
        }
        panic!("unit {unit} still alive after {max} ticks: {:?}", w.units[unit]);
    }

    #[test]
    fn hits_go_to_shield_then_armour_then_health() {
        let mut z = Unit::new(UnitKind::Zealot, Team::Enemy, Vec2::default());
        assert_eq!(z.take_hit(6.0), 6.0);
        assert_eq!((z.shield, z.hp, z.shield_delay), (44.0, 100.0, SHIELD_DELAY_TICKS));
        z.shield = 2.0;
        // 2 absorbed, 4 − 1 armour = 3 to health.
        assert_eq!(z.take_hit(6.0), 5.0);
        assert_eq!((z.shield, z.hp), (0.0, 97.0));
        assert_eq!(z.take_hit(6.0), 5.0);
        // Armour never reduces a hit below 0.5.
        assert_eq!(z.take_hit(1.0), 0.5);
        z.hp = 3.0;
        assert_eq!(z.take_hit(6.0), 3.0);
        assert!(!z.alive());
        assert_eq!(z.take_hit(6.0), 0.0);
    }

    #[test]
    fn marine_kills_a_passive_zealot_in_29_shots() {
        // 8 shots take 48 shield; the 9th takes the last 2 and 4 − 1 = 3 hp; 97 hp then need
        // ⌈97 / 5⌉ = 20 more shots. Shots land every 10 ticks from tick 1: the 29th on tick 281.
        // Shields never regenerate: every hit restarts the 160-tick delay.
        static M: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(15.0, 16.0)];
        let mut w = duel(&M, UnitKind::Zealot, &Z);
        w.units[1].command = Command::Idle;
        w.units[0].command = Command::Attack(1);
        assert_eq!(ticks_until_dead(&mut w, 1, 400), 281);
        assert_eq!(w.damage_taken[Team::Enemy.index()], 150.0);
        assert_eq!(w.units[0].hp, 45.0);
    }

    #[test]
    fn cooldown_jitter_spreads_the_kill_time_around_its_mean() {
        // With jitter, each of the 28 intervals is ⌈9.76 + U(−1, 2)⌉ ∈ 9..=12 ticks, mean
        // 9·0.08 + 10/3 + 11/3 + 12·0.76/3 = 10.76: the kill lands on tick 1 + 28·10.76 ≈ 302.3
        // on average (std ≈ 4.9 per episode, 0.7 over 50).
        static M: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(15.0, 16.0)];
        let mut total = 0;
        for seed in 0..50 {
            let mut w = duel(&M, UnitKind::Zealot, &Z);
            w.jitter = true;
            w.units[1].command = Command::Idle;
            w.units[0].command = Command::Attack(1);
            let mut rng = env_rng(seed, 7);
            let t = (1..=400)
                .find(|_| {
                    w.tick(&mut rng);
                    !w.units[1].alive()
                })
                .expect("the zealot dies");
            assert!((1 + 28 * 9..=1 + 28 * 12).contains(&t), "{t}");
            total += t;
        }
        let mean = total as f32 / 50.0;
        assert!((mean - 302.3).abs() < 3.0, "{mean}");
    }

    #[test]
    fn zealot_kills_a_marine_in_three_double_hits() {
        // 2 × 8 = 16 per attack, marine armour 0: 45 hp need 3 attacks, 14 ticks apart.
        static M: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(10.9, 16.0)];
        let mut w = duel(&M, UnitKind::Zealot, &Z);
        assert_eq!(ticks_until_dead(&mut w, 0, 100), 1 + 2 * 14);
        assert_eq!(w.damage_taken[Team::Ally.index()], 45.0);
    }

    #[test]
    fn zealot_chases_and_marine_walks_into_range() {
        // Centres 12 apart; the zealot (reach 0.975) attack-moves onto the idle marine.
        static M: [Vec2; 1] = [Vec2::new(8.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(12.0, 16.0)];
        // Acquired at 4 ≤ scan 5 + 0.375; closes (4 − 0.975) at 3.15/16 per tick = 16 ticks
        // when units push each other; ORCA slows the zealot down over the last few tenths.
        for (collisions, walk) in [(Collisions::Push, 16), (Collisions::Orca, 18)] {
            let mut w = duel(&M, UnitKind::Zealot, &Z);
            w.collisions = collisions;
            w.units[1].command = Command::AttackMove(Vec2::new(3.0, 16.0));
            let died = ticks_until_dead(&mut w, 0, 200);
            assert_eq!(died, walk + 1 + 2 * 14, "{collisions:?}");
        }
    }

    #[test]
    fn marine_duel_goes_to_whoever_fires_first_on_the_last_tick() {
        // 45 hp / 6 = 8 shots each, both in reach from tick 1 and firing on ticks 1, 11, …, 71:
        // whoever comes first in tick 71's shuffled order kills the other before its 8th shot,
        // and is left with 45 − 7 × 6 = 3 hp.
        static A: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static B: [Vec2; 1] = [Vec2::new(15.0, 16.0)];
        let mut wins = [0; 2];
        for seed in 0..40 {
            let mut w = duel(&A, UnitKind::Marine, &B);
            w.units[0].command = Command::Attack(1);
            let mut rng = env_rng(seed, 0);
            for _ in 0..71 {
                w.tick(&mut rng);
            }
            let alive: Vec<_> = w.units.iter().map(Unit::alive).collect();
            assert_eq!(alive.iter().filter(|&&a| a).count(), 1, "seed {seed}");
            let winner = usize::from(alive[1]);
            assert_eq!(w.units[winner].hp, 3.0);
            wins[winner] += 1;
        }
        // The shuffled order makes either side fire first.
        assert!(wins[0] > 5 && wins[1] > 5, "{wins:?}");
    }

    #[test]
    fn zealot_shield_regenerates_after_ten_seconds() {
        static M: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(20.0, 16.0)];
        let mut w = duel(&M, UnitKind::Zealot, &Z);
        w.units[1].command = Command::Idle;
        w.units[1].take_hit(6.0);
        let mut rng = env_rng(2, 0);
        for _ in 0..160 {
            w.tick(&mut rng);
        }
        assert_eq!(w.units[1].shield, 44.0);
        for _ in 0..16 {
            w.tick(&mut rng);
        }
        assert!((w.units[1].shield - 46.0).abs() < 1e-4);
        for _ in 0..100 {
            w.tick(&mut rng);
        }
        assert_eq!(w.units[1].shield, 50.0);
    }

    #[test]
    fn moves_stay_on_pathable_ground_and_units_do_not_overlap() {
        let push = CombatOptions { collisions: Collisions::Push, ..CombatOptions::default() };
        let mut w = World::new(MapId::EightMarines.scenario(), 0, true, push);
        let mut rng = env_rng(5, 0);
        w.reset(&mut rng);
        for u in &mut w.units {
            u.command = Command::Move(Vec2::new(16.0, 40.0));
        }
        for _ in 0..200 {
            w.tick(&mut rng);
        }
        for u in &w.units {
            assert!(w.scenario.terrain.pathable(u.pos) && u.pos.y > 23.0, "{u:?}");
        }
        // Everyone keeps pressing north against the edge: one simultaneous push per tick is a
        // soft collision, but no marine (contact distance 0.75) ends up half inside another.
        for i in 0..w.units.len() {
            for j in 0..i {
                let d = w.units[i].pos.dist(w.units[j].pos);
                assert!(d > 0.375, "{i} {j}: {d}");
            }
        }
    }

    /// The deepest overlap of two live units in `w`, as a share of their contact distance.
    fn deepest_overlap(w: &World) -> f32 {
        let live: Vec<&Unit> = w.units.iter().filter(|u| u.alive()).collect();
        let mut worst: f32 = 0.0;
        for (k, a) in live.iter().enumerate() {
            for b in &live[..k] {
                let contact = a.stats().radius + b.stats().radius;
                worst = worst.max(1.0 - a.pos.dist(b.pos) / contact);
            }
        }
        worst
    }

    #[test]
    fn with_orca_no_tick_of_10k_random_steps_ends_in_overlap() {
        // 8m with 10 decoys (standing obstacles), agents ordered at random every 8 ticks as
        // random legal actions would: stop, a move by 2, or attacking an enemy within 6.
        let mut w = World::new(MapId::EightMarines.scenario(), 10, true, CombatOptions::default());
        let mut rng = env_rng(11, 0);
        w.reset(&mut rng);
        let (mut worst, mut steps_in_episode) = (0.0f32, 0);
        for _ in 0..10_000 {
            for i in 0..w.n_allies() {
                let me = w.units[i];
                let targets: Vec<u8> = (w.n_allies()..w.units.len())
                    .filter(|&e| w.units[e].alive() && me.pos.dist(w.units[e].pos) <= 6.0)
                    .map(|e| e as u8)
                    .collect();
                w.units[i].command = match rng.random_range(0..6) {
                    0 => Command::Idle,
                    k @ 1..=4 => Command::Move(me.pos + crate::combat::DIRECTIONS[k - 1] * 2.0),
                    _ => targets
                        .get(rng.random_range(0..targets.len().max(1)))
                        .map_or(Command::Idle, |&t| Command::Attack(t)),
                };
            }
            for _ in 0..8 {
                w.tick(&mut rng);
                let o = deepest_overlap(&w);
                worst = worst.max(o);
            }
            steps_in_episode += 1;
            if w.alive(Team::Ally) == 0 || w.alive(Team::Enemy) == 0 || steps_in_episode == 120 {
                w.reset(&mut rng);
                steps_in_episode = 0;
            }
        }
        assert!(worst < 1e-3, "units overlapped by {:.2}% of their contact distance", 100.0 * worst);
    }

    #[test]
    fn same_seed_same_trajectory() {
        let run = || {
            let mut w = World::new(MapId::EightMarines.scenario(), 4, true, CombatOptions::default());
            let mut rng = env_rng(3, 0);
            w.reset(&mut rng);
            for i in 0..w.n_allies() {
                w.units[i].command = Command::Move(Vec2::new(20.0, 16.0));
            }
            for _ in 0..400 {
                w.tick(&mut rng);
            }
            w.units.iter().map(|u| (u.pos.x.to_bits(), u.pos.y.to_bits(), u.hp.to_bits())).collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn an_enemy_with_nobody_in_scan_range_walks_to_the_attack_point() {
        static M: [Vec2; 1] = [Vec2::new(5.0, 12.0)];
        static Z: [Vec2; 1] = [Vec2::new(16.0, 19.0)];
        let mut w = duel(&M, UnitKind::Zealot, &Z);
        let point = Vec2::new(16.0, 14.0);
        w.units[1].command = Command::AttackMove(point);
        let mut rng = env_rng(0, 0);
        for _ in 0..40 {
            w.tick(&mut rng);
        }
        // 5 map units at 3.15/s take 26 ticks; the marine (11 away) is never in scan range.
        assert_eq!(w.units[1].target, None);
        assert!(w.units[1].pos.dist(point) < 1e-4, "{:?}", w.units[1].pos);
    }

    #[test]
    fn move_arrives_exactly() {
        static M: [Vec2; 1] = [Vec2::new(10.0, 16.0)];
        static Z: [Vec2; 1] = [Vec2::new(25.0, 16.0)];
        let mut w = duel(&M, UnitKind::Zealot, &Z);
        w.units[1].command = Command::Idle;
        w.units[0].command = Command::Move(Vec2::new(11.0, 17.0));
        let mut rng = env_rng(0, 0);
        for _ in 0..16 {
            w.tick(&mut rng);
        }
        assert!(w.units[0].pos.dist(Vec2::new(11.0, 17.0)) < 1e-5);
    }
}

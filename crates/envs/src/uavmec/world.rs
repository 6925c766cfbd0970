//! The simulated world of one UAV-MEC episode and its slot dynamics (uavmec.md §11's step
//! order): move the UAVs, move the users, update link states, resolve associations, draw
//! arrivals, then serve every uplink, UAV CPU and user CPU through the slot.

use rand::Rng;
use rand_distr::StandardNormal;

use super::UavMecConfig;
use super::channel::{Radio, elevation_deg, next_link_state};
use super::energy::{compute_energy, flight_power};
use super::maps::{AREA, Start, UserLayout};
use super::server::{Outcome, Server};
use super::tally::{Ledger, Tally, class_index};
use super::tasks::{Bursts, Class, Task, poisson};
use crate::seeding::{EnvRng, env_rng};

/// Most UAVs a configuration may have.
pub const MAX_UAVS: usize = 8;
/// Most users a configuration may have.
pub const MAX_USERS: usize = 64;
/// Most hotspots a layout may have.
pub const MAX_HOTSPOTS: usize = 8;
/// Slot length Δt, seconds.
pub const SLOT: f64 = 1.0;
/// UAV cruise speed, m/s (15 m per slot).
pub const UAV_SPEED: f64 = 15.0;
/// Pairs of UAVs closer than this (metres, horizontally) collide.
pub const SAFE_DISTANCE: f64 = 20.0;
/// Probability that a link keeps its LoS/NLoS state from one slot to the next (κ).
pub const LINK_PERSISTENCE: f64 = 0.8;
/// UAV CPU frequency f_U, Hz.
pub const UAV_CPU_HZ: f64 = 10e9;
/// User CPU frequency f_L, Hz.
pub const USER_CPU_HZ: f64 = 1e9;
/// UAV effective switched capacitance κ_U (1e-28: 100 W at full load; uavmec.md §4.4 notes
/// that the common 1e-27 gives 1 kW at 10 GHz).
pub const UAV_KAPPA: f64 = 1e-28;
/// Most users one UAV serves at once (K_max).
pub const MAX_ASSOCIATED: usize = 4;
/// Gauss–Markov memory m of the users' speed and heading.
const MOBILITY_MEMORY: f64 = 0.5;
/// Gauss–Markov heading noise std, radians.
const HEADING_STD: f64 = 0.5;
/// Tasks a user's uplink or own CPU can hold.
const USER_QUEUE: usize = 32;
/// Tasks a UAV's CPU queue can hold.
const UAV_QUEUE: usize = 128;

/// The 8 headings of a move (N, NE, E, SE, S, SW, W, NW) as unit vectors; move 0 hovers.
pub const HEADINGS: [(f64, f64); 8] = {
    const D: f64 = std::f64::consts::FRAC_1_SQRT_2;
    [(0.0, 1.0), (D, D), (1.0, 0.0), (D, -D), (0.0, -1.0), (-D, -D), (-1.0, 0.0), (-D, D)]
};
/// Number of moves: hover and the 8 headings.
pub const N_MOVES: usize = 9;

/// Reference energy E_ref: one slot of hovering, J (168.5 J).
pub fn energy_ref() -> f64 {
    flight_power(0.0) * SLOT
}

/// Position after `movement` from `(x, y)`.
pub fn moved(x: f64, y: f64, movement: usize) -> (f64, f64) {
    match movement {
        0 => (x, y),
        m => (x + UAV_SPEED * SLOT * HEADINGS[m - 1].0, y + UAV_SPEED * SLOT * HEADINGS[m - 1].1),
    }
}

/// Whether a position lies in the area.
pub fn inside(x: f64, y: f64) -> bool {
    (0.0..=AREA).contains(&x) && (0.0..=AREA).contains(&y)
}

/// One UAV.
#[derive(Debug, Clone)]
pub struct Uav {
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Its last move.
    pub last_move: usize,
    /// Its CPU and the offloaded tasks queued at it.
    pub cpu: Server,
    /// Users associated with it this slot.
    pub associated: usize,
    /// Energy spent this episode (flight and computing), J.
    pub energy: f64,
    /// CPU busy time this episode, s.
    pub busy: f64,
}

/// One ground user.
#[derive(Debug, Clone)]
pub struct User {
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    speed: f64,
    heading: f64,
    mean_heading: f64,
    /// Hotspot whose burst state drives its LS arrivals.
    pub group: usize,
    /// Its uplink and the tasks waiting to be offloaded.
    pub uplink: Server,
    /// Its own CPU and the LT tasks it keeps.
    pub local: Server,
    /// The UAV serving it this slot.
    pub assoc: Option<usize>,
    /// LS tasks it generated in the last slot.
    pub ls_arrivals: u32,
}

impl User {
    /// Bits of LT tasks waiting at it (to upload or to compute).
    pub fn lt_bits(&self) -> f64 {
        let lt = |s: &Server| s.tasks().iter().filter(|k| k.class == Class::Lt).map(|k| k.bits).sum::<f64>();
        lt(&self.uplink) + lt(&self.local)
    }
}

/// What one slot produced, for the reward.
#[derive(Debug, Clone, Copy, Default)]
pub struct SlotReport {
    /// Value of the tasks done minus the cost of those failed in the slot.
    pub task_value: f64,
    /// Energy the UAVs spent in the slot, J.
    pub energy: f64,
    /// Collision pairs after the move.
    pub collisions: usize,
}

/// The state of one episode.
#[derive(Debug, Clone)]
pub struct World {
    /// Its options.
    pub config: UavMecConfig,
    /// The link budget.
    pub radio: Radio,
    /// The fleet.
    pub uavs: Vec<Uav>,
    /// The users.
    pub users: Vec<User>,
    /// Link state (true = LoS) of every UAV–user pair, UAV-major `[M × N]`.
    pub los: Vec<bool>,
    /// Horizontal distance of every UAV–user pair this slot, metres, `[M × N]`.
    distances: Vec<f64>,
    /// Hotspot centres (empty for a uniform layout).
    pub hotspots: Vec<(f64, f64)>,
    /// Burst state of each hotspot's LS arrivals.
    pub burst_on: Vec<bool>,
    /// Slots simulated so far.
    pub slot: usize,
    /// The episode's task bookkeeping.
    pub tally: Tally,
    /// Each user's LS tasks that missed their deadline in the last slot.
    pub ls_failures: Vec<u32>,
    /// Uplink rate of each user this slot, bit/s (0 when no UAV serves it).
    rates: Vec<f64>,
    /// Value of the tasks done minus the cost of those failed, this slot.
    slot_value: f64,
    mobility: EnvRng,
    arrivals: EnvRng,
    channel: EnvRng,
}

impl World {
    /// An empty world for `config`; [`World::reset`] fills it.
    pub fn new(config: UavMecConfig) -> Self {
        let (m, n) = (config.spec.n_uavs, config.spec.n_users);
        let uav = Uav {
            x: 0.0,
            y: 0.0,
            last_move: 0,
            cpu: Server::with_capacity(UAV_QUEUE),
            associated: 0,
            energy: 0.0,
            busy: 0.0,
        };
        let user = User {
            x: 0.0,
            y: 0.0,
            speed: 0.0,
            heading: 0.0,
            mean_heading: 0.0,
            group: 0,
            uplink: Server::with_capacity(USER_QUEUE),
            local: Server::with_capacity(USER_QUEUE),
            assoc: None,
            ls_arrivals: 0,
        };
        World {
            config,
            radio: Radio::new(config.spec.channel),
            uavs: vec![uav; m],
            users: vec![user; n],
            los: vec![false; m * n],
            distances: vec![0.0; m * n],
            hotspots: Vec::with_capacity(MAX_HOTSPOTS),
            burst_on: Vec::with_capacity(MAX_HOTSPOTS),
            slot: 0,
            tally: Tally::default(),
            ls_failures: vec![0; n],
            rates: vec![0.0; n],
            slot_value: 0.0,
            mobility: env_rng(0, 0),
            arrivals: env_rng(0, 1),
            channel: env_rng(0, 2),
        }
    }

    /// Starts an episode determined by `seed`: places users and UAVs, draws link states.
    pub fn reset(&mut self, seed: u64) {
        (self.mobility, self.arrivals, self.channel) = (env_rng(seed, 0), env_rng(seed, 1), env_rng(seed, 2));
        let spec = self.config.spec;
        let rng = &mut self.mobility;
        self.hotspots.clear();
        self.burst_on.clear();
        let (count, radius, clustered) = match spec.layout {
            UserLayout::Uniform => (0, 0.0, 0),
            UserLayout::Hotspots { count, radius, clustered } => (count.min(MAX_HOTSPOTS), radius, clustered),
        };
        for _ in 0..count {
            self.hotspots
                .push((rng.random_range(0.1 * AREA..0.9 * AREA), rng.random_range(0.1 * AREA..0.9 * AREA)));
            self.burst_on.push(false);
        }
        for (i, user) in self.users.iter_mut().enumerate() {
            (user.x, user.y) = if i < clustered && count > 0 {
                let (cx, cy) = self.hotspots[i % count];
                let (r, a) =
                    (radius * rng.random::<f64>().sqrt(), rng.random_range(0.0..std::f64::consts::TAU));
                ((cx + r * a.cos()).clamp(0.0, AREA), (cy + r * a.sin()).clamp(0.0, AREA))
            } else {
                (rng.random_range(0.0..AREA), rng.random_range(0.0..AREA))
            };
            user.group = nearest(&self.hotspots, user.x, user.y);
            user.speed = spec.mean_speed;
            user.heading = rng.random_range(0.0..std::f64::consts::TAU);
            user.mean_heading = user.heading;
            user.uplink.clear();
            user.local.clear();
            (user.assoc, user.ls_arrivals) = (None, 0);
        }
        for (k, uav) in self.uavs.iter_mut().enumerate() {
            (uav.x, uav.y) = match spec.start {
                Start::Central => {
                    (rng.random_range(0.1 * AREA..0.9 * AREA), rng.random_range(0.1 * AREA..0.9 * AREA))
                }
                Start::Pad => (30.0 + 30.0 * k as f64, 30.0),
            };
            (uav.last_move, uav.associated, uav.energy, uav.busy) = (0, 0, 0.0, 0.0);
            uav.cpu.clear();
        }
        let n = self.users.len();
        for (pair, los) in self.los.iter_mut().enumerate() {
            let p = self
                .radio
                .class
                .p_los(elevation_deg(distance(&self.uavs[pair / n], &self.users[pair % n]), spec.altitude));
            *los = self.channel.random::<f64>() < p;
        }
        self.slot = 0;
        self.tally = Tally::default();
        self.ls_failures.fill(0);
        // The first observation reads these distances: without this they were the last
        // episode's, so an episode depended on what the env played before it.
        self.measure();
    }

    /// Horizontal distance from UAV `u` to user `n`, metres, as of the last slot (or reset).
    pub fn distance(&self, u: usize, n: usize) -> f64 {
        self.distances[u * self.users.len() + n]
    }

    /// Recomputes every UAV–user distance.
    fn measure(&mut self) {
        let n = self.users.len();
        for (pair, d) in self.distances.iter_mut().enumerate() {
            *d = distance(&self.uavs[pair / n], &self.users[pair % n]);
        }
    }

    /// Rate, bit/s, that user `n` would get from UAV `u` on a 1/K_max share of its bandwidth.
    pub fn expected_rate(&self, u: usize, n: usize) -> f64 {
        self.link_rate(u, n, MAX_ASSOCIATED)
    }

    fn link_rate(&self, u: usize, n: usize, sharing: usize) -> f64 {
        let los = self.los[u * self.users.len() + n];
        let loss = self.radio.path_loss_db(self.distance(u, n), self.config.spec.altitude, los);
        self.radio.rate(self.radio.uav_bandwidth_hz / sharing.max(1) as f64, loss)
    }

    /// Simulates one slot: UAV `u` makes move `moves[u]` (legal) and admits the users `n` with
    /// `admitted[u · N + n]` (in its service range).
    pub fn step(&mut self, moves: &[usize], admitted: &[bool]) -> SlotReport {
        let mut report = SlotReport::default();
        for (uav, &movement) in self.uavs.iter_mut().zip(moves) {
            let (x, y) = moved(uav.x, uav.y, movement);
            if inside(x, y) {
                (uav.x, uav.y) = (x, y);
            }
            uav.last_move = movement;
            let energy = flight_power(if movement == 0 { 0.0 } else { UAV_SPEED }) * SLOT;
            uav.energy += energy;
            report.energy += energy;
        }
        report.collisions = self.collision_pairs();
        self.tally.collisions += report.collisions as u64;
        self.move_users();
        self.update_links();
        self.associate(admitted);
        self.slot_value = 0.0;
        self.ls_failures.fill(0);
        self.draw_arrivals();
        report.energy += self.serve();
        report.task_value = self.slot_value;
        self.slot += 1;
        report
    }

    fn collision_pairs(&self) -> usize {
        let mut pairs = 0;
        for (i, a) in self.uavs.iter().enumerate() {
            for b in &self.uavs[i + 1..] {
                pairs +=
                    usize::from((a.x - b.x).powi(2) + (a.y - b.y).powi(2) < SAFE_DISTANCE * SAFE_DISTANCE);
            }
        }
        pairs
    }

    fn move_users(&mut self) {
        let spec = self.config.spec;
        let (m, noise) = (MOBILITY_MEMORY, (1.0 - MOBILITY_MEMORY * MOBILITY_MEMORY).sqrt());
        for user in &mut self.users {
            let (ev, eh): (f64, f64) =
                (self.mobility.sample(StandardNormal), self.mobility.sample(StandardNormal));
            user.speed =
                (m * user.speed + (1.0 - m) * spec.mean_speed + noise * spec.speed_std * ev).max(0.0);
            user.heading = m * user.heading + (1.0 - m) * user.mean_heading + noise * HEADING_STD * eh;
            let (mut x, mut y) = (
                user.x + user.speed * SLOT * user.heading.cos(),
                user.y + user.speed * SLOT * user.heading.sin(),
            );
            if !(0.0..=AREA).contains(&x) {
                x = x.clamp(0.0, AREA) * 2.0 - x;
                user.heading = std::f64::consts::PI - user.heading;
                user.mean_heading = user.heading;
            }
            if !(0.0..=AREA).contains(&y) {
                y = y.clamp(0.0, AREA) * 2.0 - y;
                user.heading = -user.heading;
                user.mean_heading = user.heading;
            }
            (user.x, user.y) = (x.clamp(0.0, AREA), y.clamp(0.0, AREA));
        }
    }

    fn update_links(&mut self) {
        self.measure();
        for pair in 0..self.los.len() {
            let r = self.distances[pair];
            let p = self.radio.class.p_los(elevation_deg(r, self.config.spec.altitude));
            self.los[pair] = next_link_state(&mut self.channel, self.los[pair], p, LINK_PERSISTENCE);
        }
    }

    /// Each user goes to the admitting UAV in service range with the lowest path loss (ties to
    /// the lower index); an upload whose UAV changed restarts from its first bit.
    fn associate(&mut self, admitted: &[bool]) {
        let (n, spec) = (self.users.len(), self.config.spec);
        for uav in &mut self.uavs {
            uav.associated = 0;
        }
        for i in 0..n {
            let mut best: Option<(usize, f64)> = None;
            for u in 0..self.uavs.len() {
                let r = self.distance(u, i);
                if admitted[u * n + i] && r <= spec.service_radius {
                    let loss = self.radio.path_loss_db(r, spec.altitude, self.los[u * n + i]);
                    if best.is_none_or(|(_, l)| loss < l) {
                        best = Some((u, loss));
                    }
                }
            }
            let assoc = best.map(|(u, _)| u);
            let user = &mut self.users[i];
            if assoc != user.assoc {
                user.uplink.restart(|k| k.bits);
            }
            user.assoc = assoc;
            if let Some(u) = assoc {
                self.uavs[u].associated += 1;
            }
        }
        for i in 0..n {
            self.rates[i] =
                self.users[i].assoc.map_or(0.0, |u| self.link_rate(u, i, self.uavs[u].associated));
        }
    }

    fn draw_arrivals(&mut self) {
        let config = self.config;
        for on in &mut self.burst_on {
            *on = config.spec.bursts && Bursts::next(&mut self.arrivals, *on);
        }
        let t0 = self.slot as f64 * SLOT;
        let mut ledger = Ledger {
            config: &config,
            tally: &mut self.tally,
            ls_failures: &mut self.ls_failures,
            value: &mut self.slot_value,
        };
        for (i, user) in self.users.iter_mut().enumerate() {
            let burst = if config.spec.bursts { Bursts::multiplier(self.burst_on[user.group]) } else { 1.0 };
            let n_ls = poisson(&mut self.arrivals, config.arrival_rate * config.ls_share * burst);
            let n_lt = poisson(&mut self.arrivals, config.arrival_rate * (1.0 - config.ls_share));
            user.ls_arrivals = n_ls as u32;
            for k in 0..n_ls + n_lt {
                let (class, params) =
                    if k < n_ls { (Class::Ls, &config.ls) } else { (Class::Lt, &config.lt) };
                let at = t0 + self.arrivals.random::<f64>() * SLOT;
                let task = Task::draw(&mut self.arrivals, class, params, i as u16, at);
                ledger.tally.generated[class_index(class)] += 1;
                // LT tasks of a user no UAV serves now stay with it, computed locally.
                let queued = if class == Class::Lt && user.assoc.is_none() {
                    user.local.push(Task { work: task.cycles, ..task })
                } else {
                    user.uplink.push(task)
                };
                if let Err(task) = queued {
                    ledger.failed(&task);
                }
            }
        }
    }

    /// Serves every uplink, then every UAV CPU (which gets this slot's finished uploads), then
    /// every user CPU through the slot; returns the UAVs' computing energy, J.
    fn serve(&mut self) -> f64 {
        let (t0, t1) = (self.slot as f64 * SLOT, (self.slot + 1) as f64 * SLOT);
        let config = self.config;
        let mut ledger = Ledger {
            config: &config,
            tally: &mut self.tally,
            ls_failures: &mut self.ls_failures,
            value: &mut self.slot_value,
        };
        let uavs = &mut self.uavs;
        for (user, &rate) in self.users.iter_mut().zip(&self.rates) {
            let assoc = user.assoc;
            user.uplink.run(t0, t1, rate, |task, outcome| match (outcome, assoc) {
                (Outcome::Done(at), Some(u)) => {
                    if let Err(task) = uavs[u].cpu.push(Task { ready: at, work: task.cycles, ..task }) {
                        ledger.failed(&task);
                    }
                }
                _ => ledger.failed(&task),
            });
            user.local.run(t0, t1, USER_CPU_HZ, |task, outcome| match outcome {
                Outcome::Done(at) => ledger.done(&task, at),
                Outcome::Expired => ledger.failed(&task),
            });
        }
        let mut energy = 0.0;
        for uav in uavs.iter_mut() {
            let busy = uav.cpu.run(t0, t1, UAV_CPU_HZ, |task, outcome| match outcome {
                Outcome::Done(at) => ledger.done(&task, at),
                Outcome::Expired => ledger.failed(&task),
            });
            let spent = compute_energy(UAV_KAPPA, UAV_CPU_HZ, busy * UAV_CPU_HZ);
            (uav.busy, uav.energy, energy) = (uav.busy + busy, uav.energy + spent, energy + spent);
        }
        energy
    }

    /// Ends the episode's bookkeeping: tasks still pending whose deadline lies after the last
    /// slot are neither successes nor failures, so they leave the generated count (uavmec.md §8).
    pub fn settle(&mut self) {
        let end = self.slot as f64 * SLOT;
        let mut pending = [0u64; 2];
        let mut count = |s: &Server| {
            for task in s.tasks().iter().filter(|k| k.deadline > end) {
                pending[class_index(task.class)] += 1;
            }
        };
        for user in &self.users {
            count(&user.uplink);
            count(&user.local);
        }
        for uav in &self.uavs {
            count(&uav.cpu);
        }
        for (generated, pending) in self.tally.generated.iter_mut().zip(pending) {
            *generated -= pending;
        }
    }
}

fn distance(uav: &Uav, user: &User) -> f64 {
    ((uav.x - user.x).powi(2) + (uav.y - user.y).powi(2)).sqrt()
}

/// Index of the hotspot nearest to `(x, y)` (0 when there are none).
fn nearest(hotspots: &[(f64, f64)], x: f64, y: f64) -> usize {
    let d = |&(hx, hy): &(f64, f64)| (hx - x).hypot(hy - y);
    (0..hotspots.len()).min_by(|&a, &b| d(&hotspots[a]).total_cmp(&d(&hotspots[b]))).unwrap_or(0)
}

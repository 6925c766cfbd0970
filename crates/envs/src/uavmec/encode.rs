//! What the UAVs perceive and decide (uavmec.md §5–6): the visible users in each UAV's slots,
//! the lossy inter-UAV messages, observation, state and action layouts, masks and decoding.
//!
//! Deviations from uavmec.md, all to fit one discrete action per agent with a mask: admission
//! flags cover the first [`K_ADMIT`] = 4 = K_max user slots (so the K_max cap never binds), giving
//! 9 × 2⁴ = 144 actions; user slots show the LS tasks a user generated and failed in the last slot
//! instead of its pending LS count and slack, because an LS deadline (≤ 50 ms) ends long before
//! the next decision, so pending LS work is almost always zero when a UAV observes.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::UavMecConfig;
use super::maps::AREA;
use super::tasks::Class;
use super::world::{MAX_ASSOCIATED, N_MOVES, SLOT, UAV_CPU_HZ, World, energy_ref, inside, moved};
use crate::seeding::{EnvRng, env_rng};

/// User slots per observation.
pub const K_OBS: usize = 6;
/// Leading user slots that carry an admission flag.
pub const K_ADMIT: usize = 4;
/// Actions per UAV: move × admission subset.
pub const N_ACTIONS: usize = N_MOVES << K_ADMIT;
/// Own-status features.
const OWN: usize = 8;
/// Features per user slot.
const USER: usize = 10;
/// Features per teammate message.
const PEER: usize = 8;
/// Features per UAV in the global state.
const STATE_UAV: usize = 6;
/// Features per user in the global state.
const STATE_USER: usize = 6;
/// Marks an empty user slot.
const EMPTY: u16 = u16::MAX;
/// Counts in observations are clipped at this many tasks.
const COUNT_CAP: f32 = 5.0;
/// LT bits in observations are scaled by this (5 Mbit).
const LT_BITS_SCALE: f64 = 5e6;

/// Length of one UAV's observation with `m` UAVs.
pub fn obs_dim(m: usize) -> usize {
    OWN + K_OBS * USER + (m - 1) * PEER
}

/// Length of the global state with `m` UAVs and `n` users.
pub fn state_dim(m: usize, n: usize) -> usize {
    m * STATE_UAV + n * STATE_USER + 1
}

/// Move and admission bits of action `a`.
pub fn split_action(a: usize) -> (usize, usize) {
    (a >> K_ADMIT, a & ((1 << K_ADMIT) - 1))
}

/// What a UAV broadcasts each slot.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Message {
    x: f32,
    y: f32,
    ls_backlog: f32,
    lt_backlog: f32,
    associated: f32,
    last_move: f32,
}

/// Per-episode perception state: visibility, user slots, inboxes, the noise stream.
#[derive(Debug, Clone)]
pub struct Perception {
    config: UavMecConfig,
    /// Whether UAV u sees user n this slot, `[M × N]`.
    pub visible: Vec<bool>,
    /// The users in each UAV's slots, `[M × K_OBS]`, most urgent first.
    slots: Vec<u16>,
    scratch: Vec<(u32, f64, u16)>,
    /// Last message received by UAV i from UAV j, receiver-major `[M × M]`.
    inbox: Vec<Message>,
    /// Slots since that message arrived.
    age: Vec<u32>,
    /// Whether it arrived in the last slot.
    fresh: Vec<bool>,
    noise: Option<Normal<f32>>,
    rng: EnvRng,
    /// Best rate a user can get (LoS right below on a 1/K_max share), bit/s.
    rate_scale: f64,
}

impl Perception {
    /// Perception for `config` (empty until [`Perception::reset`]).
    pub fn new(config: UavMecConfig, world: &World) -> Self {
        let (m, n) = (config.spec.n_uavs, config.spec.n_users);
        let loss = world.radio.path_loss_db(0.0, config.spec.altitude, true);
        Perception {
            config,
            visible: vec![false; m * n],
            slots: vec![EMPTY; m * K_OBS],
            scratch: Vec::with_capacity(n),
            inbox: vec![Message::default(); m * m],
            age: vec![0; m * m],
            fresh: vec![false; m * m],
            noise: (config.noise > 0.0).then(|| Normal::new(0.0, config.noise).expect("validated σ")),
            rng: env_rng(0, 3),
            rate_scale: world.radio.rate(world.radio.uav_bandwidth_hz / MAX_ASSOCIATED as f64, loss),
        }
    }

    /// Starts an episode: every inbox holds its sender's true first message.
    pub fn reset(&mut self, seed: u64, world: &World) {
        self.rng = env_rng(seed, 3);
        let m = world.uavs.len();
        for i in 0..m * m {
            (self.inbox[i], self.age[i], self.fresh[i]) = (message(world, i % m), 0, true);
        }
        self.perceive(world);
    }

    /// After a slot: draws visibility, fills the slots and delivers messages (each lost with
    /// probability p).
    pub fn observe(&mut self, world: &World) {
        let m = world.uavs.len();
        for i in 0..m * m {
            if i / m == i % m {
                continue;
            }
            if self.rng.random::<f64>() >= self.config.message_loss {
                (self.inbox[i], self.age[i], self.fresh[i]) = (message(world, i % m), 0, true);
            } else {
                (self.age[i], self.fresh[i]) = (self.age[i] + 1, false);
            }
        }
        self.perceive(world);
    }

    fn perceive(&mut self, world: &World) {
        let (n, spec) = (world.users.len(), self.config.spec);
        for u in 0..world.uavs.len() {
            self.scratch.clear();
            for i in 0..n {
                let r = world.distance(u, i);
                let seen = r <= spec.sensing_radius
                    && (world.los[u * n + i] || self.rng.random::<f64>() >= spec.occlusion);
                self.visible[u * n + i] = seen;
                if seen {
                    self.scratch.push((world.users[i].ls_arrivals, r, i as u16));
                }
            }
            self.scratch.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
            let slots = &mut self.slots[u * K_OBS..(u + 1) * K_OBS];
            slots.fill(EMPTY);
            for (slot, &(_, _, i)) in slots.iter_mut().zip(&self.scratch) {
                *slot = i;
            }
        }
    }

    /// Whether UAV `receiver`'s last message from `sender` arrived in the last slot.
    pub fn delivered(&self, receiver: usize, sender: usize) -> bool {
        self.fresh[receiver * self.config.spec.n_uavs + sender]
    }

    /// Admission bits UAV `u` may set: slots holding a user within service range.
    pub fn admissible(&self, world: &World, u: usize) -> usize {
        let slots = &self.slots[u * K_OBS..u * K_OBS + K_ADMIT];
        slots.iter().enumerate().fold(0, |bits, (k, &i)| {
            let ok = i != EMPTY && world.distance(u, usize::from(i)) <= self.config.spec.service_radius;
            bits | (usize::from(ok) << k)
        })
    }

    /// Writes UAV `u`'s `[N_ACTIONS]` mask: moves that stay inside, admission subsets of
    /// [`Perception::admissible`].
    pub fn write_avail(&self, world: &World, u: usize, avail: &mut [bool]) {
        let allowed = self.admissible(world, u);
        let uav = &world.uavs[u];
        for (movement, row) in avail.chunks_exact_mut(1 << K_ADMIT).enumerate() {
            let (x, y) = moved(uav.x, uav.y, movement);
            let legal = inside(x, y);
            for (bits, ok) in row.iter_mut().enumerate() {
                *ok = legal && bits & !allowed == 0;
            }
        }
    }

    /// Decodes UAV `u`'s action: marks the users it admits in its row of `admitted` (`[N]`)
    /// and returns its move.
    pub fn decode(&self, u: usize, action: usize, admitted: &mut [bool]) -> usize {
        let (movement, bits) = split_action(action);
        admitted.fill(false);
        for (k, &i) in self.slots[u * K_OBS..u * K_OBS + K_ADMIT].iter().enumerate() {
            if bits >> k & 1 == 1 && i != EMPTY {
                admitted[usize::from(i)] = true;
            }
        }
        movement
    }

    /// Writes UAV `u`'s observation (`[obs_dim]`): own status (x, y, LS and LT backlog, load,
    /// energy, time, last move); [`K_OBS`] user slots (visible, dx, dy, expected rate, LS
    /// arrivals and failures of the last slot, LT bits waiting, LoS, served by me, served by
    /// another UAV; all zero when empty); and per teammate its last message (fresh, age, x, y,
    /// LS and LT backlog, load, last move). Noise σ perturbs every continuous user and teammate
    /// feature, not flags, ages or the UAV's own status.
    pub fn write_obs(&mut self, world: &World, u: usize, out: &mut [f32]) {
        let (spec, n, m) = (self.config.spec, world.users.len(), world.uavs.len());
        let uav = &world.uavs[u];
        let own = message(world, u);
        let horizon = (self.config.episode_limit as f64 * energy_ref()) as f32;
        out[..OWN].copy_from_slice(&[
            own.x,
            own.y,
            own.ls_backlog,
            own.lt_backlog,
            own.associated,
            (uav.energy as f32 / horizon).min(1.0),
            world.slot as f32 / self.config.episode_limit as f32,
            own.last_move,
        ]);
        let mut at = OWN;
        for k in 0..K_OBS {
            let row = &mut out[at..at + USER];
            at += USER;
            let i = self.slots[u * K_OBS + k];
            if i == EMPTY {
                row.fill(0.0);
                continue;
            }
            let i = usize::from(i);
            let user = &world.users[i];
            let r_s = spec.sensing_radius;
            let clean = [
                ((user.x - uav.x) / r_s) as f32,
                ((user.y - uav.y) / r_s) as f32,
                (world.expected_rate(u, i) / self.rate_scale) as f32,
                (user.ls_arrivals as f32).min(COUNT_CAP) / COUNT_CAP,
                (world.ls_failures[i] as f32).min(COUNT_CAP) / COUNT_CAP,
                (user.lt_bits() / LT_BITS_SCALE).min(1.0) as f32,
            ];
            let lo = [-1.0, -1.0, 0.0, 0.0, 0.0, 0.0];
            row[0] = 1.0;
            for (j, (&x, &low)) in clean.iter().zip(&lo).enumerate() {
                row[1 + j] = self.perturb(x, low, 1.0);
            }
            row[7] = f32::from(u8::from(world.los[u * n + i]));
            row[8] = f32::from(u8::from(user.assoc == Some(u)));
            row[9] = f32::from(u8::from(user.assoc.is_some_and(|v| v != u)));
        }
        for j in (0..m).filter(|&j| j != u) {
            let (msg, slot) = (self.inbox[u * m + j], u * m + j);
            let (fresh, age) = (self.fresh[slot], self.age[slot]);
            let row = &mut out[at..at + PEER];
            at += PEER;
            row[0] = f32::from(u8::from(fresh));
            row[1] = (age.min(10) as f32) / 10.0;
            row[2] = self.perturb(msg.x, 0.0, 1.0);
            row[3] = self.perturb(msg.y, 0.0, 1.0);
            row[4] = self.perturb(msg.ls_backlog, 0.0, 1.0);
            row[5] = self.perturb(msg.lt_backlog, 0.0, 1.0);
            row[6] = self.perturb(msg.associated, 0.0, 1.0);
            row[7] = msg.last_move;
        }
        debug_assert_eq!(at, out.len());
    }

    fn perturb(&mut self, x: f32, lo: f32, hi: f32) -> f32 {
        match &self.noise {
            Some(noise) => (x + noise.sample(&mut self.rng)).clamp(lo, hi),
            None => x,
        }
    }
}

/// UAV `u`'s broadcast: position, backlogs (cycles over one slot of its CPU), load, last move.
fn message(world: &World, u: usize) -> Message {
    let uav = &world.uavs[u];
    let backlog = |class: Class| {
        let cycles: f64 = uav.cpu.tasks().iter().filter(|k| k.class == class).map(|k| k.work).sum();
        (cycles / (UAV_CPU_HZ * SLOT)).min(1.0) as f32
    };
    Message {
        x: (uav.x / AREA) as f32,
        y: (uav.y / AREA) as f32,
        ls_backlog: backlog(Class::Ls),
        lt_backlog: backlog(Class::Lt),
        associated: uav.associated as f32 / MAX_ASSOCIATED as f32,
        last_move: uav.last_move as f32 / (N_MOVES - 1) as f32,
    }
}

/// Writes the clean global state (`[state_dim]`): every UAV's status, every user's position,
/// LS arrivals and failures of the last slot, LT bits waiting and server, and the time.
pub fn write_state(world: &World, out: &mut [f32]) {
    let (m, horizon) = (world.uavs.len() as f32, (world.config.episode_limit as f64 * energy_ref()) as f32);
    let mut at = 0;
    for (u, uav) in world.uavs.iter().enumerate() {
        let msg = message(world, u);
        out[at..at + STATE_UAV].copy_from_slice(&[
            msg.x,
            msg.y,
            msg.ls_backlog,
            msg.lt_backlog,
            msg.associated,
            (uav.energy as f32 / horizon).min(1.0),
        ]);
        at += STATE_UAV;
    }
    for (i, user) in world.users.iter().enumerate() {
        out[at..at + STATE_USER].copy_from_slice(&[
            (user.x / AREA) as f32,
            (user.y / AREA) as f32,
            (user.ls_arrivals as f32).min(COUNT_CAP) / COUNT_CAP,
            (world.ls_failures[i] as f32).min(COUNT_CAP) / COUNT_CAP,
            (user.lt_bits() / LT_BITS_SCALE).min(1.0) as f32,
            user.assoc.map_or(0.0, |u| (u + 1) as f32 / m),
        ]);
        at += STATE_USER;
    }
    out[at] = world.slot as f32 / world.config.episode_limit as f32;
}

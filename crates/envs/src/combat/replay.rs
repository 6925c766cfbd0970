//! Replays SMAClite's recorded episodes (the `smaclite-trajectories/1` format of
//! `shared/fixtures/smaclite_trajectories.md`) on this simulator and reports the first
//! difference: the tests and the `smaclite_replay` example run this.
//!
//! Each episode runs freely from `reset(seed)` on its recorded actions, with this simulator's
//! own PCG64 shuffle: after every world tick the shuffle order, the tick reward and every unit's
//! position, velocity (and whether it is float32), preferred velocity, hp, shield, cooldowns,
//! energy, healing, target and liveness must equal the record bit for bit; at reset and after
//! every step the masks, observations, state, reward, `done`, `won` and the driver's truncation
//! at SMAC's limit must too. Unit rows are compared in the record's uids (agents
//! `0..n_agents`, then enemies `n_agents + id_in_faction`).

use std::fmt;

use serde::Deserialize;
use serde::de::IgnoredAny;

use super::EnemyAi;
use super::encode::{self, Encoder, Layout};
use super::json::Json;
use super::map::MapInfo;
use super::num::Vec2n;
use super::world::{Command, World};
use crate::seeding::env_rng;

/// A fixture file.
#[derive(Debug, Clone, Deserialize)]
pub struct Fixture {
    /// `smaclite-trajectories/1`.
    pub format: String,
    /// The recorded episodes.
    pub episodes: Vec<Episode>,
}

/// One recorded episode.
#[derive(Debug, Clone, Deserialize)]
pub struct Episode {
    /// Map name.
    pub map: String,
    /// The exact map JSON SMAClite loaded.
    pub map_json: Json,
    /// `env.reset(seed=...)`.
    pub reset_seed: u64,
    /// The driver's step limit.
    pub episode_limit: usize,
    /// The policy that chose the actions (for messages).
    pub policy: String,
    /// SMAClite's `max_reward`.
    pub max_reward: f64,
    /// uid → SMAClite's placement id.
    pub units: Vec<UnitInfo>,
    /// The state after reset.
    pub reset: Reset,
    /// The env steps.
    pub steps: Vec<Step>,
}

/// A unit's identities.
#[derive(Debug, Clone, Deserialize)]
pub struct UnitInfo {
    /// The record's id.
    pub uid: usize,
    /// SMAClite's placement id (this simulator's unit index).
    pub smaclite_id: usize,
}

/// One unit's recorded state: the fields of `conventions.unit_fields` (nulls for the preferred
/// velocity of units not alive at the tick's start).
pub type Row = Vec<Option<f64>>;

/// A recorded command: kind, target uid, x, y.
pub type Cmd = (String, i64, Option<f64>, Option<f64>);

/// The state right after reset.
#[derive(Debug, Clone, Deserialize)]
pub struct Reset {
    /// Unit rows by uid.
    pub units: Vec<Row>,
    /// Masks.
    pub avail: Vec<Vec<u8>>,
    /// Observations.
    pub obs: Vec<Vec<f32>>,
    /// State.
    pub state: Vec<f32>,
}

/// One recorded env step.
#[derive(Debug, Clone, Deserialize)]
pub struct Step {
    /// Actions by agent.
    pub actions: Vec<usize>,
    /// The masks they were chosen from.
    pub avail: Vec<Vec<u8>>,
    /// The 8 world ticks.
    pub ticks: Vec<Tick>,
    /// The scaled step reward.
    pub reward: f64,
    /// `done`.
    pub done: bool,
    /// `info["battle_won"]`.
    pub won: bool,
    /// The driver's step limit was hit.
    pub truncated: bool,
    /// Observations after the step.
    pub obs: Vec<Vec<f32>>,
    /// State after the step.
    pub state: Vec<f32>,
}

/// One recorded world tick.
#[derive(Debug, Clone, Deserialize)]
pub struct Tick {
    /// The shuffled order, as uids.
    pub order: Vec<usize>,
    /// The tick's unscaled reward.
    pub reward: f64,
    /// Unit rows by uid, null where unchanged.
    pub units: Vec<Option<Row>>,
    /// First tick of a step: each unit's command (null if not alive).
    pub commands: Option<Vec<Option<Cmd>>>,
    /// Hits and heals (not compared).
    #[serde(default)]
    pub events: IgnoredAny,
}

/// Where a replay first differs from the record.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    /// Episode index.
    pub episode: usize,
    /// Env step (0-based; `None`: at reset).
    pub step: Option<usize>,
    /// World tick within the step (0–7; `None`: after the step).
    pub tick: Option<usize>,
    /// The unit's uid, if a unit differs.
    pub unit: Option<usize>,
    /// What differs.
    pub field: String,
    /// The recorded value.
    pub expected: String,
    /// This simulator's value.
    pub got: String,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "episode {}", self.episode)?;
        match self.step {
            Some(s) => write!(f, ", step {s}")?,
            None => write!(f, ", reset")?,
        }
        if let Some(t) = self.tick {
            write!(f, ", tick {t}")?;
        }
        if let Some(u) = self.unit {
            write!(f, ", unit {u}")?;
        }
        write!(f, ": {} is {} in SMAClite, {} here", self.field, self.expected, self.got)
    }
}

/// Where a comparison happens.
#[derive(Clone, Copy)]
struct At {
    episode: usize,
    step: Option<usize>,
    tick: Option<usize>,
}

impl At {
    fn differ(
        self,
        unit: Option<usize>,
        field: &str,
        expected: impl fmt::Debug,
        got: impl fmt::Debug,
    ) -> Box<Mismatch> {
        Box::new(Mismatch {
            episode: self.episode,
            step: self.step,
            tick: self.tick,
            unit,
            field: field.to_string(),
            expected: format!("{expected:?}"),
            got: format!("{got:?}"),
        })
    }
}

/// The names of a unit row's fields (`conventions.unit_fields`).
const FIELDS: [&str; 16] = [
    "x",
    "y",
    "vx",
    "vy",
    "vel_f32",
    "pvx",
    "pvy",
    "pref_f32",
    "hp",
    "shield",
    "cooldown",
    "shield_cooldown",
    "energy",
    "healing_available",
    "target",
    "alive",
];

/// Parses a fixture from its JSON text.
pub fn parse(text: &str) -> Result<Fixture, serde_json::Error> {
    serde_json::from_str(text)
}

/// Replays every episode of `fixture`; returns the number of world ticks that matched, or the
/// first mismatch.
pub fn replay_all(fixture: &Fixture) -> Result<usize, Box<Mismatch>> {
    fixture.episodes.iter().enumerate().map(|(k, e)| replay(k, e)).sum()
}

/// One episode's replay (see the module doc); `index` labels mismatches.
pub fn replay(index: usize, episode: &Episode) -> Result<usize, Box<Mismatch>> {
    let at = At { episode: index, step: None, tick: None };
    let map = MapInfo::from_json(&format!("episode {index} map_json"), &episode.map_json, None)
        .map_err(|e| at.differ(None, "map_json", "a valid map", e.to_string()))?;
    let mut world = World::new(map, 0, EnemyAi::AttackMove);
    world.reset(episode.reset_seed, &mut env_rng(0, 0));
    if world.max_reward != episode.max_reward {
        return Err(at.differ(None, "max_reward", episode.max_reward, world.max_reward));
    }
    // uid ↔ unit index.
    let mut unit_of = vec![0; episode.units.len()];
    for u in &episode.units {
        unit_of[u.uid] = u.smaclite_id;
    }
    let mut uid_of = vec![0; unit_of.len()];
    for (uid, &i) in unit_of.iter().enumerate() {
        uid_of[i] = uid;
    }
    let layout = Layout::new(&world);
    let mut views = Views::new(&layout);
    let mut rows: Vec<Row> = episode.reset.units.clone();
    compare_units(at, &world, &unit_of, &uid_of, &rows)?;
    views.write(&layout, &world, &[]);
    views.compare(at, &episode.reset.avail, &episode.reset.obs, &episode.reset.state)?;
    let mut ticks = 0;
    for (s, step) in episode.steps.iter().enumerate() {
        let at = At { step: Some(s), ..at };
        views.write(&layout, &world, &[]);
        compare_avail(at, &views.avail, layout.n_actions, &step.avail)?;
        // Masks were checked above: the recorded actions are legal here.
        world.command_agents(&step.actions);
        if let Some(commands) = step.ticks.first().and_then(|t| t.commands.as_ref()) {
            compare_commands(at, &world, &unit_of, &uid_of, commands)?;
        }
        let mut failure = None;
        let mut k = 0;
        let result = world.step(|w, reward| {
            let at = At { tick: Some(k), ..at };
            let tick = &step.ticks[k];
            k += 1;
            if failure.is_some() {
                return;
            }
            let mut check = || -> Result<(), Box<Mismatch>> {
                let order: Vec<usize> = w.order.iter().map(|&i| uid_of[usize::from(i)]).collect();
                if order != tick.order {
                    return Err(at.differ(None, "order", &tick.order, &order));
                }
                if reward != tick.reward {
                    return Err(at.differ(None, "tick reward", tick.reward, reward));
                }
                for (uid, row) in tick.units.iter().enumerate() {
                    if let Some(row) = row {
                        rows[uid] = row.clone();
                    }
                }
                compare_units(at, w, &unit_of, &uid_of, &rows)
            };
            failure = check().err();
        });
        if let Some(m) = failure {
            return Err(m);
        }
        ticks += step.ticks.len();
        let truncated = !result.done && s + 1 >= episode.episode_limit;
        let outcome = [
            ("reward", result.reward == step.reward),
            ("done", result.done == step.done),
            ("won", result.won == step.won),
        ];
        if let Some((field, _)) = outcome.iter().find(|o| !o.1) {
            let (want, got) = match *field {
                "reward" => (format!("{}", step.reward), format!("{}", result.reward)),
                "done" => (format!("{}", step.done), format!("{}", result.done)),
                _ => (format!("{}", step.won), format!("{}", result.won)),
            };
            return Err(at.differ(None, field, want, got));
        }
        if truncated != step.truncated {
            return Err(at.differ(None, "truncated", step.truncated, truncated));
        }
        views.write(&layout, &world, &step.actions);
        views.compare(at, &[], &step.obs, &step.state)?;
        if result.done || truncated {
            break;
        }
    }
    Ok(ticks)
}

/// The masks, observations and state of a world.
struct Views {
    encoder: Encoder,
    avail: Vec<bool>,
    obs: Vec<f32>,
    seen: Vec<bool>,
    state: Vec<f32>,
    obs_dim: usize,
    n_actions: usize,
}

impl Views {
    fn new(l: &Layout) -> Self {
        Views {
            encoder: Encoder::new(l),
            avail: vec![false; l.n_agents * l.n_actions],
            obs: vec![0.0; l.n_agents * l.obs_dim],
            seen: vec![false; l.n_agents * l.n_rows()],
            state: vec![0.0; l.state_dim],
            obs_dim: l.obs_dim,
            n_actions: l.n_actions,
        }
    }

    /// Encodes `world`, whose agents last took `actions` (none: zeros, as after reset).
    fn write(&mut self, l: &Layout, world: &World, actions: &[usize]) {
        encode::write_avail(l, world, &mut self.avail);
        self.encoder.write_obs(l, world, &mut self.obs, &mut self.seen);
        let last: Vec<usize> =
            if actions.is_empty() { vec![usize::MAX; l.n_agents] } else { actions.to_vec() };
        encode::write_state(l, world, &last, &mut self.state);
    }

    /// Compares with the recorded masks (if any), observations and state.
    fn compare(
        &self,
        at: At,
        avail: &[Vec<u8>],
        obs: &[Vec<f32>],
        state: &[f32],
    ) -> Result<(), Box<Mismatch>> {
        if !avail.is_empty() {
            compare_avail(at, &self.avail, self.n_actions, avail)?;
        }
        for (i, want) in obs.iter().enumerate() {
            let got = &self.obs[i * self.obs_dim..(i + 1) * self.obs_dim];
            if let Some(k) = (0..want.len().max(got.len()))
                .find(|&k| want.get(k).map(|v| v.to_bits()) != got.get(k).map(|v| v.to_bits()))
            {
                return Err(at.differ(Some(i), &format!("obs[{k}]"), want.get(k), got.get(k)));
            }
        }
        if let Some(k) = (0..state.len().max(self.state.len()))
            .find(|&k| state.get(k).map(|v| v.to_bits()) != self.state.get(k).map(|v| v.to_bits()))
        {
            return Err(at.differ(None, &format!("state[{k}]"), state.get(k), self.state.get(k)));
        }
        Ok(())
    }
}

/// Compares the masks `got` (`[N × n_actions]`) with the recorded ones.
fn compare_avail(at: At, got: &[bool], n_actions: usize, want: &[Vec<u8>]) -> Result<(), Box<Mismatch>> {
    for (i, mask) in want.iter().enumerate() {
        let mine: Vec<u8> = got[i * n_actions..(i + 1) * n_actions].iter().map(|&b| u8::from(b)).collect();
        if &mine != mask {
            return Err(at.differ(Some(i), "avail", mask, mine));
        }
    }
    Ok(())
}

/// The recorded form of unit `i`'s command.
fn command_of(world: &World, i: usize, uid_of: &[usize]) -> Option<Cmd> {
    let u = &world.units[i];
    if !u.alive {
        return None;
    }
    let xy = |p: Vec2n| (Some(p.x), Some(p.y));
    Some(match u.command {
        Command::None => return None,
        Command::Noop => ("noop".into(), -1, None, None),
        Command::Stop => ("stop".into(), -1, None, None),
        Command::Move(p) => ("move".into(), -1, xy(p).0, xy(p).1),
        Command::Attack(t) => ("attack".into(), uid_of[usize::from(t)] as i64, None, None),
        Command::AttackMove(p) => ("attack_move".into(), -1, xy(p).0, xy(p).1),
    })
}

/// Compares every unit's command with the recorded ones of a step's first tick.
fn compare_commands(
    at: At,
    world: &World,
    unit_of: &[usize],
    uid_of: &[usize],
    want: &[Option<Cmd>],
) -> Result<(), Box<Mismatch>> {
    let at = At { tick: Some(0), ..at };
    for (uid, w) in want.iter().enumerate() {
        let got = command_of(world, unit_of[uid], uid_of);
        if &got != w {
            return Err(at.differ(Some(uid), "command", w, got));
        }
    }
    Ok(())
}

/// This simulator's row of unit `i`, in the record's fields.
fn row_of(world: &World, i: usize, uid_of: &[usize]) -> [Option<f64>; 16] {
    let u = &world.units[i];
    let flag = |b: bool| Some(f64::from(u8::from(b)));
    let pref = u.pref;
    let target = u.target.map_or(-1.0, |t| uid_of[usize::from(t)] as f64);
    [
        Some(f64::from(u.pos[0])),
        Some(f64::from(u.pos[1])),
        Some(u.velocity.x),
        Some(u.velocity.y),
        flag(u.velocity.f32),
        Some(pref.x),
        Some(pref.y),
        flag(pref.f32),
        Some(u.hp),
        Some(u.shield),
        Some(u.cooldown),
        Some(u.shield_cooldown),
        Some(u.energy),
        Some(u.healing_available),
        Some(target),
        flag(u.alive),
    ]
}

/// Compares every unit with the recorded `rows` (by uid). A null preferred velocity (a unit
/// not in the game this tick) is not compared.
fn compare_units(
    at: At,
    world: &World,
    unit_of: &[usize],
    uid_of: &[usize],
    rows: &[Row],
) -> Result<(), Box<Mismatch>> {
    for (uid, row) in rows.iter().enumerate() {
        let got = row_of(world, unit_of[uid], uid_of);
        for (k, (want, got)) in row.iter().zip(&got).enumerate() {
            let Some(want) = want else { continue };
            if got.map(f64::to_bits) != Some(want.to_bits()) {
                return Err(at.differ(Some(uid), FIELDS[k], want, got.unwrap_or(f64::NAN)));
            }
        }
    }
    Ok(())
}

//! UAV mobile-edge computing (the paper's Table 3): UAVs serve the offloaded tasks of ground
//! users, latency-sensitive (LS: high value, hard deadline of tens of ms) and latency-tolerant
//! (LT: low value, seconds), under channel occlusion, sensing noise and lossy inter-UAV messages.
//!
//! No public implementation exists (the authors publish only a README); this follows the
//! specification in `docs/uavmec.md` (the project's research note, vendored; "uavmec.md §N" in
//! these modules cites it), which grounds every value in the literature:
//! - **World** ([`world`]): UAVs at a fixed altitude move one slot (Δt = 1 s) at a time: hover
//!   or one of 8 headings at 15 m/s, moves that would leave the area masked; pairs closer than
//!   20 m pay a collision penalty. Users follow Gauss–Markov mobility (memory 0.5) and generate
//!   tasks by Poisson processes, λ per user per slot of which a share ρ is LS; on maps with bursts
//!   the LS rate is Markov-modulated per hotspot ([`tasks::Bursts`]).
//! - **Channel** ([`channel`]): Al-Hourani LoS probability (elevation in degrees), excess losses in
//!   dB, a link state per UAV–user pair that persists with probability 0.8 per slot, Shannon rate
//!   on an equal FDMA share of the UAV's 2 MHz.
//! - **Computation** ([`server`]): each user uploads one task at a time, each UAV computes one at a
//!   time at 10 GHz, each user computes LT tasks it keeps at 1 GHz; LS preempts LT, EDF within a
//!   class; a task is dropped at its deadline wherever it waits. Energy: Zeng's rotary-wing
//!   flight power and κ·f² per cycle ([`energy`]).
//! - **Decisions** ([`encode`]): one discrete action per UAV = move (9) × admission flags over the
//!   4 most urgent visible users in service range (16), masked; a user admitted by several UAVs
//!   goes to the best link.
//! - **Observations** ([`encode`]): own status, 6 user slots (users in sensing range; those on an
//!   NLoS link hidden with the map's occlusion probability), Gaussian noise σ on continuous user
//!   and teammate features, and the other UAVs' last messages (delivered with probability
//!   1 − p); the global state is the clean truth.
//! - **Reward and metrics** ([`env`], counts in [`tally`]): a shared reward valuing LS far above
//!   LT, minus violation penalties, energy and collisions; task-level SR (overall and per class),
//!   VR_LS, latency, throughput, load balance and energy per episode.
//!
//! Presets are the paper's Table 3 rows `<map>/<variant>` with their p/σ/λ/ρ exactly
//! (listed in the `PRESETS` table below), plus uavmec.md §9.2's "Other" column for the two variants
//! it defines: `critical` (w_LS = 100, LS deadlines U[20, 40] ms) and `extreme` (bursts on, the
//! high-rise channel at 150 m).

pub mod channel;
pub mod encode;
pub mod energy;
mod env;
pub mod maps;
mod render;
mod scripted;
pub mod server;
pub mod tally;
pub mod tasks;
pub mod world;

pub use env::{METRICS, UavMecEnv};
pub use maps::{AREA, MapId, MapSpec, Start, UserLayout};

use crate::env::{EnvError, MultiAgentEnv};
use channel::ChannelClass;
use tasks::ClassParams;

/// Slots per episode (uavmec.md §1.2: T = 100 slots of 1 s).
pub const EPISODE_LIMIT: usize = 100;

/// Options of one UAV-MEC environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavMecConfig {
    /// The map and its (possibly overridden) description.
    pub map: MapId,
    /// The map's fleet, users, channel and radii.
    pub spec: MapSpec,
    /// Probability p that an inter-UAV message is lost (Table 3's p / 100).
    pub message_loss: f64,
    /// Std σ of the Gaussian noise on continuous observed user and teammate features.
    pub noise: f32,
    /// Task arrival rate λ per user per slot.
    pub arrival_rate: f64,
    /// Share ρ of LS tasks (Table 3's ρ / 100).
    pub ls_share: f64,
    /// LS task draws and value.
    pub ls: ClassParams,
    /// LT task draws and value.
    pub lt: ClassParams,
    /// Slots per episode.
    pub episode_limit: usize,
}

/// A variant's change beyond p/σ/λ/ρ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tweak {
    None,
    /// w_LS = 100 and LS deadlines U[20, 40] ms.
    Critical,
    /// LS bursts on and the high-rise channel at 150 m.
    Extreme,
}

/// Table 3's rows: (map, variant, p %, σ, λ, ρ %, tweak).
const PRESETS: [(MapId, &str, f64, f32, f64, f64, Tweak); 15] = [
    (MapId::Urban, "base", 5.0, 0.2, 1.5, 20.0, Tweak::None),
    (MapId::Urban, "noise", 5.0, 0.3, 1.5, 20.0, Tweak::None),
    (MapId::Urban, "loss", 10.0, 0.2, 1.5, 20.0, Tweak::None),
    (MapId::Urban, "load", 5.0, 0.2, 2.5, 20.0, Tweak::None),
    (MapId::Urban, "qos", 5.0, 0.2, 1.5, 35.0, Tweak::None),
    (MapId::Emergency, "base", 10.0, 0.2, 2.5, 25.0, Tweak::None),
    (MapId::Emergency, "noise", 10.0, 0.3, 2.5, 25.0, Tweak::None),
    (MapId::Emergency, "loss", 15.0, 0.2, 2.5, 25.0, Tweak::None),
    (MapId::Emergency, "burst", 10.0, 0.2, 3.5, 25.0, Tweak::None),
    (MapId::Emergency, "critical", 20.0, 0.3, 4.0, 40.0, Tweak::Critical),
    (MapId::Dense, "base", 10.0, 0.3, 1.5, 30.0, Tweak::None),
    (MapId::Dense, "noise", 10.0, 0.4, 1.5, 30.0, Tweak::None),
    (MapId::Dense, "loss", 15.0, 0.3, 1.5, 30.0, Tweak::None),
    (MapId::Dense, "load", 10.0, 0.3, 2.0, 30.0, Tweak::None),
    (MapId::Dense, "extreme", 15.0, 0.5, 2.0, 40.0, Tweak::Extreme),
];

impl UavMecConfig {
    /// The preset `variant` of `map`, or `None` if Table 3 has no such row.
    pub fn preset(map: MapId, variant: &str) -> Option<Self> {
        let &(_, _, p, noise, arrival_rate, rho, tweak) =
            PRESETS.iter().find(|row| row.0 == map && row.1 == variant)?;
        let mut config = UavMecConfig {
            map,
            spec: map.spec(),
            message_loss: p / 100.0,
            noise,
            arrival_rate,
            ls_share: rho / 100.0,
            ls: ClassParams::LS,
            lt: ClassParams::LT,
            episode_limit: EPISODE_LIMIT,
        };
        match tweak {
            Tweak::None => {}
            Tweak::Critical => {
                config.ls = ClassParams { value: 100.0, deadline: (0.020, 0.040), ..ClassParams::LS }
            }
            Tweak::Extreme => {
                config.spec.bursts = true;
                config.spec.channel = ChannelClass::HIGH_RISE;
                config.spec.altitude = 150.0;
            }
        }
        Some(config)
    }

    /// Checks every option; `name` labels the error.
    pub fn validate(&self, name: &str) -> Result<(), EnvError> {
        let fail = |what: String| Err(EnvError::InvalidConfig(format!("{name}: {what}")));
        if !(0.0..=1.0).contains(&self.message_loss) {
            return fail(format!("message loss p must lie in [0, 1], got {}", self.message_loss));
        }
        if !(self.noise >= 0.0 && self.noise.is_finite()) {
            return fail(format!("noise σ must be finite and >= 0, got {}", self.noise));
        }
        if !(self.arrival_rate >= 0.0 && self.arrival_rate <= 20.0) {
            return fail(format!(
                "arrival rate λ must lie in [0, 20] tasks per user per slot, got {}",
                self.arrival_rate
            ));
        }
        if !(0.0..=1.0).contains(&self.ls_share) {
            return fail(format!("LS share ρ must lie in [0, 1], got {}", self.ls_share));
        }
        if self.episode_limit == 0 {
            return fail("the episode limit must be at least 1 slot".to_string());
        }
        let s = &self.spec;
        if s.n_uavs == 0 || s.n_uavs > world::MAX_UAVS || s.n_users == 0 || s.n_users > world::MAX_USERS {
            return fail(format!(
                "1–{} UAVs and 1–{} users, got {} and {}",
                world::MAX_UAVS,
                world::MAX_USERS,
                s.n_uavs,
                s.n_users
            ));
        }
        Ok(())
    }
}

/// Every UAV-MEC registry name.
pub fn preset_names() -> Vec<String> {
    PRESETS.iter().map(|row| format!("{}/{}", row.0.name(), row.1)).collect()
}

/// Builds the UAV-MEC env registered as `name`, or `None` if the name is not a UAV-MEC one.
pub fn build(name: &str) -> Option<Result<Box<dyn MultiAgentEnv>, EnvError>> {
    let (map, variant) = name.split_once('/')?;
    let map = *MapId::ALL.iter().find(|m| m.name() == map)?;
    let config = UavMecConfig::preset(map, variant)?;
    Some(UavMecEnv::new(name, config).map(|e| Box::new(e) as Box<dyn MultiAgentEnv>))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_carry_table_3_rows() {
        assert_eq!(preset_names().len(), 15);
        let urban = UavMecConfig::preset(MapId::Urban, "qos").unwrap();
        assert_eq!(
            (urban.message_loss, urban.noise, urban.arrival_rate, urban.ls_share),
            (0.05, 0.2, 1.5, 0.35)
        );
        let crit = UavMecConfig::preset(MapId::Emergency, "critical").unwrap();
        assert_eq!((crit.message_loss, crit.noise, crit.arrival_rate, crit.ls_share), (0.2, 0.3, 4.0, 0.4));
        assert_eq!((crit.ls.value, crit.ls.deadline), (100.0, (0.020, 0.040)));
        let extreme = UavMecConfig::preset(MapId::Dense, "extreme").unwrap();
        assert_eq!(
            (extreme.message_loss, extreme.noise, extreme.arrival_rate, extreme.ls_share),
            (0.15, 0.5, 2.0, 0.4)
        );
        assert!(extreme.spec.bursts && extreme.spec.altitude == 150.0);
        assert_eq!(extreme.spec.channel, ChannelClass::HIGH_RISE);
        assert!(UavMecConfig::preset(MapId::Urban, "burst").is_none());
    }

    #[test]
    fn invalid_options_are_errors_that_name_them() {
        let base = UavMecConfig::preset(MapId::Urban, "base").unwrap();
        let bad = [
            UavMecConfig { message_loss: 1.5, ..base },
            UavMecConfig { noise: f32::NAN, ..base },
            UavMecConfig { arrival_rate: -1.0, ..base },
            UavMecConfig { ls_share: 2.0, ..base },
            UavMecConfig { episode_limit: 0, ..base },
            UavMecConfig { spec: MapSpec { n_uavs: 0, ..base.spec }, ..base },
        ];
        for (config, word) in bad.iter().zip(["loss", "noise", "arrival", "share", "limit", "UAVs"]) {
            let err = UavMecEnv::new("urban/x", *config).expect_err("must fail");
            assert!(err.to_string().contains(word) && err.to_string().contains("urban/x"), "{err}");
        }
    }
}

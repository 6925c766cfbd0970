//! The air-to-ground channel: Al-Hourani's LoS probability and path loss, a temporally
//! correlated LoS/NLoS link state, and the Shannon rate of an FDMA share (uavmec.md §3).
//!
//! Al-Hourani, Kandeepan, Lardner, "Optimal LAP Altitude for Maximum Coverage", IEEE WCL 2014:
//! P_LoS(θ) = 1 / (1 + a·exp(−b·(θ − a))) with the elevation angle θ **in degrees** (the S-curve
//! is calibrated in degrees; public simulators that pass radians get P_LoS ≈ 0.025 everywhere),
//! and the excess losses η added **in dB** to the free-space loss (a power factor 10^(η/10), not
//! the amplitude 10^(η/20) those simulators use).

use rand::Rng;

use crate::seeding::EnvRng;

/// Speed of light, m/s.
const LIGHT_SPEED: f64 = 299_792_458.0;
/// Thermal noise density, dBm/Hz.
const NOISE_DBM_PER_HZ: f64 = -174.0;

/// An environment class of Al-Hourani's table: (a, b, η_LoS dB, η_NLoS dB) at about 2 GHz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelClass {
    /// S-curve parameter a.
    pub a: f64,
    /// S-curve parameter b.
    pub b: f64,
    /// Excess loss of a LoS link, dB.
    pub eta_los_db: f64,
    /// Excess loss of an NLoS link, dB.
    pub eta_nlos_db: f64,
}

impl ChannelClass {
    /// Urban: (9.61, 0.16, 1.0, 20).
    pub const URBAN: ChannelClass = ChannelClass { a: 9.61, b: 0.16, eta_los_db: 1.0, eta_nlos_db: 20.0 };
    /// Dense urban: (12.08, 0.11, 1.6, 23).
    pub const DENSE_URBAN: ChannelClass =
        ChannelClass { a: 12.08, b: 0.11, eta_los_db: 1.6, eta_nlos_db: 23.0 };
    /// High-rise urban: (27.23, 0.08, 2.3, 34).
    pub const HIGH_RISE: ChannelClass =
        ChannelClass { a: 27.23, b: 0.08, eta_los_db: 2.3, eta_nlos_db: 34.0 };

    /// Probability of a line of sight at elevation `theta_deg` degrees.
    pub fn p_los(&self, theta_deg: f64) -> f64 {
        1.0 / (1.0 + self.a * (-self.b * (theta_deg - self.a)).exp())
    }
}

/// Elevation angle, degrees, of a UAV at height `h` seen from horizontal distance `r` (metres).
pub fn elevation_deg(r: f64, h: f64) -> f64 {
    h.atan2(r).to_degrees()
}

/// Free-space path loss, dB, over `d` metres at carrier `fc` Hz: 20·log10(4π·fc·d / c).
pub fn fspl_db(d: f64, fc: f64) -> f64 {
    20.0 * (4.0 * std::f64::consts::PI * fc * d / LIGHT_SPEED).log10()
}

/// The radio link budget shared by every link of a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radio {
    /// The map's environment class.
    pub class: ChannelClass,
    /// Carrier frequency, Hz (2 GHz).
    pub carrier_hz: f64,
    /// Uplink bandwidth of one UAV, Hz, shared equally by its associated users (2 MHz).
    pub uav_bandwidth_hz: f64,
    /// User transmit power, W (0.2 W = 23 dBm).
    pub tx_power_w: f64,
    /// Receiver noise figure, dB (7).
    pub noise_figure_db: f64,
}

impl Radio {
    /// The defaults of uavmec.md §3.3 for `class`.
    pub fn new(class: ChannelClass) -> Self {
        Radio { class, carrier_hz: 2e9, uav_bandwidth_hz: 2e6, tx_power_w: 0.2, noise_figure_db: 7.0 }
    }

    /// Path loss, dB, of a link of horizontal length `r` to a UAV at height `h`, LoS or not.
    pub fn path_loss_db(&self, r: f64, h: f64, los: bool) -> f64 {
        let eta = if los { self.class.eta_los_db } else { self.class.eta_nlos_db };
        fspl_db((r * r + h * h).sqrt(), self.carrier_hz) + eta
    }

    /// Shannon rate, bit/s, of one user on a `bandwidth_hz` share with `path_loss_db`:
    /// B·log2(1 + p·G / (N0·B·NF)).
    pub fn rate(&self, bandwidth_hz: f64, path_loss_db: f64) -> f64 {
        let noise_dbm = NOISE_DBM_PER_HZ + 10.0 * bandwidth_hz.log10() + self.noise_figure_db;
        let tx_dbm = 10.0 * (self.tx_power_w * 1e3).log10();
        let snr = 10f64.powf((tx_dbm - path_loss_db - noise_dbm) / 10.0);
        bandwidth_hz * (1.0 + snr).log2()
    }
}

/// Redraws a link state as a two-state chain: with probability `persistence` the link keeps
/// `previous`, otherwise it is drawn afresh as LoS with probability `p_los` (a Gilbert–Elliott-like
/// chain whose stationary LoS share is `p_los`; uavmec.md §3.4, κ = 0.8).
pub fn next_link_state(rng: &mut EnvRng, previous: bool, p_los: f64, persistence: f64) -> bool {
    if rng.random::<f64>() < persistence { previous } else { rng.random::<f64>() < p_los }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::env_rng;

    /// P_LoS at H = 100 m against uavmec.md §3.6's calibration (r = 0, 50, 100, 200, 300, 500 m).
    #[test]
    fn los_probability_matches_the_calibration_in_degrees() {
        let r = [0.0, 50.0, 100.0, 200.0, 300.0, 500.0];
        let urban = [1.00, 1.00, 0.97, 0.61, 0.30, 0.12];
        let dense = [1.00, 0.96, 0.76, 0.29, 0.14, 0.07];
        let high = [0.85, 0.40, 0.13, 0.03, 0.02, 0.01];
        for (class, want) in [
            (ChannelClass::URBAN, urban),
            (ChannelClass::DENSE_URBAN, dense),
            (ChannelClass::HIGH_RISE, high),
        ] {
            for (r, want) in r.iter().zip(want) {
                let got = class.p_los(elevation_deg(*r, 100.0));
                assert!((got - want).abs() < 0.006, "{class:?} r {r}: {got} vs {want}");
            }
        }
        // By hand, urban at θ = 45°: 1 / (1 + 9.61·e^{−0.16·35.39}) = 0.97046.
        let by_hand = 1.0 / (1.0 + 9.61 * (-0.16f64 * (45.0 - 9.61)).exp());
        assert!((ChannelClass::URBAN.p_los(elevation_deg(100.0, 100.0)) - by_hand).abs() < 1e-12);
        assert!((elevation_deg(100.0, 100.0) - 45.0).abs() < 1e-12);
        assert!((elevation_deg(0.0, 100.0) - 90.0).abs() < 1e-12);
    }

    #[test]
    fn path_loss_adds_eta_in_db_to_free_space() {
        // FSPL at 2 GHz over 100 m: 20·log10(4π·2e9·100 / c) = 78.468 dB.
        let fspl = fspl_db(100.0, 2e9);
        assert!((fspl - 78.4684).abs() < 1e-3, "{fspl}");
        let radio = Radio::new(ChannelClass::URBAN);
        let d = 300f64.hypot(100.0);
        assert!((radio.path_loss_db(300.0, 100.0, true) - (fspl_db(d, 2e9) + 1.0)).abs() < 1e-12);
        assert!((radio.path_loss_db(300.0, 100.0, false) - (fspl_db(d, 2e9) + 20.0)).abs() < 1e-12);
    }

    /// Shannon by hand, and uavmec.md §3.6's urban rates on a 0.5 MHz share.
    #[test]
    fn rate_is_shannon_on_the_share() {
        let radio = Radio::new(ChannelClass::URBAN);
        // 23.01 dBm − 100 dB − (−174 + 60 + 7 = −107 dBm) = 30.01 dB → SNR 1002.3.
        let snr = 10f64.powf((10.0 * 200f64.log10() - 100.0 + 107.0) / 10.0);
        let want = 1e6 * (1.0 + snr).log2();
        assert!((radio.rate(1e6, 100.0) - want).abs() < 1e-6 * want);
        let at = |r: f64, los| radio.rate(0.5e6, radio.path_loss_db(r, 100.0, los)) / 1e6;
        for (got, want) in
            [(at(50.0, true), 8.7), (at(50.0, false), 5.6), (at(300.0, true), 7.2), (at(300.0, false), 4.1)]
        {
            assert!((got - want).abs() < 0.1, "{got} vs {want} Mbit/s");
        }
    }

    #[test]
    fn link_state_chain_keeps_its_stationary_share() {
        let mut rng = env_rng(5, 0);
        let (mut los, mut count, n) = (true, 0, 200_000);
        for _ in 0..n {
            los = next_link_state(&mut rng, los, 0.3, 0.8);
            count += usize::from(los);
        }
        let share = count as f64 / n as f64;
        assert!((share - 0.3).abs() < 0.01, "{share}");
    }
}

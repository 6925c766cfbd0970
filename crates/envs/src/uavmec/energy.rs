//! Energy: the rotary-wing propulsion power of Zeng, Xu, Zhang ("Energy Minimization for
//! Wireless Communication with Rotary-Wing UAV", IEEE TWC 2019) and the κ·f² per cycle of
//! computing (uavmec.md §4.4).

/// Air density ρ, kg/m³.
const AIR_DENSITY: f64 = 1.225;
/// Rotor solidity s.
const SOLIDITY: f64 = 0.05;
/// Rotor disc area A, m².
const DISC_AREA: f64 = 0.503;
/// Profile drag coefficient δ.
const PROFILE_DRAG: f64 = 0.012;
/// Blade angular velocity Ω, rad/s.
const BLADE_SPEED: f64 = 300.0;
/// Rotor radius R, m (so the tip speed U_tip = ΩR = 120 m/s).
const ROTOR_RADIUS: f64 = 0.4;
/// Incremental correction factor k of the induced power.
const INDUCED_CORRECTION: f64 = 0.1;
/// Aircraft weight W, N.
const WEIGHT: f64 = 20.0;
/// Fuselage drag ratio d0.
const FUSELAGE_DRAG: f64 = 0.6;

/// Blade profile power in hover, P0 = δ/8·ρ·s·A·Ω³·R³ (79.86 W).
fn blade_profile_power() -> f64 {
    PROFILE_DRAG / 8.0 * AIR_DENSITY * SOLIDITY * DISC_AREA * BLADE_SPEED.powi(3) * ROTOR_RADIUS.powi(3)
}

/// Induced power in hover, Pi = (1 + k)·W^{3/2} / √(2ρA) (88.63 W).
fn induced_power() -> f64 {
    (1.0 + INDUCED_CORRECTION) * WEIGHT.powf(1.5) / (2.0 * AIR_DENSITY * DISC_AREA).sqrt()
}

/// Propulsion power, W, at horizontal speed `v` m/s:
/// P0·(1 + 3V²/U²) + Pi·(√(1 + V⁴/(4v0⁴)) − V²/(2v0²))^{1/2} + ½·d0·ρ·s·A·V³.
pub fn flight_power(v: f64) -> f64 {
    let tip = BLADE_SPEED * ROTOR_RADIUS;
    let v0 = (WEIGHT / (2.0 * AIR_DENSITY * DISC_AREA)).sqrt();
    let (v2, v02) = (v * v, v0 * v0);
    let induced = ((1.0 + v2 * v2 / (4.0 * v02 * v02)).sqrt() - v2 / (2.0 * v02)).sqrt();
    blade_profile_power() * (1.0 + 3.0 * v2 / (tip * tip))
        + induced_power() * induced
        + 0.5 * FUSELAGE_DRAG * AIR_DENSITY * SOLIDITY * DISC_AREA * v2 * v
}

/// Energy, J, of `cycles` CPU cycles at `freq_hz` with effective capacitance `kappa`: κ·f²·C.
pub fn compute_energy(kappa: f64, freq_hz: f64, cycles: f64) -> f64 {
    kappa * freq_hz * freq_hz * cycles
}

#[cfg(test)]
mod tests {
    use super::*;

    /// uavmec.md §4.4's calibration: P0 79.86 W, Pi 88.63 W, P(0) 168.5 W, P(10) ≈ 126 W,
    /// P(15) 138.5 W, P(20) 178 W, P(30) 356 W.
    #[test]
    fn rotary_wing_power_matches_the_calibration() {
        assert!((blade_profile_power() - 79.856).abs() < 0.01);
        assert!((induced_power() - 88.628).abs() < 0.01);
        for (v, want, tol) in [
            (0.0, 168.5, 0.1),
            (10.0, 126.0, 1.0),
            (15.0, 138.5, 1.0),
            (20.0, 178.0, 1.0),
            (30.0, 356.0, 2.0),
        ] {
            let got = flight_power(v);
            assert!((got - want).abs() < tol, "P({v}) = {got}, want {want}");
        }
    }

    #[test]
    fn compute_energy_is_kappa_f_squared_per_cycle() {
        // κ 1e-28 at 10 GHz: 1e-8 J per cycle, so 1e10 cycles (one busy second) cost 100 J.
        assert!((compute_energy(1e-28, 1e10, 1e10) - 100.0).abs() < 1e-9);
    }
}

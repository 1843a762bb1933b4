//! The test rig around the bearing (thesis eq. 65-68) and the shaft-order excitations real machines carry.
//!
//! Four degrees of freedom: housing (`x_h`, `y_h`, mass `m_h` on `K_h`, `D_h` to ground) and shaft at the bearing
//! (`x_s`, `y_s`, mass `m_s` on `K_s`, `D_s`), coupled only through the bearing's ball forces. SI units throughout.
//! The linearised bearing stiffness `K_bl` (and damping `D_bl`) only serve the modal estimate of eq. 68, which sets
//! the lowest sample rate accepted and the automatic integration step; the simulation itself uses the ball forces.
//! How the static load reaches the bearing is part of the rig too: [`StaticLoadPath`].

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::SimulationError;

/// Masses, stiffnesses and dampings of the 4-DOF rig. Read from a spec, a field left out takes the Paderborn rig's
/// value ([`RigParams::paderborn`]), so a `[rig]` table may change only what differs (the load path, say).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigParams {
    pub housing_mass_kg: f64,
    pub shaft_mass_kg: f64,
    pub housing_stiffness_n_per_m: f64,
    pub shaft_stiffness_n_per_m: f64,
    pub housing_damping_n_s_per_m: f64,
    pub shaft_damping_n_s_per_m: f64,
    pub linearised_bearing_stiffness_n_per_m: f64,
    pub linearised_bearing_damping_n_s_per_m: f64,
    pub static_load_path: StaticLoadPath,
}

/// How the static load reaches the bearing.
///
/// The two differ only in the static force the housing's support `K_h` carries, so they share every rig mode and
/// differ in the dynamics only through the bearing's operating point (its load zone and contact stiffness).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StaticLoadPath {
    /// Thesis eq. 67: a constant force on the housing, which `K_h` also holds to ground in parallel with the
    /// bearing and shaft. The bearing carries only the share the stiffnesses give it (94 N of 1000 N on the Paderborn
    /// rig, thesis Fig. 35), and nothing once the radial clearance exceeds the housing's own travel under the whole
    /// load, `F / K_h` (1.6 um for 300 N on the Paderborn rig): then no ball is loaded at rest, the shaft floats in
    /// the clearance, and a spall has no load zone to be felt in.
    #[default]
    SharedWithHousing,
    /// The whole static load passes through the bearing, as a rotor's weight, a belt pull or a coupling load does in
    /// a machine (and as bearing load-distribution theory, Stribeck to Harris, takes the radial load to): `K_h`
    /// carries no static force, it only resists motion about the loaded rest position. Clearance then narrows the load
    /// zone (fewer balls, each loaded more) but never empties it.
    ThroughBearing,
}

impl Default for RigParams {
    /// The Paderborn (KAt) rig of thesis section 5.2.
    fn default() -> Self {
        Self::paderborn()
    }
}

/// One mode of the linearised rig.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// Undamped natural frequency |lambda| / 2 pi.
    pub natural_hz: f64,
    /// Damping ratio -Re(lambda) / |lambda|.
    pub damping_ratio: f64,
}

impl RigParams {
    /// m_s 0.32 kg, m_h 3.2 kg, K_h 1.9e8, K_s 1.0e8 N/m, D_h 2500, D_s 800 N s/m, K_bl 4.25e7 N/m (model-notes).
    pub fn paderborn() -> Self {
        Self {
            housing_mass_kg: 3.2,
            shaft_mass_kg: 0.32,
            housing_stiffness_n_per_m: 1.9e8,
            shaft_stiffness_n_per_m: 1.0e8,
            housing_damping_n_s_per_m: 2500.0,
            shaft_damping_n_s_per_m: 800.0,
            linearised_bearing_stiffness_n_per_m: 4.25e7,
            linearised_bearing_damping_n_s_per_m: 0.0,
            static_load_path: StaticLoadPath::SharedWithHousing,
        }
    }

    pub(crate) fn check(&self) -> Result<(), SimulationError> {
        let positive = [
            ("rig.housing_mass_kg", self.housing_mass_kg, 1e-4, 1e5),
            ("rig.shaft_mass_kg", self.shaft_mass_kg, 1e-4, 1e5),
            ("rig.housing_stiffness_n_per_m", self.housing_stiffness_n_per_m, 1.0, 1e12),
            ("rig.shaft_stiffness_n_per_m", self.shaft_stiffness_n_per_m, 1.0, 1e12),
            ("rig.linearised_bearing_stiffness_n_per_m", self.linearised_bearing_stiffness_n_per_m, 1.0, 1e12),
        ];
        for (field, value, lo, hi) in positive {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(SimulationError::invalid(field, "a positive number in range (see rig docs)", value));
            }
        }
        let damping = [
            ("rig.housing_damping_n_s_per_m", self.housing_damping_n_s_per_m),
            ("rig.shaft_damping_n_s_per_m", self.shaft_damping_n_s_per_m),
            ("rig.linearised_bearing_damping_n_s_per_m", self.linearised_bearing_damping_n_s_per_m),
        ];
        for (field, value) in damping {
            if !(value.is_finite() && (0.0..=1e8).contains(&value)) {
                return Err(SimulationError::invalid(field, "between 0 and 1e8 N s/m", value));
            }
        }
        Ok(())
    }

    /// Modes of the linearised 2-DOF system of eq. 68, lowest first.
    pub fn linear_modes(&self) -> [Mode; 2] {
        let (m1, m2) = (self.housing_mass_kg, self.shaft_mass_kg);
        let (kb, cb) = (self.linearised_bearing_stiffness_n_per_m, self.linearised_bearing_damping_n_s_per_m);
        let (k11, k22, k12) = (self.housing_stiffness_n_per_m + kb, self.shaft_stiffness_n_per_m + kb, -kb);
        let (c11, c22, c12) = (self.housing_damping_n_s_per_m + cb, self.shaft_damping_n_s_per_m + cb, -cb);
        // det(l^2 M + l C + K) = (m1 l^2 + c11 l + k11)(m2 l^2 + c22 l + k22) - (c12 l + k12)^2, made monic.
        let a4 = m1 * m2;
        let coefs = [
            (m1 * c22 + c11 * m2) / a4,
            (m1 * k22 + c11 * c22 + k11 * m2 - c12 * c12) / a4,
            (c11 * k22 + k11 * c22 - 2.0 * c12 * k12) / a4,
            (k11 * k22 - k12 * k12) / a4,
        ];
        let roots = quartic_roots(coefs);
        let mut modes: Vec<Mode> = roots
            .iter()
            .filter(|r| r.im > 0.0)
            .map(|r| Mode { natural_hz: r.norm() / std::f64::consts::TAU, damping_ratio: -r.re / r.norm() })
            .collect();
        // An overdamped pair gives two real roots; report it by its undamped frequency so callers still see it.
        if modes.len() < 2 {
            let mut by_size: Vec<f64> = roots.iter().map(|r| r.norm()).collect();
            by_size.sort_by(f64::total_cmp);
            modes = by_size
                .chunks(2)
                .map(|pair| {
                    let w = (pair[0] * pair[1]).sqrt();
                    Mode { natural_hz: w / std::f64::consts::TAU, damping_ratio: 1.0 }
                })
                .collect();
        }
        modes.sort_by(|a, b| a.natural_hz.total_cmp(&b.natural_hz));
        [modes[0], modes[1]]
    }
}

/// Roots of `l^4 + c[0] l^3 + c[1] l^2 + c[2] l + c[3]` by Durand-Kerner iteration, polished by Newton steps.
fn quartic_roots(c: [f64; 4]) -> [Complex64; 4] {
    let eval = |z: Complex64| (((z + c[0]) * z + c[1]) * z + c[2]) * z + c[3];
    let deriv = |z: Complex64| ((z * 4.0 + 3.0 * c[0]) * z + 2.0 * c[1]) * z + c[2];
    // Start on a circle of the roots' geometric-mean radius, at angles that are not symmetric about the real axis.
    let radius = c[3].abs().powf(0.25).max(1e-12);
    let seed = Complex64::from_polar(1.0, 0.4);
    let odd_powers = [1, 3, 5, 7];
    let mut z: [Complex64; 4] = std::array::from_fn(|i| seed.powu(odd_powers[i]) * radius);
    for _ in 0..500 {
        let mut change = 0.0_f64;
        for i in 0..4 {
            let mut denom = Complex64::new(1.0, 0.0);
            for j in 0..4 {
                if i != j {
                    denom *= z[i] - z[j];
                }
            }
            let step = eval(z[i]) / denom;
            z[i] -= step;
            change = change.max(step.norm() / z[i].norm().max(1e-300));
        }
        if change < 1e-15 {
            break;
        }
    }
    for zi in &mut z {
        for _ in 0..3 {
            let d = deriv(*zi);
            if d.norm() > 0.0 {
                *zi -= eval(*zi) / d;
            }
        }
    }
    z
}

/// Residual unbalance on the shaft: a force `F = m_e eps W^2` turning with the shaft (eq. 67).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unbalance {
    /// `m_e eps`, kg m (thesis Table 6 uses 1e-4 and 1e-8).
    MassEccentricityKgM(f64),
    /// The force amplitude, N, at the simulated speed.
    ForceN(f64),
}

/// Misalignment of the shaft coupling: a radial force at twice the shaft speed, the classic signature of angular
/// and parallel misalignment (the coupling's reaction changes twice per turn), acting on the shaft along a fixed
/// plane: `F(t) = force_n cos(2 W t + phase_rad) (cos plane_rad, sin plane_rad)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Misalignment {
    pub force_n: f64,
    #[serde(default)]
    pub phase_rad: f64,
    /// Plane of the misalignment, azimuth from +x; 0 is along the load.
    #[serde(default)]
    pub plane_rad: f64,
}

/// Mechanical looseness of the housing: once per turn it lifts off its seat against the static load. The force is a
/// clipped cosine `force_n max(0, cos(W t + phase_rad) - clip) / (1 - clip)` pushing the housing toward +x (against
/// the load). `clip = 0` is half-wave rectification (lines at 1x and even orders); larger `clip` narrows the pulses
/// and spreads them over more orders, odd and even, as a looser joint does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Looseness {
    pub force_n: f64,
    #[serde(default)]
    pub clip: f64,
    #[serde(default)]
    pub phase_rad: f64,
}

/// Cage slip: the cage lags its rolling speed by a fraction drawn uniformly in `[min_fraction, max_fraction]`, redrawn
/// once per shaft revolution (thesis eq. A1.21: 1 % to 2 %, random).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CageSlip {
    pub min_fraction: f64,
    pub max_fraction: f64,
}

impl Default for CageSlip {
    fn default() -> Self {
        Self { min_fraction: 0.01, max_fraction: 0.02 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paderborn_modes_match_the_thesis() {
        let [first, second] = RigParams::paderborn().linear_modes();
        assert!((first.natural_hz - 1312.0).abs() < 2.0, "first mode {first:?}");
        assert!((first.damping_ratio - 0.049).abs() < 0.001, "first mode {first:?}");
        assert!((second.natural_hz - 3400.0).abs() < 50.0, "second mode {second:?}");
    }

    /// Reference: the undamped 2x2 pencil has a closed form; with tiny damping the roots must approach it.
    #[test]
    fn quartic_roots_agree_with_closed_form_undamped_modes() {
        for (m1, m2, k1, k2, kb) in
            [(3.2, 0.32, 1.9e8, 1e8, 4.25e7), (10.0, 1.0, 1e6, 5e6, 1e5), (1.0, 1.0, 1.0, 1.0, 1.0)]
        {
            let rig = RigParams {
                housing_mass_kg: m1,
                shaft_mass_kg: m2,
                housing_stiffness_n_per_m: k1,
                shaft_stiffness_n_per_m: k2,
                housing_damping_n_s_per_m: 0.0,
                shaft_damping_n_s_per_m: 0.0,
                linearised_bearing_stiffness_n_per_m: kb,
                linearised_bearing_damping_n_s_per_m: 1e-9,
                static_load_path: StaticLoadPath::SharedWithHousing,
            };
            let (a, b, c) = ((k1 + kb) / m1, (k2 + kb) / m2, kb * kb / (m1 * m2));
            let disc = ((a - b) * (a - b) + 4.0 * c).sqrt();
            let w = [((a + b - disc) / 2.0).sqrt(), ((a + b + disc) / 2.0).sqrt()];
            let modes = rig.linear_modes();
            for i in 0..2 {
                let expected = w[i] / std::f64::consts::TAU;
                assert!((modes[i].natural_hz - expected).abs() < 1e-6 * expected, "{m1} {m2}: {modes:?} vs {w:?}");
            }
        }
    }

    #[test]
    fn impossible_rig_names_the_field() {
        let rig = RigParams { shaft_mass_kg: -0.3, ..RigParams::paderborn() };
        assert!(rig.check().unwrap_err().to_string().contains("rig.shaft_mass_kg"));
        let rig = RigParams { housing_damping_n_s_per_m: f64::NAN, ..RigParams::paderborn() };
        assert!(rig.check().unwrap_err().to_string().contains("rig.housing_damping_n_s_per_m"));
    }
}

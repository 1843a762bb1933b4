//! The ball-race contact law: the reduced EHD force of thesis eq. 10-16 and 44-47, or dry Hertz as its special case.
//!
//! Per ball, with `d` the radial compression and `d'` its rate (both in metres and m/s):
//! `Q = K d^e + dF + D max(d', 0)` while `d > 0`, else `Q = 0`. A dry Hertz contact is the same law with `e = 3/2`,
//! `dF = 0`; its stiffness comes from the bearing geometry and steel (E = 206 GPa, nu = 0.3) by the exact Hertz
//! point-contact solution (elliptic integrals, the theory Harris' Rolling Bearing Analysis tabulates), the inner and
//! outer contacts combined in series by eq. 2.

use serde::{Deserialize, Serialize};

use super::SimulationError;
use crate::bearing::BearingGeometry;

/// Young's modulus of bearing steel, Pa (Harris).
pub const STEEL_YOUNG_MODULUS_PA: f64 = 206.0e9;
/// Poisson's ratio of bearing steel (Harris).
pub const STEEL_POISSON_RATIO: f64 = 0.3;
/// Groove radius over ball diameter when none is given: 0.52 is Harris' typical deep-groove conformity.
pub const DEFAULT_GROOVE_CONFORMITY: f64 = 0.52;

/// The four operating conditions of the Paderborn (KAt) data set, thesis Table 2, named like its files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PaderbornCondition {
    /// Condition 0: 1500 rpm, 1000 N, 0.7 N m.
    #[serde(rename = "N15_M07_F10")]
    N15M07F10,
    /// Condition 1: 900 rpm, 1000 N, 0.7 N m.
    #[serde(rename = "N09_M07_F10")]
    N09M07F10,
    /// Condition 2: 1500 rpm, 1000 N, 0.1 N m.
    #[serde(rename = "N15_M01_F10")]
    N15M01F10,
    /// Condition 3: 1500 rpm, 400 N, 0.7 N m.
    #[serde(rename = "N15_M07_F04")]
    N15M07F04,
}

impl PaderbornCondition {
    pub const ALL: [PaderbornCondition; 4] = [Self::N15M07F10, Self::N09M07F10, Self::N15M01F10, Self::N15M07F04];

    /// The condition's number in thesis Table 2 (0 to 3).
    pub fn index(self) -> usize {
        match self {
            Self::N15M07F10 => 0,
            Self::N09M07F10 => 1,
            Self::N15M01F10 => 2,
            Self::N15M07F04 => 3,
        }
    }

    pub fn from_index(index: usize) -> Option<Self> {
        Self::ALL.get(index).copied()
    }

    /// The file-name code, e.g. `N15_M07_F10`.
    pub fn code(self) -> &'static str {
        match self {
            Self::N15M07F10 => "N15_M07_F10",
            Self::N09M07F10 => "N09_M07_F10",
            Self::N15M01F10 => "N15_M01_F10",
            Self::N15M07F04 => "N15_M07_F04",
        }
    }

    pub fn shaft_rpm(self) -> f64 {
        match self {
            Self::N09M07F10 => 900.0,
            _ => 1500.0,
        }
    }

    pub fn static_load_n(self) -> f64 {
        match self {
            Self::N15M07F04 => 400.0,
            _ => 1000.0,
        }
    }

    /// Load torque, N m: a label only, the model has no torsional degree of freedom.
    pub fn torque_nm(self) -> f64 {
        match self {
            Self::N15M01F10 => 0.1,
            _ => 0.7,
        }
    }

    /// The reduced EHD parameters of thesis Table 3 (conditions 0 and 2 share theirs: torque is not in the model).
    pub fn table3(self) -> ReducedContact {
        let (stiffness, exponent, offset_force_n, damping_n_s_per_m) = match self {
            Self::N15M07F10 | Self::N15M01F10 => (5.46e9, 1.46, 2.90, 22.0),
            Self::N09M07F10 => (6.20e9, 1.48, 2.11, 14.2),
            Self::N15M07F04 => (3.14e9, 1.42, 2.41, 26.3),
        };
        ReducedContact { stiffness, exponent, offset_force_n, damping_n_s_per_m }
    }
}

/// The parameters of the per-ball law `Q = K d^e + dF + D max(d', 0)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReducedContact {
    /// `K`, N / m^e.
    pub stiffness: f64,
    /// `e` (the thesis' `d`), dimensionless.
    pub exponent: f64,
    /// `dF`, N: the film's offset force, acting only on a compressed ball.
    pub offset_force_n: f64,
    /// `D`, N s / m, acting only while the contact closes.
    pub damping_n_s_per_m: f64,
}

impl ReducedContact {
    /// Static force of one ball compressed by `compression_m` (no damping term).
    pub fn static_force_n(&self, compression_m: f64) -> f64 {
        if compression_m > 0.0 {
            self.stiffness * compression_m.powf(self.exponent) + self.offset_force_n
        } else {
            0.0
        }
    }

    fn check(self) -> Result<Self, SimulationError> {
        // Bounds wide enough for any steel or ceramic ball bearing, narrow enough to catch unit slips.
        let fields = [
            ("contact.stiffness", self.stiffness, 1e6, 1e14, "between 1e6 and 1e14 N/m^e"),
            ("contact.exponent", self.exponent, 1.0, 2.0, "between 1 and 2"),
            ("contact.offset_force_n", self.offset_force_n, 0.0, 1e4, "between 0 and 1e4 N"),
            ("contact.damping_n_s_per_m", self.damping_n_s_per_m, 0.0, 1e6, "between 0 and 1e6 N s/m"),
        ];
        for (field, value, lo, hi, expected) in fields {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(SimulationError::invalid(field, expected, value));
            }
        }
        Ok(self)
    }
}

/// Race groove radii as fractions of the ball diameter (`f = r_groove / de`, above 0.5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrooveConformity {
    pub inner: f64,
    pub outer: f64,
}

impl Default for GrooveConformity {
    fn default() -> Self {
        Self { inner: DEFAULT_GROOVE_CONFORMITY, outer: DEFAULT_GROOVE_CONFORMITY }
    }
}

/// How the ball-race contact force is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum ContactLaw {
    /// Thesis Table 3 for one Paderborn condition (bearing 6203).
    PaderbornTable3 { condition: PaderbornCondition },
    /// Reduced EHD parameters given by the user.
    Reduced { params: ReducedContact },
    /// Dry Hertz contact (e = 3/2, dF = 0) with the stiffness computed from the bearing geometry and steel.
    DryHertz {
        damping_n_s_per_m: f64,
        #[serde(default)]
        groove_conformity: GrooveConformity,
    },
}

impl ContactLaw {
    /// The law's parameters for a bearing, validated.
    pub fn resolve(&self, bearing: &BearingGeometry) -> Result<ReducedContact, SimulationError> {
        match *self {
            ContactLaw::PaderbornTable3 { condition } => Ok(condition.table3()),
            ContactLaw::Reduced { params } => params.check(),
            ContactLaw::DryHertz { damping_n_s_per_m, groove_conformity } => {
                let stiffness = hertz_stiffness(bearing, groove_conformity)?;
                ReducedContact { stiffness, exponent: 1.5, offset_force_n: 0.0, damping_n_s_per_m }.check()
            }
        }
    }

    pub fn describe(&self) -> String {
        match self {
            ContactLaw::PaderbornTable3 { condition } => {
                format!("reduced EHD, thesis Table 3, Paderborn condition {} ({})", condition.index(), condition.code())
            }
            ContactLaw::Reduced { .. } => "reduced EHD, user parameters".to_string(),
            ContactLaw::DryHertz { .. } => "dry Hertz (exact point contact), steel E 206 GPa, nu 0.3".to_string(),
        }
    }
}

/// Complete elliptic integrals of the first and second kind, K(m) and E(m) with m = e^2, by the arithmetic-geometric
/// mean (quadratic convergence; exact to rounding in a handful of iterations).
fn elliptic_ke(m: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0_f64, (1.0 - m).sqrt());
    let mut c_sum = 0.5 * m;
    let mut weight = 0.5;
    for _ in 0..64 {
        let c = 0.5 * (a - b);
        let a_next = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = a_next;
        weight *= 2.0;
        c_sum += weight * c * c;
        if c.abs() <= 1e-16 * a {
            break;
        }
    }
    let k = std::f64::consts::PI / (2.0 * a);
    (k, k * (1.0 - c_sum))
}

/// Stiffness `K` of one Hertz point contact, `Q = K delta^(3/2)`, N/m^1.5, from the relative curvatures (1/m) along
/// the two principal directions (`1/R_x`, `1/R_y`: sums of both bodies' curvatures, concave negative).
///
/// Exact Hertz theory (Johnson, Contact Mechanics, sec. 4.2; the theory behind Harris' tables): the gap is
/// `A x^2 + B y^2` with `A + B` half the curvature sum; the contact ellipse's eccentricity `e` solves
/// `B/A = (E(e)/(1-e^2) - K(e)) / (K(e) - E(e))` (by bisection); then `a^3 = 3 Q (K - E) / (2 pi e^2 E* A)` and
/// `delta = 3 Q K / (2 pi a E*)`, with `1/E* = 2 (1 - nu^2) / E` for two steel bodies.
pub(crate) fn hertz_point_stiffness(curvature_x: f64, curvature_y: f64) -> f64 {
    let (big, small) = if curvature_x >= curvature_y { (curvature_x, curvature_y) } else { (curvature_y, curvature_x) };
    let e_star = STEEL_YOUNG_MODULUS_PA / (2.0 * (1.0 - STEEL_POISSON_RATIO * STEEL_POISSON_RATIO));
    let a_coef = small / 2.0;
    let ratio = big / small;
    if ratio <= 1.0 + 1e-12 {
        // Circular contact, the limit e -> 0: Q = (4/3) E* sqrt(R) delta^1.5 with 1/R = 2 A.
        return 4.0 / 3.0 * e_star * (1.0 / (2.0 * a_coef)).sqrt();
    }
    let ratio_of = |m: f64| {
        let (k, e) = elliptic_ke(m);
        (e / (1.0 - m) - k) / (k - e)
    };
    // B/A grows monotonically from 1 (m = 0) to infinity (m = 1).
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if ratio_of(mid) < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let m = 0.5 * (lo + hi);
    let (k, e) = elliptic_ke(m);
    // a^3 = c Q and delta = g Q^(2/3)  =>  Q = g^(-3/2) delta^(3/2).
    let c = 3.0 * (k - e) / (2.0 * std::f64::consts::PI * m * e_star * a_coef);
    let g = 3.0 * k / (2.0 * std::f64::consts::PI * e_star) * c.powf(-1.0 / 3.0);
    g.powf(-1.5)
}

/// Dry contact stiffness K_H of a radial ball bearing (inner and outer contact in series, thesis eq. 2).
pub fn hertz_stiffness(bearing: &BearingGeometry, conformity: GrooveConformity) -> Result<f64, SimulationError> {
    for (field, value) in
        [("contact.groove_conformity.inner", conformity.inner), ("contact.groove_conformity.outer", conformity.outer)]
    {
        if !(value.is_finite() && value > 0.5 && value <= 0.6) {
            return Err(SimulationError::invalid(field, "in (0.5, 0.6] (groove radius / ball diameter)", value));
        }
    }
    let de = bearing.ball_diameter_m();
    let cos_a = bearing.contact_angle_rad().cos();
    let dp = bearing.pitch_diameter_m() / cos_a;
    // Ball: 2/de both ways. Inner race: convex 2/(dp - de) along the rolling direction, concave groove across it;
    // outer race: concave both ways.
    let ball = 2.0 / de;
    let inner_x = ball + 2.0 / (dp - de);
    let inner_y = ball - 1.0 / (conformity.inner * de);
    let outer_x = ball - 2.0 / (dp + de);
    let outer_y = ball - 1.0 / (conformity.outer * de);
    let k_inner = hertz_point_stiffness(inner_x, inner_y);
    let k_outer = hertz_point_stiffness(outer_x, outer_y);
    let d = 1.5_f64;
    Ok((k_inner.powf(-1.0 / d) + k_outer.powf(-1.0 / d)).powf(-d))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Independent reference: the Hamrock-Brewe fits of ellipticity and elliptic integrals (Hamrock & Dowson, Ball
    /// Bearing Lubrication), `delta = F [9/(2 E R) (Q/(pi k E'))^2]^(1/3)`, accurate to a few per cent.
    fn hamrock_brewe_stiffness(curvature_x: f64, curvature_y: f64) -> f64 {
        let (rx, ry) = (1.0 / curvature_x.max(curvature_y), 1.0 / curvature_x.min(curvature_y));
        let alpha = ry / rx;
        let k = 1.0339 * alpha.powf(0.636);
        let second = 1.0003 + 0.5968 / alpha;
        let first = 1.5277 + 0.6023 * alpha.ln();
        let r = 1.0 / (1.0 / rx + 1.0 / ry);
        let e_prime = STEEL_YOUNG_MODULUS_PA / (1.0 - STEEL_POISSON_RATIO * STEEL_POISSON_RATIO);
        std::f64::consts::PI * k * e_prime * (2.0 * second * r / 9.0).sqrt() / first.powf(1.5)
    }

    #[test]
    fn elliptic_integrals_match_known_values() {
        let (k, e) = elliptic_ke(0.0);
        assert!((k - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && (e - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // K(0.5) = 1.8540746773013719, E(0.5) = 1.3506438810476755 (Abramowitz & Stegun, table 17.1).
        let (k, e) = elliptic_ke(0.5);
        assert!((k - 1.854_074_677_301_372).abs() < 1e-13, "K(0.5) {k}");
        assert!((e - 1.350_643_881_047_675_5).abs() < 1e-13, "E(0.5) {e}");
    }

    #[test]
    fn exact_hertz_stiffness_agrees_with_hamrock_brewe_on_bearing_contacts() {
        for (de, dp) in [(6.75e-3, 28.55e-3), (7.94e-3, 39.04e-3), (20e-3, 150e-3), (3e-3, 12e-3)] {
            for f in [0.51, 0.52, 0.53, 0.56] {
                let ball = 2.0 / de;
                for (cx, cy) in
                    [(ball + 2.0 / (dp - de), ball - 1.0 / (f * de)), (ball - 2.0 / (dp + de), ball - 1.0 / (f * de))]
                {
                    let exact = hertz_point_stiffness(cx, cy);
                    let fit = hamrock_brewe_stiffness(cx, cy);
                    let rel = (fit - exact).abs() / exact;
                    assert!(rel < 0.05, "de {de} dp {dp} f {f}: exact {exact:.4e} vs Hamrock-Brewe {fit:.4e}");
                }
            }
        }
    }

    #[test]
    fn near_circular_contacts_approach_the_sphere_law() {
        // Two spheres of radius r: 1/R_x = 1/R_y = 2/r, Q = (4/3) E* sqrt(r/2) delta^1.5.
        let r = 5e-3_f64;
        let e_star = STEEL_YOUNG_MODULUS_PA / (2.0 * (1.0 - STEEL_POISSON_RATIO * STEEL_POISSON_RATIO));
        let classic = 4.0 / 3.0 * e_star * (r / 2.0).sqrt();
        assert!((hertz_point_stiffness(2.0 / r, 2.0 / r) - classic).abs() < 1e-12 * classic);
        let nearly = hertz_point_stiffness(2.0 / r * 1.0001, 2.0 / r);
        assert!((nearly - classic).abs() < 1e-3 * classic, "{nearly:.6e} vs {classic:.6e}");
    }

    #[test]
    fn table3_and_dry_law_resolve() {
        let b = BearingGeometry::preset("6203").unwrap();
        let t3 = ContactLaw::PaderbornTable3 { condition: PaderbornCondition::N15M07F04 }.resolve(&b).unwrap();
        assert_eq!((t3.stiffness, t3.exponent, t3.offset_force_n, t3.damping_n_s_per_m), (3.14e9, 1.42, 2.41, 26.3));
        let dry = ContactLaw::DryHertz { damping_n_s_per_m: 20.0, groove_conformity: GrooveConformity::default() }
            .resolve(&b)
            .unwrap();
        assert_eq!((dry.exponent, dry.offset_force_n), (1.5, 0.0));
        // 8.4875e9 N/m^1.5 by the same theory in scipy (ellipk, ellipe, brentq); the same order as the EHD fit of
        // Table 3 (5.46e9 N/m^1.46) for this bearing.
        assert!((dry.stiffness - 8.487_535_75e9).abs() < 1e-6 * 8.49e9, "K_H {:.6e}", dry.stiffness);
        let bad = ContactLaw::Reduced { params: ReducedContact { exponent: 3.0, ..t3 } }.resolve(&b).unwrap_err();
        assert!(bad.to_string().contains("contact.exponent"), "{bad}");
        let bad = ContactLaw::DryHertz {
            damping_n_s_per_m: 20.0,
            groove_conformity: GrooveConformity { inner: 0.5, outer: 0.52 },
        }
        .resolve(&b)
        .unwrap_err();
        assert!(bad.to_string().contains("groove_conformity.inner"), "{bad}");
    }
}

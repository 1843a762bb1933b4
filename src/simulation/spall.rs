//! Localised spalls: where they are, how deep they may be, and the path a ball follows through them.
//!
//! Angles are radians in the bearing frame of `model-notes.md`: azimuth `phi` from the +x axis in the direction the
//! cage turns; the load zone is centred at `phi = 0` (see the module docs of [`crate::simulation`]).
//! - outer race: `position_rad` is the azimuth of the spall's centre (fixed);
//! - inner race: `phase_rad` is the azimuth of the spall's centre at t = 0, after which it turns with the shaft;
//! - ball: `phase_rad` is the spin angle of the spall's centre at t = 0, measured on the ball from its contact with
//!   the outer race; the contact with the inner race is at spin angle pi (eq. 32-35).
//!
//! `span_rad` is the angle the spall subtends at the centre of the surface it is on: the bearing centre for a race
//! spall, the ball centre for a ball spall (so eq. 33-34's race-frame spans `span de/d_i`, `span de/d_o` follow).
//!
//! Depth cap (eq. 36-43) with the HALF chord `ds = r_k sin(span/2)` (model-notes.md), `C(r) = r - sqrt(r^2 - ds^2)`:
//! outer race `C_e - C_o`, inner race `C_e + C_i`, ball on the outer race `C_e - C_o`, on the inner race `C_e + C_i`.
//! A chord wider than the ball is clamped to the ball radius (the ball then drops by at most its own radius).

use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use super::SimulationError;
use crate::bearing::BearingGeometry;

/// Where a spall is. Serialised externally tagged: `{"outer_race": {"position_rad": 0.0}}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SpallLocation {
    OuterRace {
        position_rad: f64,
    },
    InnerRace {
        phase_rad: f64,
    },
    /// `ball_index` counts from 0, the ball at azimuth `cage phase` at t = 0.
    Ball {
        ball_index: u32,
        phase_rad: f64,
    },
}

/// How deep a spall is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthSpec {
    /// A fraction in (0, 1] of the geometric maximum (Table 6's "max depth ratio").
    Ratio(f64),
    /// A measured depth; one beyond the geometric maximum is capped to it.
    Metres(f64),
}

/// The path a ball follows through a spall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpallProfile {
    /// `beta = 1 - |cos(pi u / span)|` with its velocity (eq. 24, 26, 30): the ball enters, touches bottom, climbs out.
    #[default]
    Smooth,
    /// The classic rectangular step (`beta = 1` inside, no imposed velocity), for comparison.
    Step,
}

/// One spall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spall {
    pub location: SpallLocation,
    pub span_rad: f64,
    pub depth: DepthSpec,
    #[serde(default)]
    pub profile: SpallProfile,
}

impl Spall {
    /// An outer race spall centred in the load zone, smooth profile.
    pub fn outer_race(span_rad: f64, depth: DepthSpec) -> Self {
        Self::at(SpallLocation::OuterRace { position_rad: 0.0 }, span_rad, depth)
    }

    /// An inner race spall whose centre starts in the load zone, smooth profile.
    pub fn inner_race(span_rad: f64, depth: DepthSpec) -> Self {
        Self::at(SpallLocation::InnerRace { phase_rad: 0.0 }, span_rad, depth)
    }

    /// A spall on ball 0 facing the outer race at t = 0, smooth profile.
    pub fn ball(span_rad: f64, depth: DepthSpec) -> Self {
        Self::at(SpallLocation::Ball { ball_index: 0, phase_rad: 0.0 }, span_rad, depth)
    }

    pub fn at(location: SpallLocation, span_rad: f64, depth: DepthSpec) -> Self {
        Self { location, span_rad, depth, profile: SpallProfile::Smooth }
    }

    pub fn with_profile(mut self, profile: SpallProfile) -> Self {
        self.profile = profile;
        self
    }
}

/// Depth lost by a circle of radius `r` under a chord of half length `half_chord` (eq. 37-39).
fn sagitta(r: f64, half_chord: f64) -> f64 {
    let s = half_chord.min(r);
    r - (r * r - s * s).sqrt()
}

/// Geometric maximum depths of a spall (eq. 36-43, half chord): `(facing outer race, facing inner race)`.
/// For a race spall both are the same number, the one of its race.
pub fn max_depth_m(bearing: &BearingGeometry, location: &SpallLocation, span_rad: f64) -> (f64, f64) {
    let de = bearing.ball_diameter_m();
    let dp = bearing.pitch_diameter_m();
    let (r_i, r_o, r_e) = ((dp - de) / 2.0, (dp + de) / 2.0, de / 2.0);
    let half = (span_rad / 2.0).min(PI / 2.0).sin();
    match location {
        SpallLocation::OuterRace { .. } => {
            let ds = r_o * half;
            let c = sagitta(r_e, ds) - sagitta(r_o, ds);
            (c, c)
        }
        SpallLocation::InnerRace { .. } => {
            let ds = r_i * half;
            let c = sagitta(r_e, ds) + sagitta(r_i, ds);
            (c, c)
        }
        SpallLocation::Ball { .. } => {
            let ds = r_e * half;
            (sagitta(r_e, ds) - sagitta(r_o, ds), sagitta(r_e, ds) + sagitta(r_i, ds))
        }
    }
}

/// Depths of a spall as simulated, reported in [`super::EffectiveParams`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EffectiveSpall {
    pub spall: Spall,
    pub span_deg: f64,
    /// The geometric maximum; for a ball spall, where it meets the outer race.
    pub max_depth_m: f64,
    /// The depth used; for a ball spall, where it meets the outer race (C_dbo, eq. 42).
    pub depth_m: f64,
    /// A ball spall's depth where it meets the inner race (C_dbi, eq. 43); equal to `depth_m` for race spalls.
    pub depth_inner_contact_m: f64,
    /// True when a depth in metres exceeded the geometric maximum and was capped.
    pub capped: bool,
}

/// Checks a spall and computes the depths it is simulated with.
pub(crate) fn effective_spall(
    bearing: &BearingGeometry,
    spall: &Spall,
    index: usize,
) -> Result<EffectiveSpall, SimulationError> {
    let field = |name: &str| format!("spalls[{index}].{name}");
    if !(spall.span_rad.is_finite() && spall.span_rad > 0.0 && spall.span_rad <= TAU) {
        return Err(SimulationError::invalid(field("span_rad"), "in (0, 2 pi] rad (0 to 360 deg)", spall.span_rad));
    }
    let angle = match spall.location {
        SpallLocation::OuterRace { position_rad } => ("position_rad", position_rad),
        SpallLocation::InnerRace { phase_rad } => ("phase_rad", phase_rad),
        SpallLocation::Ball { ball_index, phase_rad } => {
            if ball_index >= bearing.rolling_elements() {
                return Err(SimulationError::BallIndex {
                    spall_index: index,
                    ball_index,
                    rolling_elements: bearing.rolling_elements(),
                });
            }
            ("phase_rad", phase_rad)
        }
    };
    if !(angle.1.is_finite() && angle.1.abs() <= 1e3) {
        return Err(SimulationError::invalid(field(angle.0), "a finite angle within +-1000 rad", angle.1));
    }
    if matches!(spall.location, SpallLocation::Ball { .. }) && spall.span_rad > PI {
        return Err(SimulationError::invalid(field("span_rad"), "at most pi rad on a ball", spall.span_rad));
    }
    let (max_outer, max_inner) = max_depth_m(bearing, &spall.location, spall.span_rad);
    let (depth_m, depth_inner_contact_m, capped) = match spall.depth {
        DepthSpec::Ratio(r) => {
            if !(r.is_finite() && r > 0.0 && r <= 1.0) {
                return Err(SimulationError::invalid(field("depth.ratio"), "in (0, 1]", r));
            }
            (r * max_outer, r * max_inner, false)
        }
        DepthSpec::Metres(m) => {
            if !(m.is_finite() && m > 0.0 && m <= 0.1) {
                return Err(SimulationError::invalid(field("depth.metres"), "in (0, 0.1] m", m));
            }
            (m.min(max_outer), m.min(max_inner), m > max_outer || m > max_inner)
        }
    };
    Ok(EffectiveSpall {
        spall: *spall,
        span_deg: spall.span_rad.to_degrees(),
        max_depth_m: max_outer,
        depth_m,
        depth_inner_contact_m,
        capped,
    })
}

/// `beta` and `d beta / d psi` (per radian of the spall coordinate) at `psi` in `[0, span)` from the spall's start.
#[inline]
pub(crate) fn profile_at(profile: SpallProfile, psi: f64, span_rad: f64) -> (f64, f64) {
    match profile {
        SpallProfile::Smooth => {
            let k = PI / span_rad;
            let (s, c) = (k * psi).sin_cos();
            // The symmetric derivative at the bottom (c = 0) is 0; signum(0.0) would give 1, so treat it apart.
            let slope = if c == 0.0 { 0.0 } else { c.signum() * k * s };
            (1.0 - c.abs(), slope)
        }
        SpallProfile::Step => (1.0, 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn golden_depths_of_model_notes() {
        let b6203 = BearingGeometry::preset("6203").unwrap();
        let outer = SpallLocation::OuterRace { position_rad: 0.0 };
        let (d1, _) = max_depth_m(&b6203, &outer, 1f64.to_radians());
        assert!(rel(d1, 2.84e-6) < 0.01, "6203 outer 1 deg: {d1:e}");
        let (d9, _) = max_depth_m(&b6203, &outer, 9f64.to_radians());
        assert!(rel(d9, 243e-6) < 0.01, "6203 outer 9 deg: {d9:e}");
        // Sawalhi-Randall bearing; its 0.8 mm spall is 2 deg on the outer race (r_o = 22.81 mm).
        let sawalhi = BearingGeometry::new(8, 7.12e-3, 38.5e-3, 0.0).unwrap();
        let (d_o, _) = max_depth_m(&sawalhi, &outer, 2f64.to_radians());
        assert!(rel(d_o, 18.9e-6) < 0.01, "Sawalhi outer 2 deg: {d_o:e}");
        let r_i = (38.5e-3 - 7.12e-3) / 2.0;
        let (d_i, _) = max_depth_m(&sawalhi, &SpallLocation::InnerRace { phase_rad: 0.0 }, 0.8e-3 / r_i);
        assert!(rel(d_i, 27.6e-6) < 0.01, "Sawalhi inner 0.8 mm: {d_i:e}");
    }

    #[test]
    fn ball_spall_depths_follow_both_curvatures() {
        // Thesis Fig. 31: an 8 deg spall on the Sawalhi ball gives 7.3 um and 10.5 um (the text swaps which race
        // each belongs to; eq. 42-43 make the outer contact the shallower one).
        let sawalhi = BearingGeometry::new(8, 7.12e-3, 38.5e-3, 0.0).unwrap();
        let ball = SpallLocation::Ball { ball_index: 0, phase_rad: 0.0 };
        let (outer, inner) = max_depth_m(&sawalhi, &ball, 8f64.to_radians());
        assert!(rel(outer, 7.3e-6) < 0.02, "outer contact {outer:e}");
        assert!(rel(inner, 10.5e-6) < 0.02, "inner contact {inner:e}");
    }

    #[test]
    fn depth_in_metres_is_capped_and_reported() {
        let b = BearingGeometry::preset("6203").unwrap();
        let deep = Spall::outer_race(1f64.to_radians(), DepthSpec::Metres(1e-3));
        let eff = effective_spall(&b, &deep, 0).unwrap();
        assert!(eff.capped && eff.depth_m == eff.max_depth_m);
        let shallow = Spall::outer_race(1f64.to_radians(), DepthSpec::Metres(1e-6));
        let eff = effective_spall(&b, &shallow, 0).unwrap();
        assert!(!eff.capped && eff.depth_m == 1e-6);
        let ratio = Spall::inner_race(9f64.to_radians(), DepthSpec::Ratio(0.1));
        let eff = effective_spall(&b, &ratio, 0).unwrap();
        assert!(rel(eff.depth_m, 0.1 * eff.max_depth_m) < 1e-12);
    }

    #[test]
    fn bad_spalls_name_the_field() {
        let b = BearingGeometry::preset("6203").unwrap();
        for (spall, field) in [
            (Spall::outer_race(0.0, DepthSpec::Ratio(0.5)), "spalls[3].span_rad"),
            (Spall::outer_race(7.0, DepthSpec::Ratio(0.5)), "spalls[3].span_rad"),
            (Spall::outer_race(0.1, DepthSpec::Ratio(0.0)), "spalls[3].depth.ratio"),
            (Spall::outer_race(0.1, DepthSpec::Ratio(1.5)), "spalls[3].depth.ratio"),
            (Spall::outer_race(0.1, DepthSpec::Metres(-1e-6)), "spalls[3].depth.metres"),
            (
                Spall::at(SpallLocation::OuterRace { position_rad: f64::NAN }, 0.1, DepthSpec::Ratio(0.5)),
                "spalls[3].position_rad",
            ),
        ] {
            let err = effective_spall(&b, &spall, 3).unwrap_err().to_string();
            assert!(err.contains(field), "{err} lacks {field}");
        }
        let err = effective_spall(
            &b,
            &Spall::at(SpallLocation::Ball { ball_index: 8, phase_rad: 0.0 }, 0.1, DepthSpec::Ratio(0.5)),
            0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("ball_index 8"), "{err}");
    }

    #[test]
    fn smooth_profile_velocity_is_the_derivative_of_its_path() {
        let span = 0.03;
        for i in 1..200 {
            let psi = span * f64::from(i) / 200.0;
            let (beta, slope) = profile_at(SpallProfile::Smooth, psi, span);
            assert!((0.0..=1.0).contains(&beta));
            if (psi - span / 2.0).abs() > 1e-4 {
                let h = 1e-7;
                let numeric = (profile_at(SpallProfile::Smooth, psi + h, span).0
                    - profile_at(SpallProfile::Smooth, psi - h, span).0)
                    / (2.0 * h);
                assert!((numeric - slope).abs() < 1e-4 * (PI / span), "psi {psi}: {slope} vs {numeric}");
            }
        }
        let (bottom, _) = profile_at(SpallProfile::Smooth, span / 2.0, span);
        assert!((bottom - 1.0).abs() < 1e-12);
    }
}

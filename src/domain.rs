//! Shared domain types, parsed at the boundary so the numerical modules never see an impossible value.
//!
//! Every constructor returns `Result`: a `SampleRate` is finite and positive, a `ShaftSpeed` is finite and positive,
//! a `FaultLabel` is one of the four classes the product knows. Units are in the names (`hz`, `rpm`, `rad_per_s`).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Errors from building a domain value out of raw numbers or text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DomainError {
    #[error("sample rate must be a finite number above 0 Hz and at most {max_hz} Hz, got {value_hz}")]
    SampleRate { value_hz: f64, max_hz: f64 },
    #[error("shaft speed must be a finite number above 0 and at most {max_rpm} rpm, got {value_rpm} rpm")]
    ShaftSpeed { value_rpm: f64, max_rpm: f64 },
    #[error("unknown fault label '{label}': expected one of healthy, outer_race, inner_race, ball")]
    UnknownLabel { label: String },
}

/// Sampling rate of a record in hertz.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct SampleRate(f64);

impl SampleRate {
    /// Highest rate accepted: far above any accelerometer front end (so a typo like `12000000` for `12000` is caught).
    pub const MAX_HZ: f64 = 10.0e6;

    pub fn new(hz: f64) -> Result<Self, DomainError> {
        if hz.is_finite() && hz > 0.0 && hz <= Self::MAX_HZ {
            Ok(Self(hz))
        } else {
            Err(DomainError::SampleRate { value_hz: hz, max_hz: Self::MAX_HZ })
        }
    }

    pub fn hz(self) -> f64 {
        self.0
    }

    /// Nyquist frequency, half the sample rate.
    pub fn nyquist_hz(self) -> f64 {
        self.0 / 2.0
    }
}

impl TryFrom<f64> for SampleRate {
    type Error = DomainError;
    fn try_from(hz: f64) -> Result<Self, Self::Error> {
        Self::new(hz)
    }
}

impl From<SampleRate> for f64 {
    fn from(rate: SampleRate) -> f64 {
        rate.0
    }
}

impl fmt::Display for SampleRate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} Hz", self.0)
    }
}

/// Rotational speed of the shaft (the inner ring of the bearing), stored in revolutions per second.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct ShaftSpeed(f64);

impl ShaftSpeed {
    /// 600,000 rpm: above any rolling-element bearing in service; catches unit mistakes.
    pub const MAX_RPM: f64 = 600_000.0;

    pub fn from_rpm(rpm: f64) -> Result<Self, DomainError> {
        if rpm.is_finite() && rpm > 0.0 && rpm <= Self::MAX_RPM {
            Ok(Self(rpm / 60.0))
        } else {
            Err(DomainError::ShaftSpeed { value_rpm: rpm, max_rpm: Self::MAX_RPM })
        }
    }

    pub fn from_hz(hz: f64) -> Result<Self, DomainError> {
        Self::from_rpm(hz * 60.0)
    }

    /// Shaft frequency in hertz (order 1).
    pub fn hz(self) -> f64 {
        self.0
    }

    pub fn rpm(self) -> f64 {
        self.0 * 60.0
    }

    /// Angular speed `W` of the thesis, rad/s.
    pub fn rad_per_s(self) -> f64 {
        self.0 * std::f64::consts::TAU
    }
}

/// Serialised as rpm, the unit plant systems report.
impl TryFrom<f64> for ShaftSpeed {
    type Error = DomainError;
    fn try_from(rpm: f64) -> Result<Self, Self::Error> {
        Self::from_rpm(rpm)
    }
}

impl From<ShaftSpeed> for f64 {
    fn from(speed: ShaftSpeed) -> f64 {
        speed.rpm()
    }
}

impl fmt::Display for ShaftSpeed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} rpm", self.rpm())
    }
}

/// The condition classes spall diagnoses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultLabel {
    Healthy,
    OuterRace,
    InnerRace,
    Ball,
}

impl FaultLabel {
    pub const ALL: [FaultLabel; 4] =
        [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace, FaultLabel::Ball];

    pub fn as_str(self) -> &'static str {
        match self {
            FaultLabel::Healthy => "healthy",
            FaultLabel::OuterRace => "outer_race",
            FaultLabel::InnerRace => "inner_race",
            FaultLabel::Ball => "ball",
        }
    }
}

impl fmt::Display for FaultLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for FaultLabel {
    type Err = DomainError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let trimmed = s.trim();
        FaultLabel::ALL
            .into_iter()
            .find(|label| label.as_str().eq_ignore_ascii_case(trimmed))
            .ok_or_else(|| DomainError::UnknownLabel { label: s.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_rate_rejects_impossible_values() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 2.0e7] {
            assert!(SampleRate::new(bad).is_err(), "{bad} accepted");
        }
        assert_eq!(SampleRate::new(12_000.0).unwrap().nyquist_hz(), 6_000.0);
    }

    #[test]
    fn shaft_speed_units_agree() {
        let speed = ShaftSpeed::from_rpm(1797.0).unwrap();
        assert!((speed.hz() - 29.95).abs() < 1e-12);
        assert!((ShaftSpeed::from_hz(25.0).unwrap().rpm() - 1500.0).abs() < 1e-9);
        assert!(ShaftSpeed::from_rpm(0.0).is_err());
        assert!(ShaftSpeed::from_rpm(f64::NAN).is_err());
    }

    #[test]
    fn labels_round_trip_through_text_and_json() {
        for label in FaultLabel::ALL {
            assert_eq!(label.as_str().parse::<FaultLabel>().unwrap(), label);
            let json = serde_json::to_string(&label).unwrap();
            assert_eq!(json, format!("\"{}\"", label.as_str()));
        }
        let err = "cracked".parse::<FaultLabel>().unwrap_err();
        assert!(err.to_string().contains("cracked"));
    }
}

//! Rolling-element bearing geometry and its characteristic (defect) frequencies.
//!
//! Kinematics follow thesis eq. 18, 21, 27 and 31 as fixed in `model-notes.md`, for a stationary outer ring and the
//! inner ring turning with the shaft at `W`:
//! - cage (FTF): `w_c = W/2 (1 - de/dp cos a)`
//! - BPFO = `Z w_c`, BPFI = `Z (W - w_c)` (per revolution of the shaft, in orders)
//! - ball spin (BSF): `W/2 dp/de (1 - (de/dp cos a)^2)`; a ball defect strikes both races once per spin turn, so its
//!   envelope line is at 2 x BSF, modulated by the cage.
//!
//! Orders are multiples of the shaft frequency; Hz are orders times the shaft speed in Hz.

use serde::{Deserialize, Serialize};

use crate::domain::ShaftSpeed;

/// Errors from describing a bearing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BearingError {
    #[error("bearing field '{field}' must be {expected}, got {value}")]
    InvalidField { field: &'static str, expected: &'static str, value: f64 },
    #[error("ball diameter {ball_diameter_m} m must be smaller than the pitch diameter {pitch_diameter_m} m")]
    BallLargerThanPitch { ball_diameter_m: f64, pitch_diameter_m: f64 },
    #[error("unknown bearing preset '{name}': known presets are {known}")]
    UnknownPreset { name: String, known: String },
    #[error("bearing geometry '{text}': {reason}; expected a preset name or Z,ball_mm,pitch_mm[,contact_deg]")]
    Unparsable { text: String, reason: String },
}

const INCH_M: f64 = 0.0254;

/// Built-in bearings by name: (name, rolling elements, ball diameter m, pitch diameter m, description).
const PRESETS: [(&str, u32, f64, f64, &str); 3] = [
    ("6203", 8, 6.75e-3, 28.55e-3, "Paderborn test bearing 6203"),
    ("6203-cwru-fe", 8, 0.2656 * INCH_M, 1.122 * INCH_M, "CWRU fan end 6203-2RS JEM SKF"),
    ("6205-cwru-de", 9, 0.3126 * INCH_M, 1.537 * INCH_M, "CWRU drive end 6205-2RS JEM SKF"),
];

/// Geometry of a radial ball bearing; the constructor rejects shapes no bearing can have.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BearingGeometryFields", into = "BearingGeometryFields")]
pub struct BearingGeometry {
    rolling_elements: u32,
    ball_diameter_m: f64,
    pitch_diameter_m: f64,
    contact_angle_rad: f64,
}

/// The plain fields, as they travel in JSON and TOML.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingGeometryFields {
    pub rolling_elements: u32,
    pub ball_diameter_m: f64,
    pub pitch_diameter_m: f64,
    #[serde(default)]
    pub contact_angle_rad: f64,
}

impl TryFrom<BearingGeometryFields> for BearingGeometry {
    type Error = BearingError;
    fn try_from(f: BearingGeometryFields) -> Result<Self, Self::Error> {
        BearingGeometry::new(f.rolling_elements, f.ball_diameter_m, f.pitch_diameter_m, f.contact_angle_rad)
    }
}

impl From<BearingGeometry> for BearingGeometryFields {
    fn from(g: BearingGeometry) -> Self {
        BearingGeometryFields {
            rolling_elements: g.rolling_elements,
            ball_diameter_m: g.ball_diameter_m,
            pitch_diameter_m: g.pitch_diameter_m,
            contact_angle_rad: g.contact_angle_rad,
        }
    }
}

impl BearingGeometry {
    pub fn new(
        rolling_elements: u32,
        ball_diameter_m: f64,
        pitch_diameter_m: f64,
        contact_angle_rad: f64,
    ) -> Result<Self, BearingError> {
        if !(3..=200).contains(&rolling_elements) {
            return Err(BearingError::InvalidField {
                field: "rolling_elements",
                expected: "between 3 and 200",
                value: f64::from(rolling_elements),
            });
        }
        // 0.1 mm to 10 m covers miniature to slewing bearings and catches mm given as m.
        for (field, value) in [("ball_diameter_m", ball_diameter_m), ("pitch_diameter_m", pitch_diameter_m)] {
            if !(value.is_finite() && (1e-4..=10.0).contains(&value)) {
                return Err(BearingError::InvalidField { field, expected: "between 1e-4 and 10 metres", value });
            }
        }
        if ball_diameter_m >= pitch_diameter_m {
            return Err(BearingError::BallLargerThanPitch { ball_diameter_m, pitch_diameter_m });
        }
        if !(contact_angle_rad.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&contact_angle_rad)) {
            return Err(BearingError::InvalidField {
                field: "contact_angle_rad",
                expected: "in [0, pi/2) radians",
                value: contact_angle_rad,
            });
        }
        Ok(Self { rolling_elements, ball_diameter_m, pitch_diameter_m, contact_angle_rad })
    }

    /// A built-in bearing by name (`6203`, `6203-cwru-fe`, `6205-cwru-de`).
    pub fn preset(name: &str) -> Result<Self, BearingError> {
        PRESETS
            .iter()
            .find(|p| p.0.eq_ignore_ascii_case(name.trim()))
            .map(|&(_, z, de, dp, _)| Self::new(z, de, dp, 0.0))
            .unwrap_or_else(|| {
                Err(BearingError::UnknownPreset { name: name.to_string(), known: Self::preset_names().join(", ") })
            })
    }

    /// A preset name, or the numbers `Z,ball_mm,pitch_mm[,contact_deg]` as plant engineers write them.
    pub fn parse(text: &str) -> Result<Self, BearingError> {
        if !text.contains(',') {
            return Self::preset(text);
        }
        let unparsable = |reason: String| BearingError::Unparsable { text: text.to_string(), reason };
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if !(3..=4).contains(&parts.len()) {
            return Err(unparsable(format!("{} comma-separated values", parts.len())));
        }
        let number = |i: usize, what: &str| {
            parts[i].parse::<f64>().map_err(|_| unparsable(format!("{what} '{}' is not a number", parts[i])))
        };
        let z: u32 = parts[0]
            .parse()
            .map_err(|_| unparsable(format!("rolling elements '{}' is not a whole number", parts[0])))?;
        let contact_deg = if parts.len() == 4 { number(3, "contact angle")? } else { 0.0 };
        Self::new(
            z,
            number(1, "ball diameter (mm)")? * 1e-3,
            number(2, "pitch diameter (mm)")? * 1e-3,
            contact_deg.to_radians(),
        )
    }

    pub fn preset_names() -> Vec<&'static str> {
        PRESETS.iter().map(|p| p.0).collect()
    }

    /// The preset's name and description, when this geometry is exactly a preset.
    pub fn preset_name(&self) -> Option<&'static str> {
        PRESETS.iter().find(|&&(name, ..)| Self::preset(name).ok().as_ref() == Some(self)).map(|p| p.0)
    }

    pub fn rolling_elements(&self) -> u32 {
        self.rolling_elements
    }
    pub fn ball_diameter_m(&self) -> f64 {
        self.ball_diameter_m
    }
    pub fn pitch_diameter_m(&self) -> f64 {
        self.pitch_diameter_m
    }
    pub fn contact_angle_rad(&self) -> f64 {
        self.contact_angle_rad
    }

    /// `de/dp cos a`, the ratio every kinematic formula turns on.
    fn diameter_ratio(&self) -> f64 {
        self.ball_diameter_m / self.pitch_diameter_m * self.contact_angle_rad.cos()
    }

    /// Characteristic frequencies as multiples of the shaft speed.
    pub fn characteristic_orders(&self) -> CharacteristicOrders {
        let r = self.diameter_ratio();
        let z = f64::from(self.rolling_elements);
        let ftf = 0.5 * (1.0 - r);
        let bsf = 0.5 * self.pitch_diameter_m / self.ball_diameter_m * (1.0 - r * r);
        CharacteristicOrders { ftf, bpfo: z * ftf, bpfi: z * (1.0 - ftf), bsf, two_bsf: 2.0 * bsf }
    }

    /// Characteristic frequencies in Hz at a shaft speed.
    pub fn characteristic_frequencies_hz(&self, speed: ShaftSpeed) -> CharacteristicOrders {
        self.characteristic_orders().scaled(speed.hz())
    }
}

/// FTF, BPFO, BPFI, BSF and 2 x BSF, in shaft orders or (after `scaled`) in Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CharacteristicOrders {
    /// Cage (fundamental train) frequency.
    pub ftf: f64,
    /// Ball pass frequency, outer race.
    pub bpfo: f64,
    /// Ball pass frequency, inner race.
    pub bpfi: f64,
    /// Ball spin frequency.
    pub bsf: f64,
    /// Twice the ball spin frequency: the rate a ball defect strikes the races.
    pub two_bsf: f64,
}

impl CharacteristicOrders {
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            ftf: self.ftf * factor,
            bpfo: self.bpfo * factor,
            bpfi: self.bpfi * factor,
            bsf: self.bsf * factor,
            two_bsf: self.two_bsf * factor,
        }
    }

    /// The largest of the lines, the highest order a feature set must reach to see every fault.
    pub fn highest(&self) -> f64 {
        [self.ftf, self.bpfo, self.bpfi, self.bsf, self.two_bsf].into_iter().fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn cwru_drive_end_matches_published_multiples() {
        let o = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
        // CWRU's table: BPFO 3.5848, BPFI 5.4152, FTF 0.39828, "BSF" 4.7135 (which is 2 x spin).
        assert!(close(o.bpfo, 3.5848, 5e-4), "bpfo {}", o.bpfo);
        assert!(close(o.bpfi, 5.4152, 5e-4), "bpfi {}", o.bpfi);
        assert!(close(o.ftf, 0.39828, 5e-5), "ftf {}", o.ftf);
        assert!(close(o.two_bsf, 4.7135, 5e-4), "2bsf {}", o.two_bsf);
        assert!(close(o.bsf, 2.357, 1e-3), "bsf {}", o.bsf);
    }

    #[test]
    fn cwru_fan_end_matches_published_multiples() {
        let o = BearingGeometry::preset("6203-cwru-fe").unwrap().characteristic_orders();
        assert!(close(o.bpfo, 3.0530, 5e-4), "bpfo {}", o.bpfo);
        assert!(close(o.bpfi, 4.9469, 5e-4), "bpfi {}", o.bpfi);
        assert!(close(o.ftf, 0.3817, 5e-4), "ftf {}", o.ftf);
        assert!(close(o.two_bsf, 3.9874, 5e-4), "2bsf {}", o.two_bsf);
    }

    #[test]
    fn paderborn_6203_at_1500_rpm() {
        let g = BearingGeometry::preset("6203").unwrap();
        let hz = g.characteristic_frequencies_hz(ShaftSpeed::from_rpm(1500.0).unwrap());
        // model-notes: 76.4 / 123.6 Hz; the thesis rounds to 76.25 / 123 Hz.
        assert!(close(hz.bpfo, 76.4, 0.05), "bpfo {}", hz.bpfo);
        assert!(close(hz.bpfi, 123.6, 0.05), "bpfi {}", hz.bpfi);
        assert!(close(hz.bpfo, 76.25, 0.25) && close(hz.bpfi, 123.0, 0.7));
        assert!(close(hz.bpfo + hz.bpfi, 8.0 * 25.0, 1e-9), "BPFO + BPFI = Z x shaft");
    }

    #[test]
    fn geometry_text_is_a_preset_or_the_numbers() {
        assert_eq!(BearingGeometry::parse("6205-cwru-de").unwrap(), BearingGeometry::preset("6205-cwru-de").unwrap());
        let g = BearingGeometry::parse("9, 7.94, 39.04, 15").unwrap();
        assert_eq!(g.rolling_elements(), 9);
        assert!((g.contact_angle_rad() - 15f64.to_radians()).abs() < 1e-12);
        for (bad, says) in
            [("9,x,39", "'x'"), ("9,7.94", "2 comma"), ("nine,7,39", "whole number"), ("9,50,39", "ball")]
        {
            let err = BearingGeometry::parse(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    #[test]
    fn contact_angle_lowers_the_ratio() {
        let flat = BearingGeometry::new(9, 0.008, 0.04, 0.0).unwrap().characteristic_orders();
        let angled = BearingGeometry::new(9, 0.008, 0.04, 0.26).unwrap().characteristic_orders();
        assert!(angled.bpfo > flat.bpfo && angled.bpfi < flat.bpfi);
    }

    #[test]
    fn impossible_geometry_names_the_field() {
        let err = BearingGeometry::new(2, 0.008, 0.04, 0.0).unwrap_err();
        assert!(err.to_string().contains("rolling_elements"));
        let err = BearingGeometry::new(9, 8.0, 0.04, 0.0).unwrap_err();
        assert!(err.to_string().contains("ball diameter"), "{err}");
        let err = BearingGeometry::new(9, f64::NAN, 0.04, 0.0).unwrap_err();
        assert!(err.to_string().contains("ball_diameter_m"));
        let err = BearingGeometry::preset("6309").unwrap_err();
        assert!(err.to_string().contains("6205-cwru-de"));
    }

    #[test]
    fn geometry_round_trips_and_validates_through_json() {
        let g = BearingGeometry::preset("6203").unwrap();
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(serde_json::from_str::<BearingGeometry>(&json).unwrap(), g);
        assert_eq!(g.preset_name(), Some("6203"));
        let bad = r#"{"rolling_elements":9,"ball_diameter_m":0.05,"pitch_diameter_m":0.04}"#;
        assert!(serde_json::from_str::<BearingGeometry>(bad).is_err());
    }
}

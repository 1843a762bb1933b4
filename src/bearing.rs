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

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::domain::ShaftSpeed;

/// The ways a user may write a bearing, for error messages.
pub const BEARING_FORMS: &str = "a preset name (6203, 6203-cwru-fe, 6205-cwru-de), \
                                 \"Z,ball_mm,pitch_mm[,contact_deg]\" or a table { rolling_elements, \
                                 ball_diameter_mm, pitch_diameter_mm, contact_angle_deg }";

/// Errors from describing a bearing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BearingError {
    #[error("bearing field '{field}' must be {expected}, got {value}")]
    InvalidField { field: &'static str, expected: &'static str, value: f64 },
    #[error("ball diameter {ball_diameter_mm} mm must be smaller than the pitch diameter {pitch_diameter_mm} mm")]
    BallLargerThanPitch { ball_diameter_mm: f64, pitch_diameter_mm: f64 },
    #[error("unknown bearing preset '{name}': known presets are {known}; a bearing is {BEARING_FORMS}")]
    UnknownPreset { name: String, known: String },
    #[error("bearing geometry '{text}': {reason}; expected {BEARING_FORMS}")]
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
///
/// Stored (model files, simulation parameters) in metres and radians, the units of the physics; a user writes it as
/// a [`BearingSpec`], in mm and degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BearingGeometryFields", into = "BearingGeometryFields")]
pub struct BearingGeometry {
    rolling_elements: u32,
    ball_diameter_m: f64,
    pitch_diameter_m: f64,
    contact_angle_rad: f64,
}

/// The plain fields in metres and radians, as model files store them and as older dataset specs wrote them.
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

/// A bearing's numbers in the units a plant engineer writes: mm and degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingTable {
    pub rolling_elements: u32,
    pub ball_diameter_mm: f64,
    pub pitch_diameter_mm: f64,
    #[serde(default)]
    pub contact_angle_deg: f64,
}

impl BearingTable {
    pub fn check(&self) -> Result<BearingGeometry, BearingError> {
        BearingGeometry::from_mm(
            self.rolling_elements,
            self.ball_diameter_mm,
            self.pitch_diameter_mm,
            self.contact_angle_deg,
        )
    }
}

impl From<BearingGeometry> for BearingTable {
    fn from(g: BearingGeometry) -> Self {
        BearingTable {
            rolling_elements: g.rolling_elements,
            ball_diameter_mm: g.ball_diameter_mm(),
            pitch_diameter_mm: g.pitch_diameter_mm(),
            contact_angle_deg: g.contact_angle_deg(),
        }
    }
}

/// A bearing as a user writes it, in a dataset spec, on the command line or in a manifest; [`BearingSpec::check`]
/// turns it into a [`BearingGeometry`]. Written back (a spec's copy beside its set) exactly as it was given.
#[derive(Debug, Clone, PartialEq)]
pub enum BearingSpec {
    /// A preset name, or `Z,ball_mm,pitch_mm[,contact_deg]`.
    Text(String),
    /// `{ rolling_elements, ball_diameter_mm, pitch_diameter_mm, contact_angle_deg }`.
    Table(BearingTable),
    /// `{ rolling_elements, ball_diameter_m, pitch_diameter_m, contact_angle_rad }`, the form of older specs.
    Metric(BearingGeometryFields),
}

impl BearingSpec {
    pub fn check(&self) -> Result<BearingGeometry, BearingError> {
        match self {
            BearingSpec::Text(text) => BearingGeometry::parse(text),
            BearingSpec::Table(table) => table.check(),
            BearingSpec::Metric(fields) => BearingGeometry::try_from(*fields),
        }
    }
}

impl From<&str> for BearingSpec {
    fn from(text: &str) -> Self {
        BearingSpec::Text(text.to_string())
    }
}

impl Serialize for BearingSpec {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            BearingSpec::Text(text) => serializer.serialize_str(text),
            BearingSpec::Table(table) => table.serialize(serializer),
            BearingSpec::Metric(fields) => fields.serialize(serializer),
        }
    }
}

/// Every key a bearing table may hold, so that a table in either unit system (not both) is read with one pass and
/// an unknown key is named.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct AnyBearingTable {
    rolling_elements: Option<u32>,
    ball_diameter_mm: Option<f64>,
    pitch_diameter_mm: Option<f64>,
    contact_angle_deg: Option<f64>,
    ball_diameter_m: Option<f64>,
    pitch_diameter_m: Option<f64>,
    contact_angle_rad: Option<f64>,
}

impl AnyBearingTable {
    fn into_spec(self) -> Result<BearingSpec, String> {
        let rolling_elements = self.rolling_elements.ok_or("the bearing table has no rolling_elements")?;
        let millimetres = [self.ball_diameter_mm, self.pitch_diameter_mm, self.contact_angle_deg];
        let metres = [self.ball_diameter_m, self.pitch_diameter_m, self.contact_angle_rad];
        let (has_mm, has_m) = (millimetres.iter().any(Option::is_some), metres.iter().any(Option::is_some));
        let missing = |field: &str| format!("the bearing table has no {field}; a bearing is {BEARING_FORMS}");
        match (has_mm, has_m) {
            (true, true) => {
                Err(format!("the bearing table mixes mm/degree and metre/radian fields; a bearing is {BEARING_FORMS}"))
            }
            (false, true) => Ok(BearingSpec::Metric(BearingGeometryFields {
                rolling_elements,
                ball_diameter_m: self.ball_diameter_m.ok_or_else(|| missing("ball_diameter_m"))?,
                pitch_diameter_m: self.pitch_diameter_m.ok_or_else(|| missing("pitch_diameter_m"))?,
                contact_angle_rad: self.contact_angle_rad.unwrap_or(0.0),
            })),
            _ => Ok(BearingSpec::Table(BearingTable {
                rolling_elements,
                ball_diameter_mm: self.ball_diameter_mm.ok_or_else(|| missing("ball_diameter_mm"))?,
                pitch_diameter_mm: self.pitch_diameter_mm.ok_or_else(|| missing("pitch_diameter_mm"))?,
                contact_angle_deg: self.contact_angle_deg.unwrap_or(0.0),
            })),
        }
    }
}

struct BearingSpecVisitor;

impl<'de> Visitor<'de> for BearingSpecVisitor {
    type Value = BearingSpec;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a bearing: {BEARING_FORMS}")
    }

    fn visit_str<E: de::Error>(self, text: &str) -> Result<BearingSpec, E> {
        Ok(BearingSpec::Text(text.to_string()))
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<BearingSpec, A::Error> {
        let table = AnyBearingTable::deserialize(de::value::MapAccessDeserializer::new(map))?;
        table.into_spec().map_err(de::Error::custom)
    }
}

impl<'de> Deserialize<'de> for BearingSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(BearingSpecVisitor)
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
            return Err(BearingError::BallLargerThanPitch {
                ball_diameter_mm: ball_diameter_m * 1e3,
                pitch_diameter_mm: pitch_diameter_m * 1e3,
            });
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

    /// The same checks as [`BearingGeometry::new`], with errors in the units given: mm and degrees.
    pub fn from_mm(
        rolling_elements: u32,
        ball_diameter_mm: f64,
        pitch_diameter_mm: f64,
        contact_angle_deg: f64,
    ) -> Result<Self, BearingError> {
        for (field, value) in [("ball_diameter_mm", ball_diameter_mm), ("pitch_diameter_mm", pitch_diameter_mm)] {
            if !(value.is_finite() && (0.1..=10_000.0).contains(&value)) {
                return Err(BearingError::InvalidField { field, expected: "between 0.1 and 10000 mm", value });
            }
        }
        if !(contact_angle_deg.is_finite() && (0.0..90.0).contains(&contact_angle_deg)) {
            return Err(BearingError::InvalidField {
                field: "contact_angle_deg",
                expected: "in [0, 90) degrees",
                value: contact_angle_deg,
            });
        }
        Self::new(rolling_elements, ball_diameter_mm * 1e-3, pitch_diameter_mm * 1e-3, contact_angle_deg.to_radians())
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

    /// The text form of a bearing: a preset name, or the numbers `Z,ball_mm,pitch_mm[,contact_deg]` as plant
    /// engineers write them. The one parser of that form: specs, the command line and manifests all come here.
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
        Self::from_mm(z, number(1, "ball diameter (mm)")?, number(2, "pitch diameter (mm)")?, contact_deg)
    }

    /// A bearing named in free text the way the CWRU data set describes its bearings,
    /// `6205-2RS JEM SKF (Z=9, ball 7.94 mm, pitch 39.04 mm)`: `None` when the text does not name all three, an
    /// error when it names one badly (`Z=9.5`, a diameter not in mm). Snapped to the preset with the same ball count
    /// whose diameters agree to the text's 0.01 mm, so that a published rounding names the exact preset.
    pub fn from_description(text: &str) -> Result<Option<Self>, BearingError> {
        let unparsable = |reason: String| BearingError::Unparsable { text: text.to_string(), reason };
        let (Some((z_text, _)), Some(ball), Some(pitch)) =
            (number_after(text, "Z="), number_after(text, "ball"), number_after(text, "pitch"))
        else {
            return Ok(None);
        };
        let z: u32 = z_text
            .parse()
            .map_err(|_| unparsable(format!("Z={z_text}: the number of rolling elements must be a whole number")))?;
        let mm = |key: &str, (number, unit): (&str, &str)| match number.parse::<f64>() {
            Ok(value) if unit.trim_start().starts_with("mm") => Ok(value),
            _ => Err(unparsable(format!("{key} diameter '{number}' must be a number of mm ('{key} <d> mm')"))),
        };
        let parsed = Self::from_mm(z, mm("ball", ball)?, mm("pitch", pitch)?, 0.0)?;
        Ok(Some(parsed.snapped_to_preset()))
    }

    /// The preset whose ball count matches and whose diameters agree to within 0.005 mm, or `self`.
    fn snapped_to_preset(self) -> Self {
        Self::preset_names()
            .into_iter()
            .filter_map(|name| Self::preset(name).ok())
            .find(|p| {
                p.rolling_elements == self.rolling_elements
                    && (p.ball_diameter_m - self.ball_diameter_m).abs() <= 0.5e-5
                    && (p.pitch_diameter_m - self.pitch_diameter_m).abs() <= 0.5e-5
            })
            .unwrap_or(self)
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
    pub fn ball_diameter_mm(&self) -> f64 {
        self.ball_diameter_m * 1e3
    }
    pub fn pitch_diameter_mm(&self) -> f64 {
        self.pitch_diameter_m * 1e3
    }
    pub fn contact_angle_deg(&self) -> f64 {
        self.contact_angle_rad.to_degrees()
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

/// The number written right after `key` (digits, `.`, `-`, `+`) and the text after it; `None` when `key` is absent or
/// no number follows it.
fn number_after<'t>(text: &'t str, key: &str) -> Option<(&'t str, &'t str)> {
    let rest = text[text.find(key)? + key.len()..].trim_start();
    let end = rest.find(|c: char| !(c.is_ascii_digit() || ".-+".contains(c))).unwrap_or(rest.len());
    (end > 0).then(|| rest.split_at(end))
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

    #[derive(Debug, Deserialize, Serialize)]
    struct Holder {
        bearing: BearingSpec,
    }

    fn from_toml(text: &str) -> Result<BearingGeometry, String> {
        let holder: Holder = toml::from_str(text).map_err(|e| e.to_string())?;
        holder.bearing.check().map_err(|e| e.to_string())
    }

    #[test]
    fn every_written_form_gives_the_same_bearing() {
        let de = BearingGeometry::preset("6205-cwru-de").unwrap();
        let mm = "bearing = { rolling_elements = 9, ball_diameter_mm = 7.94004, pitch_diameter_mm = 39.0398 }";
        let metric = "bearing = { rolling_elements = 9, ball_diameter_m = 0.00794004, pitch_diameter_m = 0.0390398 }";
        for text in [r#"bearing = "6205-cwru-de""#, r#"bearing = "9,7.94004,39.0398""#, mm, metric] {
            let g = from_toml(text).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(g.rolling_elements(), 9, "{text}");
            assert!((g.ball_diameter_m() - de.ball_diameter_m()).abs() < 1e-12, "{text}");
            assert!((g.pitch_diameter_m() - de.pitch_diameter_m()).abs() < 1e-12, "{text}");
            assert_eq!(g.contact_angle_rad(), 0.0, "{text}");
        }
        let angled = from_toml(
            "bearing = { rolling_elements = 9, ball_diameter_mm = 8, pitch_diameter_mm = 40, \
                                contact_angle_deg = 15 }",
        );
        assert!((angled.unwrap().contact_angle_rad() - 15f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn a_spec_writes_its_bearing_back_as_it_was_given() {
        for text in [
            "bearing = \"9,7.94,39.04\"\n",
            "[bearing]\nrolling_elements = 9\nball_diameter_mm = 7.94\npitch_diameter_mm = 39.04\n\
             contact_angle_deg = 0.0\n",
            "[bearing]\nrolling_elements = 9\nball_diameter_m = 0.00794\npitch_diameter_m = 0.03904\n\
             contact_angle_rad = 0.0\n",
        ] {
            let holder: Holder = toml::from_str(text).unwrap();
            assert_eq!(toml::to_string(&holder).unwrap(), text);
        }
    }

    #[test]
    fn bad_bearing_forms_name_the_field_and_the_forms() {
        let cases = [
            ("bearing = 9", "expected a bearing: a preset name"),
            ("bearing = \"6309\"", "Z,ball_mm,pitch_mm[,contact_deg]"),
            ("bearing = \"9,7.94\"", "2 comma-separated values"),
            ("bearing = { rolling_elements = 9, ball_mm = 7.94, pitch_diameter_mm = 39 }", "unknown field `ball_mm`"),
            ("bearing = { rolling_elements = 9, pitch_diameter_mm = 39 }", "no ball_diameter_mm"),
            ("bearing = { ball_diameter_mm = 7.9, pitch_diameter_mm = 39 }", "no rolling_elements"),
            ("bearing = { rolling_elements = 9, ball_diameter_mm = 7.9, pitch_diameter_m = 0.039 }", "mixes"),
            (
                "bearing = { rolling_elements = 9, ball_diameter_mm = 0.0079, pitch_diameter_mm = 39 }",
                "ball_diameter_mm",
            ),
            (
                concat!(
                    "bearing = { rolling_elements = 9, ball_diameter_mm = 8, pitch_diameter_mm = 40, ",
                    "contact_angle_deg = 90 }"
                ),
                "contact_angle_deg",
            ),
        ];
        for (text, says) in cases {
            let err = from_toml(text).unwrap_err();
            assert!(err.contains(says), "{text}: {err}");
        }
    }

    #[test]
    fn cwru_descriptions_are_read_strictly() {
        let text = "6205-2RS JEM SKF (Z=9, ball 7.94 mm, pitch 39.04 mm)";
        let snapped = BearingGeometry::from_description(text).unwrap();
        assert_eq!(snapped, Some(BearingGeometry::preset("6205-cwru-de").unwrap()), "snapped to the preset");
        let other = BearingGeometry::from_description("Z=9, ball 8 mm, pitch 40 mm").unwrap().unwrap();
        assert_eq!(other, BearingGeometry::from_mm(9, 8.0, 40.0, 0.0).unwrap());
        for quiet in ["6205-2RS JEM SKF", "ball 7.94 mm, pitch 39.04 mm", "Z=9, ball 7.94 mm"] {
            assert_eq!(BearingGeometry::from_description(quiet).unwrap(), None, "{quiet}");
        }
        for (bad, says) in [
            ("Z=9.5, ball 7.94 mm, pitch 39.04 mm", "Z=9.5"),
            ("Z=-9, ball 7.94 mm, pitch 39.04 mm", "whole number"),
            ("Z=9, ball 0.3126 in, pitch 1.537 in", "mm"),
            ("Z=9, ball 7.9.4 mm, pitch 39.04 mm", "ball"),
            ("Z=9, ball 50 mm, pitch 39.04 mm", "smaller than the pitch"),
        ] {
            let err = BearingGeometry::from_description(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    #[test]
    fn millimetres_and_degrees_round_trip() {
        let g = BearingGeometry::from_mm(9, 7.94, 39.04, 15.0).unwrap();
        let table = BearingTable::from(g);
        assert!((table.ball_diameter_mm - 7.94).abs() < 1e-12 && (table.contact_angle_deg - 15.0).abs() < 1e-12);
        assert_eq!(table.check().unwrap(), g);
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

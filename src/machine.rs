//! A machine as a plant engineer describes it: one type for the CLI (a TOML file), the service (a JSON body) and
//! model metadata, in the units a user writes (rpm, Hz, N, mm and degrees).
//!
//! ```toml
//! id = "pump-7"                        # [a-z0-9-], 1-64 characters, starting with a letter or digit
//! bearing = "6205-cwru-de"             # a preset, "Z,ball_mm,pitch_mm[,contact_deg]", or a table in mm and degrees
//! speeds_rpm = [600, 900, 1200]        # the operating speeds, or speed_range_rpm = [600, 1200]
//! sample_rate_hz = 51200               # the sensor's rate
//! classes = ["healthy", "outer_race", "inner_race"]   # the default; "ball" on request
//! ```
//!
//! Optional: `description`; `sensor_angle_deg`, where the sensor's axis points relative to the static radial load
//! (0: along it, the usual mounting over the load zone; 90: across it); `static_load_n = [low, high]`; `rig`, the
//! simulator's 4-DOF rig in the fields of a dataset spec's `[rig]` table, when it is known; `rig_modes_hz`, the
//! housing's resonances when a tap test or a spectrum shows them; `sensor_unit` (`g` or `m_s2`) and `iso_group`
//! (1-4, see [`crate::severity::IsoGroup`]) for the vibration severity.
//!
//! [`MachineParams::check`] turns the description into a [`Machine`], whose every value is possible; the error names
//! the field at fault and what was expected.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::bearing::{BearingGeometry, BearingSpec};
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::severity::{AccelerationUnit, IsoGroup};
use crate::simulation::RigParams;

/// Why a machine description is refused; `field` names the field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MachineError {
    #[error("{field}: {message}")]
    Field { field: &'static str, message: String },
    #[error("the machine description does not parse: {message}")]
    Parse { message: String },
}

impl MachineError {
    /// The field at fault, `None` when the description did not parse at all.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            MachineError::Field { field, .. } => Some(field),
            MachineError::Parse { .. } => None,
        }
    }

    fn field_error(field: &'static str, message: impl Into<String>) -> Self {
        MachineError::Field { field, message: message.into() }
    }
}

/// A machine's name in URLs, file names and model metadata: 1-64 of `a-z`, `0-9` and `-`, starting with a letter or
/// a digit.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct MachineId(String);

impl MachineId {
    pub const MAX_LEN: usize = 64;

    pub fn new(id: &str) -> Result<Self, MachineError> {
        let valid = (1..=Self::MAX_LEN).contains(&id.len())
            && id.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
            && !id.starts_with('-');
        if valid {
            Ok(Self(id.to_string()))
        } else {
            Err(MachineError::field_error(
                "id",
                format!(
                    "'{}' must be 1-{} characters of a-z, 0-9 and '-', starting with a letter or a digit",
                    id.escape_debug(),
                    Self::MAX_LEN
                ),
            ))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for MachineId {
    type Error = MachineError;
    fn try_from(id: String) -> Result<Self, Self::Error> {
        Self::new(&id)
    }
}

impl From<MachineId> for String {
    fn from(id: MachineId) -> String {
        id.0
    }
}

impl FromStr for MachineId {
    type Err = MachineError;
    fn from_str(id: &str) -> Result<Self, Self::Err> {
        Self::new(id)
    }
}

impl fmt::Display for MachineId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The description as written (TOML or JSON), before it is checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineParams {
    pub id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    pub bearing: BearingSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speeds_rpm: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_range_rpm: Option<[f64; 2]>,
    pub sample_rate_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub classes: Option<Vec<FaultLabel>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_angle_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_load_n: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<RigParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig_modes_hz: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_unit: Option<AccelerationUnit>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iso_group: Option<IsoGroup>,
}

/// The operating speeds of a machine.
#[derive(Debug, Clone, PartialEq)]
pub enum OperatingSpeeds {
    /// The speeds it runs at, ascending, without repeats.
    Listed(Vec<ShaftSpeed>),
    /// Any speed between the two.
    Range { low: ShaftSpeed, high: ShaftSpeed },
}

impl OperatingSpeeds {
    pub fn lowest(&self) -> ShaftSpeed {
        match self {
            OperatingSpeeds::Listed(speeds) => speeds[0],
            OperatingSpeeds::Range { low, .. } => *low,
        }
    }

    pub fn highest(&self) -> ShaftSpeed {
        match self {
            OperatingSpeeds::Listed(speeds) => speeds[speeds.len() - 1],
            OperatingSpeeds::Range { high, .. } => *high,
        }
    }

    /// Whether `speed` is an operating speed, within `tolerance` (a fraction) of a listed speed or of the range.
    pub fn contains(&self, speed: ShaftSpeed, tolerance: f64) -> bool {
        let near = |a: f64, b: f64| (a - b).abs() <= tolerance * b;
        match self {
            OperatingSpeeds::Listed(speeds) => speeds.iter().any(|s| near(speed.rpm(), s.rpm())),
            OperatingSpeeds::Range { low, high } => {
                speed.rpm() >= low.rpm() * (1.0 - tolerance) && speed.rpm() <= high.rpm() * (1.0 + tolerance)
            }
        }
    }
}

/// A checked machine description: every value possible, defaults filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    params: MachineParams,
    id: MachineId,
    bearing: BearingGeometry,
    speeds: OperatingSpeeds,
    sample_rate: SampleRate,
    classes: Vec<FaultLabel>,
}

/// Classes a model is trained for unless the machine asks for others.
pub const DEFAULT_CLASSES: [FaultLabel; 3] = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];

/// Most operating speeds a machine may list.
pub const MAX_SPEEDS: usize = 64;

impl MachineParams {
    /// Read a TOML description; `source` names it in errors.
    pub fn from_toml(source: &str, text: &str) -> Result<Self, MachineError> {
        toml::from_str(text).map_err(|e| MachineError::Parse { message: format!("{source}: {e}") })
    }

    pub fn check(self) -> Result<Machine, MachineError> {
        let id = MachineId::new(&self.id)?;
        let bearing = self.bearing.check().map_err(|e| MachineError::field_error("bearing", e.to_string()))?;
        let speeds = self.check_speeds()?;
        let sample_rate = SampleRate::new(self.sample_rate_hz)
            .map_err(|e| MachineError::field_error("sample_rate_hz", e.to_string()))?;
        let classes = self.check_classes()?;
        self.check_optional()?;
        Ok(Machine { id, bearing, speeds, sample_rate, classes, params: self })
    }

    fn check_speeds(&self) -> Result<OperatingSpeeds, MachineError> {
        let speed = |field: &'static str, rpm: f64| {
            ShaftSpeed::from_rpm(rpm).map_err(|e| MachineError::field_error(field, e.to_string()))
        };
        match (&self.speeds_rpm, &self.speed_range_rpm) {
            (Some(list), None) => {
                if list.is_empty() || list.len() > MAX_SPEEDS {
                    return Err(MachineError::field_error(
                        "speeds_rpm",
                        format!("must list 1 to {MAX_SPEEDS} operating speeds, got {}", list.len()),
                    ));
                }
                let mut speeds = list.iter().map(|&rpm| speed("speeds_rpm", rpm)).collect::<Result<Vec<_>, _>>()?;
                speeds.sort_by(|a, b| a.rpm().total_cmp(&b.rpm()));
                speeds.dedup_by(|a, b| (a.rpm() - b.rpm()).abs() < 1e-9);
                Ok(OperatingSpeeds::Listed(speeds))
            }
            (None, Some([low, high])) => {
                let (low, high) = (speed("speed_range_rpm", *low)?, speed("speed_range_rpm", *high)?);
                if low.rpm() > high.rpm() {
                    return Err(MachineError::field_error(
                        "speed_range_rpm",
                        format!("[{}, {}] must be [low, high] with low <= high", low.rpm(), high.rpm()),
                    ));
                }
                Ok(OperatingSpeeds::Range { low, high })
            }
            (Some(_), Some(_)) => {
                Err(MachineError::field_error("speeds_rpm", "give speeds_rpm or speed_range_rpm, not both"))
            }
            (None, None) => Err(MachineError::field_error(
                "speeds_rpm",
                "a machine needs its operating speeds: speeds_rpm = [..] or speed_range_rpm = [low, high]",
            )),
        }
    }

    fn check_classes(&self) -> Result<Vec<FaultLabel>, MachineError> {
        let Some(given) = &self.classes else { return Ok(DEFAULT_CLASSES.to_vec()) };
        // In the product's order, each once.
        let classes: Vec<FaultLabel> = FaultLabel::ALL.into_iter().filter(|c| given.contains(c)).collect();
        if !classes.contains(&FaultLabel::Healthy) || classes.len() < 2 {
            return Err(MachineError::field_error(
                "classes",
                "must hold healthy and at least one of outer_race, inner_race, ball",
            ));
        }
        Ok(classes)
    }

    fn check_optional(&self) -> Result<(), MachineError> {
        if let Some(angle) = self.sensor_angle_deg.filter(|a| !(a.is_finite() && (0.0..=180.0).contains(a))) {
            return Err(MachineError::field_error("sensor_angle_deg", format!("must be 0-180 degrees, got {angle}")));
        }
        if let Some([low, high]) = self.static_load_n {
            if !(low.is_finite() && high.is_finite() && low > 0.0 && low <= high && high <= 1.0e7) {
                return Err(MachineError::field_error(
                    "static_load_n",
                    format!("[{low}, {high}] must be [low, high] in newtons with 0 < low <= high <= 1e7"),
                ));
            }
        }
        if let Some(modes) = &self.rig_modes_hz {
            let bad = modes.iter().find(|f| !(f.is_finite() && **f > 0.0 && **f < self.sample_rate_hz / 2.0));
            if modes.is_empty() || modes.len() > 16 || bad.is_some() {
                return Err(MachineError::field_error(
                    "rig_modes_hz",
                    format!(
                        "must list 1-16 resonance frequencies between 0 and half the sample rate ({} Hz)",
                        self.sample_rate_hz / 2.0
                    ),
                ));
            }
        }
        if self.description.as_ref().is_some_and(|d| d.len() > 1024) {
            return Err(MachineError::field_error("description", "must be at most 1024 bytes"));
        }
        Ok(())
    }
}

impl Machine {
    pub fn id(&self) -> &MachineId {
        &self.id
    }

    pub fn bearing(&self) -> BearingGeometry {
        self.bearing
    }

    pub fn speeds(&self) -> &OperatingSpeeds {
        &self.speeds
    }

    pub fn sample_rate(&self) -> SampleRate {
        self.sample_rate
    }

    pub fn classes(&self) -> &[FaultLabel] {
        &self.classes
    }

    /// Where the sensor's axis points relative to the static load, degrees (0 unless the description says).
    pub fn sensor_angle_deg(&self) -> f64 {
        self.params.sensor_angle_deg.unwrap_or(0.0)
    }

    /// The description as written, for storing and for model metadata.
    pub fn params(&self) -> &MachineParams {
        &self.params
    }
}

impl TryFrom<MachineParams> for Machine {
    type Error = MachineError;
    fn try_from(params: MachineParams) -> Result<Self, Self::Error> {
        params.check()
    }
}

impl From<Machine> for MachineParams {
    fn from(machine: Machine) -> Self {
        machine.params
    }
}

impl Serialize for Machine {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.params.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Machine {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        MachineParams::deserialize(deserializer)?.check().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PUMP: &str = r#"
        id = "pump-7"
        bearing = "6205-cwru-de"
        speeds_rpm = [1200, 600, 900, 900]
        sample_rate_hz = 51200
    "#;

    fn check(text: &str) -> Result<Machine, MachineError> {
        MachineParams::from_toml("machine.toml", text)?.check()
    }

    #[test]
    fn a_plain_description_gets_its_defaults() {
        let machine = check(PUMP).unwrap();
        assert_eq!(machine.id().as_str(), "pump-7");
        assert_eq!(machine.bearing(), BearingGeometry::preset("6205-cwru-de").unwrap());
        let OperatingSpeeds::Listed(speeds) = machine.speeds() else { panic!("listed speeds") };
        assert_eq!(speeds.iter().map(|s| s.rpm().round()).collect::<Vec<_>>(), [600.0, 900.0, 1200.0]);
        assert_eq!(machine.classes(), DEFAULT_CLASSES);
        assert_eq!(machine.sensor_angle_deg(), 0.0);
        assert!(machine.speeds().contains(ShaftSpeed::from_rpm(905.0).unwrap(), 0.01));
        assert!(!machine.speeds().contains(ShaftSpeed::from_rpm(750.0).unwrap(), 0.01));
    }

    #[test]
    fn every_bearing_form_and_a_speed_range_are_taken() {
        for bearing in
            [r#""9,7.94,39.04""#, r#"{ rolling_elements = 9, ball_diameter_mm = 7.94, pitch_diameter_mm = 39.04 }"#]
        {
            let text = format!(
                "id = \"m1\"\nbearing = {bearing}\nspeed_range_rpm = [600, 1200]\nsample_rate_hz = 12000\n\
                 classes = [\"ball\", \"healthy\", \"outer_race\"]\nsensor_angle_deg = 90\niso_group = 3\n\
                 sensor_unit = \"g\""
            );
            let machine = check(&text).unwrap();
            assert_eq!(machine.bearing().rolling_elements(), 9);
            assert_eq!(machine.speeds().highest().rpm(), 1200.0);
            assert_eq!(machine.classes(), [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::Ball]);
            assert_eq!(machine.params().iso_group, Some(IsoGroup::MediumRigid));
        }
    }

    #[test]
    fn bad_descriptions_name_their_field() {
        let cases = [
            (PUMP.replace("pump-7", "Pump 7"), "id"),
            (PUMP.replace("pump-7", "-pump"), "id"),
            (PUMP.replace("6205-cwru-de", "9,7.94"), "bearing"),
            (PUMP.replace("speeds_rpm = [1200, 600, 900, 900]", ""), "speeds_rpm"),
            (PUMP.replace("[1200, 600, 900, 900]", "[]"), "speeds_rpm"),
            (PUMP.replace("[1200, 600, 900, 900]", "[1200, -5]"), "speeds_rpm"),
            (PUMP.replace("speeds_rpm = [1200, 600, 900, 900]", "speed_range_rpm = [1200, 600]"), "speed_range_rpm"),
            (PUMP.replace("51200", "0"), "sample_rate_hz"),
            (format!("{PUMP}\nclasses = [\"outer_race\"]"), "classes"),
            (format!("{PUMP}\nsensor_angle_deg = 270"), "sensor_angle_deg"),
            (format!("{PUMP}\nstatic_load_n = [600, 300]"), "static_load_n"),
            (format!("{PUMP}\nrig_modes_hz = [30000]"), "rig_modes_hz"),
        ];
        for (text, field) in cases {
            let err = check(&text).unwrap_err();
            assert_eq!(err.field(), Some(field), "{text}: {err}");
        }
        let unknown = check(&format!("{PUMP}\nspeed = 3")).unwrap_err();
        assert!(unknown.field().is_none() && unknown.to_string().contains("speed"), "{unknown}");
    }

    #[test]
    fn a_machine_round_trips_through_json_as_written() {
        let machine = check(PUMP).unwrap();
        let json = serde_json::to_value(&machine).unwrap();
        assert_eq!(json["speeds_rpm"], serde_json::json!([1200.0, 600.0, 900.0, 900.0]));
        let back: Machine = serde_json::from_value(json).unwrap();
        assert_eq!(back, machine);
        let refused = serde_json::from_value::<Machine>(serde_json::json!({"id": "x", "bearing": "6203"}));
        assert!(refused.is_err());
    }
}

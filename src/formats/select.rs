//! Picking a channel out of a parsed MAT-file: the CWRU and Paderborn layouts, and MATLAB-style paths.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::mat::{MatFile, MatValue};
use super::{limit_samples, FileFormat, FormatError, Layout, ReadLimits, Recording};
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};

/// Most channel names listed in an error or by `list_channels` for a `.mat` file of no known layout.
const MAX_LISTED: usize = 200;

/// The damage a Paderborn bearing code states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PaderbornDamage {
    /// `K0xx`
    Healthy,
    /// `KAxx`
    OuterRace,
    /// `KIxx`
    InnerRace,
    /// `KBxx`: damage on both rings, which no single [`FaultLabel`] describes.
    OuterAndInner,
}

impl PaderbornDamage {
    /// The class spall trains on, `None` for combined damage (keep those files out of a four-class data set).
    pub fn fault_label(self) -> Option<FaultLabel> {
        match self {
            PaderbornDamage::Healthy => Some(FaultLabel::Healthy),
            PaderbornDamage::OuterRace => Some(FaultLabel::OuterRace),
            PaderbornDamage::InnerRace => Some(FaultLabel::InnerRace),
            PaderbornDamage::OuterAndInner => None,
        }
    }
}

/// What a Paderborn file name (`N15_M07_F10_KA04_1`) says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaderbornBearing {
    /// The bearing code, e.g. `KA04`.
    pub bearing_code: String,
    pub damage: PaderbornDamage,
    /// The measurement number after the code (1..=20 in the published set).
    pub measurement: u32,
}

/// Operating condition and bearing parsed from a Paderborn name.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PaderbornName {
    pub rpm: f64,
    pub torque_nm: f64,
    pub radial_load_n: f64,
    pub bearing: PaderbornBearing,
}

/// Parse `N15_M07_F10_KA04_1`: N = speed / 100 rpm, M = torque x 10 N m, F = radial force / 100 N.
pub(crate) fn parse_paderborn_name(name: &str) -> Option<PaderbornName> {
    let parts: Vec<&str> = name.split('_').collect();
    let [n, m, f, code, measurement] = parts.as_slice() else {
        return None;
    };
    let number = |part: &str, prefix: char| -> Option<f64> {
        let digits = part.strip_prefix(prefix)?;
        (digits.len() == 2 && digits.bytes().all(|b| b.is_ascii_digit())).then(|| digits.parse::<f64>().ok())?
    };
    let rpm = number(n, 'N')? * 100.0;
    let torque_nm = number(m, 'M')? / 10.0;
    let radial_load_n = number(f, 'F')? * 100.0;
    let code_bytes = code.as_bytes();
    if code_bytes.len() != 4 || code_bytes[0] != b'K' || !code_bytes[2..].iter().all(u8::is_ascii_digit) {
        return None;
    }
    let damage = match code_bytes[1] {
        b'0' => PaderbornDamage::Healthy,
        b'A' => PaderbornDamage::OuterRace,
        b'I' => PaderbornDamage::InnerRace,
        b'B' => PaderbornDamage::OuterAndInner,
        _ => return None,
    };
    let measurement = measurement.parse().ok()?;
    Some(PaderbornName {
        rpm,
        torque_nm,
        radial_load_n,
        bearing: PaderbornBearing { bearing_code: code.to_string(), damage, measurement },
    })
}

/// Sample rates of the Paderborn rasters (the `Raster` field of each `Y` entry).
fn paderborn_raster_hz(raster: &str) -> Option<f64> {
    match raster {
        "HostService" => Some(64_000.0),
        "Mech_4kHz" => Some(4_000.0),
        "Temp_1Hz" => Some(1.0),
        _ => None,
    }
}

/// The Paderborn layout of a file: the top-level struct's name and its `Y` struct array.
struct PaderbornY<'f> {
    variable: &'f str,
    field_names: &'f [String],
    elements: &'f [Vec<MatValue>],
    /// `Name` of each entry, `None` where it is not text.
    names: Vec<Option<&'f str>>,
}

impl<'f> PaderbornY<'f> {
    fn find(file: &'f MatFile) -> Option<Self> {
        file.variables.iter().find_map(|(variable, value)| {
            let MatValue::Struct { field_names, elements, .. } = value.field("Y")? else {
                return None;
            };
            let name_index = field_names.iter().position(|f| f == "Name")?;
            field_names.iter().position(|f| f == "Data")?;
            let names = elements.iter().map(|e| e[name_index].as_text()).collect();
            Some(Self { variable, field_names, elements, names })
        })
    }

    fn channel_names(&self) -> impl Iterator<Item = &'f str> + '_ {
        self.names.iter().flatten().copied()
    }

    fn field(&self, entry: usize, name: &str) -> Option<&'f MatValue> {
        self.field_names.iter().position(|f| f == name).map(|i| &self.elements[entry][i])
    }
}

/// CWRU channel variables `X<no>_<DE|FE|BA>_time` as (number, position, variable name).
fn cwru_channels(file: &MatFile) -> Vec<(String, &'static str, &str)> {
    let mut found = Vec::new();
    for (name, _) in &file.variables {
        let Some(rest) = name.strip_prefix('X') else { continue };
        for position in ["DE", "FE", "BA"] {
            if let Some(number) = rest.strip_suffix(&format!("_{position}_time")) {
                if !number.is_empty() && number.bytes().all(|b| b.is_ascii_digit()) {
                    found.push((number.to_string(), position, name.as_str()));
                }
            }
        }
    }
    found
}

fn cwru_rpm(file: &MatFile, number: &str) -> Option<f64> {
    match file.variable(&format!("X{number}RPM"))? {
        MatValue::Numeric(n) => n.scalar(),
        _ => None,
    }
}

/// Channels of a parsed MAT-file, layout aliases first, then every path to a numeric array of more than one value.
pub(crate) fn mat_channels(file: &MatFile) -> Vec<String> {
    let mut names = Vec::new();
    if let Some(y) = PaderbornY::find(file) {
        names.extend(y.channel_names().map(str::to_string));
    }
    for (_, position, variable) in cwru_channels(file) {
        if !names.iter().any(|n| n == position) {
            names.push(position.to_string());
        }
        names.push(variable.to_string());
    }
    for (name, value) in &file.variables {
        collect_paths(name.clone(), value, &mut names);
    }
    names
}

fn collect_paths(path: String, value: &MatValue, out: &mut Vec<String>) {
    if out.len() >= MAX_LISTED {
        return;
    }
    match value {
        MatValue::Numeric(n) if n.len() > 1 && !out.contains(&path) => out.push(path),
        MatValue::Cell { cells, .. } => {
            for (i, cell) in cells.iter().enumerate() {
                collect_paths(format!("{path}{{{}}}", i + 1), cell, out);
            }
        }
        MatValue::Struct { field_names, elements, .. } => {
            for (i, fields) in elements.iter().enumerate() {
                let prefix = if elements.len() == 1 { path.clone() } else { format!("{path}({})", i + 1) };
                for (field, value) in field_names.iter().zip(fields) {
                    collect_paths(format!("{prefix}.{field}"), value, out);
                }
            }
        }
        _ => {}
    }
}

/// Read the asked (or default) channel of a parsed MAT-file, with what its layout says about speed and load: the
/// Paderborn layout first, then CWRU's, then a variable or path of any file.
pub(crate) fn recording_from_mat(
    file_name: &str,
    file: &MatFile,
    channel: Option<&str>,
    limits: &ReadLimits,
) -> Result<Recording, FormatError> {
    if let Some(y) = PaderbornY::find(file) {
        if let Some(recording) = paderborn_recording(file_name, file, &y, channel, limits)? {
            return Ok(recording);
        }
    }
    let cwru = cwru_channels(file);
    if !cwru.is_empty() {
        if let Some(recording) = cwru_recording(file_name, file, &cwru, channel, limits)? {
            return Ok(recording);
        }
    }
    plain_mat_recording(file_name, file, channel, limits)
}

fn not_found(file_name: &str, file: &MatFile, wanted: &str) -> FormatError {
    FormatError::ChannelNotFound {
        file: file_name.to_string(),
        channel: wanted.to_string(),
        available: mat_channels(file),
    }
}

/// A channel of the `Y` struct array by its `Name` (default `vibration_1`), with the rate of its raster and the
/// operating condition of the file's name; `None` when an asked channel is not in `Y` (it may be a path).
fn paderborn_recording(
    file_name: &str,
    file: &MatFile,
    y: &PaderbornY<'_>,
    channel: Option<&str>,
    limits: &ReadLimits,
) -> Result<Option<Recording>, FormatError> {
    let wanted = channel.unwrap_or("vibration_1");
    let Some(index) = y.names.iter().position(|n| *n == Some(wanted)) else {
        return match channel {
            None => Err(not_found(file_name, file, wanted)),
            Some(_) => Ok(None),
        };
    };
    let data = y.field(index, "Data").ok_or_else(|| not_found(file_name, file, wanted))?;
    let samples = signal(file_name, wanted, data, limits)?;
    let rate_hz = y.field(index, "Raster").and_then(MatValue::as_text).and_then(paderborn_raster_hz);
    let stem = Path::new(file_name).file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let parsed = parse_paderborn_name(y.variable).or_else(|| parse_paderborn_name(stem));
    let mut recording = base_recording(wanted, samples, Layout::Paderborn);
    recording.sample_rate =
        rate_hz.map(SampleRate::new).transpose().map_err(|e| bad_metadata(file_name, "sample rate", e))?;
    if let Some(name) = parsed {
        recording.shaft_speed =
            Some(ShaftSpeed::from_rpm(name.rpm).map_err(|e| bad_metadata(file_name, "speed (N..)", e))?);
        recording.torque_nm = Some(name.torque_nm);
        recording.radial_load_n = Some(name.radial_load_n);
        recording.label_hint = name.bearing.damage.fault_label();
        recording.paderborn = Some(name.bearing);
    }
    Ok(Some(recording))
}

/// A CWRU channel by position (`DE`, the default, `FE`, `BA`) or variable name, with the speed of its `X<no>RPM`;
/// `None` when the asked channel is neither (it may be a path).
fn cwru_recording(
    file_name: &str,
    file: &MatFile,
    cwru: &[(String, &'static str, &str)],
    channel: Option<&str>,
    limits: &ReadLimits,
) -> Result<Option<Recording>, FormatError> {
    let position = match channel {
        None => Some("DE"),
        Some(c) => ["DE", "FE", "BA"].into_iter().find(|p| p.eq_ignore_ascii_case(c.trim())),
    };
    let chosen = match position {
        Some(position) => Some(cwru_position(file_name, file, cwru, position, channel)?),
        None => cwru.iter().find(|(_, _, v)| Some(*v) == channel),
    };
    let Some((number, _, variable)) = chosen else { return Ok(None) };
    let value = file.variable(variable).ok_or_else(|| not_found(file_name, file, variable))?;
    let samples = signal(file_name, variable, value, limits)?;
    let mut recording = base_recording(variable, samples, Layout::Cwru);
    if let Some(rpm) = cwru_rpm(file, number) {
        recording.shaft_speed =
            Some(ShaftSpeed::from_rpm(rpm).map_err(|e| bad_metadata(file_name, &format!("X{number}RPM"), e))?);
    }
    Ok(Some(recording))
}

/// The one channel at a CWRU position: some files hold a second record's channels too, and the one with an RPM
/// variable is the file's own.
fn cwru_position<'c, 'f>(
    file_name: &str,
    file: &MatFile,
    cwru: &'c [(String, &'static str, &'f str)],
    position: &str,
    channel: Option<&str>,
) -> Result<&'c (String, &'static str, &'f str), FormatError> {
    let candidates: Vec<_> = cwru.iter().filter(|(_, p, _)| *p == position).collect();
    let with_rpm: Vec<_> = candidates.iter().copied().filter(|(n, _, _)| cwru_rpm(file, n).is_some()).collect();
    match (candidates.as_slice(), with_rpm.as_slice()) {
        ([], _) => Err(not_found(file_name, file, channel.unwrap_or(position))),
        ([only], _) | (_, [only]) => Ok(*only),
        _ => Err(FormatError::ChannelRequired {
            file: file_name.to_string(),
            available: candidates.iter().map(|(_, _, v)| v.to_string()).collect(),
        }),
    }
}

/// A variable or MATLAB-style path (default: the only signal-shaped variable), with a rate and speed from scalar
/// variables named `sample_rate_hz`/`fs`/`Fs` and `rpm`/`RPM`.
fn plain_mat_recording(
    file_name: &str,
    file: &MatFile,
    channel: Option<&str>,
    limits: &ReadLimits,
) -> Result<Recording, FormatError> {
    let path = match channel {
        Some(path) => path.to_string(),
        None => {
            let candidates: Vec<&str> = file
                .variables
                .iter()
                .filter(|(_, v)| matches!(v, MatValue::Numeric(n) if n.len() > 1))
                .map(|(n, _)| n.as_str())
                .collect();
            match candidates.as_slice() {
                [only] => only.to_string(),
                _ => {
                    return Err(FormatError::ChannelRequired {
                        file: file_name.to_string(),
                        available: mat_channels(file),
                    })
                }
            }
        }
    };
    let value = resolve_path(file, &path).ok_or_else(|| not_found(file_name, file, &path))?;
    let samples = signal(file_name, &path, value, limits)?;
    let mut recording = base_recording(&path, samples, Layout::Plain);
    let scalar = |names: &[&str]| {
        names.iter().find_map(|n| match file.variable(n) {
            Some(MatValue::Numeric(v)) => v.scalar(),
            _ => None,
        })
    };
    if let Some(hz) = scalar(&["sample_rate_hz", "fs", "Fs"]) {
        recording.sample_rate = Some(SampleRate::new(hz).map_err(|e| bad_metadata(file_name, "sample rate", e))?);
    }
    if let Some(rpm) = scalar(&["rpm", "RPM"]) {
        recording.shaft_speed = Some(ShaftSpeed::from_rpm(rpm).map_err(|e| bad_metadata(file_name, "rpm", e))?);
    }
    Ok(recording)
}

fn base_recording(channel: &str, samples: Vec<f64>, layout: Layout) -> Recording {
    let mut recording = super::plain_recording(FileFormat::Mat, channel.to_string(), samples, None);
    recording.layout = layout;
    recording
}

fn bad_metadata(file: &str, field: &str, error: crate::domain::DomainError) -> FormatError {
    FormatError::BadMetadata {
        file: file.to_string(),
        field: field.to_string(),
        value: match &error {
            crate::domain::DomainError::SampleRate { value_hz, .. } => value_hz.to_string(),
            crate::domain::DomainError::ShaftSpeed { value_rpm, .. } => value_rpm.to_string(),
            crate::domain::DomainError::UnknownLabel { label } => label.clone(),
        },
        reason: error.to_string(),
    }
}

/// One step of a MATLAB-style path.
#[derive(Debug, PartialEq)]
enum Step<'a> {
    Field(&'a str),
    /// `(k)`, 1-based, into a struct array or a cell.
    Paren(usize),
    /// `{k}`, 1-based, into a cell.
    Brace(usize),
}

fn parse_path(path: &str) -> Option<(&str, Vec<Step<'_>>)> {
    let path = path.trim();
    let first_end = path.find(['.', '(', '{']).unwrap_or(path.len());
    let (head, mut rest) = path.split_at(first_end);
    if head.is_empty() {
        return None;
    }
    let mut steps = Vec::new();
    while !rest.is_empty() {
        // By character, not byte: what follows a `)` or `}` is the caller's text and may be any character.
        let mut chars = rest.chars();
        let open = chars.next()?;
        let tail = chars.as_str();
        match open {
            '.' => {
                let end = tail.find(['.', '(', '{']).unwrap_or(tail.len());
                if end == 0 {
                    return None;
                }
                steps.push(Step::Field(&tail[..end]));
                rest = &tail[end..];
            }
            '(' | '{' => {
                let close = if open == '(' { ')' } else { '}' };
                let end = tail.find(close)?;
                let index: usize = tail[..end].trim().parse().ok().filter(|&k| k >= 1)?;
                steps.push(if open == '(' { Step::Paren(index) } else { Step::Brace(index) });
                rest = &tail[end + 1..];
            }
            _ => return None,
        }
    }
    Some((head, steps))
}

/// Follow a path like `bearing.gs`, `Y(7).Data` or `c{2}` from a top-level variable.
fn resolve_path<'f>(file: &'f MatFile, path: &str) -> Option<&'f MatValue> {
    let (head, steps) = parse_path(path)?;
    let mut value = file.variable(head)?;
    // `(k)` on a struct array selects an element, which is then a 1 x 1 struct for the next `.field`.
    let mut element: Option<&'f Vec<MatValue>> = None;
    for step in steps {
        match (step, value) {
            (Step::Field(name), MatValue::Struct { field_names, elements, .. }) => {
                let fields = match element.take() {
                    Some(fields) => fields,
                    None if elements.len() == 1 => &elements[0],
                    None => return None,
                };
                value = &fields[field_names.iter().position(|f| f == name)?];
            }
            (Step::Paren(k), MatValue::Struct { elements, .. }) if element.is_none() => {
                element = Some(elements.get(k - 1)?);
            }
            (Step::Paren(k) | Step::Brace(k), MatValue::Cell { cells, .. }) if element.is_none() => {
                value = cells.get(k - 1)?;
            }
            _ => return None,
        }
    }
    if element.is_some() {
        // A bare struct element is not a signal; treat the path as unresolved.
        return None;
    }
    Some(value)
}

/// The samples of a numeric vector (any class, logical as 0/1).
fn signal(file: &str, channel: &str, value: &MatValue, limits: &ReadLimits) -> Result<Vec<f64>, FormatError> {
    let not_a_signal =
        |reason: String| FormatError::NotASignal { file: file.to_string(), channel: channel.to_string(), reason };
    match value {
        MatValue::Numeric(numeric) => {
            if numeric.complex {
                return Err(FormatError::Unsupported {
                    file: file.to_string(),
                    what: format!("channel '{channel}' is complex"),
                });
            }
            let long_dims = numeric.dims.iter().filter(|&&d| d > 1).count();
            if long_dims > 1 {
                return Err(not_a_signal(format!(
                    "a {:?} {} matrix, expected a vector (pick a column in MATLAB first)",
                    numeric.dims,
                    value.class_name()
                )));
            }
            limit_samples(file, "number of samples", numeric.len() as u64, limits)?;
            Ok(numeric.to_f64())
        }
        MatValue::Unsupported { class } => Err(FormatError::Unsupported {
            file: file.to_string(),
            what: format!("channel '{channel}' is a {} array", class.as_str()),
        }),
        other => Err(not_a_signal(format!("a {} array, expected a numeric vector", other.class_name()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paderborn_names_give_condition_and_bearing() {
        let name = parse_paderborn_name("N15_M07_F10_KA04_1").unwrap();
        assert_eq!((name.rpm, name.torque_nm, name.radial_load_n), (1500.0, 0.7, 1000.0));
        assert_eq!(name.bearing.bearing_code, "KA04");
        assert_eq!(name.bearing.damage, PaderbornDamage::OuterRace);
        let name = parse_paderborn_name("N09_M01_F04_KB23_20").unwrap();
        assert_eq!((name.rpm, name.torque_nm, name.radial_load_n), (900.0, 0.1, 400.0));
        assert_eq!(name.bearing.measurement, 20);
        assert_eq!(name.bearing.damage.fault_label(), None);
        assert_eq!(parse_paderborn_name("N15_M07_F10_K001_3").unwrap().bearing.damage, PaderbornDamage::Healthy);
        assert_eq!(parse_paderborn_name("N15_M07_F10_KI14_3").unwrap().bearing.damage, PaderbornDamage::InnerRace);
        for bad in ["N15_M07_F10_KX04_1", "N1_M07_F10_KA04_1", "N15_M07_F10_KA04", "recording", "N15_M07_F10_KA4_1"] {
            assert!(parse_paderborn_name(bad).is_none(), "{bad} parsed");
        }
    }

    #[test]
    fn paths_parse_matlab_style() {
        assert_eq!(parse_path("bearing.gs").unwrap(), ("bearing", vec![Step::Field("gs")]));
        assert_eq!(
            parse_path("S.Y(7).Data").unwrap(),
            ("S", vec![Step::Field("Y"), Step::Paren(7), Step::Field("Data")])
        );
        assert_eq!(parse_path("c{2}").unwrap(), ("c", vec![Step::Brace(2)]));
        // Any text after a closing bracket, multibyte characters included, is refused, never a panic.
        for bad in ["", ".a", "a..b", "a(0)", "a(x)", "a(1", "a{-1}", "a(1)\u{112}", "a{2}\u{1F600}.b", "a(1)x"] {
            assert!(parse_path(bad).is_none(), "{bad} parsed");
        }
    }
}

//! The machine's healthy recordings: read through [`crate::formats`], checked (rate, length, not silent, no dropout),
//! their isolated spikes bridged (as a diagnosis does), and split
//! in time into a training part (the simulated set mixes and cuts its healthy class from it) and a validation part
//! (held out: the model's false alarms are counted on it).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::CommissionError;
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{find_glitches, GlitchValidParams};
use crate::formats::{read_recording, ReadOptions};

/// Fraction of each healthy recording (of its time range) kept for validation: its last 30 %. The training part
/// gets at least two windows (one per simulated group) when the recording is long enough for more than that.
pub const VALIDATION_FRACTION: f64 = 0.3;

/// One healthy recording as the caller names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthyRecording {
    /// The file (any format [`crate::formats`] reads).
    pub path: PathBuf,
    /// The channel; `None` for the layout's default.
    #[serde(default)]
    pub channel: Option<String>,
    /// Shaft speed during the recording.
    pub rpm: f64,
    /// The recording's rate; needed when the file does not state it (CWRU files do not).
    #[serde(default)]
    pub sample_rate_hz: Option<f64>,
    /// Start of the part used, seconds from the record's start (default: its start).
    #[serde(default)]
    pub start_s: Option<f64>,
    /// End of the part used, seconds from the record's start (default: its end).
    #[serde(default)]
    pub end_s: Option<f64>,
}

impl HealthyRecording {
    /// The name reports use: the file name without its folder (a report holds no absolute path).
    pub fn name(&self) -> String {
        self.path.file_name().map_or_else(|| self.path.display().to_string(), |n| n.to_string_lossy().into_owned())
    }
}

/// A healthy recording read and checked, with its split.
#[derive(Debug, Clone)]
pub struct ReadHealthy {
    pub source: HealthyRecording,
    pub rate: SampleRate,
    pub shaft: ShaftSpeed,
    /// The samples of the part used (`start_s`..`end_s`).
    pub samples: Vec<f64>,
    /// Where the part used starts in the record, s.
    pub offset_s: f64,
    /// Samples of the part used that go to training (the rest is validation).
    pub training_len: usize,
}

impl ReadHealthy {
    pub fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / self.rate.hz()
    }

    /// The training part's time range in the record, s.
    pub fn training_range_s(&self) -> (f64, f64) {
        (self.offset_s, self.offset_s + self.training_len as f64 / self.rate.hz())
    }

    pub fn validation_samples(&self) -> &[f64] {
        &self.samples[self.training_len..]
    }

    pub fn validation_s(&self) -> f64 {
        self.validation_samples().len() as f64 / self.rate.hz()
    }
}

/// Read every recording, check it, and split it: `min_training_s` is what the simulated set needs of each
/// (one record per group), `window_s` the validation windows' length.
pub fn read_all(recordings: &[HealthyRecording], min_training_s: f64) -> Result<Vec<ReadHealthy>, CommissionError> {
    if recordings.is_empty() {
        return Err(CommissionError::NoHealthy);
    }
    recordings.iter().enumerate().map(|(index, r)| read_one(index, r, min_training_s)).collect()
}

fn read_one(index: usize, source: &HealthyRecording, min_training_s: f64) -> Result<ReadHealthy, CommissionError> {
    let bad =
        |field: &'static str, message: String| CommissionError::Healthy { index, file: source.name(), field, message };
    let shaft = ShaftSpeed::from_rpm(source.rpm).map_err(|e| bad("rpm", e.to_string()))?;
    if !source.path.is_file() {
        return Err(bad("file", "no such file".into()));
    }
    let opts = ReadOptions { channel: source.channel.clone(), ..ReadOptions::default() };
    let recording =
        read_recording(&source.path, &opts).map_err(|e| bad("file", strip_path(&e.to_string(), &source.path)))?;
    let rate = match (source.sample_rate_hz, recording.sample_rate) {
        (Some(hz), Some(stated)) if (hz - stated.hz()).abs() > 1e-6 * hz => {
            return Err(bad("sample_rate_hz", format!("{hz} Hz given but the file states {} Hz", stated.hz())))
        }
        (Some(hz), _) => SampleRate::new(hz).map_err(|e| bad("sample_rate_hz", e.to_string()))?,
        (None, Some(stated)) => stated,
        (None, None) => return Err(bad("sample_rate_hz", "the file states no rate: give sample_rate_hz".into())),
    };
    let (start, end) = time_range(source, recording.samples.len(), rate).map_err(|(f, m)| bad(f, m))?;
    let samples = recording.samples[start..end].to_vec();
    if samples.iter().all(|&x| x == samples[0]) {
        return Err(bad("file", "the part used is constant (a silent or disconnected sensor)".into()));
    }
    let samples = without_glitches(samples, rate).map_err(|m| bad("file", m))?;
    let duration_s = samples.len() as f64 / rate.hz();
    if duration_s < min_training_s {
        return Err(bad(
            "end_s",
            format!(
                "the part used is {duration_s:.3} s long; commissioning needs at least {min_training_s:.3} s of \
                 each healthy recording (one window per simulated group)"
            ),
        ));
    }
    let training_len = training_len(samples.len(), rate, min_training_s);
    Ok(ReadHealthy { source: source.clone(), rate, shaft, samples, offset_s: start as f64 / rate.hz(), training_len })
}

/// The part used with its isolated spikes bridged, as a diagnosis bridges them ([`crate::dsp::find_glitches`]), so
/// that neither the healthy class nor the baseline is built from glitches; a part with a dropout is refused (a run of
/// one value is no healthy vibration, and the windows cut from it are not checked one by one).
fn without_glitches(samples: Vec<f64>, rate: SampleRate) -> Result<Vec<f64>, String> {
    let report = find_glitches(&samples, rate, &GlitchValidParams::default()).map_err(|e| e.to_string())?;
    report
        .into_cleaned_without_dropouts()
        .map_err(|found| format!("the part used has {}; leave them out with start_s and end_s", found.describe(rate)))
}

/// Samples of a part of `len` samples that go to training: `1 - VALIDATION_FRACTION` of it, but at least
/// `min_training_s` (the validation part shrinks first; the report warns when it holds no window).
fn training_len(len: usize, rate: SampleRate, min_training_s: f64) -> usize {
    let share = (len as f64 * (1.0 - VALIDATION_FRACTION)).ceil();
    let minimum = (min_training_s * rate.hz()).ceil();
    #[allow(clippy::cast_possible_truncation, reason = "both at most `len` as f64, clamped below")]
    let samples = share.max(minimum) as usize;
    samples.min(len)
}

/// The sample range `start_s`..`end_s`, or the field at fault and why.
fn time_range(
    source: &HealthyRecording,
    len: usize,
    rate: SampleRate,
) -> Result<(usize, usize), (&'static str, String)> {
    let length_s = len as f64 / rate.hz();
    let to_sample = |field: &'static str, t: f64| {
        if !(t.is_finite() && t >= 0.0 && t <= length_s + 0.5 / rate.hz()) {
            return Err((field, format!("{t} s is outside the record, which is {length_s:.4} s long")));
        }
        #[allow(clippy::cast_possible_truncation, reason = "a rounded time within the record: at most `len`")]
        Ok(((t * rate.hz()).round() as usize).min(len))
    };
    let start = source.start_s.map(|t| to_sample("start_s", t)).transpose()?.unwrap_or(0);
    let end = source.end_s.map(|t| to_sample("end_s", t)).transpose()?.unwrap_or(len);
    if end <= start + 1 {
        return Err(("end_s", format!("must come after start_s ({:?} s to {:?} s)", source.start_s, source.end_s)));
    }
    Ok((start, end))
}

/// A format error's text without the file's folder: reports and service answers name no server path.
fn strip_path(message: &str, path: &Path) -> String {
    let name = path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    message.replace(&path.display().to_string(), &name)
}

/// The rows of a healthy manifest (the project's format, every row labelled `healthy`) as recordings; `file` is
/// relative to the manifest's folder and `rpm` is required in every row.
pub fn from_manifest(manifest: &crate::formats::manifest::Manifest) -> Result<Vec<HealthyRecording>, CommissionError> {
    let name = manifest.path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let bad = |line: u64, column: &'static str, message: String| CommissionError::HealthyManifest {
        manifest: name.clone(),
        line,
        column,
        message,
    };
    if manifest.entries.is_empty() {
        return Err(bad(1, "file", "lists no recording".into()));
    }
    manifest
        .entries
        .iter()
        .map(|entry| {
            if entry.label != crate::domain::FaultLabel::Healthy {
                return Err(bad(entry.line, "label", format!("'{}': every row must be healthy", entry.label.as_str())));
            }
            let rpm = entry.shaft_speed.ok_or_else(|| bad(entry.line, "rpm", "the shaft speed is required".into()))?;
            let time = |column: &'static str| -> Result<Option<f64>, CommissionError> {
                match entry.metadata_value(column).map(str::trim).filter(|v| !v.is_empty()) {
                    None => Ok(None),
                    Some(text) => text
                        .parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t >= 0.0)
                        .map(Some)
                        .ok_or_else(|| bad(entry.line, column, format!("'{text}' is not a time of at least 0 s"))),
                }
            };
            Ok(HealthyRecording {
                path: manifest.entry_path(entry),
                channel: entry.channel.clone(),
                rpm: rpm.rpm(),
                sample_rate_hz: entry.sample_rate.map(SampleRate::hz),
                start_s: time("start_s")?,
                end_s: time("end_s")?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recording(dir: &Path, name: &str, samples: &[f64]) -> HealthyRecording {
        let path = dir.join(name);
        crate::formats::csv_signal::write_csv(&path, "a", samples).unwrap();
        HealthyRecording {
            path,
            channel: None,
            rpm: 1797.0,
            sample_rate_hz: Some(12_000.0),
            start_s: None,
            end_s: None,
        }
    }

    #[test]
    fn spikes_are_bridged_and_a_dropout_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let clean: Vec<f64> = (0..24_000).map(|i| (i as f64 * 0.37).sin() + 0.3 * (i as f64 * 1.91).sin()).collect();
        let mut spiked = clean.clone();
        spiked[5000] = 1e12;
        let read = read_all(&[recording(dir.path(), "spiked.csv", &spiked)], 1.0).unwrap();
        assert!(read[0].samples.iter().all(|v| v.abs() < 1.5), "the spike is bridged");
        let mut dropout = clean;
        dropout[9000..9600].fill(0.0);
        let err = read_all(&[recording(dir.path(), "dropout.csv", &dropout)], 1.0).unwrap_err();
        assert!(err.to_string().contains("1 dropout (") && err.to_string().contains("0.0500 s long"), "{err}");
    }
}

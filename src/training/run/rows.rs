//! The rows of a manifest as the loader reads them: a row's recording and the stretch of it its `start_s`/`end_s`
//! select, its glitches bridged, and the bearing rows state.

use std::ops::Range;

use super::error::RunError;
use crate::bearing::BearingGeometry;
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{find_glitches, GlitchValidParams};
use crate::formats::manifest::{Manifest, ManifestEntry};
use crate::formats::ReadLimits;

pub(super) fn row_error(
    manifest: &Manifest,
    entry: &ManifestEntry,
    column: &str,
    value: &str,
    reason: String,
) -> RunError {
    RunError::Field {
        manifest: manifest.path.display().to_string(),
        line: entry.line,
        column: column.to_string(),
        value: value.to_string(),
        reason,
    }
}

/// The `start_s`/`end_s` columns of a row as a sample range of a record of `n` samples at `rate`.
fn time_range(
    manifest: &Manifest,
    entry: &ManifestEntry,
    n: usize,
    rate: SampleRate,
) -> Result<Range<usize>, RunError> {
    let duration_s = n as f64 / rate.hz();
    let read = |column: &str| -> Result<Option<f64>, RunError> {
        match entry.metadata_value(column).map(str::trim).filter(|v| !v.is_empty()) {
            None => Ok(None),
            Some(text) => {
                let value: f64 =
                    text.parse().map_err(|_| row_error(manifest, entry, column, text, "is not a number".into()))?;
                if !(value.is_finite() && value >= 0.0 && value <= duration_s + 0.5 / rate.hz()) {
                    return Err(row_error(
                        manifest,
                        entry,
                        column,
                        text,
                        format!("must be between 0 and the record's {duration_s} s"),
                    ));
                }
                Ok(Some(value))
            }
        }
    };
    let start_s = read("start_s")?.unwrap_or(0.0);
    let end_s = read("end_s")?.unwrap_or(duration_s);
    if end_s <= start_s {
        let text = entry.metadata_value("end_s").unwrap_or("").to_string();
        return Err(row_error(manifest, entry, "end_s", &text, format!("must be after start_s ({start_s} s)")));
    }
    #[allow(clippy::cast_possible_truncation, reason = "t is checked to lie within the record: a sample index up to n")]
    let to_sample = |t: f64| ((t * rate.hz()).round() as usize).min(n);
    Ok(to_sample(start_s)..to_sample(end_s))
}

/// A bearing stated by a row, read by the manifest's one rule ([`Manifest::entry_bearing`]: `geometry`, else CWRU's
/// free-text `bearing`).
pub(super) fn row_bearing(manifest: &Manifest, entry: &ManifestEntry) -> Result<Option<BearingGeometry>, RunError> {
    manifest.entry_bearing(entry).map_err(|e| match e {
        crate::formats::manifest::ManifestError::Field { manifest, line, value, reason, .. } => {
            RunError::Bearing { manifest, line, text: value, reason }
        }
        other => RunError::from(other),
    })
}

pub(super) struct Row<'a> {
    pub(super) manifest: &'a Manifest,
    pub(super) entry: &'a ManifestEntry,
    pub(super) samples: Vec<f64>,
    pub(super) rate: SampleRate,
    pub(super) speed: ShaftSpeed,
    /// Where the part used starts in the record, seconds.
    pub(super) offset_s: f64,
}

/// Read a row's recording and keep the part its `start_s`/`end_s` select; a recording as recorded (not made by
/// `spall dataset`) has its glitches bridged or is refused ([`without_glitches`]).
pub(super) fn read_row<'a>(
    manifest: &'a Manifest,
    entry: &'a ManifestEntry,
    limits: &ReadLimits,
) -> Result<Row<'a>, RunError> {
    let recording = manifest.load_recording(entry, limits)?;
    let (Some(rate), Some(speed)) = (recording.sample_rate, recording.shaft_speed) else {
        // load_recording fills both or fails; keep the error path anyway.
        return Err(row_error(manifest, entry, "sample_rate_hz", "", "is missing".into()));
    };
    let range = time_range(manifest, entry, recording.samples.len(), rate)?;
    let mut samples = recording.samples;
    samples.truncate(range.end);
    samples.drain(..range.start);
    let offset_s = range.start as f64 / rate.hz();
    let samples =
        if made_by_dataset(entry) { samples } else { without_glitches(manifest, entry, samples, rate, offset_s)? };
    Ok(Row { manifest, entry, samples, rate, speed, offset_s })
}

/// Whether `spall dataset` wrote the row (its `source` column, `simulated` or `real_healthy`, is filled): its
/// healthy part was cleaned when the set was made, and its faults are the simulator's, not an acquisition's (a
/// simulated impact can be as sharp as a spike: 6 of the 384 records of a `cwru-de` draw hold a sample the glitch
/// scan takes for one).
pub(super) fn made_by_dataset(entry: &ManifestEntry) -> bool {
    entry.metadata_value("source").is_some_and(|s| !s.trim().is_empty())
}

/// The part's samples with their isolated spikes bridged, as a diagnosis bridges them
/// ([`crate::dsp::find_glitches`]), so that no model, evaluation or baseline is built from an acquisition's
/// glitches (as `spall dataset` and `spall commission` clean their healthy recordings); a part with a dropout is
/// refused: a run of one repeated value is no vibration, and its windows are not checked one by one.
fn without_glitches(
    manifest: &Manifest,
    entry: &ManifestEntry,
    samples: Vec<f64>,
    rate: SampleRate,
    offset_s: f64,
) -> Result<Vec<f64>, RunError> {
    let (manifest_name, file) = (manifest.path.display().to_string(), entry.file.clone());
    let report = find_glitches(&samples, rate, &GlitchValidParams::default()).map_err(|source| RunError::Glitches {
        manifest: manifest_name.clone(),
        line: entry.line,
        file: file.clone(),
        source,
    })?;
    report.into_cleaned_without_dropouts().map_err(|found| RunError::Dropout {
        manifest: manifest_name,
        line: entry.line,
        file,
        dropouts: found.count,
        first_start_s: offset_s + found.first_start_s(rate),
        first_len_s: found.first_len_s(rate),
    })
}

/// The bearing the manifests state, checking that they agree.
pub(super) fn stated_bearing(manifests: &[Manifest]) -> Result<Option<BearingGeometry>, RunError> {
    let mut bearing: Option<BearingGeometry> = None;
    for manifest in manifests {
        for entry in &manifest.entries {
            if let Some(found) = row_bearing(manifest, entry)? {
                match bearing {
                    Some(earlier) if earlier != found => {
                        return Err(RunError::BearingConflict {
                            manifest: manifest.path.display().to_string(),
                            line: entry.line,
                            found: Box::new(found),
                            earlier: Box::new(earlier),
                        });
                    }
                    _ => bearing = Some(found),
                }
            }
        }
    }
    Ok(bearing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::FaultLabel;

    #[test]
    fn geometry_text_parses_presets_numbers_and_cwru_free_text() {
        let manifest =
            Manifest { path: "m.csv".into(), root: ".".into(), extra_columns: vec!["bearing".into()], entries: vec![] };
        let mut entry = ManifestEntry::new("f.mat", FaultLabel::Healthy, "g");
        entry.metadata = vec![("bearing".into(), "6205-2RS JEM SKF (Z=9, ball 7.94 mm, pitch 39.04 mm)".into())];
        assert_eq!(row_bearing(&manifest, &entry).unwrap(), Some(BearingGeometry::preset("6205-cwru-de").unwrap()));
        entry.metadata = vec![("bearing".into(), "some bearing".into())];
        assert_eq!(row_bearing(&manifest, &entry).unwrap(), None);
    }

    #[test]
    fn cwru_free_text_wants_a_whole_number_of_balls() {
        let manifest =
            Manifest { path: "m.csv".into(), root: ".".into(), extra_columns: vec!["bearing".into()], entries: vec![] };
        let mut entry = ManifestEntry::new("f.mat", FaultLabel::Healthy, "g");
        entry.metadata = vec![("bearing".into(), "6205-2RS JEM SKF (Z=9.5, ball 7.94 mm, pitch 39.04 mm)".into())];
        let err = row_bearing(&manifest, &entry).unwrap_err();
        assert!(matches!(&err, RunError::Bearing { line: 0, .. }), "{err}");
        assert!(err.to_string().contains("Z=9.5") && err.to_string().contains("whole number"), "{err}");
    }
}

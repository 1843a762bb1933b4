//! `spall evaluate --speed estimated`: every record of the manifests diagnosed twice, at the speed its file (or
//! manifest) states and at the speed estimated from its own spectrum with the speed withheld, with the accuracy of
//! both and the estimate's error per record.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use rayon::prelude::*;

use crate::diagnosis::{diagnose_with_speed, DiagnoseOptions, RecordDiagnosis, SpeedInput, SpeedSource};
use crate::domain::FaultLabel;
use crate::formats::manifest::Manifest;
use crate::formats::ReadLimits;
use crate::model_file::ModelFile;

/// One record diagnosed at both speeds.
struct RecordComparison {
    file: String,
    label: FaultLabel,
    file_rpm: f64,
    stated: RecordDiagnosis,
    /// The diagnosis with the speed withheld, or why there is none.
    estimated: Result<RecordDiagnosis, String>,
}

/// Windows diagnosed as `label`, and windows.
fn correct_windows(d: &RecordDiagnosis, label: FaultLabel) -> (usize, usize) {
    (d.windows.iter().filter(|w| w.label == label).count(), d.windows.len())
}

fn compare(
    model: &ModelFile,
    manifest: &Manifest,
    index: usize,
    window_s: Option<f64>,
) -> anyhow::Result<RecordComparison> {
    let entry = &manifest.entries[index];
    let recording = manifest.load_recording(entry, &ReadLimits::default())?;
    let file = manifest.entry_path(entry).display().to_string();
    let rate = recording.sample_rate.with_context(|| format!("{file}: no sample rate"))?;
    let shaft = recording.shaft_speed.with_context(|| format!("{file}: no shaft speed to compare with"))?;
    let samples = span(entry, &recording.samples, rate.hz()).with_context(|| file.clone())?;
    let options = DiagnoseOptions { window_s, ..DiagnoseOptions::default() };
    let given = SpeedInput { stated: Some((shaft, SpeedSource::File)), range: None };
    let stated = diagnose_with_speed(model, samples, rate, given, options).with_context(|| file.clone())?;
    let estimated =
        diagnose_with_speed(model, samples, rate, SpeedInput::default(), options).map_err(|e| e.to_string());
    Ok(RecordComparison { file, label: entry.label, file_rpm: shaft.rpm(), stated, estimated })
}

/// The part of a record its manifest row's `start_s` / `end_s` columns select (the whole record without them), as
/// `spall evaluate` reads it.
fn span<'a>(
    entry: &crate::formats::manifest::ManifestEntry,
    samples: &'a [f64],
    rate_hz: f64,
) -> anyhow::Result<&'a [f64]> {
    let seconds = |column: &str| -> anyhow::Result<Option<f64>> {
        let text = entry.metadata_value(column).map(str::trim).filter(|t| !t.is_empty());
        text.map(|t| t.parse::<f64>().with_context(|| format!("{column} '{t}' is not a number"))).transpose()
    };
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "clamped to the record's length")]
    let index = |s: f64| ((s * rate_hz).round().max(0.0) as usize).min(samples.len());
    let start = seconds("start_s")?.map_or(0, index);
    let end = seconds("end_s")?.map_or(samples.len(), index);
    anyhow::ensure!(start < end, "start_s / end_s select no samples");
    Ok(&samples[start..end])
}

/// Diagnose every record of `manifests` at both speeds and print the comparison.
pub fn evaluate_speed(
    model: &ModelFile,
    manifests: &[PathBuf],
    window_s: Option<f64>,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let mut records = Vec::new();
    for path in manifests {
        let manifest = Manifest::load(path)?;
        let compared: Vec<RecordComparison> = (0..manifest.entries.len())
            .into_par_iter()
            .map(|i| compare(model, &manifest, i, window_s))
            .collect::<anyhow::Result<_>>()?;
        records.extend(compared);
    }
    writeln!(
        out,
        "{:<44} {:<11} {:>8} {:>10} {:>8} {:>9} {:>11} {:>11}",
        "file", "label", "file rpm", "estimate", "error %", "confid.", "file speed", "estimated"
    )?;
    let (mut windows, mut right_stated, mut right_estimated, mut records_stated, mut records_estimated) =
        (0, 0, 0, 0, 0);
    let (mut within_half, mut within_one) = (0, 0);
    let classes = model.pipeline.classes();
    let known = records.iter().filter(|r| classes.contains(&r.label)).count();
    for r in &records {
        let (right, total) = correct_windows(&r.stated, r.label);
        let name = std::path::Path::new(&r.file).file_name().and_then(|n| n.to_str()).unwrap_or(&r.file);
        if !classes.contains(&r.label) {
            if let Ok(d) = &r.estimated {
                let error = (d.speed.rpm - r.file_rpm) / r.file_rpm * 100.0;
                within_half += usize::from(error.abs() <= 0.5);
                within_one += usize::from(error.abs() <= 1.0);
                writeln!(
                    out,
                    "{name:<44} {:<11} {:>8.1} {:>10.2} {error:>+8.3} {:>9.3}  (not a class of the model)",
                    r.label.as_str(),
                    r.file_rpm,
                    d.speed.rpm,
                    d.speed.confidence.unwrap_or(f64::NAN)
                )?;
            } else {
                writeln!(out, "{name:<44} {:<11} {:>8.1} no estimate", r.label.as_str(), r.file_rpm)?;
            }
            continue;
        }
        windows += total;
        right_stated += right;
        records_stated += usize::from(r.stated.label == r.label);
        match &r.estimated {
            Ok(d) => {
                let (right_e, _) = correct_windows(d, r.label);
                right_estimated += right_e;
                records_estimated += usize::from(d.label == r.label);
                let error = (d.speed.rpm - r.file_rpm) / r.file_rpm * 100.0;
                within_half += usize::from(error.abs() <= 0.5);
                within_one += usize::from(error.abs() <= 1.0);
                let confidence = d.speed.confidence.unwrap_or(f64::NAN);
                writeln!(
                    out,
                    "{name:<44} {:<11} {:>8.1} {:>10.2} {error:>+8.3} {confidence:>9.3} {:>5}/{:<5} {:>5}/{:<5}",
                    r.label.as_str(),
                    r.file_rpm,
                    d.speed.rpm,
                    right,
                    total,
                    right_e,
                    total
                )?;
            }
            Err(e) => writeln!(out, "{name:<44} {:<11} {:>8.1} no estimate: {e}", r.label.as_str(), r.file_rpm)?,
        }
    }
    let n = records.len();
    let pct = |a: usize, b: usize| if b == 0 { f64::NAN } else { 100.0 * a as f64 / b as f64 };
    writeln!(
        out,
        "estimate within 0.5 %: {within_half}/{n} records ({:.1} %); within 1 %: {within_one}/{n} ({:.1} %)",
        pct(within_half, n),
        pct(within_one, n)
    )?;
    writeln!(out, "window accuracy (labels the model knows): file speed {right_stated}/{windows} ({:.2} %), estimated speed {right_estimated}/{windows} ({:.2} %)", pct(right_stated, windows), pct(right_estimated, windows))?;
    writeln!(
        out,
        "record accuracy (labels the model knows): file speed {records_stated}/{known} ({:.1} %), estimated speed \
         {records_estimated}/{known} ({:.1} %)",
        pct(records_stated, known),
        pct(records_estimated, known)
    )?;
    Ok(())
}

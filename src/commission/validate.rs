//! Validation of a commissioned model on what it did not train on: the real healthy recordings' held-out parts, and
//! a held-out simulated set; and the evidence behind the warnings (bearing lines in the healthy recordings).

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use super::healthy::ReadHealthy;
use super::report::{HealthyFalseAlarms, LineToBackground, RecallRow, RecordingFalseAlarms};
use super::CommissionError;
use crate::diagnosis::{diagnose, DiagnoseOptions, LineEvidence, RecordDiagnosis};
use crate::domain::FaultLabel;
use crate::features::CharacteristicLine;
use crate::formats::manifest::Manifest;
use crate::formats::ReadLimits;
use crate::model_file::ModelFile;

/// The characteristic line of a fault class.
pub fn class_line(class: FaultLabel) -> Option<CharacteristicLine> {
    match class {
        FaultLabel::Healthy => None,
        FaultLabel::OuterRace => Some(CharacteristicLine::Bpfo),
        FaultLabel::InnerRace => Some(CharacteristicLine::Bpfi),
        FaultLabel::Ball => Some(CharacteristicLine::TwoBsf),
    }
}

/// The first harmonic's peak over background of `line` in a diagnosis.
pub fn line_value(lines: &[LineEvidence], line: CharacteristicLine) -> Option<f64> {
    lines.iter().find(|l| l.line == line).and_then(|l| l.peak_to_background.first().copied())
}

/// The model on the validation part of every healthy recording long enough for one window.
pub fn healthy_false_alarms(
    model: &ModelFile,
    healthy: &[ReadHealthy],
    window_s: f64,
) -> Result<HealthyFalseAlarms, CommissionError> {
    let mut per_recording = Vec::new();
    for h in healthy {
        let (windows, false_alarms) = if h.validation_s() >= window_s {
            let d = diagnose(model, h.validation_samples(), h.rate, h.shaft, DiagnoseOptions::default())?;
            (d.windows.len(), d.windows.iter().filter(|w| w.label != FaultLabel::Healthy).count())
        } else {
            (0, 0)
        };
        per_recording.push(RecordingFalseAlarms {
            recording: h.source.name(),
            validation_s: h.validation_s(),
            windows,
            false_alarms,
        });
    }
    let windows: usize = per_recording.iter().map(|r| r.windows).sum();
    let false_alarms: usize = per_recording.iter().map(|r| r.false_alarms).sum();
    let rate = (windows > 0).then(|| false_alarms as f64 / windows as f64);
    Ok(HealthyFalseAlarms { windows, false_alarms, rate, per_recording })
}

/// Each healthy recording's whole part diagnosed: its bearing lines (for the warning and the real background).
pub fn healthy_diagnoses(model: &ModelFile, healthy: &[ReadHealthy]) -> Result<Vec<RecordDiagnosis>, CommissionError> {
    healthy.iter().map(|h| Ok(diagnose(model, &h.samples, h.rate, h.shaft, DiagnoseOptions::default())?)).collect()
}

/// One held-out simulated record's answer.
struct HeldOut {
    class: FaultLabel,
    span_deg: f64,
    windows: usize,
    correct: usize,
    line: Option<f64>,
}

/// Each fault class's characteristic-line values (peak over background), one per record.
pub type ClassLines = BTreeMap<FaultLabel, Vec<f64>>;

/// The model on every fault record of the held-out simulated set: recall per class and span, and the class lines.
pub fn held_out_simulated(
    model: &ModelFile,
    manifest_path: &Path,
) -> Result<(Vec<RecallRow>, ClassLines), CommissionError> {
    let manifest = Manifest::load(manifest_path).map_err(crate::training::run::RunError::from)?;
    let faults: Vec<_> = manifest.entries.iter().filter(|e| e.label != FaultLabel::Healthy).collect();
    let answers: Vec<HeldOut> = faults
        .par_iter()
        .map(|entry| {
            let recording =
                manifest.load_recording(entry, &ReadLimits::default()).map_err(crate::training::run::RunError::from)?;
            let (Some(rate), Some(shaft)) = (recording.sample_rate, recording.shaft_speed) else {
                return Err(CommissionError::Internal { message: format!("{}: no rate or speed", entry.file) });
            };
            let d = diagnose(model, &recording.samples, rate, shaft, DiagnoseOptions::default())?;
            let span_deg = entry.metadata_value("span_deg").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
            Ok(HeldOut {
                class: entry.label,
                span_deg,
                windows: d.windows.len(),
                correct: d.windows.iter().filter(|w| w.label == entry.label).count(),
                line: class_line(entry.label).and_then(|l| line_value(&d.lines, l)),
            })
        })
        .collect::<Result<_, CommissionError>>()?;
    let mut rows: BTreeMap<(FaultLabel, u64), (f64, usize, usize)> = BTreeMap::new();
    let mut lines = ClassLines::new();
    for a in &answers {
        let row = rows.entry((a.class, a.span_deg.to_bits())).or_insert((a.span_deg, 0, 0));
        row.1 += a.windows;
        row.2 += a.correct;
        lines.entry(a.class).or_default().extend(a.line);
    }
    let mut recall: Vec<RecallRow> = rows
        .into_iter()
        .map(|((class, _), (span_deg, windows, correct))| RecallRow {
            class,
            span_deg,
            windows,
            correct,
            recall: if windows > 0 { correct as f64 / windows as f64 } else { 0.0 },
        })
        .collect();
    recall.sort_by(|a, b| a.class.cmp(&b.class).then(a.span_deg.total_cmp(&b.span_deg)));
    Ok((recall, lines))
}

/// Geometric mean (of peak-over-background ratios, which multiply); 0 for none.
pub fn geometric_mean(values: &[f64]) -> f64 {
    let positive: Vec<f64> = values.iter().copied().filter(|v| *v > 0.0 && v.is_finite()).collect();
    if positive.is_empty() {
        return 0.0;
    }
    (positive.iter().map(|v| v.ln()).sum::<f64>() / positive.len() as f64).exp()
}

/// Per fault class of the model: its line on the held-out simulated records against the real healthy recordings.
pub fn line_to_background(
    classes: &[FaultLabel],
    simulated: &ClassLines,
    healthy: &[RecordDiagnosis],
) -> Vec<LineToBackground> {
    classes
        .iter()
        .filter_map(|&class| {
            let line = class_line(class)?;
            let simulated = geometric_mean(simulated.get(&class).map_or(&[][..], Vec::as_slice));
            let real: Vec<f64> = healthy.iter().filter_map(|d| line_value(&d.lines, line)).collect();
            let real_healthy = geometric_mean(&real);
            let ratio = if real_healthy > 0.0 { simulated / real_healthy } else { 0.0 };
            Some(LineToBackground { class, line, simulated, real_healthy, ratio })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometric_mean_matches_the_definition() {
        assert_eq!(geometric_mean(&[]), 0.0);
        assert!((geometric_mean(&[2.0, 8.0]) - 4.0).abs() < 1e-12);
        assert!((geometric_mean(&[3.0, 0.0, f64::NAN]) - 3.0).abs() < 1e-12);
    }
}

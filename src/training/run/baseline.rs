//! The healthy baseline beside the pipeline: the healthy recordings as recorded, at the model's rate, fitted by
//! [`crate::baseline`]. Kept apart from training's windows and search: the classifier never sees it.
//!
//! Which rows: an explicit baseline manifest ([`BaselineRows::Every`]) must list only healthy recordings (optional
//! `start_s`/`end_s` select a stretch); from the training manifests ([`BaselineRows::AsRecorded`]) only the healthy
//! rows with no `source` are taken: a row written by `spall dataset` (`source` = `real_healthy`) is a healthy
//! stretch mixed with noise to some SNR, not the machine as recorded, and would widen the baseline.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use super::error::RunError;
use super::load::bring_to_rate;
use super::rows::{made_by_dataset, read_row};
use crate::baseline::{BaselineScore, BaselineValidParams, HealthyBaseline, HealthyRecording};
use crate::domain::{FaultLabel, SampleRate};
use crate::formats::manifest::{Manifest, ManifestEntry};
use crate::formats::ReadLimits;
use crate::training::windows::window_ranges;

/// Which rows of the manifests the baseline is fitted from (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaselineRows {
    /// Every row, each of which must be labelled healthy.
    Every,
    /// The healthy rows recorded as they are (no `source` column value).
    AsRecorded,
}

/// Fit the baseline of the healthy rows of `manifests` brought to `rate`; `Ok(None)` when
/// [`BaselineRows::AsRecorded`] finds no such row.
pub fn fit_baseline(
    manifests: &[PathBuf],
    rows: BaselineRows,
    rate: SampleRate,
    params: &BaselineValidParams,
    cancel: &AtomicBool,
) -> Result<Option<HealthyBaseline>, RunError> {
    let parsed: Vec<Manifest> = manifests.iter().map(|p| Manifest::load(p)).collect::<Result<_, _>>()?;
    let mut recordings: Vec<(String, Vec<f64>, crate::domain::ShaftSpeed)> = Vec::new();
    for manifest in &parsed {
        for entry in &manifest.entries {
            if cancel.load(Ordering::Relaxed) {
                return Err(RunError::Cancelled);
            }
            if !takes(manifest, entry, rows)? {
                continue;
            }
            let mut row = read_row(manifest, entry, &ReadLimits::default())?;
            bring_to_rate(&mut row, rate)?;
            let name = format!("{}:{} ({})", manifest.path.display(), entry.line, entry.file);
            recordings.push((name, row.samples, row.speed));
        }
    }
    if recordings.is_empty() {
        return match (rows, parsed.first()) {
            (BaselineRows::Every, Some(first)) => {
                Err(RunError::EmptyManifest { manifest: first.path.display().to_string() })
            }
            (BaselineRows::Every, None) => Err(RunError::NoManifests),
            (BaselineRows::AsRecorded, _) => Ok(None),
        };
    }
    let healthy: Vec<HealthyRecording<'_>> = recordings
        .iter()
        .map(|(name, samples, shaft)| HealthyRecording { name, samples, sample_rate: rate, shaft: *shaft })
        .collect();
    params.fit(&healthy).map(Some).map_err(|source| RunError::Baseline { source })
}

/// Whether the baseline takes `entry`.
fn takes(manifest: &Manifest, entry: &ManifestEntry, rows: BaselineRows) -> Result<bool, RunError> {
    match rows {
        BaselineRows::Every if entry.label != FaultLabel::Healthy => Err(RunError::NotHealthy {
            manifest: manifest.path.display().to_string(),
            line: entry.line,
            label: entry.label,
        }),
        BaselineRows::Every => Ok(true),
        BaselineRows::AsRecorded => Ok(entry.label == FaultLabel::Healthy && !made_by_dataset(entry)),
    }
}

/// Every window of `manifests` (cut as [`super::load_windows`] cuts them: in manifest and row order, whole windows
/// of `window_s` at `rate`) scored against `baseline`; `None` for a window without signal.
pub(super) fn score_windows(
    manifests: &[PathBuf],
    window_s: f64,
    rate: SampleRate,
    baseline: &HealthyBaseline,
    cancel: &AtomicBool,
) -> Result<Vec<Option<BaselineScore>>, RunError> {
    use rayon::prelude::*;
    let parsed: Vec<Manifest> = manifests.iter().map(|p| Manifest::load(p)).collect::<Result<_, _>>()?;
    let mut scores = Vec::new();
    for manifest in &parsed {
        for entry in &manifest.entries {
            if cancel.load(Ordering::Relaxed) {
                return Err(RunError::Cancelled);
            }
            let mut row = read_row(manifest, entry, &ReadLimits::default())?;
            bring_to_rate(&mut row, rate)?;
            let context = |source| RunError::Windows {
                manifest: manifest.path.display().to_string(),
                line: entry.line,
                file: entry.file.clone(),
                source,
            };
            let ranges = window_ranges(row.samples.len(), rate, window_s).map_err(context)?;
            let window_scores: Vec<Option<BaselineScore>> = ranges
                .par_iter()
                .map(|range| {
                    let sum = baseline.sum(&row.samples[range.clone()], rate).map_err(|source| RunError::Spectrum {
                        manifest: manifest.path.display().to_string(),
                        line: entry.line,
                        file: entry.file.clone(),
                        start_s: row.offset_s + range.start as f64 / rate.hz(),
                        source,
                    })?;
                    Ok(baseline.score(&sum))
                })
                .collect::<Result<_, RunError>>()?;
            scores.extend(window_scores);
        }
    }
    Ok(scores)
}

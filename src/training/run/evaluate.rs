//! Evaluation: a model (every member) on every window of the manifests, scored per window, group, speed and record
//! (module docs of [`super`]).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::baseline::score_windows;
use super::error::RunError;
use super::load::LoadedSet;
use super::load::{load_windows, LoadOptions, WindowInfo};
use crate::baseline::Verdict;
use crate::classifier::{ClassifierError, Diagnosis};
use crate::domain::FaultLabel;
use crate::formats::ReadLimits;
use crate::model_file::{ModelFile, ModelMetadata};
use crate::training::evaluate::{detection, evaluate, majority_vote, ConfusionMatrix, Evaluation, KeyScore};

/// Settings of [`evaluate_manifests`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvaluateOptions {
    /// Window length; `None` = the model's training window.
    pub window_s: Option<f64>,
    /// Rate records are resampled down to; `None` = the model's training rate when it had one, else each set's lowest.
    pub target_sample_rate_hz: Option<f64>,
}

/// One record's windows and their majority verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordVerdict {
    pub record: String,
    pub file: String,
    pub group: String,
    pub label: FaultLabel,
    pub shaft_speed_rpm: f64,
    pub windows: usize,
    /// Windows diagnosed as the true label (0 for a label the model does not know).
    pub correct_windows: usize,
    /// The label most windows got.
    pub majority: FaultLabel,
    /// Whether the label is one of the model's classes.
    pub known_label: bool,
}

/// Everything `spall evaluate` reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationReport {
    pub model_classes: Vec<FaultLabel>,
    pub window_s: f64,
    pub sample_rate_hz: f64,
    pub windows: usize,
    /// Window scores; `per_key` is per group.
    pub overall: Evaluation,
    pub per_rpm: BTreeMap<String, KeyScore>,
    /// Records with a known label whose majority verdict is right, and how many there are.
    pub per_file: KeyScore,
    pub files: Vec<RecordVerdict>,
}

impl EvaluationReport {
    pub fn confusion(&self) -> &ConfusionMatrix {
        &self.overall.confusion
    }
}

/// Diagnose every window of the manifests with the model and score the diagnoses (module docs).
pub fn evaluate_manifests(
    model: &ModelFile,
    manifests: &[PathBuf],
    opts: &EvaluateOptions,
    cancel: &AtomicBool,
) -> Result<EvaluationReport, RunError> {
    let (metadata, pipeline) = (&model.metadata, &model.pipeline);
    let window_s = opts.window_s.unwrap_or(metadata.training.window_s);
    let [rate_lo, rate_hi] = metadata.training.sample_rate_hz_range.hz();
    let target = opts.target_sample_rate_hz.or((rate_lo == rate_hi).then_some(rate_lo));
    let load = LoadOptions {
        window_s,
        target_sample_rate_hz: target,
        keep_bins: None,
        limits: ReadLimits::default(),
        demodulation: metadata.demodulation,
    };
    let loaded = load_windows(manifests, &load, cancel)?;
    // Each member reads the windows with its own encoder; the answer is the members' mean probability.
    let per_member: Vec<Vec<Diagnosis>> = model
        .members()
        .map(|member| {
            let encoder = member.encoder();
            let rows: Vec<Vec<f64>> = loaded
                .spectra
                .par_iter()
                .map(|w| Ok(encoder.encode_normalised(&w.normalised, w.order_step)?.features))
                .collect::<Result<_, ClassifierError>>()?;
            member.predict_features_rows(&rows)
        })
        .collect::<Result<_, _>>()?;
    let diagnoses: Vec<Diagnosis> = model.mean_answers(&per_member);
    let truth: Vec<FaultLabel> = loaded.info.iter().map(|w| w.label).collect();
    let predicted: Vec<FaultLabel> = diagnoses.iter().map(|d| d.label).collect();
    let classes = pipeline.classes();
    let groups: Vec<String> = loaded.info.iter().map(|w| w.group.clone()).collect();
    let rpms: Vec<String> = loaded.info.iter().map(|w| format!("{:.0}", w.shaft_speed.rpm())).collect();
    let mut overall = evaluate(classes, &truth, &predicted, &groups)?;
    let verdicts = window_verdicts(metadata, manifests, window_s, &loaded, &diagnoses, cancel)?;
    overall.detection = detection(&truth, &verdicts);
    let per_rpm = evaluate(classes, &truth, &predicted, &rpms)?.per_key;
    let records: Vec<String> = loaded.info.iter().map(|w| w.record.clone()).collect();
    let votes = majority_vote(&records, &diagnoses)?;
    let files = record_verdicts(&loaded.info, &predicted, &votes, classes);
    let known: Vec<&RecordVerdict> = files.iter().filter(|f| f.known_label).collect();
    let per_file = KeyScore { correct: known.iter().filter(|f| f.majority == f.label).count(), total: known.len() };
    Ok(EvaluationReport {
        model_classes: classes.to_vec(),
        window_s,
        sample_rate_hz: loaded.info.first().map_or(0.0, |w| w.sample_rate.hz()),
        windows: loaded.len(),
        overall,
        per_rpm,
        per_file,
        files,
    })
}

/// Each window's verdict: its label against the model's baseline ([`Verdict::of`]), the label itself without one.
fn window_verdicts(
    metadata: &ModelMetadata,
    manifests: &[PathBuf],
    window_s: f64,
    loaded: &LoadedSet,
    diagnoses: &[Diagnosis],
    cancel: &AtomicBool,
) -> Result<Vec<Verdict>, RunError> {
    let label_verdict = |d: &Diagnosis| Verdict::Class(d.label);
    let (Some(baseline), Some(first)) = (&metadata.baseline, loaded.info.first()) else {
        return Ok(diagnoses.iter().map(label_verdict).collect());
    };
    if !baseline.fits_rate(first.sample_rate) {
        return Ok(diagnoses.iter().map(label_verdict).collect());
    }
    let scores = score_windows(manifests, window_s, first.sample_rate, baseline, cancel)?;
    if scores.len() != diagnoses.len() {
        let (got, expected) = (scores.len(), diagnoses.len());
        return Err(crate::training::TrainingError::LengthMismatch { what: "baseline scores", got, expected }.into());
    }
    Ok(diagnoses
        .iter()
        .zip(&scores)
        .map(|(d, s)| Verdict::of(d.label, d.score(d.label), s.as_ref().map(|s| s.abnormal)))
        .collect())
}

/// One verdict per record, in the order the records first appear, with its windows counted.
fn record_verdicts(
    info: &[WindowInfo],
    predicted: &[FaultLabel],
    votes: &BTreeMap<String, FaultLabel>,
    classes: &[FaultLabel],
) -> Vec<RecordVerdict> {
    let mut files: Vec<RecordVerdict> = Vec::new();
    let mut index: BTreeMap<&str, usize> = BTreeMap::new();
    for (w, &predicted) in info.iter().zip(predicted) {
        let k = *index.entry(&w.record).or_insert_with(|| {
            files.push(RecordVerdict {
                record: w.record.clone(),
                file: w.file.clone(),
                group: w.group.clone(),
                label: w.label,
                shaft_speed_rpm: w.shaft_speed.rpm(),
                windows: 0,
                correct_windows: 0,
                majority: votes[&w.record],
                known_label: classes.contains(&w.label),
            });
            files.len() - 1
        });
        files[k].windows += 1;
        files[k].correct_windows += usize::from(predicted == w.label);
    }
    files
}

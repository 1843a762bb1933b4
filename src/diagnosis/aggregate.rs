//! Step 4, the windows gathered into the record's answer: every window's own answer, the mean of their
//! probabilities (the record's scores, its label the most probable class) and the means behind the evidence.

use std::collections::BTreeMap;

use serde::Serialize;

use super::agreement::{agreement, MemberMeans};
use super::evidence::{add_to_mean, Evidence, EvidenceScope, LineEvidence, LineEvidenceMean, SpectrumEvidenceMean};
use super::window::WindowAnalysis;
use crate::baseline::{BaselineScore, Verdict};
use crate::classifier::Diagnosis;
use crate::domain::{FaultLabel, ShaftSpeed};
use crate::model_file::ModelFile;

/// One window's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowDiagnosis {
    pub index: usize,
    pub start_s: f64,
    pub label: FaultLabel,
    pub scores: BTreeMap<FaultLabel, f64>,
    /// The window against the model's healthy baseline; `null` when the model has none (step `verdict`).
    pub baseline: Option<BaselineScore>,
    /// The label, or `abnormal` (step `verdict`, [`Verdict::of`]).
    pub verdict: Verdict,
    /// Share of the model's members whose own answer is `label` (`agreement`).
    pub agreement: f64,
}

/// The windows' answers and means so far.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RecordAggregate {
    classes: Vec<FaultLabel>,
    count: usize,
    windows: Vec<WindowDiagnosis>,
    mean_probabilities: Vec<f64>,
    member_means: MemberMeans,
    lines: LineEvidenceMean,
    /// Only when the caller asked for the evidence spectrum.
    spectrum: Option<SpectrumEvidenceMean>,
}

/// What the windows say about the record.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RecordAnswer {
    pub(super) diagnosis: Diagnosis,
    pub(super) agreement: f64,
    pub(super) windows: Vec<WindowDiagnosis>,
    pub(super) lines: Vec<LineEvidence>,
    pub(super) evidence: Option<Evidence>,
}

impl RecordAggregate {
    /// For a record of `count` windows diagnosed with `model`, with the evidence spectrum of `evidence`'s windows.
    pub(super) fn new(model: &ModelFile, count: usize, evidence: Option<EvidenceScope>) -> Self {
        let classes = model.pipeline.classes().to_vec();
        let orders = model.metadata.bearing.characteristic_orders();
        Self {
            mean_probabilities: vec![0.0; classes.len()],
            member_means: MemberMeans::new(model.member_count(), classes.len(), count),
            classes,
            count,
            windows: Vec::with_capacity(count),
            lines: LineEvidenceMean::new(orders, count),
            spectrum: evidence.map(|scope| SpectrumEvidenceMean::new(scope, count, orders)),
        }
    }

    /// Add the next window, in window order (the means are summed in that order).
    pub(super) fn add(&mut self, window: WindowAnalysis) {
        self.lines.add(&window.spectrum);
        add_to_mean(&mut self.mean_probabilities, &window.probabilities, self.count);
        self.member_means.add(&window.member_probabilities);
        let answer = Diagnosis::from_probabilities(&self.classes, &window.probabilities);
        self.windows.push(WindowDiagnosis {
            index: window.index,
            start_s: window.start_s,
            label: answer.label,
            scores: answer.scores,
            baseline: None,
            verdict: Verdict::Class(answer.label),
            agreement: agreement(&window.probabilities, &window.member_probabilities),
        });
        if let Some(spectrum) = &mut self.spectrum {
            spectrum.add(window.index, &window.spectrum, &window.encoded);
        }
    }

    /// The record's answer; `needed_order` bounds the evidence spectrum.
    pub(super) fn finish(self, shaft: ShaftSpeed, needed_order: f64) -> RecordAnswer {
        let record_lines = if self.spectrum.is_some() { self.lines.feature_evidence() } else { Vec::new() };
        RecordAnswer {
            diagnosis: Diagnosis::from_probabilities(&self.classes, &self.mean_probabilities),
            agreement: self.member_means.agreement(&self.mean_probabilities),
            windows: self.windows,
            lines: self.lines.finish(shaft),
            evidence: self.spectrum.map(|s| s.finish(needed_order, record_lines)),
        }
    }
}

//! The validation report of a commissioning run: what was chosen, how the model scores on what it did not train on,
//! what to be careful about, and where the time went. The same report goes into the model's metadata.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::domain::FaultLabel;
use crate::features::CharacteristicLine;

/// Everything a commissioning run reports; no absolute path (recordings are named by their file name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommissionReport {
    pub machine_id: String,
    pub chosen: ChosenParameters,
    /// Leave-one-group-out cross-validation of the chosen parameters on the simulated set (inner CV).
    pub cross_validation: InnerCrossValidation,
    /// The model's healthy label on the held-out (validation) parts of the real healthy recordings.
    pub healthy_label_false_alarms: HealthyFalseAlarms,
    /// Recall on a held-out simulated set (its own seed, so its own rigs, loads, positions and noise draws), per
    /// class and spall span.
    pub held_out_simulated_recall: Vec<RecallRow>,
    /// Per simulated fault class: how far its characteristic line stands above the background, on the held-out
    /// simulated records and on the real healthy recordings.
    pub line_to_background: Vec<LineToBackground>,
    pub warnings: Vec<CommissionWarning>,
    /// Wall time of each phase, s, in the order they ran.
    pub phases_s: Vec<PhaseTime>,
    pub total_s: f64,
}

/// The parameters the run chose, with the reasons where they are not the caller's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenParameters {
    pub sample_rate_hz: f64,
    pub sample_rate_reason: String,
    pub window_s: f64,
    pub seed: u64,
    pub calls: usize,
    pub members: usize,
    pub classes: Vec<FaultLabel>,
    pub simulated_speeds_rpm: Vec<f64>,
    pub static_loads_n: Vec<f64>,
    pub outer_race_positions_deg: Vec<[f64; 2]>,
    /// `machine` (the description's rig) or `randomised` (the simulator's rig with drawn stiffness factors).
    pub rig: String,
    /// Fraction of each healthy recording's part kept for validation (its end).
    pub validation_fraction: f64,
    pub simulated_records: u64,
    pub held_out_simulated_records: u64,
    /// The encoder and SVM the search chose, as `spall model inspect` shows them.
    pub encoder: serde_json::Value,
    pub svm: serde_json::Value,
}

/// The first member's leave-one-group-out scores, and every member's mean error (each member is searched on its own
/// draw of the simulated set, so their errors differing says how much the draw mattered).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InnerCrossValidation {
    pub mean_error: f64,
    pub fold_errors: BTreeMap<String, f64>,
    /// One per member, in member order (the first is `mean_error`).
    #[serde(default)]
    pub member_mean_errors: Vec<f64>,
}

/// Windows of the real healthy validation parts that the model did not call healthy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HealthyFalseAlarms {
    pub windows: usize,
    pub false_alarms: usize,
    /// `false_alarms / windows`; `None` when no validation window fits.
    pub rate: Option<f64>,
    pub per_recording: Vec<RecordingFalseAlarms>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingFalseAlarms {
    pub recording: String,
    pub validation_s: f64,
    pub windows: usize,
    pub false_alarms: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecallRow {
    pub class: FaultLabel,
    pub span_deg: f64,
    pub windows: usize,
    pub correct: usize,
    pub recall: f64,
}

/// A class's characteristic line (first harmonic): geometric mean of peak over background.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineToBackground {
    pub class: FaultLabel,
    pub line: CharacteristicLine,
    /// On the held-out simulated records of the class (fault mixed into the real background).
    pub simulated: f64,
    /// On the real healthy recordings (the background alone).
    pub real_healthy: f64,
    /// `simulated / real_healthy`: about 1 means the simulated fault does not show above the real background.
    pub ratio: f64,
}

/// Why a run's result should be read with care.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommissionWarningCode {
    /// A healthy recording already shows one of the bearing's lines clearly.
    HealthyShowsBearingLine,
    /// The healthy recordings leave fewer validation windows than a false-alarm rate needs.
    TooLittleHealthyData,
    /// An operating speed lies outside the healthy recordings' speeds.
    SpeedOutsideHealthy,
    /// The machine asks for ball faults, and the ball fault's line (2 x BSF) lies too close to a race line to be told
    /// from it (`features::ball_line_conflicts`): the model may read race faults as ball faults.
    BallLineNearRaceLine,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommissionWarning {
    pub code: CommissionWarningCode,
    pub message: String,
}

/// A phase of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    ReadHealthy,
    Generate,
    Train,
    Validate,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::ReadHealthy => "read_healthy",
            Phase::Generate => "generate",
            Phase::Train => "train",
            Phase::Validate => "validate",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseTime {
    pub phase: Phase,
    pub seconds: f64,
}

impl CommissionReport {
    /// The report as a table for a person.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let c = &self.chosen;
        let _ = writeln!(s, "machine {}: classes {:?}", self.machine_id, c.classes);
        let _ = writeln!(s, "sample rate     {}", c.sample_rate_reason);
        let _ = writeln!(
            s,
            "window          {} s, seed {}, {} calls, {} member(s)",
            c.window_s, c.seed, c.calls, c.members
        );
        let _ = writeln!(
            s,
            "simulated set   {} records (held out: {}), speeds {:?} rpm, loads {:?} N, outer race at {:?} deg, rig {}",
            c.simulated_records,
            c.held_out_simulated_records,
            c.simulated_speeds_rpm,
            c.static_loads_n,
            c.outer_race_positions_deg,
            c.rig
        );
        let cv = &self.cross_validation;
        let _ = writeln!(s, "inner CV error  {:.3} (per held-out group {:?})", cv.mean_error, cv.fold_errors);
        if cv.member_mean_errors.len() > 1 {
            let members: Vec<String> = cv.member_mean_errors.iter().map(|e| format!("{e:.3}")).collect();
            let _ = writeln!(s, "members' inner CV errors  {}", members.join(" / "));
        }
        let f = &self.healthy_label_false_alarms;
        let rate = f.rate.map_or_else(|| "n/a".to_string(), |r| format!("{:.1} %", 100.0 * r));
        let _ = writeln!(
            s,
            "healthy-label false alarms  {rate} ({} of {} held-out real healthy windows; validation fraction {})",
            f.false_alarms, f.windows, c.validation_fraction
        );
        let _ = writeln!(s, "{:<12} {:>9} {:>8} {:>8}", "class", "span_deg", "windows", "recall");
        for r in &self.held_out_simulated_recall {
            let _ = writeln!(
                s,
                "{:<12} {:>9.2} {:>8} {:>7.1} %",
                r.class.as_str(),
                r.span_deg,
                r.windows,
                100.0 * r.recall
            );
        }
        for l in &self.line_to_background {
            let _ = writeln!(
                s,
                "{:<12} line {:<8} simulated {:>7.2}, real healthy {:>6.2}, ratio {:>6.2}",
                l.class.as_str(),
                l.line.as_str(),
                l.simulated,
                l.real_healthy,
                l.ratio
            );
        }
        for w in &self.warnings {
            let _ = writeln!(
                s,
                "warning {}: {}",
                serde_json::to_value(w.code).unwrap_or_default().as_str().unwrap_or(""),
                w.message
            );
        }
        let phases: Vec<String> =
            self.phases_s.iter().map(|p| format!("{} {:.1} s", p.phase.as_str(), p.seconds)).collect();
        let _ = writeln!(s, "wall time       {:.1} s ({})", self.total_s, phases.join(", "));
        s
    }
}

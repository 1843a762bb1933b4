//! Evaluation arithmetic: confusion matrix, accuracy, balanced accuracy, per-key accuracy, majority vote.
//!
//! Samples whose true label the model does not know cannot be right or wrong in the model's terms; they are left
//! out of every score and reported apart, with what the model called them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::TrainingError;
use crate::baseline::Verdict;
use crate::classifier::Diagnosis;
use crate::domain::FaultLabel;

/// Counts of (true, predicted) pairs: `counts[t][p]`, rows true, columns predicted, both in `classes` order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfusionMatrix {
    pub classes: Vec<FaultLabel>,
    pub counts: Vec<Vec<usize>>,
}

impl ConfusionMatrix {
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    pub fn correct(&self) -> usize {
        (0..self.classes.len()).map(|i| self.counts[i][i]).sum()
    }

    /// Fraction of samples on the diagonal; `None` without samples.
    pub fn accuracy(&self) -> Option<f64> {
        let total = self.total();
        (total > 0).then(|| self.correct() as f64 / total as f64)
    }

    /// Mean over the true classes present of each class's recall; `None` without samples.
    pub fn balanced_accuracy(&self) -> Option<f64> {
        let recalls: Vec<f64> = (0..self.classes.len())
            .filter_map(|i| {
                let row: usize = self.counts[i].iter().sum();
                (row > 0).then(|| self.counts[i][i] as f64 / row as f64)
            })
            .collect();
        (!recalls.is_empty()).then(|| recalls.iter().sum::<f64>() / recalls.len() as f64)
    }
}

/// Correct and total samples of one key (a group, a file, an operating condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyScore {
    pub correct: usize,
    pub total: usize,
}

impl KeyScore {
    pub fn accuracy(&self) -> f64 {
        self.correct as f64 / self.total as f64
    }
}

/// Everything computed from one set of predictions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub confusion: ConfusionMatrix,
    pub accuracy: Option<f64>,
    pub balanced_accuracy: Option<f64>,
    /// Accuracy per key over the samples with a known label.
    pub per_key: BTreeMap<String, KeyScore>,
    /// For each true label the model does not know: how many samples, by predicted label.
    pub unknown_labels: BTreeMap<FaultLabel, BTreeMap<FaultLabel, usize>>,
    /// What the verdicts detect, over every sample (a label the model does not know included).
    #[serde(flatten)]
    pub detection: DetectionScores,
}

/// Missed detections (fault samples whose verdict is healthy) and false alarms (healthy samples whose verdict is
/// anything else), with the counts behind the rates, and the verdicts' confusion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionScores {
    pub fault_windows: usize,
    pub missed_detections: usize,
    /// `missed_detections / fault_windows`; `None` without fault samples.
    pub missed_detection_rate: Option<f64>,
    pub healthy_windows: usize,
    pub false_alarms: usize,
    /// `false_alarms / healthy_windows`; `None` without healthy samples.
    pub false_alarm_rate: Option<f64>,
    pub verdict_confusion: VerdictConfusion,
}

/// Counts of (true label, verdict) pairs: `counts[t][v]`, rows the true labels present, columns the verdicts
/// given, both sorted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VerdictConfusion {
    pub labels: Vec<FaultLabel>,
    pub verdicts: Vec<Verdict>,
    pub counts: Vec<Vec<usize>>,
}

/// The detection scores of `verdicts` against `truth` (same length).
pub fn detection(truth: &[FaultLabel], verdicts: &[Verdict]) -> DetectionScores {
    let mut labels: Vec<FaultLabel> = truth.to_vec();
    labels.sort();
    labels.dedup();
    let mut columns: Vec<Verdict> = verdicts.to_vec();
    columns.sort();
    columns.dedup();
    let mut counts = vec![vec![0usize; columns.len()]; labels.len()];
    let (mut fault_windows, mut missed, mut healthy_windows, mut alarms) = (0, 0, 0, 0);
    for (&t, &v) in truth.iter().zip(verdicts) {
        if let (Some(r), Some(c)) = (labels.iter().position(|&l| l == t), columns.iter().position(|&x| x == v)) {
            counts[r][c] += 1;
        }
        if t == FaultLabel::Healthy {
            healthy_windows += 1;
            alarms += usize::from(!v.is_healthy());
        } else {
            fault_windows += 1;
            missed += usize::from(v.is_healthy());
        }
    }
    let rate = |k: usize, n: usize| (n > 0).then(|| k as f64 / n as f64);
    DetectionScores {
        fault_windows,
        missed_detections: missed,
        missed_detection_rate: rate(missed, fault_windows),
        healthy_windows,
        false_alarms: alarms,
        false_alarm_rate: rate(alarms, healthy_windows),
        verdict_confusion: VerdictConfusion { labels, verdicts: columns, counts },
    }
}

/// Score predictions against the truth. `keys[i]` is sample i's key for the per-key breakdown.
pub fn evaluate(
    model_classes: &[FaultLabel],
    truth: &[FaultLabel],
    predicted: &[FaultLabel],
    keys: &[String],
) -> Result<Evaluation, TrainingError> {
    let n = truth.len();
    for (what, got) in [("predicted", predicted.len()), ("keys", keys.len())] {
        if got != n {
            return Err(TrainingError::LengthMismatch { what, got, expected: n });
        }
    }
    let mut classes = model_classes.to_vec();
    classes.sort();
    classes.dedup();
    let index = |label: FaultLabel| classes.iter().position(|&c| c == label);
    let mut counts = vec![vec![0usize; classes.len()]; classes.len()];
    let mut per_key: BTreeMap<String, KeyScore> = BTreeMap::new();
    let mut unknown_labels: BTreeMap<FaultLabel, BTreeMap<FaultLabel, usize>> = BTreeMap::new();
    for i in 0..n {
        let Some(t) = index(truth[i]) else {
            *unknown_labels.entry(truth[i]).or_default().entry(predicted[i]).or_default() += 1;
            continue;
        };
        // A prediction outside the model's classes cannot come from the model; it still counts as wrong.
        let hit = predicted[i] == truth[i];
        if let Some(p) = index(predicted[i]) {
            counts[t][p] += 1;
        }
        let score = per_key.entry(keys[i].clone()).or_insert(KeyScore { correct: 0, total: 0 });
        score.total += 1;
        score.correct += usize::from(hit);
    }
    let confusion = ConfusionMatrix { classes, counts };
    Ok(Evaluation {
        accuracy: confusion.accuracy(),
        balanced_accuracy: confusion.balanced_accuracy(),
        confusion,
        per_key,
        unknown_labels,
        detection: detection(truth, &predicted.iter().map(|&p| Verdict::Class(p)).collect::<Vec<_>>()),
    })
}

/// The label of each key (a file) by majority over its windows' diagnoses; a tie goes to the class with the larger
/// summed probability, then to the first in class order.
pub fn majority_vote<K: Ord + Clone>(
    keys: &[K],
    diagnoses: &[Diagnosis],
) -> Result<BTreeMap<K, FaultLabel>, TrainingError> {
    if keys.len() != diagnoses.len() {
        return Err(TrainingError::LengthMismatch { what: "diagnoses", got: diagnoses.len(), expected: keys.len() });
    }
    let mut tallies: BTreeMap<K, BTreeMap<FaultLabel, (usize, f64)>> = BTreeMap::new();
    for (key, d) in keys.iter().zip(diagnoses) {
        let tally = tallies.entry(key.clone()).or_default();
        tally.entry(d.label).or_insert((0, 0.0)).0 += 1;
        for (&label, &p) in &d.scores {
            tally.entry(label).or_insert((0, 0.0)).1 += p;
        }
    }
    Ok(tallies
        .into_iter()
        .map(|(key, tally)| {
            let mut best: Option<(FaultLabel, (usize, f64))> = None;
            for (label, score) in tally {
                let better = match best {
                    None => true,
                    Some((_, b)) => score.0 > b.0 || (score.0 == b.0 && score.1 > b.1),
                };
                if better {
                    best = Some((label, score));
                }
            }
            (key, best.map_or(FaultLabel::Healthy, |b| b.0))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use FaultLabel::{Ball, Healthy, InnerRace, OuterRace};

    #[test]
    fn confusion_matrix_of_a_hand_made_set_is_exact() {
        let truth = [Healthy, Healthy, Healthy, OuterRace, OuterRace, InnerRace, InnerRace, InnerRace, Ball, Ball];
        let predicted =
            [Healthy, Healthy, OuterRace, OuterRace, InnerRace, InnerRace, InnerRace, Healthy, Healthy, OuterRace];
        let keys: Vec<String> = ["a", "a", "a", "b", "b", "c", "c", "c", "d", "d"].map(String::from).to_vec();
        let e = evaluate(&[Healthy, OuterRace, InnerRace], &truth, &predicted, &keys).unwrap();
        assert_eq!(e.confusion.classes, vec![Healthy, OuterRace, InnerRace]);
        assert_eq!(e.confusion.counts, vec![vec![2, 1, 0], vec![0, 1, 1], vec![1, 0, 2]]);
        assert_eq!(e.accuracy, Some(5.0 / 8.0));
        let balanced = (2.0 / 3.0 + 1.0 / 2.0 + 2.0 / 3.0) / 3.0;
        assert!((e.balanced_accuracy.unwrap() - balanced).abs() < 1e-15);
        assert_eq!(e.per_key["a"], KeyScore { correct: 2, total: 3 });
        assert_eq!(e.per_key["b"], KeyScore { correct: 1, total: 2 });
        assert_eq!(e.per_key["c"].accuracy(), 2.0 / 3.0);
        assert!(!e.per_key.contains_key("d"), "ball is unknown to the model");
        assert_eq!(e.unknown_labels[&Ball], [(Healthy, 1), (OuterRace, 1)].into_iter().collect());
    }

    #[test]
    fn empty_and_mismatched_inputs() {
        let e = evaluate(&[Healthy, Ball], &[], &[], &[]).unwrap();
        assert_eq!((e.accuracy, e.balanced_accuracy), (None, None));
        let err = evaluate(&[Healthy], &[Healthy], &[], &["k".to_string()]).unwrap_err();
        assert!(matches!(err, TrainingError::LengthMismatch { what: "predicted", .. }));
    }

    fn d(label: FaultLabel, p: [f64; 3]) -> Diagnosis {
        Diagnosis { label, scores: [(Healthy, p[0]), (OuterRace, p[1]), (InnerRace, p[2])].into_iter().collect() }
    }

    #[test]
    fn majority_vote_counts_windows_then_breaks_ties_by_probability() {
        let keys = ["f1", "f1", "f1", "f2", "f2", "f3"];
        let diagnoses = [
            d(OuterRace, [0.2, 0.5, 0.3]),
            d(OuterRace, [0.1, 0.6, 0.3]),
            d(Healthy, [0.9, 0.05, 0.05]),
            d(Healthy, [0.4, 0.3, 0.3]),
            d(InnerRace, [0.1, 0.1, 0.8]),
            d(Healthy, [0.5, 0.25, 0.25]),
        ];
        let votes = majority_vote(&keys, &diagnoses).unwrap();
        assert_eq!(votes["f1"], OuterRace, "two windows against one, whatever the probabilities");
        assert_eq!(votes["f2"], InnerRace, "one each: 0.8 + 0.3 beats 0.4 + 0.1");
        assert_eq!(votes["f3"], Healthy);
        assert!(majority_vote(&keys[..2], &diagnoses).is_err());
    }
}

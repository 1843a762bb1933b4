//! The SVM behind one small trait, [`Classifier`], implemented with libsvm-rs (a pure-Rust port of LIBSVM).
//!
//! Why libsvm-rs and not linfa-svm (measured on this machine, seeded 3-class poly-5 problem of 800 x 60, C = 4,
//! gamma 0.05, coef0 1): libsvm-rs 0.9.2 one-vs-one fit 77 ms (363 ms with LIBSVM's own probability calibration),
//! linfa-svm 0.8.1 one-vs-rest as 3 binary fits 300 ms (454 ms with its Platt scaling), best of 5 in a scratch
//! crate outside this repository. `cargo bench --bench svm` here: 82 ms for `svm_train` alone, 353 ms for
//! [`SvmValidParams::fit`] with the seeded calibration, 71 us for one prediction from a feature row. linfa-svm is
//! two-class only, its polynomial kernel has no gamma and its one-vs-rest wrapper gives labels without
//! probabilities; libsvm-rs is the algorithm scikit-learn (and so the thesis) uses: one-vs-one with pairwise Platt
//! scaling coupled by the method of Wu, Lin and Weng. Its models are serde (behind its `serde` feature) and
//! re-validated by libsvm-rs when deserialised.
//!
//! Determinism: LIBSVM calibrates each pair's Platt sigmoid on a 5-fold CV whose shuffle draws from a process-wide
//! `rand()` replica that cannot be reseeded, so a model would depend on what was fitted before it in the process
//! (and on thread timing when folds run in parallel). We therefore train LIBSVM without its probability option and
//! do the calibration ourselves exactly as LIBSVM does (same folds layout, same decision-value sign convention,
//! LIBSVM's `sigmoid_train`), but with the shuffle drawn from a ChaCha8 generator seeded by
//! [`SvmParams::platt_seed`] and the pair index. The fitted A, B go into the LIBSVM model, whose
//! `predict_probability` then applies the pairwise coupling.
//!
//! Kernels: polynomial `(gamma <u, v> + coef0)^degree`, RBF `exp(-gamma |u - v|^2)` and linear `<u, v>`; penalty C.

use libsvm_rs::predict::{predict_probability, predict_values};
use libsvm_rs::probability::sigmoid_train;
use libsvm_rs::train::svm_train;
use libsvm_rs::{KernelType, SvmNode, SvmParameter, SvmProblem, SvmType};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::error::ClassifierError;
use super::rows::{check_row, check_rows};
use crate::domain::FaultLabel;

/// A fitted probabilistic classifier over feature rows.
pub trait Classifier {
    /// The classes in the order of [`Classifier::predict_proba`]'s output.
    fn classes(&self) -> &[FaultLabel];
    /// Length of the rows the classifier takes.
    fn n_features(&self) -> usize;
    /// One probability per class, summing to 1.
    fn predict_proba(&self, row: &[f64]) -> Result<Vec<f64>, ClassifierError>;
}

/// The SVM kernel and its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
// Externally tagged (`{"polynomial": {...}}`): postcard, a non-self-describing format, cannot read internal tags.
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SvmKernel {
    /// `(gamma <u, v> + coef0)^degree`.
    Polynomial { gamma: f64, coef0: f64, degree: u32 },
    /// `exp(-gamma |u - v|^2)`.
    Rbf { gamma: f64 },
    /// `<u, v>`: each pairwise decision is a weighted sum of the features, so on evidence-like features (the line
    /// encoder's log line-to-background ratios) a stronger line never moves a window away from its class - a
    /// curved kernel fitted on simulated faults may, where real faults are stronger than any simulated one.
    /// Last, so that files written before it existed keep their variant indices.
    Linear,
}

/// Unchecked SVM settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SvmParams {
    pub kernel: SvmKernel,
    /// Penalty C on margin violations.
    pub c: f64,
    /// Seed of the shuffles of the probability calibration's internal 5-fold CV.
    pub platt_seed: u64,
}

impl Default for SvmParams {
    /// The region the thesis found best: polynomial of degree 5, coef0 1, C 4.
    fn default() -> Self {
        Self { kernel: SvmKernel::Polynomial { gamma: 0.05, coef0: 1.0, degree: 5 }, c: 4.0, platt_seed: 0 }
    }
}

impl SvmParams {
    pub fn new(kernel: SvmKernel, c: f64) -> Self {
        Self { kernel, c, platt_seed: 0 }
    }

    pub fn platt_seed(mut self, seed: u64) -> Self {
        self.platt_seed = seed;
        self
    }

    /// Largest polynomial degree accepted: beyond it `(.)^degree` overflows for ordinary scaled rows.
    pub const MAX_DEGREE: u32 = 20;

    pub fn check(self) -> Result<SvmValidParams, ClassifierError> {
        let positive = |field: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 && value <= 1e6 {
                Ok(())
            } else {
                Err(ClassifierError::InvalidParam { field, expected: "a finite number in (0, 1e6]", value })
            }
        };
        positive("c", self.c)?;
        match self.kernel {
            SvmKernel::Polynomial { gamma, coef0, degree } => {
                positive("gamma", gamma)?;
                if !(coef0.is_finite() && coef0.abs() <= 1e6) {
                    return Err(ClassifierError::InvalidParam {
                        field: "coef0",
                        expected: "a finite number in [-1e6, 1e6]",
                        value: coef0,
                    });
                }
                if !(1..=Self::MAX_DEGREE).contains(&degree) {
                    return Err(ClassifierError::InvalidParam {
                        field: "degree",
                        expected: "a whole number from 1 to 20",
                        value: f64::from(degree),
                    });
                }
            }
            SvmKernel::Rbf { gamma } => positive("gamma", gamma)?,
            SvmKernel::Linear => {}
        }
        Ok(SvmValidParams { params: self })
    }
}

/// Checked SVM settings, ready to fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SvmParams", into = "SvmParams")]
pub struct SvmValidParams {
    params: SvmParams,
}

impl TryFrom<SvmParams> for SvmValidParams {
    type Error = ClassifierError;
    fn try_from(p: SvmParams) -> Result<Self, Self::Error> {
        p.check()
    }
}

impl From<SvmValidParams> for SvmParams {
    fn from(s: SvmValidParams) -> Self {
        s.params
    }
}

/// LIBSVM's integer class code for a label: its index in `FaultLabel::ALL`.
fn class_code(label: FaultLabel) -> i32 {
    match label {
        FaultLabel::Healthy => 0,
        FaultLabel::OuterRace => 1,
        FaultLabel::InnerRace => 2,
        FaultLabel::Ball => 3,
    }
}

fn code_label(code: i32) -> Option<FaultLabel> {
    usize::try_from(code).ok().and_then(|i| FaultLabel::ALL.get(i).copied())
}

/// Dense row to LIBSVM's sparse nodes, 1-based, zeros included (so every row has the same node count).
fn nodes(row: &[f64]) -> Vec<SvmNode> {
    (1..).zip(row).map(|(index, &value)| SvmNode { index, value }).collect()
}

impl SvmValidParams {
    pub fn params(&self) -> SvmParams {
        self.params
    }

    fn libsvm_parameter(&self) -> SvmParameter {
        let (kernel_type, gamma, coef0, degree) = match self.params.kernel {
            SvmKernel::Polynomial { gamma, coef0, degree } => (KernelType::Polynomial, gamma, coef0, degree as i32),
            SvmKernel::Rbf { gamma } => (KernelType::Rbf, gamma, 0.0, 3),
            // The linear kernel reads no gamma, but LIBSVM replaces a zero gamma by 1/features when it trains, and
            // the stored parameters must equal these for the model to load.
            SvmKernel::Linear => (KernelType::Linear, 1.0, 0.0, 3),
        };
        SvmParameter {
            svm_type: SvmType::CSvc,
            kernel_type,
            degree,
            gamma,
            coef0,
            c: self.params.c,
            // LIBSVM's defaults, the ones scikit-learn's SVC uses: tolerance 1e-3, shrinking on.
            eps: 1e-3,
            cache_size: 100.0,
            shrinking: true,
            probability: false,
            ..SvmParameter::default()
        }
    }

    /// Fit on feature rows (already scaled) with their labels.
    pub fn fit(&self, rows: &[Vec<f64>], labels: &[FaultLabel]) -> Result<SvmModel, ClassifierError> {
        let width = check_rows(rows, None)?;
        if rows.len() != labels.len() {
            return Err(ClassifierError::LabelCount { rows: rows.len(), labels: labels.len() });
        }
        let mut classes: Vec<FaultLabel> = labels.to_vec();
        classes.sort();
        classes.dedup();
        if classes.len() < 2 {
            return Err(ClassifierError::SingleClass { class: classes[0] });
        }
        // LIBSVM orders classes by first appearance; presenting rows sorted by label makes that FaultLabel order.
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.sort_by_key(|&i| labels[i]);
        let problem = SvmProblem {
            labels: order.iter().map(|&i| f64::from(class_code(labels[i]))).collect(),
            instances: order.iter().map(|&i| nodes(&rows[i])).collect(),
        };
        let param = self.libsvm_parameter();
        libsvm_rs::types::check_parameter(&problem, &param)
            .map_err(|e| ClassifierError::Backend { reason: e.to_string() })?;
        libsvm_rs::set_quiet(true);
        let mut model = svm_train(&problem, &param);
        let model_classes: Vec<FaultLabel> = model.label.iter().filter_map(|&c| code_label(c)).collect();
        if model_classes != classes {
            return Err(ClassifierError::Backend {
                reason: format!("LIBSVM ordered the classes {:?}, expected {:?}", model.label, classes),
            });
        }
        let (prob_a, prob_b) = self.calibrate(&problem, &param, &classes);
        model.prob_a = prob_a;
        model.prob_b = prob_b;
        model.param.probability = true;
        Ok(SvmModel { params: *self, classes, n_features: width, model })
    }

    /// Platt A, B for every class pair (i < j), class i as +1, as LIBSVM's `svm_binary_svc_probability`.
    fn calibrate(&self, problem: &SvmProblem, param: &SvmParameter, classes: &[FaultLabel]) -> (Vec<f64>, Vec<f64>) {
        let mut sub_param = param.clone();
        sub_param.probability = false;
        let mut prob_a = Vec::new();
        let mut prob_b = Vec::new();
        let mut pair = 0u64;
        for i in 0..classes.len() {
            for j in (i + 1)..classes.len() {
                let (ci, cj) = (f64::from(class_code(classes[i])), f64::from(class_code(classes[j])));
                let members: Vec<usize> =
                    (0..problem.labels.len()).filter(|&k| problem.labels[k] == ci || problem.labels[k] == cj).collect();
                let sign: Vec<f64> =
                    members.iter().map(|&k| if problem.labels[k] == ci { 1.0 } else { -1.0 }).collect();
                let l = members.len();
                let mut perm: Vec<usize> = (0..l).collect();
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.params.platt_seed ^ (pair << 32));
                perm.shuffle(&mut rng);
                let folds = 5.min(l);
                let mut dec_values = vec![0.0; l];
                for fold in 0..folds {
                    let (begin, end) = (fold * l / folds, (fold + 1) * l / folds);
                    let train: Vec<usize> = perm[..begin].iter().chain(&perm[end..]).copied().collect();
                    let positives = train.iter().filter(|&&t| sign[t] > 0.0).count();
                    let negatives = train.len() - positives;
                    let constant = match (positives, negatives) {
                        (0, 0) => Some(0.0),
                        (_, 0) => Some(1.0),
                        (0, _) => Some(-1.0),
                        _ => None,
                    };
                    if let Some(value) = constant {
                        perm[begin..end].iter().for_each(|&k| dec_values[k] = value);
                        continue;
                    }
                    let sub = SvmProblem {
                        labels: train.iter().map(|&t| sign[t]).collect(),
                        instances: train.iter().map(|&t| problem.instances[members[t]].clone()).collect(),
                    };
                    let sub_model = svm_train(&sub, &sub_param);
                    // The sub-model's first class is whichever sign came first; orient its decision to +1.
                    let orient = f64::from(sub_model.label[0]);
                    for &k in &perm[begin..end] {
                        let mut dv = [0.0];
                        predict_values(&sub_model, &problem.instances[members[k]], &mut dv);
                        dec_values[k] = dv[0] * orient;
                    }
                }
                let (a, b) = sigmoid_train(&dec_values, &sign);
                prob_a.push(a);
                prob_b.push(b);
                pair += 1;
            }
        }
        (prob_a, prob_b)
    }
}

/// A fitted SVM with probability calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmModel {
    params: SvmValidParams,
    classes: Vec<FaultLabel>,
    n_features: usize,
    model: libsvm_rs::SvmModel,
}

impl SvmModel {
    /// The settings the model was fitted with.
    pub fn params(&self) -> SvmParams {
        self.params.params()
    }

    /// Consistency of a deserialised model: classes sorted and matching LIBSVM's; one bias and one Platt pair per
    /// class pair; support-vector counts per class that add up; a coefficient row per other class for every
    /// support vector; support vectors dense, of the stated width, indexed 1..=width; every number finite. LIBSVM's
    /// prediction indexes all of these, so a file that passed its checksum but not this would panic there.
    pub(crate) fn is_consistent(&self) -> bool {
        let k = self.classes.len();
        let pairs = k * k.saturating_sub(1) / 2;
        let m = &self.model;
        let codes: Vec<i32> = self.classes.iter().map(|&c| class_code(c)).collect();
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        k >= 2
            && self.classes.windows(2).all(|w| w[0] < w[1])
            && m.nr_class == k
            && m.label == codes
            && m.prob_a.len() == pairs
            && m.prob_b.len() == pairs
            && m.rho.len() == pairs
            && finite(&m.prob_a)
            && finite(&m.prob_b)
            && finite(&m.rho)
            && m.n_sv.len() == k
            && m.n_sv.iter().sum::<usize>() == m.sv.len()
            && m.sv_coef.len() == k - 1
            && m.sv_coef.iter().all(|row| row.len() == m.sv.len() && finite(row))
            && m.sv.iter().all(|sv| {
                sv.len() == self.n_features
                    && (1..).zip(sv).all(|(index, node)| node.index == index && node.value.is_finite())
            })
            && m.param == {
                let mut p = self.params.libsvm_parameter();
                p.probability = true;
                p
            }
    }

    /// Probabilities for a batch of rows.
    pub fn predict_proba_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, ClassifierError> {
        rows.iter()
            .enumerate()
            .map(|(i, row)| {
                check_row(i, row, self.n_features)?;
                self.predict_proba(row)
            })
            .collect()
    }
}

impl Classifier for SvmModel {
    fn classes(&self) -> &[FaultLabel] {
        &self.classes
    }

    fn n_features(&self) -> usize {
        self.n_features
    }

    fn predict_proba(&self, row: &[f64]) -> Result<Vec<f64>, ClassifierError> {
        check_row(0, row, self.n_features)?;
        let (_, mut p) = predict_probability(&self.model, &nodes(row)).ok_or(ClassifierError::NoProbabilities)?;
        // The pairwise coupling converges to a vector summing to 1 within its tolerance; make it exact.
        let total: f64 = p.iter().sum();
        if !(total.is_finite() && total > 0.0) || p.len() != self.classes.len() {
            return Err(ClassifierError::NoProbabilities);
        }
        p.iter_mut().for_each(|v| *v /= total);
        Ok(p)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// Seeded Gaussian blobs: `per_class` rows of `width` features per class, means `separation` apart.
    pub(crate) fn blobs(
        classes: &[FaultLabel],
        per_class: usize,
        width: usize,
        separation: f64,
        seed: u64,
    ) -> (Vec<Vec<f64>>, Vec<FaultLabel>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let means: Vec<Vec<f64>> =
            classes.iter().map(|_| (0..width).map(|_| rng.random_range(-separation..separation)).collect()).collect();
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for i in 0..per_class * classes.len() {
            let c = i % classes.len();
            rows.push((0..width).map(|j| means[c][j] + noise.sample(&mut rng)).collect());
            labels.push(classes[c]);
        }
        (rows, labels)
    }

    const THREE: [FaultLabel; 3] = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];

    #[test]
    fn probabilities_sum_to_one_and_follow_the_classes() {
        for (kernel, classes) in [
            (SvmKernel::Polynomial { gamma: 0.1, coef0: 1.0, degree: 3 }, &THREE[..]),
            (SvmKernel::Rbf { gamma: 0.2 }, &FaultLabel::ALL[..]),
            (SvmKernel::Rbf { gamma: 0.2 }, &[FaultLabel::OuterRace, FaultLabel::Healthy][..]),
        ] {
            let (rows, labels) = blobs(classes, 30, 6, 1.0, 11);
            let model = SvmParams::new(kernel, 2.0).check().unwrap().fit(&rows, &labels).unwrap();
            let mut sorted = classes.to_vec();
            sorted.sort();
            assert_eq!(model.classes(), &sorted[..]);
            let (test_rows, _) = blobs(classes, 20, 6, 1.0, 12);
            for (i, p) in model.predict_proba_rows(&test_rows).unwrap().iter().enumerate() {
                let total: f64 = p.iter().sum();
                assert!((total - 1.0).abs() < 1e-12, "{kernel:?} row {i}: sum {total}");
                assert!(p.iter().all(|&v| (0.0..=1.0).contains(&v)), "{kernel:?} row {i}: {p:?}");
            }
        }
    }

    #[test]
    fn separable_blobs_are_learnt_and_probabilities_point_at_the_class() {
        let (rows, labels) = blobs(&THREE, 40, 8, 4.0, 5);
        let model = SvmParams::default().check().unwrap().fit(&rows, &labels).unwrap();
        let (test_rows, test_labels) = blobs(&THREE, 40, 8, 4.0, 5);
        for (row, label) in test_rows.iter().zip(&test_labels) {
            let p = model.predict_proba(row).unwrap();
            let best = (0..p.len()).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
            assert_eq!(model.classes()[best], *label, "{p:?}");
        }
    }

    /// Every kernel's fitted model survives the model file's payload format and still passes the load-time
    /// consistency check (a linear model once failed it: LIBSVM had rewritten its unused gamma).
    #[test]
    fn every_kernel_round_trips_through_postcard_and_stays_consistent() {
        let (rows, labels) = blobs(&THREE, 20, 4, 3.0, 12);
        for kernel in [
            SvmKernel::Polynomial { gamma: 0.2, coef0: 1.0, degree: 3 },
            SvmKernel::Rbf { gamma: 0.3 },
            SvmKernel::Linear,
        ] {
            let model = SvmParams::new(kernel, 2.0).check().unwrap().fit(&rows, &labels).unwrap();
            let bytes = postcard::to_allocvec(&model).unwrap();
            let back: SvmModel = postcard::from_bytes(&bytes).unwrap();
            assert!(back.is_consistent(), "{kernel:?}");
            assert_eq!(back, model, "{kernel:?}");
            for row in &rows {
                assert_eq!(back.predict_proba(row).unwrap(), model.predict_proba(row).unwrap(), "{kernel:?}");
            }
        }
        let json = serde_json::to_string(&SvmParams::new(SvmKernel::Linear, 2.0)).unwrap();
        assert!(json.contains(r#""kernel":"linear""#), "{json}");
    }

    /// Every structure LIBSVM's prediction indexes is checked, so a damaged model is refused at load rather than
    /// panicking at its first prediction.
    #[test]
    fn structural_damage_is_inconsistent() {
        let (rows, labels) = blobs(&THREE, 20, 4, 3.0, 13);
        let good = SvmParams::new(SvmKernel::Rbf { gamma: 0.3 }, 2.0).check().unwrap().fit(&rows, &labels).unwrap();
        assert!(good.is_consistent());
        type Damage = fn(&mut libsvm_rs::SvmModel);
        let damages: [(&str, Damage); 8] = [
            ("rho", |m| {
                m.rho.pop();
            }),
            ("n_sv", |m| m.n_sv[0] += 1),
            ("n_sv length", |m| {
                m.n_sv.pop();
            }),
            ("sv_coef rows", |m| {
                m.sv_coef.pop();
            }),
            ("sv_coef row", |m| {
                m.sv_coef[0].pop();
            }),
            ("sv index", |m| m.sv[0][1].index = 7),
            ("sv value", |m| m.sv[0][0].value = f64::NAN),
            ("prob_a", |m| m.prob_a[0] = f64::INFINITY),
        ];
        for (what, damage) in damages {
            let mut bad = good.clone();
            damage(&mut bad.model);
            assert!(!bad.is_consistent(), "damaged {what} passed the check");
        }
    }

    #[test]
    fn fitting_is_deterministic_whatever_was_fitted_before() {
        let (rows, labels) = blobs(&THREE, 30, 5, 0.5, 8);
        let spec = SvmParams::new(SvmKernel::Rbf { gamma: 0.3 }, 1.0).platt_seed(9).check().unwrap();
        let first = spec.fit(&rows, &labels).unwrap();
        // Something else in between, as other folds would be.
        let (other, other_labels) = blobs(&THREE, 25, 5, 0.5, 1);
        spec.fit(&other, &other_labels).unwrap();
        let again = spec.fit(&rows, &labels).unwrap();
        assert_eq!(first, again);
        let reseeded = SvmParams { platt_seed: 10, ..spec.params() }.check().unwrap().fit(&rows, &labels).unwrap();
        assert_eq!(first.model.sv, reseeded.model.sv, "the seed only moves the calibration");
    }

    #[test]
    fn polynomial_kernel_matches_its_formula() {
        // One support vector per side on a line: the decision is sum_i coef_i K(sv_i, x) - rho; check K itself by
        // reconstructing the decision value from the model's support vectors with the closed-form kernel.
        let (rows, labels) = blobs(&THREE[..2], 15, 3, 1.5, 21);
        for kernel in [
            SvmKernel::Polynomial { gamma: 0.3, coef0: 1.2, degree: 4 },
            SvmKernel::Rbf { gamma: 0.7 },
            SvmKernel::Linear,
        ] {
            let model = SvmParams::new(kernel, 3.0).check().unwrap().fit(&rows, &labels).unwrap();
            let k = |u: &[f64], v: &[f64]| match kernel {
                SvmKernel::Polynomial { gamma, coef0, degree } => {
                    (gamma * u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>() + coef0).powi(degree as i32)
                }
                SvmKernel::Rbf { gamma } => (-gamma * u.iter().zip(v).map(|(a, b)| (a - b).powi(2)).sum::<f64>()).exp(),
                SvmKernel::Linear => u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>(),
            };
            for row in rows.iter().take(10) {
                let mut dv = [0.0];
                predict_values(&model.model, &nodes(row), &mut dv);
                let by_hand: f64 = model
                    .model
                    .sv
                    .iter()
                    .zip(&model.model.sv_coef[0])
                    .map(|(sv, coef)| coef * k(&sv.iter().map(|n| n.value).collect::<Vec<_>>(), row))
                    .sum::<f64>()
                    - model.model.rho[0];
                assert!((dv[0] - by_hand).abs() < 1e-9 * (1.0 + by_hand.abs()), "{kernel:?}: {} vs {by_hand}", dv[0]);
            }
        }
    }

    /// Our seeded calibration against LIBSVM's own (same algorithm, other shuffles): close probabilities.
    #[test]
    fn calibration_agrees_with_libsvms_own() {
        let (rows, labels) = blobs(&THREE, 60, 6, 0.8, 31);
        let spec = SvmParams::new(SvmKernel::Polynomial { gamma: 0.1, coef0: 1.0, degree: 3 }, 2.0).check().unwrap();
        let ours = spec.fit(&rows, &labels).unwrap();
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.sort_by_key(|&i| labels[i]);
        let problem = SvmProblem {
            labels: order.iter().map(|&i| f64::from(class_code(labels[i]))).collect(),
            instances: order.iter().map(|&i| nodes(&rows[i])).collect(),
        };
        let mut param = spec.libsvm_parameter();
        param.probability = true;
        let theirs = svm_train(&problem, &param);
        assert_eq!(theirs.sv, ours.model.sv, "same SVM, only the calibration differs");
        let (test_rows, _) = blobs(&THREE, 40, 6, 0.8, 32);
        let mut worst = 0.0f64;
        let mut total = 0.0;
        for row in &test_rows {
            let p = ours.predict_proba(row).unwrap();
            let (_, q) = predict_probability(&theirs, &nodes(row)).unwrap();
            for (a, b) in p.iter().zip(&q) {
                worst = worst.max((a - b).abs());
                total += (a - b).abs();
            }
        }
        let mean = total / (3 * test_rows.len()) as f64;
        // Measured: mean 0.014, worst 0.049; a sign or pairing mistake in the calibration gives tenths.
        assert!(mean < 0.03 && worst < 0.1, "mean |dp| {mean}, worst {worst}");
    }

    /// Decision values against scikit-learn 1.9.1's `SVC(decision_function_shape="ovo")` (C LIBSVM inside) on a
    /// fixed 3-class set: the port solves the same problem to the same answer.
    #[test]
    fn decision_values_match_scikit_learn() {
        let rows: Vec<Vec<f64>> = [
            [2.041, -2.556, 0.418],
            [-0.568, -0.453, -0.216],
            [-2.02, -0.232, -0.865],
            [3.323, 0.226, -0.353],
            [-0.281, -0.668, -1.055],
            [-0.391, 0.482, -0.239],
            [2.458, -0.2, 0.024],
            [3.046, 0.545, -0.505],
            [1.317, 0.541, 1.935],
            [1.23, -0.244, 1.002],
            [0.614, -0.292, 0.883],
            [2.08, 0.092, 0.67],
            [-2.828, 2.521, -0.96],
            [-1.669, 1.776, 0.701],
            [-0.445, 0.424, 0.026],
            [-0.053, 2.906, 0.747],
            [0.194, 2.612, -0.206],
            [-0.926, 2.084, 0.583],
        ]
        .iter()
        .map(|r| r.to_vec())
        .collect();
        let labels: Vec<FaultLabel> = (0..18).map(|i| THREE[i / 6]).collect();
        let test = [[0.2, 0.1, -0.3], [1.2, -0.4, 0.5], [-0.5, 1.7, 0.2]];
        let cases = [
            (
                SvmParams::new(SvmKernel::Polynomial { gamma: 0.3, coef0: 1.0, degree: 3 }, 2.0),
                [
                    [-0.03627341462920458, 1.02385162922981, -0.5459413883981148],
                    [-1.5185868669485485, 0.8183467558304655, 1.2278906664366855],
                    [1.4035827051049683, -0.16556121353078812, -1.7036283472398557],
                ],
                [5, 3, 4],
            ),
            (
                SvmParams::new(SvmKernel::Rbf { gamma: 0.5 }, 1.5),
                [
                    [0.5558026019625991, 0.6915971525619657, -0.42799589902728535],
                    [-1.05211009564765, 0.32576577460796263, 1.0132516405477172],
                    [0.42757805980574887, -0.7877530303199795, -1.1916140629801069],
                ],
                [6, 4, 5],
            ),
        ];
        for (params, want, n_sv) in cases {
            let model = params.check().unwrap().fit(&rows, &labels).unwrap();
            assert_eq!(model.model.n_sv, n_sv, "{params:?}");
            for (t, w) in test.iter().zip(want) {
                let mut dv = [0.0; 3];
                predict_values(&model.model, &nodes(t), &mut dv);
                for (pair, (got, want)) in dv.iter().zip(w).enumerate() {
                    assert!((got - want).abs() < 1e-6, "{params:?} at {t:?}, pair {pair}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn class_codes_are_indices_in_fault_label_order() {
        for (i, label) in FaultLabel::ALL.into_iter().enumerate() {
            assert_eq!(usize::try_from(class_code(label)).unwrap(), i);
            assert_eq!(code_label(class_code(label)), Some(label));
        }
        assert_eq!(code_label(-1), None);
        assert_eq!(code_label(4), None);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let spec = SvmParams::default().check().unwrap();
        assert_eq!(spec.fit(&[], &[]).unwrap_err(), ClassifierError::NoRows);
        let rows = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
        assert!(matches!(
            spec.fit(&rows, &[FaultLabel::Ball, FaultLabel::Ball]),
            Err(ClassifierError::SingleClass { class: FaultLabel::Ball })
        ));
        assert!(matches!(spec.fit(&rows, &[FaultLabel::Ball]), Err(ClassifierError::LabelCount { .. })));
        for (params, field) in [
            (SvmParams::new(SvmKernel::Rbf { gamma: 0.0 }, 1.0), "gamma"),
            (SvmParams::new(SvmKernel::Rbf { gamma: 0.1 }, f64::NAN), "c"),
            (SvmParams::new(SvmKernel::Polynomial { gamma: 0.1, coef0: 1.0, degree: 0 }, 1.0), "degree"),
            (SvmParams::new(SvmKernel::Polynomial { gamma: 0.1, coef0: f64::INFINITY, degree: 3 }, 1.0), "coef0"),
        ] {
            let err = params.check().unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
        let (rows, labels) = blobs(&THREE, 5, 3, 1.0, 2);
        let model = spec.fit(&rows, &labels).unwrap();
        assert!(matches!(model.predict_proba(&[1.0]), Err(ClassifierError::RowLength { .. })));
        assert!(matches!(model.predict_proba(&[1.0, f64::NAN, 0.0]), Err(ClassifierError::NonFinite { .. })));
    }
}

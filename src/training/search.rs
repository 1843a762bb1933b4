//! The search of thesis section 3.5: Bayesian optimisation of the encoder's and the SVM's parameters together,
//! minimising the mean error over leave-one-group-out folds of the training groups.
//!
//! - Objective of a point: for each fold (one held-out group) encode every window, fit the scaler and SVM on the
//!   other groups, validate on the held-out group; `objective = mean fold error + tie_break_weight x mean fold
//!   log-loss`. The log-loss term only matters when errors tie, typically when every fold is already perfect and
//!   the error alone gives the optimiser nothing to choose by; `tie_break_weight = 0` turns it off.
//! - A fold whose training groups hold a single class predicts that class with probability 1 (the only model such
//!   data supports) instead of failing.
//! - Infeasible points (bands that stop short of `needed_order`, the highest characteristic order the model must
//!   see, or that run past a window's Nyquist order) are not evaluated; they score [`infeasible_objective`], worse
//!   than any feasible point.
//! - Folds run in parallel (rayon); every fit is seeded, so a point's objective is a pure function of the point.
//! - Cancellation ([`SearchValidParams::run`]'s `cancel`) is checked before every call and before every fold of a
//!   call; once it is set no further point is evaluated, the call in flight is dropped unreported, and the search
//!   returns [`SearchError::Cancelled`] with the number of calls completed (each of which was reported to
//!   `progress`), never a pipeline. The flag is only read, so a search that is not cancelled computes exactly what
//!   it would without it.
//! - The encoder searched is the thesis' bands (span, N, overlap; [`search`]) or the bearing's lines (harmonics,
//!   tolerance, background width; [`EncoderSearch::Lines`]); either takes the first three dimensions of the space,
//!   the SVM's follow. A point is read back by dimension name ([`super::bayesopt::NamedPoint`]).
//! - Settings: [`SearchParams`] -> `check(encoder)` -> [`SearchValidParams`] (space built, optimiser checked) ->
//!   `run` -> [`SearchResult`].

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::bayesopt::{Acquisition, BayesOptParams, BayesOptValidParams, Dimension, NamedPoint, Space, Value};
use super::cv::{leave_one_group_out, Fold};
use super::{TrainingError, MIN_PROBABILITY};
use crate::bearing::CharacteristicOrders;
use crate::classifier::{Classifier, Pipeline, StandardScaler, SvmKernel, SvmParams};
use crate::domain::FaultLabel;
use crate::dsp::EnvelopeSpectrum;
use crate::features::{BandParams, EncoderParams, EncoderValidParams, LineParams};
use crate::model_file::CrossValidationScores;

/// What the encoder reads of one window's envelope spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSpectrum {
    /// Normalised amplitude (thesis eq. 59), bins from order 0.
    pub normalised: Vec<f64>,
    /// Bin spacing in shaft orders.
    pub order_step: f64,
}

impl From<&EnvelopeSpectrum> for WindowSpectrum {
    fn from(s: &EnvelopeSpectrum) -> Self {
        Self { normalised: s.normalised.clone(), order_step: s.order_step() }
    }
}

/// The training windows with their labels and groups (the physical bearing each came from).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    windows: Vec<WindowSpectrum>,
    labels: Vec<FaultLabel>,
    groups: Vec<String>,
}

impl TrainingSet {
    pub fn new(
        windows: Vec<WindowSpectrum>,
        labels: Vec<FaultLabel>,
        groups: Vec<String>,
    ) -> Result<Self, TrainingError> {
        if windows.is_empty() {
            return Err(TrainingError::NoSamples);
        }
        for (what, got) in [("labels", labels.len()), ("groups", groups.len())] {
            if got != windows.len() {
                return Err(TrainingError::LengthMismatch { what, got, expected: windows.len() });
            }
        }
        Ok(Self { windows, labels, groups })
    }

    pub fn len(&self) -> usize {
        self.windows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    pub fn labels(&self) -> &[FaultLabel] {
        &self.labels
    }

    pub fn groups(&self) -> &[String] {
        &self.groups
    }

    /// Windows per label and per group, as the model file records them.
    pub fn counts(&self) -> (BTreeMap<FaultLabel, usize>, BTreeMap<String, usize>) {
        let mut per_label = BTreeMap::new();
        let mut per_group = BTreeMap::new();
        for (l, g) in self.labels.iter().zip(&self.groups) {
            *per_label.entry(*l).or_insert(0) += 1;
            *per_group.entry(g.clone()).or_insert(0) += 1;
        }
        (per_label, per_group)
    }

    /// Every window encoded, or why the encoder cannot serve (named by window).
    fn encode(&self, encoder: &EncoderValidParams, needed_order: f64) -> Result<Vec<Vec<f64>>, String> {
        self.windows
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let reach = encoder.highest_order(w.order_step).map_err(|e| format!("window {i}: {e}"))?;
                if reach < needed_order {
                    return Err(format!("bands reach order {reach:.3}, short of the needed order {needed_order:.3}"));
                }
                Ok(encoder
                    .encode_normalised(&w.normalised, w.order_step)
                    .map_err(|e| format!("window {i}: {e}"))?
                    .features)
            })
            .collect()
    }
}

/// The SVM kernels the search may choose. Their names (`polynomial`, `rbf`, `linear`) come from `clap::ValueEnum`:
/// the command line parses them, the search space's kernel dimension lists them, and serde writes the same names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    Polynomial,
    Rbf,
    Linear,
}

impl KernelKind {
    /// The kernel's name, as the command line and the search space spell it.
    pub fn name(self) -> String {
        use clap::ValueEnum;
        self.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default()
    }

    /// The kernel of a name [`KernelKind::name`] gave.
    pub fn from_name(name: &str) -> Option<Self> {
        <Self as clap::ValueEnum>::from_str(name, false).ok()
    }
}

/// Inclusive bounds of every searched parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchBounds {
    pub span_orders: [f64; 2],
    pub n_features: [usize; 2],
    pub overlap: [f64; 2],
    pub kernels: Vec<KernelKind>,
    pub c: [f64; 2],
    /// Searched log-uniformly.
    pub gamma: [f64; 2],
    pub degree: [u32; 2],
    pub coef0: [f64; 2],
}

impl SearchBounds {
    /// The thesis' ranges: span from the cage order to 1, N 50-100, overlap -1 to 0.45, C 1-8, gamma 0.01-0.6;
    /// degree 2-6 and coef0 0-2 bracket the polynomial kernels it found best (degree 5-6, coef0 1-1.5).
    pub fn for_bearing(orders: &CharacteristicOrders) -> Self {
        Self {
            span_orders: [orders.ftf.min(1.0), 1.0],
            n_features: [50, 100],
            overlap: [-1.0, 0.45],
            kernels: vec![KernelKind::Polynomial, KernelKind::Rbf],
            c: [1.0, 8.0],
            gamma: [0.01, 0.6],
            degree: [2, 6],
            coef0: [0.0, 2.0],
        }
    }

    fn space(&self, encoder: &EncoderSearch) -> Result<Space, TrainingError> {
        if self.kernels.is_empty() {
            return Err(TrainingError::BadDimension { name: "kernel".into(), reason: "no kernel to choose".into() });
        }
        let names: Vec<String> = self.kernels.iter().map(|k| k.name()).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        // The order of the dimensions is part of the search path (the optimiser draws and models the coordinates in
        // this order): the encoder's three, whichever its kind, then the SVM's.
        let encoder_dims = match encoder {
            EncoderSearch::Bands => [
                Dimension::real("span_orders", self.span_orders[0], self.span_orders[1]),
                Dimension::integer(
                    "n_features",
                    dimension_bound(self.n_features[0])?,
                    dimension_bound(self.n_features[1])?,
                ),
                Dimension::real("overlap", self.overlap[0], self.overlap[1]),
            ],
            EncoderSearch::Lines(l) => [
                Dimension::integer("harmonics", dimension_bound(l.harmonics[0])?, dimension_bound(l.harmonics[1])?),
                Dimension::real("tolerance", l.tolerance[0], l.tolerance[1]),
                Dimension::real("background_orders", l.background_orders[0], l.background_orders[1]),
            ],
        };
        let [d0, d1, d2] = encoder_dims;
        Space::new(vec![
            d0,
            d1,
            d2,
            Dimension::categorical("kernel", &names),
            Dimension::real("c", self.c[0], self.c[1]),
            Dimension::log_real("gamma", self.gamma[0], self.gamma[1]),
            Dimension::integer("degree", i64::from(self.degree[0]), i64::from(self.degree[1])),
            Dimension::real("coef0", self.coef0[0], self.coef0[1]),
        ])
    }

    /// The encoder and SVM parameters at a point of [`SearchBounds::space`], read by dimension name.
    fn params_at(
        &self,
        point: &NamedPoint<'_>,
        platt_seed: u64,
        encoder: &EncoderSearch,
    ) -> Result<CandidateParams, TrainingError> {
        let kernel_name = point.category("kernel")?;
        let kernel = match KernelKind::from_name(kernel_name) {
            Some(KernelKind::Polynomial) => SvmKernel::Polynomial {
                gamma: point.real("gamma")?,
                coef0: point.real("coef0")?,
                degree: point.integer_as("degree")?,
            },
            Some(KernelKind::Rbf) => SvmKernel::Rbf { gamma: point.real("gamma")? },
            Some(KernelKind::Linear) => SvmKernel::Linear,
            None => return Err(point.impossible("kernel", format!("'{kernel_name}' is not a kernel"))),
        };
        let encoder = match encoder {
            EncoderSearch::Bands => {
                BandParams::new(point.real("span_orders")?, point.integer_as("n_features")?, point.real("overlap")?)
                    .into()
            }
            EncoderSearch::Lines(l) => LineParams::new(
                l.orders,
                point.integer_as("harmonics")?,
                point.real("tolerance")?,
                point.real("background_orders")?,
            )
            .shaft_lines(l.shaft_lines)
            .into(),
        };
        Ok(CandidateParams { encoder, svm: SvmParams::new(kernel, point.real("c")?).platt_seed(platt_seed) })
    }
}

/// A count bound as an integer dimension's bound.
fn dimension_bound(count: usize) -> Result<i64, TrainingError> {
    i64::try_from(count).map_err(|_| TrainingError::BadDimension {
        name: "bounds".into(),
        reason: format!("{count} is too large a bound"),
    })
}

/// Which encoder the search tunes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EncoderSearch {
    /// The thesis' bands, over the span, N and overlap of [`SearchBounds`].
    Bands,
    /// The bearing's characteristic lines ([`crate::features::LineValidParams`]).
    Lines(LineSearchBounds),
}

/// Ranges of the line encoder's search a caller sets in place of [`LineSearchBounds::for_orders`]' (`None`: that
/// range), for example a tolerance fixed by a machine's known slip. A range with equal ends fixes the parameter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LineRanges {
    pub harmonics: Option<[usize; 2]>,
    /// Fraction of a line's order.
    pub tolerance: Option<[f64; 2]>,
    /// Orders on each side of a line.
    pub background_orders: Option<[f64; 2]>,
}

/// [`LineRanges`] whose every range is ordered and inside what the encoder accepts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LineRangesValid(LineRanges);

/// The line tolerance of models trained on simulated faults, a fraction of a line's order: the bearing's slip
/// ([`crate::features::BEARING_SLIP`], 1-2 %), the most a line wanders from its kinematic order; the speed a record
/// states or the estimator gives is within 0.5 %.
pub const SIMULATED_FAULTS_LINE_TOLERANCE: f64 = crate::features::BEARING_SLIP;

/// The background of models trained on simulated faults, orders on each side of a line: the middle of the searched
/// 0.5-2, one shaft order, wide enough for a median of 30 bins of a 1 s window at 1800 rpm.
pub const SIMULATED_FAULTS_BACKGROUND_ORDERS: f64 = 1.0;

impl LineRanges {
    /// Tolerance and background fixed ([`SIMULATED_FAULTS_LINE_TOLERANCE`], [`SIMULATED_FAULTS_BACKGROUND_ORDERS`]),
    /// harmonics searched. Over five disjoint sets of draws of the `cwru-de` preset, searching the two gave
    /// three-member ensembles 76.4-83.9 % on CWRU's protocol 2 and fixing them 83.9-84.7 % (`docs/results.md`,
    /// "Fixed line tolerance and background"): the inner validation chose over the whole ranges (tolerance 1-5 %,
    /// background 0.5-2 orders) at errors it could not tell apart, and a 5 % tolerance reads 2 x BPFI inside
    /// 3 x BPFO's window (10.83 against 10.75 orders on a 6205), which made one model call outer race inner race.
    pub fn for_simulated_faults() -> Self {
        Self {
            harmonics: None,
            tolerance: Some([SIMULATED_FAULTS_LINE_TOLERANCE; 2]),
            background_orders: Some([SIMULATED_FAULTS_BACKGROUND_ORDERS; 2]),
        }
    }

    /// Each range low end first and inside what the line encoder accepts ([`LineParams::check`]: harmonics
    /// 1-[`LineParams::MAX_HARMONICS`], tolerance in (0, [`LineParams::MAX_TOLERANCE`]], background in
    /// (0, [`LineParams::MAX_BACKGROUND_ORDERS`]]), so that a range no encoder could take is refused before the
    /// search rather than by every one of its points.
    pub fn check(self) -> Result<LineRangesValid, TrainingError> {
        let bad = |name: &str, reason: String| Err(TrainingError::BadDimension { name: name.into(), reason });
        if let Some([low, high]) = self.harmonics {
            if !(1 <= low && low <= high && high <= LineParams::MAX_HARMONICS) {
                let most = LineParams::MAX_HARMONICS;
                return bad("harmonics", format!("[{low}, {high}] must satisfy 1 <= low <= high <= {most}"));
            }
        }
        for (name, range, most) in [
            ("tolerance", self.tolerance, LineParams::MAX_TOLERANCE),
            ("background_orders", self.background_orders, LineParams::MAX_BACKGROUND_ORDERS),
        ] {
            if let Some([low, high]) = range {
                if !(low.is_finite() && high.is_finite() && 0.0 < low && low <= high && high <= most) {
                    return bad(name, format!("[{low}, {high}] must satisfy 0 < low <= high <= {most}"));
                }
            }
        }
        Ok(LineRangesValid(self))
    }
}

/// Inclusive bounds of the line encoder's searched parameters, with the bearing whose lines it reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineSearchBounds {
    pub orders: CharacteristicOrders,
    pub harmonics: [usize; 2],
    pub tolerance: [f64; 2],
    pub background_orders: [f64; 2],
    /// Whether the encoders read FTF, 1x and 2x ([`LineParams::shaft_lines`]); not searched.
    #[serde(default = "crate::features::default_shaft_lines")]
    pub shaft_lines: bool,
}

impl LineSearchBounds {
    /// Harmonics 2-5 (a small fault shows few), tolerance 1-5 % of a line's order (slip of a few %), background
    /// 0.5-2 orders on each side (wide enough for a median, narrow enough to stay local).
    pub fn for_orders(orders: CharacteristicOrders) -> Self {
        Self { orders, harmonics: [2, 5], tolerance: [0.01, 0.05], background_orders: [0.5, 2.0], shaft_lines: true }
    }

    /// These bounds with the ranges a caller narrowed (each `None` keeps its own).
    pub fn narrowed(mut self, ranges: &LineRangesValid) -> Self {
        let r = &ranges.0;
        self.harmonics = r.harmonics.unwrap_or(self.harmonics);
        self.tolerance = r.tolerance.unwrap_or(self.tolerance);
        self.background_orders = r.background_orders.unwrap_or(self.background_orders);
        self
    }

    /// The highest order any encoder of these bounds reads, on the coarsest bin spacing it may see
    /// (`max_order_step`), so that loaders can keep only the bins the search can use.
    pub fn highest_order(&self, max_order_step: f64) -> f64 {
        let o = &self.orders;
        let h = self.harmonics[1] as f64;
        let stretch = 1.0 + self.tolerance[1];
        let line =
            (h * o.bpfo * stretch).max(h * o.bpfi * stretch + 1.0).max(h * o.two_bsf * stretch).max(2.0 * stretch);
        // Two bins for the rounding of a window's edges outwards.
        line + self.background_orders[1] + 2.0 * max_order_step
    }
}

/// One point of the search: encoder and SVM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateParams {
    pub encoder: EncoderParams,
    pub svm: SvmParams,
}

/// Settings of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchParams {
    pub bounds: SearchBounds,
    pub calls: usize,
    pub initial_points: usize,
    pub seed: u64,
    /// Weight of the mean log-loss added to the mean error.
    pub tie_break_weight: f64,
    /// The highest order (shaft orders) the bands must reach.
    pub needed_order: f64,
}

impl SearchParams {
    /// 20 calls of which 10 random, tie-break weight 0.01, bands reaching past the bearing's highest line.
    pub fn for_bearing(orders: &CharacteristicOrders) -> Self {
        Self {
            bounds: SearchBounds::for_bearing(orders),
            calls: 20,
            initial_points: 10,
            seed: 0,
            tie_break_weight: 0.01,
            needed_order: orders.highest(),
        }
    }

    /// Check the settings and build the space of `encoder`'s and the SVM's parameters.
    pub fn check(&self, encoder: EncoderSearch) -> Result<SearchValidParams, TrainingError> {
        let tie_break = TieBreakWeight::new(self.tie_break_weight)?;
        let optimiser = BayesOptParams {
            n_calls: self.calls,
            n_initial_points: self.initial_points,
            seed: self.seed,
            ..BayesOptParams::default()
        }
        .check()?;
        SearchValidParams::new(self.bounds.clone(), encoder, optimiser, tie_break, self.needed_order)
    }
}

/// Weight of the mean log-loss in the search objective: a finite number >= 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieBreakWeight(f64);

impl TieBreakWeight {
    pub fn new(weight: f64) -> Result<Self, TrainingError> {
        if weight.is_finite() && weight >= 0.0 {
            Ok(Self(weight))
        } else {
            Err(TrainingError::BadSetting {
                field: "tie_break_weight",
                expected: "a finite number >= 0",
                value: weight,
            })
        }
    }

    pub fn get(self) -> f64 {
        self.0
    }
}

/// A checked search: its space built, its optimiser checked; [`SearchValidParams::run`] makes the [`SearchResult`]
/// of a training set.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchValidParams {
    bounds: SearchBounds,
    encoder: EncoderSearch,
    space: Space,
    optimiser: BayesOptValidParams,
    tie_break: TieBreakWeight,
    needed_order: f64,
}

impl SearchValidParams {
    /// A search of `bounds` for `encoder` with a checked optimiser and weight, the bands reaching `needed_order`.
    pub fn new(
        bounds: SearchBounds,
        encoder: EncoderSearch,
        optimiser: BayesOptValidParams,
        tie_break: TieBreakWeight,
        needed_order: f64,
    ) -> Result<Self, TrainingError> {
        if !(needed_order.is_finite() && needed_order >= 0.0) {
            return Err(TrainingError::BadSetting {
                field: "needed_order",
                expected: "a finite order >= 0",
                value: needed_order,
            });
        }
        let space = bounds.space(&encoder)?;
        Ok(Self { bounds, encoder, space, optimiser, tie_break, needed_order })
    }

    pub fn calls(&self) -> usize {
        self.optimiser.params().n_calls
    }
}

/// The objective of an infeasible point: above the worst feasible objective (error 1 and every probability at the
/// clamp).
pub fn infeasible_objective(tie_break_weight: f64) -> f64 {
    1.0 + tie_break_weight * -MIN_PROBABILITY.ln() + 1.0
}

/// Why a search returned no result.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error("the search was cancelled after {calls_done} of {calls} calls")]
    Cancelled { calls_done: usize, calls: usize },
    #[error(transparent)]
    Training(#[from] TrainingError),
}

/// One call of the search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CallRecord {
    pub call: usize,
    pub params: CandidateParams,
    pub objective: f64,
    /// `None` when the point was infeasible.
    pub scores: Option<CrossValidationScores>,
    pub infeasible: Option<String>,
    /// The acquisition that proposed the point; `None` for initial random points.
    pub acquisition: Option<Acquisition>,
}

/// The outcome of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    pub best: CandidateParams,
    pub best_scores: CrossValidationScores,
    pub history: Vec<CallRecord>,
    /// The best parameters fitted on every training window.
    pub pipeline: Pipeline,
}

/// Scores of one fold's validation windows.
struct FoldScore {
    group: String,
    error: f64,
    log_loss: f64,
}

fn score_fold(
    rows: &[Vec<f64>],
    set: &TrainingSet,
    fold: &Fold<String>,
    svm: &SvmParams,
) -> Result<FoldScore, TrainingError> {
    let train_rows: Vec<Vec<f64>> = fold.train.iter().map(|&i| rows[i].clone()).collect();
    let train_labels: Vec<FaultLabel> = fold.train.iter().map(|&i| set.labels[i]).collect();
    let scaler = StandardScaler::fit(&train_rows)?;
    let spec = svm.check()?;
    let mut classes = train_labels.clone();
    classes.sort();
    classes.dedup();
    let model =
        if classes.len() >= 2 { Some(spec.fit(&scaler.transform_rows(&train_rows)?, &train_labels)?) } else { None };
    let mut wrong = 0usize;
    let mut log_loss = 0.0;
    for &i in &fold.validation {
        let truth = set.labels[i];
        let (predicted, p_truth) = match &model {
            Some(m) => {
                let p = m.predict_proba(&scaler.transform(&rows[i])?)?;
                let best = (0..p.len()).fold(0, |b, k| if p[k] > p[b] { k } else { b });
                let p_truth = m.classes().iter().position(|&c| c == truth).map_or(0.0, |k| p[k]);
                (m.classes()[best], p_truth)
            }
            None => (classes[0], if classes[0] == truth { 1.0 } else { 0.0 }),
        };
        wrong += usize::from(predicted != truth);
        log_loss -= p_truth.max(MIN_PROBABILITY).ln();
    }
    let n = fold.validation.len() as f64;
    Ok(FoldScore { group: fold.held_out.clone(), error: wrong as f64 / n, log_loss: log_loss / n })
}

/// Why a point could not be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub enum Infeasible {
    /// The encoder or SVM parameters are out of range or the bands do not fit the windows.
    Point(String),
    /// The data cannot be cross-validated (fewer than two groups) or a fit failed.
    Data(TrainingError),
    /// The search was cancelled before every fold ran; only the search sees this, never [`cross_validate`].
    Cancelled,
}

/// Leave-one-group-out scores of one point.
pub fn cross_validate(
    set: &TrainingSet,
    params: &CandidateParams,
    needed_order: f64,
    tie_break_weight: f64,
) -> Result<CrossValidationScores, Infeasible> {
    cross_validate_unless_cancelled(set, params, needed_order, tie_break_weight, &AtomicBool::new(false))
}

/// [`cross_validate`] that checks `cancel` before encoding and before each fold.
fn cross_validate_unless_cancelled(
    set: &TrainingSet,
    params: &CandidateParams,
    needed_order: f64,
    tie_break_weight: f64,
    cancel: &AtomicBool,
) -> Result<CrossValidationScores, Infeasible> {
    let folds = leave_one_group_out(&set.groups).map_err(Infeasible::Data)?;
    let encoder = params.encoder.check().map_err(|e| Infeasible::Point(e.to_string()))?;
    params.svm.check().map_err(|e| Infeasible::Point(e.to_string()))?;
    if cancel.load(Ordering::Relaxed) {
        return Err(Infeasible::Cancelled);
    }
    let rows = set.encode(&encoder, needed_order).map_err(Infeasible::Point)?;
    let scores: Vec<FoldScore> = folds
        .par_iter()
        .map(|fold| {
            if cancel.load(Ordering::Relaxed) {
                return Err(Infeasible::Cancelled);
            }
            score_fold(&rows, set, fold, &params.svm).map_err(Infeasible::Data)
        })
        .collect::<Result<_, _>>()?;
    let k = scores.len() as f64;
    let mean_error = scores.iter().map(|s| s.error).sum::<f64>() / k;
    let mean_log_loss = scores.iter().map(|s| s.log_loss).sum::<f64>() / k;
    Ok(CrossValidationScores {
        mean_error,
        mean_log_loss,
        objective: mean_error + tie_break_weight * mean_log_loss,
        fold_errors: scores.into_iter().map(|s| (s.group, s.error)).collect(),
    })
}

/// Search the bounds for the point of the band encoder and SVM with the lowest objective, reporting each call to
/// `progress`, then fit the best point on all of `set`. Never cancelled.
pub fn search(
    set: &TrainingSet,
    params: &SearchParams,
    progress: &mut dyn FnMut(&CallRecord),
) -> Result<SearchResult, SearchError> {
    params.check(EncoderSearch::Bands)?.run(set, progress, &AtomicBool::new(false))
}

/// What a call of the objective ends with besides a value.
enum CallFailure {
    Cancelled,
    /// The point could not be read as parameters.
    Point(TrainingError),
}

impl SearchValidParams {
    /// Search for the point with the lowest objective, reporting each call to `progress`, then fit the best point on
    /// all of `set`; stops between calls and between folds once `cancel` is set (module docs).
    pub fn run(
        &self,
        set: &TrainingSet,
        progress: &mut dyn FnMut(&CallRecord),
        cancel: &AtomicBool,
    ) -> Result<SearchResult, SearchError> {
        leave_one_group_out(&set.groups)?;
        let calls = self.calls();
        let mut history: Vec<CallRecord> = Vec::with_capacity(calls);
        let mut data_error: Option<TrainingError> = None;
        let mut failure: Option<CallFailure> = None;
        // A cancel stops the optimiser itself: before a call (ahead of its surrogate fit and proposal) or inside one,
        // between folds; `history` only ever holds whole calls.
        let minimised = self.optimiser.minimize_until(
            &self.space,
            || cancel.load(Ordering::Relaxed),
            |point| match self.call(set, point, history.len(), &mut data_error, cancel) {
                Ok(record) => {
                    let objective = record.objective;
                    progress(&record);
                    history.push(record);
                    ControlFlow::Continue(objective)
                }
                Err(stop) => {
                    failure = Some(stop);
                    ControlFlow::Break(())
                }
            },
        );
        if let Some(CallFailure::Point(e)) = failure {
            return Err(e.into());
        }
        // A cancel after the last call: no final fit.
        let result = match minimised {
            Some(result) if !cancel.load(Ordering::Relaxed) => result,
            _ => return Err(SearchError::Cancelled { calls_done: history.len(), calls }),
        };
        for (record, trial) in history.iter_mut().zip(&result.trials) {
            record.acquisition = trial.acquisition;
        }
        self.fit_best(set, history, data_error)
    }

    /// One call of the objective: the point's parameters cross-validated, or the penalty of an infeasible point.
    fn call(
        &self,
        set: &TrainingSet,
        point: &[Value],
        call: usize,
        data_error: &mut Option<TrainingError>,
        cancel: &AtomicBool,
    ) -> Result<CallRecord, CallFailure> {
        let point = NamedPoint::new(&self.space, point);
        let seed = self.optimiser.params().seed;
        let candidate = self.bounds.params_at(&point, seed, &self.encoder).map_err(CallFailure::Point)?;
        let penalty = infeasible_objective(self.tie_break.get());
        let scored = cross_validate_unless_cancelled(set, &candidate, self.needed_order, self.tie_break.get(), cancel);
        let (objective, scores, infeasible) = match scored {
            Ok(s) => (s.objective, Some(s), None),
            Err(Infeasible::Point(reason)) => (penalty, None, Some(reason)),
            Err(Infeasible::Data(e)) => {
                let reason = e.to_string();
                data_error.get_or_insert(e);
                (penalty, None, Some(reason))
            }
            Err(Infeasible::Cancelled) => return Err(CallFailure::Cancelled),
        };
        Ok(CallRecord { call, params: candidate, objective, scores, infeasible, acquisition: None })
    }

    /// The best feasible call's parameters fitted on every window of `set`.
    fn fit_best(
        &self,
        set: &TrainingSet,
        history: Vec<CallRecord>,
        data_error: Option<TrainingError>,
    ) -> Result<SearchResult, SearchError> {
        let (best, best_scores) = history
            .iter()
            .filter_map(|r| r.scores.as_ref().map(|s| (r.params, s.clone())))
            .min_by(|a, b| a.1.objective.total_cmp(&b.1.objective))
            .ok_or_else(|| match data_error {
                Some(e) => e,
                None => TrainingError::NothingFeasible {
                    reason: history.last().and_then(|r| r.infeasible.clone()).unwrap_or_default(),
                },
            })?;
        let encoder =
            best.encoder.check().map_err(|e| TrainingError::from(crate::classifier::ClassifierError::from(e)))?;
        let rows =
            set.encode(&encoder, self.needed_order).map_err(|reason| TrainingError::NothingFeasible { reason })?;
        let svm = best.svm.check().map_err(TrainingError::from)?;
        let pipeline = Pipeline::fit_features(encoder, &svm, &rows, &set.labels).map_err(TrainingError::from)?;
        Ok(SearchResult { best, best_scores, history, pipeline })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Windows with one line at a class's order (no harmonics), 2 groups per class, `per_group` windows each.
    /// Outer and inner race lines sit only 0.25 orders apart, so wide bands mix them up.
    fn planted_set(per_group: usize, seed: u64) -> TrainingSet {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let order_step = 0.02;
        let bins = 801; // orders 0..=16
        let mut windows = Vec::new();
        let mut labels = Vec::new();
        let mut groups = Vec::new();
        for (label, line) in
            [(FaultLabel::Healthy, None), (FaultLabel::OuterRace, Some(3.05)), (FaultLabel::InnerRace, Some(3.30))]
        {
            for g in 0..2 {
                for _ in 0..per_group {
                    let mut x: Vec<f64> = (0..bins).map(|_| rng.random_range(0.0..0.3)).collect();
                    if let Some(order) = line {
                        let jitter: f64 = rng.random_range(-0.02..0.02);
                        x[((order + jitter) / order_step).round() as usize] = 1.0;
                    }
                    let max = x.iter().copied().fold(0.0, f64::max);
                    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
                    windows
                        .push(WindowSpectrum { normalised: x.iter().map(|v| (v - min) / max).collect(), order_step });
                    labels.push(label);
                    groups.push(format!("{label}-{g}"));
                }
            }
        }
        TrainingSet::new(windows, labels, groups).unwrap()
    }

    fn bounds() -> SearchBounds {
        SearchBounds {
            span_orders: [0.05, 1.0],
            n_features: [5, 60],
            overlap: [-1.0, 0.45],
            kernels: vec![KernelKind::Polynomial, KernelKind::Rbf],
            c: [1.0, 8.0],
            gamma: [0.01, 0.6],
            degree: [2, 4],
            coef0: [0.0, 2.0],
        }
    }

    #[test]
    fn search_finds_the_planted_optimum_and_survives_infeasible_points() {
        let set = planted_set(5, 1);
        let params = SearchParams {
            bounds: bounds(),
            calls: 20,
            initial_points: 10,
            seed: 3,
            tie_break_weight: 0.01,
            needed_order: 5.0,
        };
        let mut seen = 0;
        let result = search(&set, &params, &mut |r| {
            assert_eq!(r.call, seen);
            seen += 1;
        })
        .unwrap();
        assert_eq!(seen, 20);
        assert_eq!(result.best_scores.mean_error, 0.0, "{:?}", result.best);
        let errors: Vec<f64> = result.history.iter().filter_map(|r| r.scores.as_ref().map(|s| s.mean_error)).collect();
        assert!(errors.iter().any(|&e| e > 0.2), "the space has bad regions: {errors:?}");
        assert!(result.history.iter().any(|r| r.infeasible.is_some()), "some points cannot reach order 5");
        for r in result.history.iter().filter(|r| r.infeasible.is_some()) {
            assert_eq!(r.objective, infeasible_objective(0.01));
        }
        // The final pipeline is the best point fitted on everything, and it diagnoses fresh windows.
        assert_eq!(result.pipeline.encoder().params(), result.best.encoder);
        let fresh = planted_set(3, 2);
        let rows: Vec<Vec<f64>> = fresh
            .windows
            .iter()
            .map(|w| result.pipeline.encoder().encode_normalised(&w.normalised, w.order_step).unwrap().features)
            .collect();
        let diagnoses = result.pipeline.predict_features_rows(&rows).unwrap();
        let right = diagnoses.iter().zip(fresh.labels()).filter(|(d, l)| d.label == **l).count();
        assert!(right as f64 >= 0.9 * fresh.len() as f64, "{right} of {}", fresh.len());
        // Deterministic.
        let again = search(&set, &params, &mut |_| {}).unwrap();
        assert_eq!(again.history, result.history);
    }

    #[test]
    fn wide_bands_confuse_close_lines_and_narrow_ones_separate_them() {
        let set = planted_set(5, 4);
        let point = |span: f64, n: usize, overlap: f64| CandidateParams {
            encoder: BandParams::new(span, n, overlap).into(),
            svm: SvmParams::new(SvmKernel::Rbf { gamma: 0.05 }, 4.0),
        };
        // Band [3, 4) holds both lines (3.03..3.07 and 3.28..3.32): outer and inner race are indistinguishable.
        let wide = cross_validate(&set, &point(1.0, 10, 0.0), 5.0, 0.0).unwrap();
        assert!(wide.mean_error > 0.2, "{wide:?}");
        assert_eq!(wide.objective, wide.mean_error, "weight 0 leaves the error alone");
        let narrow = cross_validate(&set, &point(0.2, 30, 0.0), 5.0, 0.01).unwrap();
        assert_eq!(narrow.mean_error, 0.0, "{narrow:?}");
        assert!((narrow.objective - 0.01 * narrow.mean_log_loss).abs() < 1e-15);
        assert_eq!(narrow.fold_errors.len(), 6);
        match cross_validate(&set, &point(0.1, 10, 0.0), 5.0, 0.0) {
            Err(Infeasible::Point(reason)) => assert!(reason.contains("short of the needed order"), "{reason}"),
            other => panic!("{other:?}"),
        }
        match cross_validate(&set, &point(1.0, 30, 0.0), 5.0, 0.0) {
            Err(Infeasible::Point(reason)) => assert!(reason.contains("Nyquist"), "{reason}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_fold_without_a_second_class_predicts_the_one_it_has() {
        // Two groups, each a single class: every fold trains on one class only.
        let full = planted_set(3, 5);
        let keep: Vec<usize> = (0..full.len())
            .filter(|&i| full.groups[i].ends_with("-0") && full.labels[i] != FaultLabel::InnerRace)
            .collect();
        let set = TrainingSet::new(
            keep.iter().map(|&i| full.windows[i].clone()).collect(),
            keep.iter().map(|&i| full.labels[i]).collect(),
            keep.iter().map(|&i| full.groups[i].clone()).collect(),
        )
        .unwrap();
        let point = CandidateParams {
            encoder: BandParams::new(0.1, 60, 0.0).into(),
            svm: SvmParams::new(SvmKernel::Rbf { gamma: 0.05 }, 4.0),
        };
        let s = cross_validate(&set, &point, 5.0, 0.0).unwrap();
        assert_eq!(s.mean_error, 1.0);
        assert!((s.mean_log_loss + MIN_PROBABILITY.ln()).abs() < 1e-12);
        let one_group =
            TrainingSet::new(vec![full.windows[0].clone()], vec![FaultLabel::Healthy], vec!["g".into()]).unwrap();
        assert!(matches!(
            cross_validate(&one_group, &point, 5.0, 0.0),
            Err(Infeasible::Data(TrainingError::TooFewGroups { .. }))
        ));
        let params = SearchParams {
            calls: 3,
            initial_points: 3,
            ..SearchParams::for_bearing(
                &crate::bearing::BearingGeometry::preset("6203").unwrap().characteristic_orders(),
            )
        };
        assert!(matches!(
            search(&one_group, &params, &mut |_| {}),
            Err(SearchError::Training(TrainingError::TooFewGroups { groups: 1 }))
        ));
    }

    #[test]
    fn the_line_search_reads_the_planted_lines_and_keeps_them_inside_their_windows() {
        let set = planted_set(5, 6);
        // A bearing whose outer and inner race lines are the planted 3.05 and 3.30 orders.
        let orders = CharacteristicOrders { ftf: 0.4, bpfo: 3.05, bpfi: 3.30, bsf: 1.2, two_bsf: 2.4 };
        let lines = LineSearchBounds {
            orders,
            harmonics: [1, 3],
            tolerance: [0.002, 0.015],
            background_orders: [0.2, 1.0],
            shaft_lines: true,
        };
        let params = SearchParams {
            bounds: bounds(),
            calls: 12,
            initial_points: 6,
            seed: 1,
            tie_break_weight: 0.01,
            needed_order: 4.3,
        };
        let result =
            params.check(EncoderSearch::Lines(lines)).unwrap().run(&set, &mut |_| {}, &AtomicBool::new(false)).unwrap();
        // Chance is 2/3 wrong; a noise peak may beat a healthy window's background in one fold.
        assert!(result.best_scores.mean_error < 0.1, "{:?} {:?}", result.best, result.best_scores);
        let EncoderParams::Lines(best) = result.best.encoder else { panic!("{:?}", result.best.encoder) };
        assert!((1..=3).contains(&best.harmonics), "{best:?}");
        assert!((0.002..=0.015).contains(&best.tolerance), "{best:?}");
        assert_eq!(result.pipeline.encoder().params(), result.best.encoder);
        for r in &result.history {
            assert!(r.infeasible.is_none(), "call {}: {:?}", r.call, r.infeasible);
        }
        // The loader's bound on the bins covers the largest encoder of the bounds.
        let widest = LineParams::new(orders, 3, 0.015, 1.0).check().unwrap();
        assert!(widest.highest_order(0.02).unwrap() <= lines.highest_order(0.02), "{}", lines.highest_order(0.02));
    }

    #[test]
    fn line_ranges_narrow_the_bounds_and_an_equal_pair_fixes_the_parameter() {
        let orders = CharacteristicOrders { ftf: 0.4, bpfo: 3.05, bpfi: 3.30, bsf: 1.2, two_bsf: 2.4 };
        let wide = LineSearchBounds::for_orders(orders);
        assert_eq!(wide.narrowed(&LineRanges::default().check().unwrap()), wide);
        let fixed = wide.narrowed(&LineRanges::for_simulated_faults().check().unwrap());
        assert_eq!((fixed.harmonics, fixed.tolerance, fixed.background_orders), (wide.harmonics, [0.02; 2], [1.0; 2]));

        // A fixed tolerance and background are what the search chooses, whatever the data.
        let set = planted_set(5, 6);
        let ranges = LineRanges { harmonics: Some([2, 2]), tolerance: Some([0.01; 2]), background_orders: None };
        let lines = LineSearchBounds { harmonics: [1, 3], tolerance: [0.002, 0.015], ..wide }
            .narrowed(&ranges.check().unwrap());
        let params = SearchParams {
            bounds: bounds(),
            calls: 4,
            initial_points: 2,
            seed: 3,
            tie_break_weight: 0.01,
            needed_order: 9.0,
        };
        let result =
            params.check(EncoderSearch::Lines(lines)).unwrap().run(&set, &mut |_| {}, &AtomicBool::new(false)).unwrap();
        let EncoderParams::Lines(best) = result.best.encoder else { panic!("{:?}", result.best.encoder) };
        assert_eq!((best.harmonics, best.tolerance), (2, 0.01), "{best:?}");
    }

    #[test]
    fn line_ranges_out_of_order_or_outside_the_encoder_s_limits_are_refused_by_name() {
        let refused = |r: LineRanges| match r.check() {
            Err(TrainingError::BadDimension { name, reason }) => format!("{name}: {reason}"),
            other => panic!("{r:?} gave {other:?}"),
        };
        let none = LineRanges::default();
        for (ranges, name) in [
            (LineRanges { harmonics: Some([3, 2]), ..none }, "harmonics"),
            (LineRanges { harmonics: Some([0, 2]), ..none }, "harmonics"),
            (LineRanges { harmonics: Some([1, 21]), ..none }, "harmonics"),
            (LineRanges { tolerance: Some([0.0, 0.02]), ..none }, "tolerance"),
            (LineRanges { tolerance: Some([0.03, 0.02]), ..none }, "tolerance"),
            (LineRanges { tolerance: Some([0.01, 0.3]), ..none }, "tolerance"),
            (LineRanges { tolerance: Some([f64::NAN, 0.02]), ..none }, "tolerance"),
            (LineRanges { background_orders: Some([-1.0, 1.0]), ..none }, "background_orders"),
            (LineRanges { background_orders: Some([1.0, f64::INFINITY]), ..none }, "background_orders"),
            (LineRanges { background_orders: Some([1.0, 10.5]), ..none }, "background_orders"),
        ] {
            let message = refused(ranges);
            assert!(message.starts_with(name), "{message}");
        }
        // The encoder's own limits are accepted, and so is every encoder a range inside them holds.
        let edges =
            LineRanges { harmonics: Some([1, 20]), tolerance: Some([0.2; 2]), background_orders: Some([10.0; 2]) };
        assert!(edges.check().is_ok());
        let orders = CharacteristicOrders { ftf: 0.4, bpfo: 3.05, bpfi: 3.30, bsf: 1.2, two_bsf: 2.4 };
        assert!(LineParams::new(orders, 20, 0.2, 10.0).check().is_ok());
    }

    #[test]
    fn a_search_cancelled_after_call_k_stops_there_with_the_error_and_no_pipeline() {
        let set = planted_set(3, 7);
        let params = SearchParams {
            bounds: bounds(),
            calls: 12,
            initial_points: 6,
            seed: 2,
            tie_break_weight: 0.01,
            needed_order: 5.0,
        };
        let full = search(&set, &params, &mut |_| {}).unwrap();
        // Before, among and after the random initial points, and after the last call (before the final fit).
        for k in [0usize, 1, 6, 9, 12] {
            let cancel = AtomicBool::new(k == 0);
            let mut seen: Vec<CallRecord> = Vec::new();
            let outcome = params.check(EncoderSearch::Bands).unwrap().run(
                &set,
                &mut |r| {
                    seen.push(r.clone());
                    if seen.len() == k {
                        cancel.store(true, Ordering::Relaxed);
                    }
                },
                &cancel,
            );
            match outcome {
                Err(SearchError::Cancelled { calls_done, calls }) => {
                    assert_eq!((calls_done, calls), (k, 12), "cancelled after call {k}")
                }
                other => panic!("cancelled after call {k}: {other:?}"),
            }
            assert_eq!(seen.len(), k, "progress calls when cancelled after call {k}");
            // The calls made before the cancel are the uncancelled search's first k, bit for bit (the acquisition is
            // only filled in once the search ends).
            for (i, (a, b)) in seen.iter().zip(&full.history).enumerate() {
                let b = CallRecord { acquisition: None, ..b.clone() };
                assert_eq!(a, &b, "cancelled after call {k}: call {i} differs");
            }
        }
        assert!(SearchError::Cancelled { calls_done: 3, calls: 12 }.to_string().contains("after 3 of 12 calls"));
    }

    #[test]
    fn a_cancelled_cross_validation_evaluates_nothing() {
        let set = planted_set(3, 8);
        let point = CandidateParams {
            encoder: BandParams::new(0.2, 30, 0.0).into(),
            svm: SvmParams::new(SvmKernel::Rbf { gamma: 0.05 }, 4.0),
        };
        let cancel = AtomicBool::new(true);
        assert!(matches!(
            cross_validate_unless_cancelled(&set, &point, 5.0, 0.01, &cancel),
            Err(Infeasible::Cancelled)
        ));
        cancel.store(false, Ordering::Relaxed);
        assert_eq!(
            cross_validate_unless_cancelled(&set, &point, 5.0, 0.01, &cancel).unwrap(),
            cross_validate(&set, &point, 5.0, 0.01).unwrap()
        );
    }

    /// A point is read by dimension name: every parameter of the candidate is the point's value of the dimension
    /// of that name, whatever its position; a point that does not fit the space is a typed error, not a stand-in.
    #[test]
    fn points_are_read_by_dimension_name_and_impossible_points_are_errors() {
        let bounds = SearchBounds { kernels: vec![KernelKind::Linear, KernelKind::Polynomial], ..bounds() };
        let space = bounds.space(&EncoderSearch::Bands).unwrap();
        let names: Vec<&str> = space.dims().iter().map(|d| d.name()).collect();
        assert_eq!(names, ["span_orders", "n_features", "overlap", "kernel", "c", "gamma", "degree", "coef0"]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let values = space.sample(&mut rng);
            let point = NamedPoint::new(&space, &values);
            let candidate = bounds.params_at(&point, 7, &EncoderSearch::Bands).unwrap();
            let EncoderParams::Bands(bands) = candidate.encoder else { panic!("{candidate:?}") };
            assert_eq!(bands.span_orders, point.real("span_orders").unwrap());
            assert_eq!(bands.n_features, point.integer_as::<usize>("n_features").unwrap());
            assert_eq!(bands.overlap, point.real("overlap").unwrap());
            assert_eq!((candidate.svm.c, candidate.svm.platt_seed), (point.real("c").unwrap(), 7));
            match (point.category("kernel").unwrap(), candidate.svm.kernel) {
                ("linear", SvmKernel::Linear) => {}
                ("polynomial", SvmKernel::Polynomial { gamma, coef0, degree }) => {
                    assert_eq!(gamma, point.real("gamma").unwrap());
                    assert_eq!(coef0, point.real("coef0").unwrap());
                    assert_eq!(degree, point.integer_as::<u32>("degree").unwrap());
                }
                other => panic!("{other:?}"),
            }
        }
        let mut values = space.sample(&mut rng);
        values[3] = Value::Categorical(1);
        let mut wrong_kind = values.clone();
        wrong_kind[3] = Value::Integer(0);
        let mut beyond = values.clone();
        beyond[3] = Value::Categorical(2);
        for bad in [wrong_kind, beyond, values[..7].to_vec()] {
            match bounds.params_at(&NamedPoint::new(&space, &bad), 0, &EncoderSearch::Bands) {
                Err(TrainingError::ImpossiblePoint { dimension, .. }) => {
                    assert!(["kernel", "coef0"].contains(&dimension.as_str()), "{dimension}")
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        let lines = LineSearchBounds::for_orders(CharacteristicOrders {
            ftf: 0.4,
            bpfo: 3.05,
            bpfi: 3.3,
            bsf: 1.2,
            two_bsf: 2.4,
        });
        let line_space = bounds.space(&EncoderSearch::Lines(lines)).unwrap();
        let values = line_space.sample(&mut rng);
        // A line point read as a band point lacks the band dimensions.
        match bounds.params_at(&NamedPoint::new(&line_space, &values), 0, &EncoderSearch::Bands) {
            Err(TrainingError::ImpossiblePoint { dimension, .. }) => assert_eq!(dimension, "span_orders"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn kernel_names_are_one_set_of_strings() {
        use clap::ValueEnum;
        for kind in KernelKind::value_variants() {
            assert_eq!(serde_json::to_string(kind).unwrap(), format!("\"{}\"", kind.name()));
            assert_eq!(KernelKind::from_name(&kind.name()), Some(*kind));
        }
        let names: Vec<String> = KernelKind::value_variants().iter().map(|k| k.name()).collect();
        assert_eq!(names, ["polynomial", "rbf", "linear"]);
        assert_eq!(KernelKind::from_name("cubic"), None);
    }

    #[test]
    fn search_settings_are_checked_before_the_search() {
        let base = SearchParams {
            bounds: bounds(),
            calls: 4,
            initial_points: 2,
            seed: 0,
            tie_break_weight: 0.01,
            needed_order: 5.0,
        };
        for (params, field) in [
            (SearchParams { tie_break_weight: -0.1, ..base.clone() }, "tie_break_weight"),
            (SearchParams { tie_break_weight: f64::NAN, ..base.clone() }, "tie_break_weight"),
            (SearchParams { needed_order: f64::INFINITY, ..base.clone() }, "needed_order"),
            (SearchParams { calls: 0, ..base.clone() }, "n_calls"),
        ] {
            match params.check(EncoderSearch::Bands) {
                Err(TrainingError::BadSetting { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        let no_kernel = SearchParams { bounds: SearchBounds { kernels: vec![], ..bounds() }, ..base.clone() };
        assert!(matches!(no_kernel.check(EncoderSearch::Bands), Err(TrainingError::BadDimension { .. })));
        assert_eq!(base.check(EncoderSearch::Bands).unwrap().calls(), 4);
    }
}

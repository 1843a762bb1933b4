//! Training: manifests -> windows -> the search of the encoder's and SVM's parameters -> the fitted model and its
//! metadata (module docs of [`super`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use super::error::RunError;
use super::load::{load_windows, KeepBins, LoadOptions, LoadedSet, WindowInfo};
use super::rows::stated_bearing;
use crate::bearing::{BearingGeometry, CharacteristicOrders};
use crate::classifier::Pipeline;
use crate::domain::{FaultLabel, SampleRate};
use crate::dsp::BandSelection;
use crate::features::EncoderKind;
use crate::formats::manifest::Manifest;
use crate::formats::ReadLimits;
use crate::model_file::{self, ModelFile, ModelFileError, ModelMetadata, TrainingRange, TrainingSummary};
use crate::training::bayesopt::{BayesOptParams, BayesOptValidParams};
use crate::training::search::{
    CallRecord, CandidateParams, EncoderSearch, KernelKind, LineRanges, LineRangesValid, LineSearchBounds,
    SearchBounds, SearchError, SearchValidParams, TieBreakWeight, TrainingSet,
};
use crate::training::TrainingError;

/// Unchecked settings of [`train_from_manifests`]; [`TrainOptions::check`] makes the [`TrainValidOptions`] it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Calls of the Bayesian search.
    pub calls: usize,
    /// Random initial points among the calls; `None` = half of them (at least 1).
    pub initial_points: Option<usize>,
    pub seed: u64,
    pub window_s: f64,
    /// The bearing; `None` = the one the manifests state.
    pub bearing: Option<BearingGeometry>,
    /// The machine or rig the model is for, free text.
    pub rig: String,
    /// Search bounds; `None` = [`SearchBounds::for_bearing`].
    pub bounds: Option<SearchBounds>,
    /// The kernels searched, in place of the bounds' own list.
    pub kernels: Option<Vec<KernelKind>>,
    /// Weight of the mean log-loss in the objective (see [`crate::training::search`]).
    pub tie_break_weight: f64,
    /// See [`LoadOptions::target_sample_rate_hz`].
    pub target_sample_rate_hz: Option<f64>,
    /// The encoder searched: the thesis' bands or the bearing's lines.
    pub encoder: EncoderKind,
    /// Ranges of the line encoder's search narrowed from [`LineSearchBounds::for_orders`] of the bearing.
    pub line_ranges: LineRanges,
    /// False leaves FTF, 1x and 2x out of the line encoder whatever the bounds say (models trained on simulated
    /// faults: [`crate::features::LineParams::shaft_lines`]).
    pub shaft_lines: bool,
    /// The band demodulated before each window's envelope spectrum, stored in the model.
    pub demodulation: BandSelection,
}

impl Default for TrainOptions {
    /// 20 calls (10 random), seed 0, 1 s windows, tie-break weight 0.01, bearing from the manifests.
    fn default() -> Self {
        Self {
            calls: 20,
            initial_points: None,
            seed: 0,
            window_s: 1.0,
            bearing: None,
            rig: String::new(),
            bounds: None,
            kernels: None,
            tie_break_weight: 0.01,
            target_sample_rate_hz: None,
            encoder: EncoderKind::Bands,
            line_ranges: LineRanges::default(),
            shaft_lines: true,
            demodulation: BandSelection::WholeBand,
        }
    }
}

impl TrainOptions {
    /// The recipe for a set whose faults are simulated (that of the shipped model, `docs/results.md`): the line
    /// encoder without the shaft lines and a linear kernel, otherwise the defaults. A linear decision on log
    /// line-to-background ratios never turns a real fault stronger than any simulated one into another class, and
    /// a simulated rig's shaft lines are not the machine's. The line tolerance and background are fixed
    /// ([`LineRanges::for_simulated_faults`]): validation on simulated groups cannot tell their values apart, and
    /// searching them only carried one draw's luck into the model.
    pub fn for_simulated_faults() -> Self {
        Self {
            encoder: EncoderKind::Lines,
            shaft_lines: false,
            kernels: Some(vec![KernelKind::Linear]),
            line_ranges: LineRanges::for_simulated_faults(),
            ..Self::default()
        }
    }
}

impl TrainOptions {
    /// Check every setting that does not depend on the data, once, before anything is read: the optimiser's calls,
    /// the window length, the tie-break weight, the target rate, the kernel list and the line encoder's ranges.
    /// (The search bounds are checked where their space is built, once the bearing and the classes are known.)
    pub fn check(&self) -> Result<TrainValidOptions, RunError> {
        let optimiser = BayesOptParams {
            n_calls: self.calls,
            n_initial_points: self.initial_points.unwrap_or((self.calls / 2).max(1)).min(self.calls),
            seed: self.seed,
            ..BayesOptParams::default()
        }
        .check()?;
        if !(self.window_s.is_finite() && self.window_s > 0.0 && self.window_s <= 1e6) {
            return Err(TrainingError::WindowLength { window_s: self.window_s }.into());
        }
        let tie_break = TieBreakWeight::new(self.tie_break_weight)?;
        let target_sample_rate = self
            .target_sample_rate_hz
            .map(|target_hz| SampleRate::new(target_hz).map_err(|source| RunError::TargetRate { target_hz, source }))
            .transpose()?;
        if self.kernels.as_ref().is_some_and(Vec::is_empty) {
            let reason = "no kernel to choose".to_string();
            return Err(TrainingError::BadDimension { name: "kernel".into(), reason }.into());
        }
        Ok(TrainValidOptions {
            optimiser,
            window_s: self.window_s,
            bearing: self.bearing,
            rig: self.rig.clone(),
            bounds: self.bounds.clone(),
            kernels: self.kernels.clone(),
            tie_break,
            target_sample_rate,
            encoder: self.encoder,
            line_ranges: self.line_ranges.check()?,
            shaft_lines: self.shaft_lines,
            demodulation: self.demodulation,
        })
    }
}

/// Checked settings of [`train_from_manifests`] (the fields of [`TrainOptions`], parsed).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainValidOptions {
    /// Calls, initial random points and seed of the search.
    optimiser: BayesOptValidParams,
    window_s: f64,
    bearing: Option<BearingGeometry>,
    rig: String,
    bounds: Option<SearchBounds>,
    /// Not empty.
    kernels: Option<Vec<KernelKind>>,
    tie_break: TieBreakWeight,
    target_sample_rate: Option<SampleRate>,
    encoder: EncoderKind,
    line_ranges: LineRangesValid,
    shaft_lines: bool,
    demodulation: BandSelection,
}

impl TrainValidOptions {
    /// Calls of the search.
    pub fn calls(&self) -> usize {
        self.optimiser.params().n_calls
    }

    /// Weight of the mean log-loss in the search objective.
    pub fn tie_break_weight(&self) -> f64 {
        self.tie_break.get()
    }

    /// Length of one window, seconds.
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// The same settings with `rate` as the target rate when none was given (an ensemble's later members train at
    /// the first member's rate).
    pub(crate) fn with_default_target_rate(&self, rate: SampleRate) -> Self {
        Self { target_sample_rate: Some(self.target_sample_rate.unwrap_or(rate)), ..self.clone() }
    }
}

/// A trained model with the record of how its parameters were found.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedModel {
    pub metadata: ModelMetadata,
    pub pipeline: Pipeline,
    pub best: CandidateParams,
    pub history: Vec<CallRecord>,
    /// The order every band layout of the search had to reach.
    pub needed_order: f64,
    /// The members after the first of an ensemble ([`crate::training::ensemble`]); empty for one model.
    pub other_members: Vec<Pipeline>,
}

impl TrainedModel {
    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelFileError> {
        model_file::ensemble_to_bytes(&self.metadata, &self.pipeline, &self.other_members)
    }

    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        model_file::save_ensemble(path, &self.metadata, &self.pipeline, &self.other_members)
    }

    /// The model as loading its file gives it.
    pub fn to_model_file(&self) -> ModelFile {
        ModelFile {
            metadata: self.metadata.clone(),
            pipeline: self.pipeline.clone(),
            other_members: self.other_members.clone(),
        }
    }
}

/// What training needs before it reads the windows: the bearing, the search bounds, the encoder searched and how
/// windows are loaded.
struct TrainingSetup {
    bearing: BearingGeometry,
    bounds: SearchBounds,
    encoder_search: EncoderSearch,
    load: LoadOptions,
}

impl TrainingSetup {
    fn new(manifests: &[PathBuf], opts: &TrainValidOptions) -> Result<Self, RunError> {
        let bearing = training_bearing(manifests, opts)?;
        let (bounds, encoder_search) = search_bounds(opts, bearing.characteristic_orders());
        let load = LoadOptions {
            window_s: opts.window_s,
            target_sample_rate_hz: opts.target_sample_rate.map(SampleRate::hz),
            keep_bins: Some(match encoder_search {
                EncoderSearch::Bands => KeepBins::for_bounds(&bounds),
                EncoderSearch::Lines(lines) => KeepBins::up_to_order(lines),
            }),
            limits: ReadLimits::default(),
            demodulation: opts.demodulation,
        };
        Ok(Self { bearing, bounds, encoder_search, load })
    }
}

/// The windows of `manifests` as a training set, with their descriptions, the manifests' hash and the classes.
fn training_set(
    manifests: &[PathBuf],
    load: &LoadOptions,
    cancel: &AtomicBool,
) -> Result<(TrainingSet, Vec<WindowInfo>, String, Vec<FaultLabel>), RunError> {
    let LoadedSet { spectra, info, manifest_hash, .. } = load_windows(manifests, load, cancel)?;
    let labels: Vec<FaultLabel> = info.iter().map(|w| w.label).collect();
    let classes = classes_of(&labels)?;
    let set = TrainingSet::new(spectra, labels, info.iter().map(|w| w.group.clone()).collect())?;
    Ok((set, info, manifest_hash, classes))
}

/// The highest order the bands must reach to see every class trained, with its first sideband (module docs).
pub fn needed_order(orders: &CharacteristicOrders, labels: &[FaultLabel]) -> f64 {
    labels
        .iter()
        .map(|label| match label {
            FaultLabel::Healthy => 0.0,
            FaultLabel::OuterRace => orders.bpfo,
            FaultLabel::InnerRace => orders.bpfi + 1.0,
            FaultLabel::Ball => orders.two_bsf + orders.ftf,
        })
        .fold(0.0, f64::max)
}

/// Load the manifests, search the encoder's and SVM's parameters, fit the best on every window and describe the
/// model. `progress(calls done, calls total)` is called once before the search and after every call; `cancel` is
/// honoured while loading, between the search's calls and folds, and after the final fit.
pub fn train_from_manifests(
    manifests: &[PathBuf],
    opts: &TrainValidOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<TrainedModel, RunError> {
    let TrainingSetup { bearing, bounds, encoder_search, load } = TrainingSetup::new(manifests, opts)?;
    let (set, info, manifest_hash, classes) = training_set(manifests, &load, cancel)?;
    let needed = needed_order(&bearing.characteristic_orders(), &classes);
    let search = SearchValidParams::new(bounds, encoder_search, opts.optimiser, opts.tie_break, needed)?;
    let calls = opts.calls();
    progress(0, calls);
    let result = search.run(&set, &mut |record| progress(record.call + 1, calls), cancel).map_err(|e| match e {
        SearchError::Cancelled { .. } => RunError::Cancelled,
        SearchError::Training(e) => RunError::Training(e),
    })?;
    // A cancel that comes during the final fit.
    if cancel.load(Ordering::Relaxed) {
        return Err(RunError::Cancelled);
    }
    let training = summary(&set, &info, manifest_hash, opts.window_s)?;
    // Whole seconds, as the file has always written them; `from_second` fails only outside jiff's range of years.
    let now = jiff::Timestamp::now();
    let created_at = jiff::Timestamp::from_second(now.as_second()).unwrap_or(now);
    let metadata =
        ModelMetadata::new(&result.pipeline, bearing, opts.rig.clone(), training, result.best_scores, created_at)
            .with_demodulation(opts.demodulation);
    Ok(TrainedModel {
        metadata,
        pipeline: result.pipeline,
        best: result.best,
        history: result.history,
        needed_order: needed,
        other_members: Vec::new(),
    })
}

/// The bearing given, else the one the manifests state (read once to find it: the bounds need it).
fn training_bearing(manifests: &[PathBuf], opts: &TrainValidOptions) -> Result<BearingGeometry, RunError> {
    if let Some(bearing) = opts.bearing {
        return Ok(bearing);
    }
    let parsed: Vec<Manifest> = manifests.iter().map(|p| Manifest::load(p)).collect::<Result<_, _>>()?;
    stated_bearing(&parsed)?.ok_or(RunError::NoBearing)
}

/// The search bounds (the given ones or the thesis' for the bearing, with the kernels asked for) and the encoder
/// searched.
fn search_bounds(opts: &TrainValidOptions, orders: CharacteristicOrders) -> (SearchBounds, EncoderSearch) {
    let mut bounds = opts.bounds.clone().unwrap_or_else(|| SearchBounds::for_bearing(&orders));
    if let Some(kernels) = &opts.kernels {
        bounds.kernels = kernels.clone();
    }
    let encoder_search = match opts.encoder {
        EncoderKind::Bands => EncoderSearch::Bands,
        EncoderKind::Lines => {
            let mut lines = LineSearchBounds::for_orders(orders).narrowed(&opts.line_ranges);
            lines.shaft_lines &= opts.shaft_lines;
            EncoderSearch::Lines(lines)
        }
    };
    (bounds, encoder_search)
}

/// The classes among `labels`, in label order; a model needs two.
fn classes_of(labels: &[FaultLabel]) -> Result<Vec<FaultLabel>, RunError> {
    let mut classes = labels.to_vec();
    classes.sort();
    classes.dedup();
    match classes.as_slice() {
        [] => Err(TrainingError::NoSamples.into()),
        [label] => Err(RunError::OneClass { label: *label }),
        _ => Ok(classes),
    }
}

/// What the model was trained on.
fn summary(
    set: &TrainingSet,
    info: &[WindowInfo],
    manifest_hash: String,
    window_s: f64,
) -> Result<TrainingSummary, RunError> {
    let (windows_per_label, windows_per_group) = set.counts();
    let no_windows = || RunError::from(TrainingError::NoSamples);
    Ok(TrainingSummary {
        manifest_hash,
        windows_per_label,
        windows_per_group,
        window_s,
        shaft_speed_rpm_range: TrainingRange::spanning(info.iter().map(|w| w.shaft_speed)).ok_or_else(no_windows)?,
        sample_rate_hz_range: TrainingRange::spanning(info.iter().map(|w| w.sample_rate)).ok_or_else(no_windows)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn needed_order_reaches_the_first_sideband_of_each_class() {
        let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
        use FaultLabel::{Ball, Healthy, InnerRace, OuterRace};
        assert_eq!(needed_order(&orders, &[Healthy]), 0.0);
        assert_eq!(needed_order(&orders, &[Healthy, OuterRace]), orders.bpfo);
        assert_eq!(needed_order(&orders, &[Healthy, OuterRace, InnerRace]), orders.bpfi + 1.0);
        assert!(needed_order(&orders, &[Ball]) > orders.two_bsf);
    }
}

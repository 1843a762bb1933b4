//! Training and evaluation end to end: manifests -> windows -> envelope spectra -> search -> model file, and
//! model + manifests -> diagnoses -> scores.
//!
//! Loading a set ([`load_windows`]):
//! - every manifest row's recording is read with [`Manifest::load_recording`] (sample rate and speed from the file,
//!   else from the row);
//! - optional extra columns `start_s` and `end_s` (seconds from the start of the record, empty = the record's start
//!   or end) restrict the part of the record used. This is how "the first half of the CWRU healthy record" is
//!   written: two rows of one file, `end_s = 2.54` labelled for training and `start_s = 2.54` in the test manifest;
//!   rows of one file with different `group` values split it in time between groups;
//! - a recording as recorded (a row not made by `spall dataset`) has its part's isolated spikes bridged, and a part
//!   with a dropout is refused ([`crate::dsp::find_glitches`], as a diagnosis bridges them and `spall dataset` and
//!   `spall commission` clean their healthy recordings);
//! - a record sampled faster than the set's target rate (see [`LoadOptions::target_sample_rate_hz`]), by any
//!   ratio, is brought to it by [`crate::dsp::resample()`] (band-limited: its DFT truncated below the target Nyquist), so
//!   every window's whole-band envelope covers the same frequencies (the CWRU healthy record is 48 kHz, its faults
//!   12 kHz); a slower one is an error;
//! - the (part of the) record is cut into non-overlapping windows of `window_s` ([`super::windows`]); each window's
//!   envelope spectrum (demodulated in [`LoadOptions::demodulation`], the whole band unless the model says
//!   otherwise) is computed in parallel (rayon, one [`EnvelopeWorkspace`] per thread) and only its
//!   normalised amplitude (eq. 59, over the whole spectrum) is kept, truncated after the last bin any encoder of the
//!   search bounds can read (`(N max - 1) x round(di max x (1 - overlap min)) + di max` bins with
//!   `di max = round(span max / order step)`): the memory per window is what the search can use, not the record's
//!   Nyquist;
//! - every window keeps its label, group, record (manifest and line, the unit of the per-file majority vote), shaft
//!   speed and sample rate.
//!
//! Training ([`train_from_manifests`]): the search of [`super::search`] over [`SearchBounds::for_bearing`] (or the
//! caller's bounds) with the thesis' band encoder or the line encoder ([`TrainOptions::encoder`]; the lines'
//! bounds are [`LineSearchBounds::for_orders`] of the bearing narrowed by [`TrainOptions::line_ranges`], and the
//! windows keep the bins up to the highest line they can read), with `needed_order` = the highest line of the
//! classes trained plus its first sideband: BPFO for outer race, BPFI + 1 (the shaft-order sideband an inner race
//! fault carries) for inner race, 2 x BSF + FTF (the cage sideband) for ball. The model's manifest hash is the
//! SHA-256 of the manifests' [`Manifest::content_hash`]es in the order given.
//!
//! Evaluation ([`evaluate_manifests`]): the model's pipeline on every window of the manifests, scored with
//! [`super::evaluate`] per window, per group, per shaft speed (rounded to 1 rpm) and per record by majority vote.
//! Windows whose label the model does not know are reported apart.
//!
//! Settings are checked once, before anything is read: [`TrainOptions`] -> `check()` -> [`TrainValidOptions`], which
//! [`train_from_manifests`] takes.
//!
//! The healthy baseline ([`fit_baseline`]) is fitted beside the pipeline from healthy recordings as recorded (an
//! explicit baseline manifest, or the training manifests' healthy rows not made by `spall dataset`), brought to the
//! model's rate; evaluation scores every window against it and reports the verdict's missed detections and false
//! alarms beside the label's scores.
//!
//! The submodules, each using only those before it: `error` ([`RunError`]), `rows` (a manifest row's recording,
//! stretch and bearing), `load` ([`load_windows`]), `baseline` ([`fit_baseline`]), `train`
//! ([`train_from_manifests`]) and `evaluate` ([`evaluate_manifests`]).
//!
//! [`Manifest::load_recording`]: crate::formats::manifest::Manifest::load_recording
//! [`Manifest::content_hash`]: crate::formats::manifest::Manifest::content_hash
//! [`EnvelopeWorkspace`]: crate::dsp::EnvelopeWorkspace
//! [`SearchBounds::for_bearing`]: super::search::SearchBounds::for_bearing
//! [`LineSearchBounds::for_orders`]: super::search::LineSearchBounds::for_orders

mod baseline;
mod error;
mod evaluate;
mod load;
mod rows;
mod train;

pub use baseline::{fit_baseline, BaselineRows};
pub use error::RunError;
pub use evaluate::{evaluate_manifests, EvaluateOptions, EvaluationReport, RecordVerdict};
pub use load::{load_windows, KeepBins, LoadOptions, LoadedSet, WindowInfo};
pub use train::{needed_order, train_from_manifests, TrainOptions, TrainValidOptions, TrainedModel};

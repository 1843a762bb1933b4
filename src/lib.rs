//! # spall: rolling-element bearing diagnosis from vibration
//!
//! Architecture in layers, one way down: a module uses only modules of the layers below its own, and within a layer
//! only those an arrow shows (`python3 .ci/structure.py` refuses any import cycle):
//!
//! ```text
//!   main.rs ──► cli                                        thin: flags, tables, progress bars
//!   service  ─► http ──► jobs ──► model_store, machine_store    async (tokio/axum) and job workers
//!   ───────────────────────────────────────────────────────── pure and synchronous below this line
//!   7  commission, plot          a machine commissioned; pictures of an answer
//!   6  dataset, training, diagnosis
//!   5  model_file ──► classifier
//!   4  machine
//!   3  features, simulation, severity, baseline
//!   2  dsp, formats
//!   1  bearing, persist ──► domain (newtypes parsed at the boundary); error_text
//! ```
//!
//! Numerical modules are pure and synchronous; only [`http`], [`jobs`], [`model_store`] and [`machine_store`] touch
//! threads or async, and CPU work runs on a rayon pool or the job workers, never on the runtime's threads.
//!
//! - [`domain`]: `SampleRate`, `ShaftSpeed`, `FaultLabel`, the values every module shares.
//! - [`bearing`]: `BearingGeometry`, presets, characteristic frequencies (FTF, BPFO, BPFI, BSF, 2 x BSF).
//! - [`dsp`]: FFT plan cache, analytic signal, envelope spectrum in shaft orders, band selection, fast kurtogram,
//!   acquisition glitches (spikes, dropouts, clipping) by robust statistics.
//! - [`features`]: the order-band max encoder of thesis eq. 60-64.
//! - [`baseline`]: the machine's healthy baseline (gain-invariant shape features of frames, robust statistics, a
//!   cross-fitted threshold) and the verdict rule; over `dsp`, used by `model_file`, `training` and `diagnosis`.
//! - [`formats`]: `.mat` (level 5), Paderborn and CWRU layouts, WAV, CSV, `.npy`, the dataset manifest.
//! - [`simulation`]: ball bearing with reduced EHD contact and smooth spalls on a 4-DOF rig; noise; mixing.
//! - [`dataset`]: simulated training sets from a spec (TOML), presets, shards and their merge.
//! - [`classifier`]: standard scaler, SVM (libsvm-rs) with calibrated probabilities, the fitted `Pipeline`.
//! - [`model_file`]: the `.spall` model file (magic, version, JSON metadata, postcard payload, CRC-32).
//! - [`training`]: windows, leave-one-group-out CV, Bayesian optimisation (GP + gp_hedge), search, evaluation;
//!   `training::run` goes from manifests to a model file and from a model and manifests to scores;
//!   `training::ensemble` trains one member per simulated-set draw into one model file.
//! - [`diagnosis`]: one record through a model: the shaft speed (given or estimated), windows, per-window and record
//!   scores with the members' agreement, the verdict against the healthy baseline, severity, warnings, evidence.
//! - [`machine`]: a machine as a plant engineer describes it (bearing, operating speeds, sample rate, classes, sensor
//!   mounting, rig), one type for the CLI, the service and model metadata.
//! - [`commission`]: a machine description and its healthy recordings to a validated model: the simulated set
//!   planned from the machine, the healthy recordings split in time, training, the healthy baseline, the validation
//!   report; one entry point for `spall commission` and the service's commission job.
//! - [`persist`]: the one atomic file writer (temporary file, fsync, rename, fsync of the folder), timestamps, and
//!   the clean-up of a killed writer's leftovers; a leaf used by `model_file`, `dataset`, `model_store` and `jobs`.
//! - [`error_text`]: one line for an error and its causes, each said once (the CLI, the binary, job records).
//! - [`plot`]: SVG pictures of the evidence: the envelope spectrum in orders with the bearing's lines marked and
//!   labelled, the confusion matrix.
//! - [`severity`]: velocity r.m.s. in 10-1000 Hz by frequency-domain integration, peak and r.m.s. acceleration,
//!   the ISO 20816-3 zone of a machine group.
//! - [`model_store`]: the loaded models, validated uploads, atomic swaps, and polling of a shared models folder.
//! - [`machine_store`]: the service's machines and their uploaded healthy recordings under the data folder, with
//!   disk quotas; what the commission job and the training-set job read recordings from.
//! - [`jobs`]: background jobs, generic over their kind, on a bounded worker pool and one CPU pool, with records
//!   that survive a restart; `jobs::training_set` (over `dataset`, `training`) and `jobs::commission` (over
//!   `commission`) are its kinds, writing into `model_store` and reading `machine_store`.
//! - [`http`]: the axum service over hyper's server (timeouts, a connection bound, graceful shutdown).
//! - [`cli`]: the `spall` command line, a thin layer over the modules above.

// Outside tests, no unwrap and no silently truncating cast: each intended cast carries an allow with its reason.
#![warn(clippy::unwrap_used, clippy::cast_possible_truncation)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::cast_possible_truncation))]

pub mod baseline;
pub mod bearing;
pub mod classifier;
pub mod cli;
pub mod commission;
pub mod dataset;
pub mod diagnosis;
pub mod domain;
pub mod dsp;
pub mod error_text;
pub mod features;
pub mod formats;
pub mod http;
pub mod jobs;
pub mod machine;
pub mod machine_store;
pub mod model_file;
pub mod model_store;
pub mod persist;
pub mod plot;
pub mod severity;
pub mod simulation;
pub mod training;

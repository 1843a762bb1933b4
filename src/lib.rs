//! # spall: rolling-element bearing diagnosis from vibration
//!
//! Architecture, one way down (a module only uses the ones listed under it):
//!
//! ```text
//!   main.rs ── cli ─────────────┐
//!                               ▼
//!   formats   dsp   features   (pure, synchronous numerics; no tokio/axum)
//!       │      │       │
//!       └──────┴───────┴──► domain, bearing (newtypes parsed at the boundary)
//! ```
//!
//! - [`domain`]: `SampleRate`, `ShaftSpeed`, `FaultLabel`, the values every module shares.
//! - [`bearing`]: `BearingGeometry`, presets, characteristic frequencies (FTF, BPFO, BPFI, BSF, 2 x BSF).
//! - [`dsp`]: FFT plan cache, analytic signal, envelope spectrum in shaft orders, band selection (band-pass, fast kurtogram).
//! - [`features`]: the order-band max encoder of thesis eq. 60-64.
//! - [`formats`]: `.mat` (level 5), Paderborn and CWRU layouts, WAV, CSV, `.npy`, the dataset manifest.
//! - [`classifier`]: standard scaler, SVM (libsvm-rs) with calibrated probabilities, the fitted `Pipeline`.
//! - [`model_file`]: the `.spall` model file (magic, version, JSON metadata, postcard payload, CRC-32).
//! - [`training`]: windows, leave-one-group-out CV, Bayesian optimisation (GP + gp_hedge), search, evaluation.
//! - [`cli`]: the `spall` command line, a thin layer over the modules above.
//! - [`http`] (axum) and [`jobs`] (a bounded worker pool with persisted records): the service layer, the only
//!   async code; CPU work runs on a rayon pool or the job workers, never on the runtime's threads.

pub mod bearing;
pub mod classifier;
pub mod cli;
pub mod domain;
pub mod dsp;
pub mod features;
pub mod formats;
pub mod http;
pub mod jobs;
pub mod model_file;
pub mod training;

//! Signal processing: FFT plan cache, analytic signal, envelope spectrum in shaft orders, band selection,
//! acquisition glitches.
//!
//! Conventions (the ones `../shared/golden` was computed with):
//! - analytic signal of the mean-removed record by an FFT of the record's own length (thesis eq. 53, no padding);
//! - envelope = |analytic|; envelope spectrum = one-sided magnitude of the FFT of the mean-removed envelope divided
//!   by the record length n, bins k = 0..=n/2 at k * fs / n Hz;
//! - normalised amplitude (eq. 59) = (X - min X) / max X.
//!
//! The submodules are private; everything they offer is re-exported below. They form a DAG, each module using
//! only modules to its right (and `error`, used by all):
//!
//! ```text
//!   envelope ──► band ──► kurtogram ──► analytic ──► plan ◄── resample
//!      │                      │            │          ▲
//!      └──────────────────────┴────────────┴──► record ◄── speed
//!                                                    ▲
//!                                                    └── glitch
//! ```
//!
//! - `plan`: the thread-safe FFT plan cache, one plan per length and direction shared by all threads;
//! - `record`: the checks every transform makes (finite, long enough, not constant) and the exact power-of-two
//!   scaling;
//! - `analytic`: analytic signal and envelope (band-pass by zeroing bins while the analytic signal is built) on a
//!   reusable [`EnvelopeWorkspace`];
//! - `kurtogram`: Antoni's fast kurtogram, for automatic band selection;
//! - `band`: [`BandSelection`] and the DFT bins a selection keeps;
//! - `envelope`: the [`EnvelopeSpectrum`] of a record in the selected band;
//! - `resample`: band-limited FFT resampling between any two rates ([`resample()`]);
//! - `glitch`: acquisition glitches found with robust statistics (median, MAD): isolated spikes (removed and
//!   bridged), dropouts (runs of one value) and clipping ([`find_glitches`]);
//! - `speed`: the shaft speed from the record's own spectrum, a harmonic comb searched within a prior range
//!   ([`estimate_shaft_speed`]), and its drift over sub-windows ([`estimate_speed_drift`]).
//!
//! Nothing here is parallel or asynchronous: callers parallelise over records, each thread with its own
//! [`EnvelopeWorkspace`].

mod analytic;
mod band;
mod envelope;
mod error;
mod glitch;
mod kurtogram;
mod plan;
mod record;
mod resample;
mod speed;

pub use analytic::{analytic_signal, envelope, with_thread_workspace, EnvelopeWorkspace, THREAD_WORKSPACE_MAX_SAMPLES};
pub use band::{BandSelection, DemodulationBand};
pub use envelope::{envelope_spectrum, EnvelopeSpectrum};
pub use error::DspError;
pub use glitch::{
    find_glitches, robust_scale, Clipped, Dropout, DropoutsFound, GlitchError, GlitchParams, GlitchReport,
    GlitchValidParams, RobustScale, Spike, MAD_TO_SIGMA,
};
pub use kurtogram::{
    fast_kurtogram, Kurtogram, KurtogramBand, KurtogramLevel, KurtogramParams, KurtogramPeak, KurtogramValidParams,
};
pub use plan::{FftPlanCache, RealForward, RealInverse};
pub use record::MIN_RECORD_SAMPLES;
pub use resample::{is_faster, resample, resampled_len, ResampleError, MAX_RESAMPLED_SAMPLES};
pub use speed::{
    estimate_shaft_speed, estimate_shaft_speed_from_rfft, estimate_speed_drift, SpeedDrift, SpeedError, SpeedEstimate,
    SpeedEstimatorParams, SpeedEstimatorValidParams, SpeedPrior, WindowSpeed,
};

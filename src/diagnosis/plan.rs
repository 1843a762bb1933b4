//! Step 2, the windows: the window length, the checks that the model's features fit the record at this rate and
//! speed, and the sample ranges diagnosed.

use std::ops::Range;

use super::error::DiagnosisError;
use super::prepare::PreparedRecord;
use super::warning::{Warning, WarningCode};
use crate::domain::ShaftSpeed;
use crate::features::EncoderValidParams;
use crate::model_file::ModelFile;

/// Fewest spectrum bins one encoder band may span: below it a record is too short to resolve the bands.
pub const MIN_BINS_PER_BAND: f64 = 3.0;

/// Where the windows of a record fall.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct WindowPlan {
    pub(super) window_s: f64,
    /// Sample ranges of the windows, in order; one range over the whole record when it is shorter than a window.
    pub(super) ranges: Vec<Range<usize>>,
    /// The highest order the model's encoder reads on a whole window.
    pub(super) needed_order: f64,
    /// About the windows (a tail left out, a record shorter than a window).
    pub(super) warnings: Vec<Warning>,
}

/// The window length asked for, else the model's training window.
pub(super) fn window_length(model: &ModelFile, window_s: Option<f64>) -> Result<f64, DiagnosisError> {
    let window_s = window_s.unwrap_or(model.metadata.training.window_s);
    if !(window_s.is_finite() && window_s > 0.0 && window_s <= 3600.0) {
        return Err(DiagnosisError::WindowLength { window_s });
    }
    Ok(window_s)
}

/// Check that the model's features fit the record and cut it into windows of `window_s`.
pub(super) fn plan_windows(
    model: &ModelFile,
    record: &PreparedRecord<'_>,
    shaft: ShaftSpeed,
    window_s: f64,
) -> Result<WindowPlan, DiagnosisError> {
    let (samples, sample_rate) = (record.samples.len(), record.sample_rate);
    let fs = sample_rate.hz();

    // Each member's encoder reads a fixed band of orders: the sample rate must reach the highest at this speed.
    let mut needed_order = 0.0_f64;
    for member in model.members() {
        needed_order = needed_order.max(encoder_reach(member.encoder(), window_s, fs, shaft)?);
    }
    let needed_hz = needed_order * shaft.hz();
    if needed_hz >= sample_rate.nyquist_hz() {
        return Err(DiagnosisError::SampleRateTooLow {
            sample_rate_hz: fs,
            shaft_speed_rpm: shaft.rpm(),
            needed_order,
            needed_hz,
            min_rate_hz: 2.0 * needed_hz,
        });
    }

    // A band must span a few bins, or the features of a short record are not comparable to the training ones.
    let window_len = window_len_for(window_s, fs);
    let record_order_step = fs / samples.max(1) as f64 / shaft.hz();
    let span = model.members().map(|m| narrowest_read(m.encoder())).fold(f64::INFINITY, f64::min);
    if samples < window_len && span / record_order_step < MIN_BINS_PER_BAND {
        return Err(DiagnosisError::TooShort {
            samples,
            sample_rate_hz: fs,
            duration_s: samples as f64 / fs,
            max_order: record_order_step * (samples / 2) as f64,
            needed_order,
            needed_s: MIN_BINS_PER_BAND / (span * shaft.hz()),
        });
    }
    let (ranges, warnings) = cut(samples, window_len, window_s, fs);
    Ok(WindowPlan { window_s, ranges, needed_order, warnings })
}

/// Whole windows of `window_len` samples, the tail left out; or, for a record shorter than a window, the record.
fn cut(samples: usize, window_len: usize, window_s: f64, fs: f64) -> (Vec<Range<usize>>, Vec<Warning>) {
    if samples >= window_len && window_len >= 2 {
        let count = samples / window_len;
        let tail = samples - count * window_len;
        let warnings = (tail > 0)
            .then(|| {
                Warning::new(
                    WarningCode::TailNotDiagnosed,
                    format!(
                        "the last {:.3} s do not fill a {window_s} s window and were not diagnosed",
                        tail as f64 / fs
                    ),
                )
            })
            .into_iter()
            .collect();
        ((0..count).map(|i| i * window_len..(i + 1) * window_len).collect(), warnings)
    } else {
        let shorter = Warning::new(
            WarningCode::ShorterThanWindow,
            format!(
                "the record ({:.3} s) is shorter than the model's {window_s} s window; it was diagnosed whole, with a \
                 coarser order resolution than the model was trained on",
                samples as f64 / fs
            ),
        );
        (std::iter::once(0..samples).collect(), vec![shorter])
    }
}

/// The narrowest stretch of orders the encoder reads: a band's span, or a line's window (a line is read within a
/// few % of its order; its narrowest window is the first harmonic's).
fn narrowest_read(encoder: &EncoderValidParams) -> f64 {
    match encoder {
        EncoderValidParams::Bands(bands) => bands.params().span_orders,
        EncoderValidParams::Lines(lines) => 2.0 * lines.params().tolerance * lines.params().orders.bpfo,
    }
}

#[allow(
    clippy::cast_possible_truncation,
    reason = "a whole number of samples: window_s is at most 3600 s and rates at most 10 MHz"
)]
fn window_len_for(window_s: f64, fs: f64) -> usize {
    (window_s * fs).round() as usize
}

/// The highest order the encoder reads on a window of `window_s` at `fs`.
fn encoder_reach(
    encoder: &EncoderValidParams,
    window_s: f64,
    fs: f64,
    shaft: ShaftSpeed,
) -> Result<f64, DiagnosisError> {
    let window_len = (window_s * fs).round().max(2.0);
    let order_step = fs / window_len / shaft.hz();
    encoder.highest_order(order_step).map_err(|source| DiagnosisError::Features { source })
}

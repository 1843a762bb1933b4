//! The one error type of the signal processing.

/// Errors from the signal processing: what is wrong with the record or the settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DspError {
    #[error("the record is empty")]
    EmptyRecord,
    #[error("the record has {samples} samples; an envelope spectrum needs at least {min_samples}")]
    TooFewSamples { samples: usize, min_samples: usize },
    #[error("sample {index} of the record is {value}; every sample must be a finite number")]
    NonFiniteSample { index: usize, value: f64 },
    #[error("the record is constant (every sample is {value}), so it has no envelope to analyse")]
    ConstantRecord { value: f64 },
    #[error("band-pass {low_hz} Hz to {high_hz} Hz must lie strictly between 0 Hz and Nyquist ({nyquist_hz} Hz)")]
    BandOutsideNyquist { low_hz: f64, high_hz: f64, nyquist_hz: f64 },
    #[error("band-pass low edge {low_hz} Hz must be below its high edge {high_hz} Hz")]
    BandInverted { low_hz: f64, high_hz: f64 },
    #[error(
        "band-pass {low_hz} Hz to {high_hz} Hz holds no spectrum bin (bins are {bin_hz} Hz apart); \
         widen the band or use a longer record"
    )]
    BandNarrowerThanBin { low_hz: f64, high_hz: f64, bin_hz: f64 },
    #[error("the envelope spectrum is zero at every bin (max X = 0), so eq. 59 cannot scale it")]
    FlatEnvelope,
    #[error("kurtogram parameter '{field}' must be {expected}, got {value}")]
    InvalidKurtogramParam { field: &'static str, expected: &'static str, value: usize },
    #[error(
        "a kurtogram down to level {max_level} needs at least {min_samples} samples, the record has {samples}; \
         lower max_level or use a longer record"
    )]
    TooShortForKurtogram { samples: usize, max_level: usize, min_samples: usize },
    /// The FFT library rejected a call; buffers are sized from the plans, so this means a bug here, not bad input.
    #[error("FFT failed: {detail}")]
    Fft { detail: String },
}

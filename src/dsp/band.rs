//! Band selection: which part of a record's spectrum is demodulated, and which DFT bins that keeps.
//!
//! A band-pass keeps the bins whose frequency `k fs / n` lies in `[low_hz, high_hz]` (edges included), so the
//! frequency the spectrum reports decides membership; the automatic band is the fast kurtogram's most impulsive
//! band, kept between its nominal edges.

use std::ops::RangeInclusive;

use serde::{Deserialize, Serialize};

use super::error::DspError;
use super::kurtogram::{KurtogramParams, KurtogramPeak};
use crate::domain::SampleRate;

/// Which part of the record's spectrum is demodulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BandSelection {
    /// The whole band, 0 Hz to Nyquist (the thesis' choice on Paderborn).
    #[default]
    WholeBand,
    /// Keep only the bins whose frequency is in `[low_hz, high_hz]`, with `0 < low_hz < high_hz < Nyquist`.
    BandPass { low_hz: f64, high_hz: f64 },
    /// The band of highest spectral kurtosis found by the fast kurtogram, applied as a band-pass between its nominal
    /// edges `centre ± bandwidth / 2` (which may reach 0 Hz or Nyquist).
    Auto(KurtogramParams),
}

/// The band the record was demodulated in, when one was selected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemodulationBand {
    pub centre_hz: f64,
    pub bandwidth_hz: f64,
    /// Level and kurtosis of the band when the fast kurtogram chose it (`BandSelection::Auto`), `None` otherwise.
    #[serde(default)]
    pub kurtogram: Option<KurtogramPeak>,
}

/// A band selection applied to one record: the bins it keeps and the band to report.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SelectedBand {
    pub(super) bins: RangeInclusive<usize>,
    pub(super) band: DemodulationBand,
}

impl BandSelection {
    /// The bins of a record of `samples` at `sample_rate` this selection keeps (`None`: all of them). `Auto` runs
    /// the kurtogram on the record.
    pub(super) fn select(&self, samples: &[f64], sample_rate: SampleRate) -> Result<Option<SelectedBand>, DspError> {
        let n = samples.len();
        let bin_hz = sample_rate.hz() / n as f64;
        match *self {
            BandSelection::WholeBand => Ok(None),
            BandSelection::BandPass { low_hz, high_hz } => {
                check_band(low_hz, high_hz, sample_rate)?;
                let bins = band_bins(low_hz, high_hz, n, bin_hz)?;
                let band = DemodulationBand {
                    centre_hz: (low_hz + high_hz) / 2.0,
                    bandwidth_hz: high_hz - low_hz,
                    kurtogram: None,
                };
                Ok(Some(SelectedBand { bins, band }))
            }
            BandSelection::Auto(params) => {
                let best = params.check()?.run(samples, sample_rate)?.best;
                let bins = band_bins(best.low_hz(), best.high_hz(), n, bin_hz)?;
                let band = DemodulationBand {
                    centre_hz: best.centre_hz,
                    bandwidth_hz: best.bandwidth_hz,
                    kurtogram: Some(KurtogramPeak { level: best.level, kurtosis: best.kurtosis }),
                };
                Ok(Some(SelectedBand { bins, band }))
            }
        }
    }
}

/// A band-pass `low_hz..high_hz` lies strictly between 0 Hz and Nyquist, low edge first.
fn check_band(low_hz: f64, high_hz: f64, sample_rate: SampleRate) -> Result<(), DspError> {
    let nyquist_hz = sample_rate.nyquist_hz();
    let inside = |f: f64| f.is_finite() && f > 0.0 && f < nyquist_hz;
    if !inside(low_hz) || !inside(high_hz) {
        return Err(DspError::BandOutsideNyquist { low_hz, high_hz, nyquist_hz });
    }
    if low_hz >= high_hz {
        return Err(DspError::BandInverted { low_hz, high_hz });
    }
    Ok(())
}

/// Bins `k` in `0..=n/2` with `low_hz <= k * bin_hz <= high_hz`.
fn band_bins(low_hz: f64, high_hz: f64, n: usize, bin_hz: f64) -> Result<RangeInclusive<usize>, DspError> {
    let last = n / 2;
    // Start from the rounded quotient and step to the exact edge, so `k * bin_hz` (the frequency the spectrum reports)
    // decides membership rather than the rounding of a division.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the rounded quotients are clamped at 0 and to `last` or `last + 1`; a saturating cast of a larger \
                  or infinite quotient lands there too"
    )]
    let (lo, hi) = (
        ((low_hz / bin_hz).ceil().max(0.0) as usize).min(last + 1),
        ((high_hz / bin_hz).floor().max(0.0) as usize).min(last),
    );
    let mut lo = lo;
    while lo > 0 && (lo - 1) as f64 * bin_hz >= low_hz {
        lo -= 1;
    }
    while lo <= last && (lo as f64) * bin_hz < low_hz {
        lo += 1;
    }
    let mut hi = hi;
    while hi < last && (hi + 1) as f64 * bin_hz <= high_hz {
        hi += 1;
    }
    while hi > 0 && (hi as f64) * bin_hz > high_hz {
        hi -= 1;
    }
    if lo > hi || lo > last || (hi as f64) * bin_hz > high_hz {
        return Err(DspError::BandNarrowerThanBin { low_hz, high_hz, bin_hz });
    }
    Ok(lo..=hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_bins_follow_the_reported_frequencies() {
        // n = 100 at 1000 Hz: bins 10 Hz apart, up to bin 50 (500 Hz).
        assert_eq!(band_bins(100.0, 200.0, 100, 10.0).unwrap(), 10..=20);
        assert_eq!(band_bins(101.0, 199.0, 100, 10.0).unwrap(), 11..=19);
        assert_eq!(band_bins(0.5, 499.0, 100, 10.0).unwrap(), 1..=49);
        assert!(matches!(band_bins(101.0, 109.0, 100, 10.0), Err(DspError::BandNarrowerThanBin { .. })));
    }

    #[test]
    fn band_errors_are_typed() {
        let rate = SampleRate::new(1000.0).unwrap();
        assert!(matches!(check_band(0.0, 100.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert!(matches!(check_band(10.0, 500.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert!(matches!(check_band(f64::NAN, 100.0, rate), Err(DspError::BandOutsideNyquist { .. })));
        assert_eq!(check_band(200.0, 100.0, rate), Err(DspError::BandInverted { low_hz: 200.0, high_hz: 100.0 }));
        assert_eq!(check_band(100.0, 100.0, rate), Err(DspError::BandInverted { low_hz: 100.0, high_hz: 100.0 }));
    }
}

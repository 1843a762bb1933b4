//! Cutting a record into non-overlapping windows of `window_s` seconds, each one training sample.

use std::ops::Range;

use super::TrainingError;
use crate::domain::SampleRate;

/// Sample ranges of the whole windows of a record; a tail shorter than a window is dropped (a short window has a
/// coarser order resolution and would not be comparable to the others).
pub fn window_ranges(
    n_samples: usize,
    sample_rate: SampleRate,
    window_s: f64,
) -> Result<Vec<Range<usize>>, TrainingError> {
    if !(window_s.is_finite() && window_s > 0.0 && window_s <= 1e6) {
        return Err(TrainingError::WindowLength { window_s });
    }
    let window = (window_s * sample_rate.hz()).round();
    if window < 2.0 || window > n_samples as f64 {
        return Err(TrainingError::RecordShorterThanWindow { n_samples, sample_rate_hz: sample_rate.hz(), window_s });
    }
    #[allow(clippy::cast_possible_truncation, reason = "a whole number of samples in 2..=n_samples")]
    let window = window as usize;
    Ok((0..n_samples / window).map(|i| i * window..(i + 1) * window).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_tile_the_record_without_overlap() {
        let fs = SampleRate::new(12_000.0).unwrap();
        for (n, window_s, count) in [(121_000, 1.0, 10), (12_000, 1.0, 1), (48_000, 0.5, 8), (30_001, 0.25, 10)] {
            let w = window_ranges(n, fs, window_s).unwrap();
            assert_eq!(w.len(), count, "{n} samples, {window_s} s");
            assert_eq!(w[0].start, 0);
            assert!(w.windows(2).all(|p| p[0].end == p[1].start));
            assert!(w.iter().all(|r| r.len() == (window_s * 12_000.0) as usize && r.end <= n));
        }
        assert!(matches!(window_ranges(11_999, fs, 1.0), Err(TrainingError::RecordShorterThanWindow { .. })));
        assert!(matches!(window_ranges(12_000, fs, 0.0), Err(TrainingError::WindowLength { .. })));
        assert!(matches!(window_ranges(12_000, fs, f64::NAN), Err(TrainingError::WindowLength { .. })));
    }
}

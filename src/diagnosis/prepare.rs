//! Steps 0 and 1, the record as the model must see it. First ([`clean`]) the acquisition's glitches on the record
//! as acquired ([`crate::dsp::find_glitches`]): isolated spikes removed (`spikes_removed`), clipping reported
//! (`clipping`), dropouts found, and a record that is mostly glitch refused; every later step sees the cleaned
//! samples. Then ([`prepare`]) a record faster than the model's rate brought to that rate; the windows that overlap
//! a dropout left out ([`windows_clear_of_dropouts`], `dropout`); and the operating point checked against the
//! model's training ranges.
//!
//! Dropouts are left out rather than bridged: a run of zeros or of a stuck value inside a window puts a step into
//! its envelope and removes the impacts of that stretch, which could make a fault look healthy; a window without
//! dropouts is diagnosed as if the record held only such windows. A record every window of which overlaps a dropout
//! is refused, never diagnosed on its dropouts.

use std::borrow::Cow;
use std::ops::Range;

use super::error::DiagnosisError;
use super::warning::{Warning, WarningCode};
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{find_glitches, GlitchReport, GlitchValidParams};
use crate::model_file::ModelFile;

/// The record with its spikes removed, and what the glitch detector found.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CleanRecord {
    /// The record as acquired with every spike bridged.
    pub(super) samples: Vec<f64>,
    /// `spikes_removed`, `clipping`.
    pub(super) warnings: Vec<Warning>,
    /// The dropouts, in seconds from the record's start.
    pub(super) dropouts_s: Vec<Range<f64>>,
    /// The longest dropout's value (the first of the longest ones), for the warning.
    longest_value: f64,
}

/// Find the record's glitches, remove its spikes, refuse it when it is mostly glitch. See the module docs.
pub(super) fn clean(samples: &[f64], sample_rate: SampleRate) -> Result<CleanRecord, DiagnosisError> {
    let report = find_glitches(samples, sample_rate, &GlitchValidParams::default())
        .map_err(|source| DiagnosisError::Signal { source })?;
    if report.is_mostly_glitch() {
        return Err(DiagnosisError::MostlyGlitch {
            samples: samples.len(),
            spike_samples: report.spike_samples(),
            dropout_samples: report.dropout_samples(),
            clipped_samples: report.clipped_samples(),
            share: report.glitch_share(),
            max_share: report.max_glitch_share,
        });
    }
    let warnings = spike_warning(&report).into_iter().chain(clipping_warning(&report)).collect();
    let fs = sample_rate.hz();
    let dropouts_s = report.dropouts.iter().map(|d| d.start as f64 / fs..(d.start + d.len) as f64 / fs).collect();
    let longest_value = report.dropouts.iter().rev().max_by_key(|d| d.len).map_or(0.0, |d| d.value);
    Ok(CleanRecord { samples: report.cleaned, warnings, dropouts_s, longest_value })
}

/// A robust-sigma figure for a message: whole sigmas, or three digits and an exponent for a huge one.
fn sigmas_text(sigmas: f64) -> String {
    if sigmas < 1e6 {
        format!("{sigmas:.0}")
    } else {
        format!("{sigmas:.2e}")
    }
}

fn spike_warning(report: &GlitchReport) -> Option<Warning> {
    let count = report.spikes.len();
    (count > 0).then(|| {
        Warning::new(
            WarningCode::SpikesRemoved,
            format!(
                "{count} isolated spike{} ({} samples; the largest {} robust sigmas from the median, sigma = 1.4826 x \
                 MAD) removed and bridged by straight lines before the analysis: acquisition glitches (bit errors, \
                 electrical transients) that no fault impact looks like",
                if count == 1 { "" } else { "s" },
                report.spike_samples(),
                sigmas_text(report.largest_spike_sigmas())
            ),
        )
    })
}

/// A record whose extreme value repeats many times was clipped by the acquisition (an overloaded input range).
fn clipping_warning(report: &GlitchReport) -> Option<Warning> {
    let at_peak = report.clipped_samples();
    let values: Vec<String> = report.clipped.iter().map(|c| c.value.to_string()).collect();
    (at_peak > 0).then(|| {
        Warning::new(
            WarningCode::Clipping,
            format!(
                "{at_peak} samples sit at the record's extreme value {}: the signal looks clipped, which adds false \
                 impulses to the envelope",
                values.join(" and ")
            ),
        )
    })
}

/// The windows of `ranges` (samples at `rate`) that overlap no dropout, and the `dropout` warning when any does.
pub(super) fn windows_clear_of_dropouts(
    clean: &CleanRecord,
    ranges: Vec<Range<usize>>,
    rate: SampleRate,
    window_s: f64,
) -> Result<(Vec<Range<usize>>, Option<Warning>), DiagnosisError> {
    if clean.dropouts_s.is_empty() {
        return Ok((ranges, None));
    }
    let fs = rate.hz();
    let overlaps = |r: &Range<usize>| {
        let (a, b) = (r.start as f64 / fs, r.end as f64 / fs);
        clean.dropouts_s.iter().any(|d| d.start < b && d.end > a)
    };
    let windows = ranges.len();
    let kept: Vec<Range<usize>> = ranges.into_iter().filter(|r| !overlaps(r)).collect();
    let count = clean.dropouts_s.len();
    let total_s: f64 = clean.dropouts_s.iter().map(|d| d.end - d.start).sum();
    let first_s = clean.dropouts_s[0].start;
    if kept.is_empty() {
        return Err(DiagnosisError::DropoutInEveryWindow {
            dropouts: count,
            dropout_s: total_s,
            first_s,
            windows,
            window_s,
        });
    }
    let longest = clean.dropouts_s.iter().map(|d| d.end - d.start).fold(0.0, f64::max);
    let warning = Warning::new(
        WarningCode::Dropout,
        format!(
            "{count} dropout{} (runs of one repeated value: a lost connection or a stuck converter), {total_s:.4} s in \
             all, the first at {first_s:.4} s, the longest {longest:.4} s at {}; the {} of {windows} windows that \
             overlap them were not diagnosed",
            if count == 1 { "" } else { "s" },
            clean.longest_value,
            windows - kept.len()
        ),
    );
    Ok((kept, Some(warning)))
}

/// A record ready to be cut into windows, with what its preparation found.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PreparedRecord<'a> {
    /// The samples analysed: the record as given, or resampled to the model's rate.
    pub(super) samples: Cow<'a, [f64]>,
    pub(super) sample_rate: SampleRate,
    /// About the rate (the resampling); listed first in the answer.
    pub(super) rate_warnings: Vec<Warning>,
    /// About the acquisition (spikes, clipping; dropouts come with the windows); listed last in the answer.
    pub(super) acquisition_warnings: Vec<Warning>,
}

impl PreparedRecord<'_> {
    pub(super) fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate.hz()
    }

    /// Whether the samples analysed are the (cleaned) record as acquired, not resampled.
    pub(super) fn at_acquired_rate(&self) -> bool {
        matches!(self.samples, Cow::Borrowed(_))
    }
}

/// Check the acquisition and bring the record to the model's rate.
pub(super) fn prepare<'a>(
    model: &ModelFile,
    samples: &'a [f64],
    sample_rate: SampleRate,
    acquisition_warnings: Vec<Warning>,
) -> Result<PreparedRecord<'a>, DiagnosisError> {
    // Clipping shows as flat tops in the record as acquired; low-passing it for the model would round them off, so
    // the glitches were found before (`clean`) and their warnings are passed in.
    // A record sampled faster than the model's analysis rate is brought to that rate the way training and
    // `spall evaluate` bring theirs (band-limited, by any ratio), so the envelope covers the band the model learnt.
    let Some(rate) = analysis_rate(model, sample_rate) else {
        let samples = Cow::Borrowed(samples);
        return Ok(PreparedRecord { samples, sample_rate, rate_warnings: Vec::new(), acquisition_warnings });
    };
    let resampled = crate::dsp::resample(samples, sample_rate, rate).map_err(|source| DiagnosisError::Resampling {
        from_hz: sample_rate.hz(),
        to_hz: rate.hz(),
        source,
    })?;
    let decimated = Warning::new(
        WarningCode::Decimated,
        format!(
            "the record was low-passed and resampled from {} Hz to the model's {} Hz (factor {:.4})",
            sample_rate.hz(),
            rate.hz(),
            sample_rate.hz() / rate.hz()
        ),
    );
    Ok(PreparedRecord {
        samples: Cow::Owned(resampled),
        sample_rate: rate,
        rate_warnings: vec![decimated],
        acquisition_warnings,
    })
}

/// The single rate the model was trained at, when `rate` is above it.
fn analysis_rate(model: &ModelFile, rate: SampleRate) -> Option<SampleRate> {
    let range = model.metadata.training.sample_rate_hz_range;
    let [lo, hi] = range.hz();
    if (hi - lo).abs() > 1e-9 * hi {
        return None;
    }
    Some(range.low()).filter(|&trained| crate::dsp::is_faster(rate, trained))
}

/// Warnings when the record's speed or rate lies outside what the model was trained on (10 % margin on speed).
pub(super) fn training_range_warnings(model: &ModelFile, sample_rate: SampleRate, shaft: ShaftSpeed) -> Vec<Warning> {
    let t = &model.metadata.training;
    let mut warnings = Vec::new();
    let [lo, hi] = t.shaft_speed_rpm_range.rpm();
    let rpm = shaft.rpm();
    if rpm < lo * 0.9 || rpm > hi * 1.1 {
        warnings.push(Warning::new(
            WarningCode::SpeedOutsideTraining,
            format!(
                "shaft speed {rpm:.0} rpm is outside the {lo:.0}-{hi:.0} rpm the model was trained on; the features \
                 are in shaft orders, but speed-dependent dynamics (resonances, slip) may differ"
            ),
        ));
    }
    let [lo, hi] = t.sample_rate_hz_range.hz();
    let fs = sample_rate.hz();
    if fs < lo * 0.999 || fs > hi * 1.001 {
        warnings.push(Warning::new(
            WarningCode::SampleRateOutsideTraining,
            format!(
                "sample rate {fs} Hz differs from the {lo}-{hi} Hz the model was trained on; the envelope then \
                 contains a different band of the machine's resonances"
            ),
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rate() -> SampleRate {
        SampleRate::new(12_000.0).unwrap()
    }

    fn signal() -> Vec<f64> {
        (0..24_000).map(|i| (i as f64 * 0.37).sin() + 0.3 * (i as f64 * 1.91).sin()).collect()
    }

    #[test]
    fn a_clean_record_passes_unchanged_and_without_warnings() {
        let x = signal();
        let cleaned = clean(&x, rate()).unwrap();
        assert_eq!(cleaned.samples, x);
        assert!(cleaned.warnings.is_empty() && cleaned.dropouts_s.is_empty());
        let ranges = vec![0..12_000, 12_000..24_000];
        assert_eq!(windows_clear_of_dropouts(&cleaned, ranges.clone(), rate(), 1.0).unwrap(), (ranges, None));
    }

    #[test]
    fn spikes_and_clipping_are_warned_and_dropout_windows_left_out() {
        let mut x: Vec<f64> = signal().iter().map(|v| v.clamp(-1.1, 1.1)).collect();
        x[100] = 1e20;
        x[7000] = -50.0;
        let cleaned = clean(&x, rate()).unwrap();
        let codes: Vec<WarningCode> = cleaned.warnings.iter().map(|w| w.code).collect();
        assert_eq!(codes, [WarningCode::SpikesRemoved, WarningCode::Clipping]);
        assert!(
            cleaned.warnings[0].message.starts_with("2 isolated spikes (2 samples; the largest 1."),
            "{:?}",
            cleaned.warnings
        );
        assert!(cleaned.samples.iter().all(|v| v.abs() <= 1.1));

        let mut x = signal();
        x[13_000..13_600].fill(0.0);
        let cleaned = clean(&x, rate()).unwrap();
        let (kept, warning) =
            windows_clear_of_dropouts(&cleaned, vec![0..12_000, 12_000..24_000], rate(), 1.0).unwrap();
        assert_eq!(kept, vec![0..12_000, 12_000..24_000][..1]);
        let warning = warning.unwrap();
        assert_eq!(warning.code, WarningCode::Dropout);
        assert!(
            warning.message.starts_with("1 dropout (") && warning.message.contains("0.0500 s in all"),
            "{warning:?}"
        );
        assert!(warning.message.contains("the 1 of 2 windows"), "{warning:?}");
        let none_left =
            windows_clear_of_dropouts(&cleaned, std::iter::once(0..24_000).collect(), rate(), 2.0).unwrap_err();
        assert!(
            matches!(none_left, DiagnosisError::DropoutInEveryWindow { dropouts: 1, windows: 1, .. }),
            "{none_left}"
        );
    }

    #[test]
    fn a_record_mostly_glitch_is_refused_with_what_was_wrong() {
        for (x, dropout_samples) in
            [(vec![0.0; 12_000], 12_000), ([vec![0.0; 8000], signal()[1..4001].to_vec()].concat(), 8000)]
        {
            let err = clean(&x, rate()).unwrap_err();
            let DiagnosisError::MostlyGlitch { samples, dropout_samples: d, share, max_share, .. } = err else {
                panic!("{err}");
            };
            assert_eq!((samples, d, max_share), (12_000, dropout_samples, 0.5));
            assert!((share - dropout_samples as f64 / 12_000.0).abs() < 1e-12);
        }
    }
}

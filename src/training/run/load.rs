//! Loading a set: manifests -> rows -> records at the set's rate -> windows with their envelope spectra (module docs
//! of [`super`]).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::error::RunError;
use super::rows::{read_row, stated_bearing, Row};
use crate::bearing::BearingGeometry;
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};
use crate::dsp::{resample, BandSelection, EnvelopeWorkspace};
use crate::formats::manifest::Manifest;
use crate::formats::ReadLimits;
use crate::training::search::{LineSearchBounds, SearchBounds, WindowSpectrum};
use crate::training::windows::window_ranges;

/// How windows are cut from the manifests' recordings.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Length of one window in seconds.
    pub window_s: f64,
    /// Sample rate every record is resampled down to before windowing; `None` = the lowest rate among the records.
    pub target_sample_rate_hz: Option<f64>,
    /// Keep at most this many bins of each window's spectrum as a function of its order step (the truncation the
    /// module docs describe); `None` keeps every bin.
    pub keep_bins: Option<KeepBins>,
    pub limits: ReadLimits,
    /// The part of each window's spectrum demodulated (the model's `demodulation`).
    pub demodulation: BandSelection,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            target_sample_rate_hz: None,
            keep_bins: None,
            limits: ReadLimits::default(),
            demodulation: BandSelection::WholeBand,
        }
    }
}

/// How many bins of a window's spectrum to keep: as many as the largest encoder of the search reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeepBins {
    /// Band encoders with a span up to `span_orders_max`, up to `n_features_max` bands and an overlap down to
    /// `overlap_min`.
    Bands { span_orders_max: f64, n_features_max: usize, overlap_min: f64 },
    /// Line encoders of these bounds.
    Lines(LineSearchBounds),
}

impl KeepBins {
    pub fn for_bounds(bounds: &SearchBounds) -> Self {
        KeepBins::Bands {
            span_orders_max: bounds.span_orders[1],
            n_features_max: bounds.n_features[1],
            overlap_min: bounds.overlap[0],
        }
    }

    pub fn up_to_order(lines: LineSearchBounds) -> Self {
        KeepBins::Lines(lines)
    }

    /// Bins kept on a spectrum of this order step. Bands: width and stride only grow with the span and shrink with
    /// the overlap (both rounded half to even, as the encoder rounds), so the largest encoder reads the most.
    pub fn bins(&self, order_step: f64) -> usize {
        let bins = match *self {
            KeepBins::Bands { span_orders_max, n_features_max, overlap_min } => {
                let di = (span_orders_max / order_step).round_ties_even().max(1.0);
                let stride = (di * (1.0 - overlap_min)).round_ties_even().max(1.0);
                (n_features_max.saturating_sub(1) as f64) * stride + di
            }
            KeepBins::Lines(lines) => (lines.highest_order(order_step) / order_step).ceil() + 1.0,
        };
        if bins.is_finite() && bins < usize::MAX as f64 {
            #[allow(clippy::cast_possible_truncation, reason = "a whole, finite number of bins below usize::MAX")]
            let bins = bins as usize;
            bins
        } else {
            usize::MAX
        }
    }
}

/// What is known about one window besides its spectrum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowInfo {
    pub label: FaultLabel,
    pub group: String,
    /// `manifest:line`, the record the window was cut from.
    pub record: String,
    /// The file as the manifest names it.
    pub file: String,
    /// Start of the window in the original record, seconds.
    pub start_s: f64,
    #[serde(rename = "shaft_speed_rpm")]
    pub shaft_speed: ShaftSpeed,
    /// The rate the window was analysed at (after any decimation).
    #[serde(rename = "sample_rate_hz")]
    pub sample_rate: SampleRate,
}

/// Windows of one or more manifests.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedSet {
    pub spectra: Vec<WindowSpectrum>,
    pub info: Vec<WindowInfo>,
    /// SHA-256 over the manifests' content hashes, hex.
    pub manifest_hash: String,
    /// The bearing the manifests state (`geometry` or `bearing` column), if any.
    pub bearing: Option<BearingGeometry>,
}

impl LoadedSet {
    pub fn len(&self) -> usize {
        self.info.len()
    }

    pub fn is_empty(&self) -> bool {
        self.info.is_empty()
    }
}

/// Read every manifest's rows and cut them into windows with their envelope spectra. See the module docs.
pub fn load_windows(manifests: &[PathBuf], opts: &LoadOptions, cancel: &AtomicBool) -> Result<LoadedSet, RunError> {
    if manifests.is_empty() {
        return Err(RunError::NoManifests);
    }
    let parsed: Vec<Manifest> = manifests.iter().map(|p| Manifest::load(p)).collect::<Result<_, _>>()?;
    let manifest_hash = manifest_hash(&parsed)?;
    let target = target_rate(&parsed, opts)?;
    let mut spectra = Vec::new();
    let mut info = Vec::new();
    for (manifest, entry) in parsed.iter().flat_map(|m| m.entries.iter().map(move |e| (m, e))) {
        if cancel.load(Ordering::Relaxed) {
            return Err(RunError::Cancelled);
        }
        let mut row = read_row(manifest, entry, &opts.limits)?;
        bring_to_rate(&mut row, target)?;
        for (spectrum, window) in row_windows(&row, target, opts)? {
            spectra.push(spectrum);
            info.push(window);
        }
    }
    let bearing = stated_bearing(&parsed)?;
    Ok(LoadedSet { spectra, info, manifest_hash, bearing })
}

/// SHA-256 over the manifests' content hashes in the order given, hex; a manifest without rows is an error.
fn manifest_hash(parsed: &[Manifest]) -> Result<String, RunError> {
    let mut hasher = Sha256::new();
    for manifest in parsed {
        if manifest.entries.is_empty() {
            return Err(RunError::EmptyManifest { manifest: manifest.path.display().to_string() });
        }
        hasher.update(manifest.content_hash()?.as_bytes());
        hasher.update([0u8]);
    }
    Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The set's rate: the one asked for, else the lowest of the set. A row's stated rate is used where it has one
/// (a file that disagrees is refused when read), else the file is read for it, one record in memory at a time.
fn target_rate(parsed: &[Manifest], opts: &LoadOptions) -> Result<SampleRate, RunError> {
    let target_hz = match opts.target_sample_rate_hz {
        Some(hz) => hz,
        None => {
            let mut lowest = f64::INFINITY;
            for manifest in parsed {
                for entry in &manifest.entries {
                    let hz = match entry.sample_rate {
                        Some(rate) => rate.hz(),
                        None => read_row(manifest, entry, &opts.limits)?.rate.hz(),
                    };
                    lowest = lowest.min(hz);
                }
            }
            lowest
        }
    };
    SampleRate::new(target_hz).map_err(|source| RunError::TargetRate { target_hz, source })
}

/// Bring the row's samples to the set's rate. Faster records are brought down to it by any ratio (band-limited,
/// `dsp::resample`); a slower one cannot be brought up without inventing the band it never recorded.
/// (`row.rate` stays the rate the record was acquired at, which its `offset_s` was measured in.)
pub(super) fn bring_to_rate(row: &mut Row<'_>, target: SampleRate) -> Result<(), RunError> {
    let manifest = row.manifest.path.display().to_string();
    if crate::dsp::is_faster(target, row.rate) {
        return Err(RunError::Resample {
            manifest,
            line: row.entry.line,
            file: row.entry.file.clone(),
            sample_rate_hz: row.rate.hz(),
            target_hz: target.hz(),
        });
    }
    if crate::dsp::is_faster(row.rate, target) {
        row.samples = resample(&row.samples, row.rate, target).map_err(|source| RunError::Resampling {
            manifest,
            line: row.entry.line,
            file: row.entry.file.clone(),
            target_hz: target.hz(),
            source,
        })?;
    }
    Ok(())
}

/// The windows of one row (its samples at `target`), each with its spectrum, computed in parallel; an error names
/// the first window, in time, that failed.
fn row_windows(
    row: &Row<'_>,
    target: SampleRate,
    opts: &LoadOptions,
) -> Result<Vec<(WindowSpectrum, WindowInfo)>, RunError> {
    let samples = &row.samples;
    let manifest = row.manifest.path.display().to_string();
    let ranges = window_ranges(samples.len(), target, opts.window_s).map_err(|source| RunError::Windows {
        manifest: manifest.clone(),
        line: row.entry.line,
        file: row.entry.file.clone(),
        source,
    })?;
    ranges
        .par_iter()
        .map_init(EnvelopeWorkspace::new, |workspace, range| {
            let start_s = row.offset_s + range.start as f64 / target.hz();
            let spectrum = workspace
                .envelope_spectrum(&samples[range.clone()], target, row.speed, &opts.demodulation)
                .map_err(|source| RunError::Spectrum {
                    manifest: manifest.clone(),
                    line: row.entry.line,
                    file: row.entry.file.clone(),
                    start_s,
                    source,
                })?;
            let order_step = spectrum.order_step();
            let mut normalised = spectrum.normalised;
            if let Some(keep) = opts.keep_bins {
                normalised.truncate(keep.bins(order_step));
                normalised.shrink_to_fit();
            }
            let window = WindowInfo {
                label: row.entry.label,
                group: row.entry.group.clone(),
                record: format!("{}:{}", manifest, row.entry.line),
                file: row.entry.file.clone(),
                start_s,
                shaft_speed: row.speed,
                sample_rate: target,
            };
            Ok((WindowSpectrum { normalised, order_step }, window))
        })
        .collect::<Vec<Result<_, RunError>>>()
        .into_iter()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::BearingGeometry;

    #[test]
    fn kept_bins_cover_every_encoder_of_the_bounds() {
        let bounds =
            SearchBounds::for_bearing(&BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders());
        let keep = KeepBins::for_bounds(&bounds);
        for order_step in [1.0 / 29.95, 0.5 / 29.95, 0.02, 0.1] {
            let kept = keep.bins(order_step);
            for span in [bounds.span_orders[0], 0.5, bounds.span_orders[1]] {
                for n in [bounds.n_features[0], bounds.n_features[1]] {
                    for overlap in [bounds.overlap[0], 0.0, bounds.overlap[1]] {
                        let encoder = crate::features::BandParams::new(span, n, overlap).check().unwrap();
                        let Ok(layout) = encoder.placement(order_step) else { continue };
                        assert!(
                            layout.bins_needed() <= kept,
                            "step {order_step} span {span} n {n} overlap {overlap}: {} > {kept}",
                            layout.bins_needed()
                        );
                    }
                }
            }
            let largest =
                crate::features::BandParams::new(bounds.span_orders[1], bounds.n_features[1], bounds.overlap[0]);
            assert_eq!(
                largest.check().unwrap().placement(order_step).unwrap().bins_needed(),
                kept,
                "step {order_step}"
            );
        }
    }
}

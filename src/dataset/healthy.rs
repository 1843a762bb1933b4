//! The real healthy recordings of a spec: read once, cleaned of isolated spikes (a recording with a dropout is
//! refused), resampled to the spec's rate, cut into one slice per group so that no real sample is shared between
//! groups.

use std::path::{Path, PathBuf};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{DatasetError, DatasetValidSpec, HealthySource};
use crate::domain::SampleRate;
use crate::dsp::{find_glitches, GlitchValidParams};
use crate::formats::{read_recording, ReadOptions, Recording};

/// A healthy source read once, at the spec's rate, cut into one slice per group.
#[derive(Debug)]
pub(super) struct HealthyPool {
    /// The file as the spec names it (what the manifest records, so output does not depend on the working folder).
    pub named: PathBuf,
    pub rpm: f64,
    /// Where the samples start in the recording, s.
    offset_s: f64,
    /// The spec's rate, which the samples are at.
    rate: SampleRate,
    samples: Vec<f64>,
    /// Sample range of each group's slice.
    slices: Vec<std::ops::Range<usize>>,
}

impl HealthyPool {
    /// A segment of `len` samples from `group`'s slice at a random start, and where it starts in the recording, s.
    pub fn segment(&self, group: usize, len: usize, rng: &mut ChaCha8Rng) -> (f64, Vec<f64>) {
        let slice = self.slices[group].clone();
        let latest = slice.end - len;
        let start = if latest > slice.start { rng.random_range(slice.start..=latest) } else { slice.start };
        (self.offset_s + start as f64 / self.rate.hz(), self.samples[start..start + len].to_vec())
    }
}

/// Samples in one record of the spec.
#[allow(clippy::cast_possible_truncation, reason = "checked by DatasetSpec::check: at most 3600 s at 10 MHz")]
pub(super) fn record_len(spec: &DatasetValidSpec) -> usize {
    (spec.duration_s * spec.sample_rate().hz()).round() as usize
}

/// Read the healthy sources once, resample them to the spec's rate, and cut each into one slice per group.
pub(super) fn load_healthy(spec: &DatasetValidSpec, base_dir: &Path) -> Result<Vec<HealthyPool>, DatasetError> {
    spec.healthy.iter().enumerate().map(|(index, source)| load_one(spec, base_dir, index, source)).collect()
}

fn load_one(
    spec: &DatasetValidSpec,
    base_dir: &Path,
    index: usize,
    source: &HealthySource,
) -> Result<HealthyPool, DatasetError> {
    let rate = spec.sample_rate();
    let path = base_dir.join(&source.file);
    let recording = read_source(&path, index, source)?;
    let source_rate = match (source.sample_rate_hz, recording.sample_rate) {
        (Some(hz), _) => SampleRate::new(hz).map_err(|e| {
            DatasetError::field(&format!("healthy[{index}].sample_rate_hz"), "a valid rate", e.to_string())
        })?,
        (None, Some(rate)) => rate,
        (None, None) => return Err(DatasetError::HealthyRate { index, path }),
    };
    let range = source.range(index, recording.samples.len(), source_rate)?;
    let offset_s = range.start as f64 / source_rate.hz();
    let part = without_glitches(&recording.samples[range], source_rate, index, &path)?;
    let samples = if source_rate == rate {
        part
    } else {
        crate::dsp::resample(&part, source_rate, rate).map_err(|e| {
            DatasetError::field(
                &format!("healthy[{index}].file"),
                "a record that can be resampled to the spec's sample rate",
                format!("{}: {e}", path.display()),
            )
        })?
    };
    let groups = spec.groups.len();
    let slice_len = samples.len() / groups;
    if slice_len < record_len(spec) {
        return Err(DatasetError::HealthyTooShort {
            index,
            path,
            group: spec.groups[0].name.clone(),
            available_s: slice_len as f64 / rate.hz(),
            needed_s: spec.duration_s,
        });
    }
    let slices = (0..groups).map(|g| g * slice_len..(g + 1) * slice_len).collect();
    Ok(HealthyPool { named: source.file.clone(), rpm: source.rpm, offset_s, rate, samples, slices })
}

/// The part used at its own rate, its isolated spikes bridged as a diagnosis bridges them
/// ([`crate::dsp::find_glitches`]), so that neither the healthy class nor the mixed fault records carry an
/// acquisition's glitches; a part with a dropout is refused (see
/// [`crate::dsp::GlitchReport::into_cleaned_without_dropouts`]).
fn without_glitches(part: &[f64], rate: SampleRate, index: usize, path: &Path) -> Result<Vec<f64>, DatasetError> {
    let report = find_glitches(part, rate, &GlitchValidParams::default()).map_err(|e| {
        DatasetError::field(&format!("healthy[{index}].file"), "a finite recording", format!("{}: {e}", path.display()))
    })?;
    report.into_cleaned_without_dropouts().map_err(|found| DatasetError::HealthyDropout {
        index,
        path: path.to_path_buf(),
        dropouts: found.count,
        first_start_s: found.first_start_s(rate),
        first_len_s: found.first_len_s(rate),
    })
}

fn read_source(path: &Path, index: usize, source: &HealthySource) -> Result<Recording, DatasetError> {
    if !path.is_file() {
        return Err(DatasetError::field(
            &format!("healthy[{index}].file"),
            "an existing recording file",
            path.display().to_string(),
        ));
    }
    let opts = ReadOptions { channel: source.channel.clone(), ..ReadOptions::default() };
    read_recording(path, &opts).map_err(|e| DatasetError::Healthy {
        index,
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

/// The healthy source closest in speed to `rpm` (the same operating condition, as far as the sources allow).
pub(super) fn closest_pool(pools: &[HealthyPool], rpm: f64) -> Option<&HealthyPool> {
    pools.iter().min_by(|a, b| (a.rpm - rpm).abs().total_cmp(&(b.rpm - rpm).abs()))
}

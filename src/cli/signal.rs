//! Reading one recording for a command, with the flags that supply what the file does not say.

use std::path::Path;

use anyhow::Context;

use crate::domain::{SampleRate, ShaftSpeed};
use crate::formats::{read_recording, ReadOptions, Recording};

/// The input flags shared by `envelope`, `features` and `diagnose`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct InputArgs {
    /// Channel: a variable name or path (`.mat`), DE/FE/BA (CWRU), a Paderborn signal name, a column (CSV) or a
    /// channel index (WAV, .npy).
    #[arg(long)]
    pub channel: Option<String>,
    /// Shaft speed in rpm, when the file does not state it (it overrides the file when given).
    #[arg(long)]
    pub rpm: Option<f64>,
    /// Sample rate in Hz, when the file does not state it (it overrides the file when given).
    #[arg(long = "sample-rate-hz")]
    pub sample_rate_hz: Option<f64>,
}

/// A recording with a known sample rate and shaft speed.
#[derive(Debug, Clone)]
pub struct LoadedSignal {
    pub samples: Vec<f64>,
    pub sample_rate: SampleRate,
    pub shaft: ShaftSpeed,
    pub recording: Recording,
}

impl LoadedSignal {
    pub fn load(path: &Path, input: &InputArgs) -> anyhow::Result<Self> {
        let opts = ReadOptions { channel: input.channel.clone(), ..ReadOptions::default() };
        let mut recording = read_recording(path, &opts)?;
        let sample_rate = match (input.sample_rate_hz, recording.sample_rate) {
            (Some(hz), file) => {
                let rate = SampleRate::new(hz).context("--sample-rate-hz")?;
                if let Some(file) = file.filter(|f| (f.hz() - hz).abs() > 1e-9 * hz) {
                    eprintln!("note: {} says {file}; using --sample-rate-hz {hz}", path.display());
                }
                rate
            }
            (None, Some(rate)) => rate,
            (None, None) => {
                anyhow::bail!("{}: the file does not state its sample rate; give --sample-rate-hz", path.display())
            }
        };
        let shaft = match (input.rpm, recording.shaft_speed) {
            (Some(rpm), _) => ShaftSpeed::from_rpm(rpm).context("--rpm")?,
            (None, Some(speed)) => speed,
            (None, None) => {
                anyhow::bail!("{}: the file does not state the shaft speed; give --rpm", path.display())
            }
        };
        let samples = std::mem::take(&mut recording.samples);
        Ok(Self { samples, sample_rate, shaft, recording })
    }
}

/// Write a signal as `.npy` (f64), `.wav` (f32) or `.csv`, by the file's extension.
pub fn write_signal(path: &Path, samples: &[f64], sample_rate: SampleRate) -> anyhow::Result<()> {
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("npy") => crate::formats::npy::write_npy(path, samples, crate::formats::npy::NpyDtype::F64)?,
        Some("wav") => crate::formats::wav::write_wav_f32(path, samples, sample_rate)?,
        Some("csv") => crate::formats::csv_signal::write_csv(path, "acceleration_m_s2", samples)?,
        _ => anyhow::bail!("--out {}: use a .npy, .wav or .csv file name", path.display()),
    }
    Ok(())
}

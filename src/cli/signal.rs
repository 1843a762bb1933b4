//! Reading one recording for a command, with the flags that supply what the file does not say.

use std::path::Path;

use crate::domain::{SampleRate, ShaftSpeed};
use crate::formats::operating_point::{
    CallerOperatingPoint, OperatingField, OperatingPoint, OperatingPointError, StatedSpeed,
};
use crate::formats::{read_recording, ReadOptions, Recording};

/// The input flags shared by `envelope`, `features` and `diagnose`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct InputArgs {
    /// Channel: a variable name or path (`.mat`), DE/FE/BA (CWRU), a Paderborn signal name, a column (CSV) or a
    /// channel index (WAV, .npy).
    #[arg(long)]
    pub channel: Option<String>,
    /// Shaft speed in rpm, when the file does not state it (when it does, the two must agree within 1 %); `spall
    /// diagnose` without either estimates it from the record.
    #[arg(long)]
    pub rpm: Option<f64>,
    /// Sample rate in Hz, when the file does not state it (when it does, the two must agree).
    #[arg(long = "sample-rate-hz")]
    pub sample_rate_hz: Option<f64>,
}

impl InputArgs {
    pub(crate) fn caller(&self) -> CallerOperatingPoint {
        CallerOperatingPoint { sample_rate_hz: self.sample_rate_hz, shaft_speed: self.rpm.map(StatedSpeed::Rpm) }
    }
}

/// The flag a value of the operating point is given with.
fn flag(field: OperatingField) -> &'static str {
    match field {
        OperatingField::SampleRate => "--sample-rate-hz",
        OperatingField::ShaftSpeed(_) => "--rpm",
    }
}

/// An operating-point error of `path`, naming the flag to fix.
pub fn operating_point_error(path: &Path, err: OperatingPointError) -> anyhow::Error {
    anyhow::anyhow!("{}: {err} ({})", path.display(), flag(err.field()))
}

/// A recording with a known sample rate and shaft speed, decided by the rule of
/// [`crate::formats::operating_point`].
#[derive(Debug, Clone)]
pub struct LoadedSignal {
    pub samples: Vec<f64>,
    pub sample_rate: SampleRate,
    pub shaft: ShaftSpeed,
    pub operating_point: OperatingPoint,
    pub recording: Recording,
}

impl LoadedSignal {
    pub fn load(path: &Path, input: &InputArgs) -> anyhow::Result<Self> {
        let opts = ReadOptions { channel: input.channel.clone(), ..ReadOptions::default() };
        let mut recording = read_recording(path, &opts)?;
        let op =
            OperatingPoint::of_recording(&recording, &input.caller()).map_err(|e| operating_point_error(path, e))?;
        let samples = std::mem::take(&mut recording.samples);
        Ok(Self { samples, sample_rate: op.sample_rate, shaft: op.shaft, operating_point: op, recording })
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

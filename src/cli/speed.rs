//! `spall speed`: the shaft speed of a recording read from its spectrum ([`crate::dsp::estimate_shaft_speed`]), with its confidence
//! and, for a record of at least two windows, the speed of each window and their drift.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use crate::domain::SampleRate;
use crate::dsp::{
    estimate_speed_drift, SpeedDrift, SpeedEstimate, SpeedEstimatorParams, SpeedEstimatorValidParams, SpeedPrior,
};
use crate::formats::{read_recording, ReadOptions};

/// Half-width of the default speed range around the speed a file states.
pub const DEFAULT_RANGE_FRACTION: f64 = 0.15;

#[derive(Debug, clap::Args)]
pub struct SpeedArgs {
    /// Recording file (.mat, .wav, .csv, .npy).
    pub file: PathBuf,
    /// Channel: a variable name or path (`.mat`), DE/FE/BA (CWRU), a Paderborn signal name, a column (CSV) or a
    /// channel index (WAV, .npy).
    #[arg(long)]
    pub channel: Option<String>,
    /// Sample rate in Hz, when the file does not state it (it overrides the file when given).
    #[arg(long = "sample-rate-hz")]
    pub sample_rate_hz: Option<f64>,
    /// Speed range searched, `LO:HI` in rpm (default: +-15 % around the speed the file states).
    #[arg(long = "range-rpm")]
    pub range_rpm: Option<String>,
    /// Supply frequencies whose harmonics are masked, in Hz: `50`, `60`, `50,60` (the default) or `none`.
    #[arg(long = "mains-hz")]
    pub mains_hz: Option<String>,
    /// Window of the drift check, in seconds.
    #[arg(long = "window-s", default_value_t = 1.0)]
    pub window_s: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct SpeedReport {
    file: String,
    channel: String,
    sample_rate_hz: f64,
    duration_s: f64,
    #[serde(flatten)]
    estimate: SpeedEstimate,
    /// The speed the file states, when it states one.
    file_rpm: Option<f64>,
    /// Per window of `window_s`, when at least two fit.
    drift: Option<SpeedDrift>,
}

/// Run `spall speed`.
pub fn speed(args: &SpeedArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let file = args.file.display().to_string();
    let recording = read_recording(&args.file, &ReadOptions { channel: args.channel.clone(), ..Default::default() })?;
    let sample_rate = match (args.sample_rate_hz, recording.sample_rate) {
        (Some(hz), _) => SampleRate::new(hz).context("--sample-rate-hz")?,
        (None, Some(rate)) => rate,
        (None, None) => anyhow::bail!("{file}: the file does not state its sample rate; give --sample-rate-hz"),
    };
    let prior = match (&args.range_rpm, recording.shaft_speed) {
        (Some(text), _) => parse_range_rpm(text)?,
        (None, Some(stated)) => SpeedPrior::around(stated, DEFAULT_RANGE_FRACTION)?,
        (None, None) => {
            anyhow::bail!("{file}: the file states no shaft speed to search around; give --range-rpm LO:HI")
        }
    };
    let mut params = SpeedEstimatorParams::default();
    if let Some(text) = &args.mains_hz {
        params = params.mains_hz(parse_mains_hz(text)?);
    }
    let params: SpeedEstimatorValidParams = params.check()?;
    let samples = &recording.samples;
    let estimate = params.estimate(samples, sample_rate, prior).with_context(|| format!("speed of {file}"))?;
    let drift = estimate_speed_drift(samples, sample_rate, prior, &params, args.window_s)
        .with_context(|| format!("speed of {file} over {} s windows", args.window_s))?;
    let report = SpeedReport {
        file,
        channel: recording.channel.clone(),
        sample_rate_hz: sample_rate.hz(),
        duration_s: samples.len() as f64 / sample_rate.hz(),
        estimate,
        file_rpm: recording.shaft_speed.map(|s| s.rpm()),
        drift,
    };
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &report)?;
        writeln!(out)?;
    } else {
        write_text(&report, out)?;
    }
    Ok(())
}

/// `LO:HI` in rpm.
pub fn parse_range_rpm(text: &str) -> anyhow::Result<SpeedPrior> {
    let (low, high) =
        text.split_once(':').with_context(|| format!("--range-rpm '{text}': expected LO:HI in rpm, e.g. 1500:2000"))?;
    let number =
        |s: &str| s.trim().parse::<f64>().with_context(|| format!("--range-rpm '{text}': '{s}' is not a number"));
    SpeedPrior::from_rpm(number(low)?, number(high)?).with_context(|| format!("--range-rpm '{text}'"))
}

/// `none`, or frequencies in Hz separated by commas.
pub fn parse_mains_hz(text: &str) -> anyhow::Result<Vec<f64>> {
    if text.trim().eq_ignore_ascii_case("none") {
        return Ok(Vec::new());
    }
    text.split(',')
        .map(|s| {
            s.trim().parse::<f64>().with_context(|| format!("--mains-hz '{text}': '{s}' is not a number (or use none)"))
        })
        .collect()
}

fn write_text(r: &SpeedReport, out: &mut dyn Write) -> anyhow::Result<()> {
    let e = &r.estimate;
    let [low, high]: [f64; 2] = e.prior.into();
    writeln!(out, "{} ({}, {} Hz, {:.3} s)", r.file, r.channel, r.sample_rate_hz, r.duration_s)?;
    let verdict = if e.confident { "confident" } else { "not confident" };
    let uncertainty = e.uncertainty_rpm.map_or(String::new(), |u| format!(", +-{u:.2} rpm"));
    writeln!(
        out,
        "speed {:.2} rpm{uncertainty}: confidence {:.3} ({verdict}), harmonic fraction {:.3} from {} harmonics; \
         searched {low:.1} to {high:.1} rpm",
        e.speed.rpm(),
        e.confidence,
        e.harmonic_fraction,
        e.harmonics_used
    )?;
    if let Some(runner_up) = e.runner_up_rpm {
        writeln!(out, "best other speed {runner_up:.2} rpm")?;
    }
    if let Some(stated) = r.file_rpm {
        let off = (e.speed.rpm() - stated) / stated * 100.0;
        writeln!(out, "the file states {stated} rpm: the estimate is {off:+.3} % from it")?;
    }
    if let Some(d) = &r.drift {
        let confident = d.windows.iter().filter(|w| w.confident).count();
        let median = d.median_rpm.map_or("-".to_string(), |m| format!("{m:.2} rpm"));
        let drift = d.drift_fraction.map_or("-".to_string(), |f| format!("{:.3} %", f * 100.0));
        writeln!(
            out,
            "over {} s windows: {} windows, {confident} confident, median {median}, drift {drift}",
            d.window_s,
            d.windows.len()
        )?;
    }
    Ok(())
}

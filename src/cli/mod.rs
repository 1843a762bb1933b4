//! The `spall` command line: argument types and one function per subcommand, all synchronous.
//!
//! `main.rs` parses [`Cli`], starts the service for `serve`, and calls [`run`] for everything else; every failure
//! comes back as an `anyhow::Error` whose chain says which file, field or value was wrong, printed to stderr with a
//! non-zero exit.

mod commission;
mod evaluate_speed;
mod signal;
mod speed;
mod train;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use clap::{Parser, Subcommand};
use serde::Serialize;

use crate::bearing::{BearingGeometry, BearingTable, CharacteristicOrders};
use crate::dataset::{DatasetSpec, GenerateOptions, HealthySource, Shard};
use crate::diagnosis::{diagnose_with_speed, DiagnoseOptions, EvidenceScope, RecordDiagnosis, SpeedInput, SpeedSource};
use crate::domain::{FaultLabel, ShaftSpeed};
use crate::dsp::{envelope_spectrum, BandSelection, SpeedPrior};
use crate::features::{BandParams, CharacteristicLine};
use crate::formats::operating_point::{resolve_rate_and_speed, StatedBy};
use crate::formats::{read_recording, ReadOptions};
use crate::http::ServiceConfig;
use crate::model_file::ModelFile;
use crate::severity::SeverityInputs;

pub use signal::{InputArgs, LoadedSignal};

#[derive(Debug, Parser)]
#[command(name = "spall", version, about = "Rolling-element bearing diagnosis from vibration")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Start the HTTP service with the models in the models folder.
    Serve(ServiceConfig),
    /// Diagnose recording files with a model, one result per file.
    Diagnose(DiagnoseArgs),
    /// Write the envelope spectrum of a recording as CSV (frequency_hz,order,amplitude,normalised_amplitude).
    Envelope(EnvelopeArgs),
    /// Print the encoded order-band features of a recording as JSON.
    Features(FeaturesArgs),
    /// Print a bearing's characteristic frequencies in Hz and in shaft orders.
    Bearing(BearingArgs),
    /// Estimate the shaft speed of a recording from its spectrum (harmonic comb), with its confidence and drift.
    Speed(speed::SpeedArgs),
    /// Simulate one record of housing acceleration with the physics model.
    Simulate(SimulateArgs),
    /// Generate a simulated training set from a preset or a spec file (or merge shards).
    Dataset(DatasetArgs),
    /// Train a model on manifests: Bayesian search under leave-one-group-out CV, then the final fit.
    Train(train::TrainArgs),
    /// Score a model on manifests: accuracy, balanced accuracy, confusion matrix, per group, rpm and file.
    Evaluate(train::EvaluateArgs),
    /// Commission a machine: its description and healthy recordings in, a validated model and report out.
    Commission(commission::CommissionArgs),
    /// Model files.
    #[command(subcommand)]
    Model(train::ModelCommand),
}

#[derive(Debug, clap::Args)]
pub struct BearingArgs {
    /// A preset (6203, 6203-cwru-fe, 6205-cwru-de) or `Z,ball_mm,pitch_mm[,contact_deg]`.
    pub geometry: String,
    /// Shaft speed in revolutions per minute.
    #[arg(long)]
    pub rpm: f64,
}

#[derive(Debug, clap::Args)]
pub struct EnvelopeArgs {
    pub file: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Demodulation band: `auto` (fast kurtogram) or `LOW:HIGH` in Hz; the whole band when absent.
    #[arg(long)]
    pub band: Option<String>,
    /// Write the CSV here instead of stdout (with --plot, the CSV is written only when --out is given).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw the spectrum in shaft orders as an SVG picture here, with the bearing's lines when --geometry is given.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Bearing whose lines the picture marks: a preset (6203, 6203-cwru-fe, 6205-cwru-de) or
    /// `Z,ball_mm,pitch_mm[,contact_deg]`.
    #[arg(long)]
    pub geometry: Option<String>,
    /// Highest order the picture draws (default: as far as the line evidence reads, else 20).
    #[arg(long = "max-order")]
    pub max_order: Option<f64>,
}

#[derive(Debug, clap::Args)]
pub struct FeaturesArgs {
    pub file: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Width of one band in shaft orders.
    #[arg(long)]
    pub span: f64,
    /// Number of bands.
    #[arg(long = "n-features")]
    pub n_features: usize,
    /// Overlap of neighbouring bands as a fraction of the span (below 0.5; negative leaves gaps).
    #[arg(long, allow_hyphen_values = true)]
    pub overlap: f64,
    /// Demodulation band: `auto` or `LOW:HIGH` in Hz.
    #[arg(long)]
    pub band: Option<String>,
}

#[derive(Debug, clap::Args)]
pub struct DiagnoseArgs {
    /// Recording files (.mat, .wav, .csv, .npy).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Model file.
    #[arg(long, default_value = "models/default.spall")]
    pub model: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Window length in seconds (default: the model's training window).
    #[arg(long = "window-s")]
    pub window_s: Option<f64>,
    /// Print JSON (one array of results) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Draw each file's evidence spectrum with its lines marked: with one file, the SVG written here; with several,
    /// a folder (created if missing) that gets one `<file stem>.svg` per file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// With --plot, draw this window's spectrum instead of the mean over the record's windows.
    #[arg(long = "plot-window", requires = "plot")]
    pub plot_window: Option<usize>,
    /// The recordings' acceleration unit, g or m_s2: with it, the severity (velocity r.m.s. 10-1000 Hz, peak and
    /// r.m.s. acceleration); without it, none, and a warning.
    #[arg(long)]
    pub units: Option<crate::severity::AccelerationUnit>,
    /// ISO 20816-3 machine group, 1-4 (1: group 1 rigid, 2: group 1 flexible, 3: group 2 rigid, 4: group 2
    /// flexible): with --units, the evaluation zone A-D and its limits.
    #[arg(long = "iso-group")]
    pub iso_group: Option<crate::severity::IsoGroup>,
    /// Without --rpm, for a file that states no speed: the range the speed is estimated in, `LO:HI` in rpm
    /// (default: the model's training range widened by 10 %).
    #[arg(long = "range-rpm")]
    pub range_rpm: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FaultArg {
    Healthy,
    Outer,
    Inner,
    Ball,
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    #[arg(long, value_enum)]
    pub fault: FaultArg,
    /// Paderborn operating condition (0-3, thesis Table 2), with its Table 3 contact law and the 6203 bearing.
    #[arg(long, conflicts_with_all = ["rpm", "load_n"])]
    pub condition: Option<usize>,
    /// Shaft speed, rpm (with --load-n instead of --condition).
    #[arg(long)]
    pub rpm: Option<f64>,
    /// Static radial load, N.
    #[arg(long = "load-n")]
    pub load_n: Option<f64>,
    /// Bearing preset or `Z,ball_mm,pitch_mm[,contact_deg]` (default 6203; other bearings use dry Hertz contact).
    #[arg(long)]
    pub geometry: Option<String>,
    /// Spall span in degrees.
    #[arg(long = "span-deg", default_value_t = 1.8)]
    pub span_deg: f64,
    /// Spall depth as a fraction of the geometric maximum.
    #[arg(long = "depth-ratio", conflicts_with = "depth_m")]
    pub depth_ratio: Option<f64>,
    /// Spall depth in metres (capped at the geometric maximum).
    #[arg(long = "depth-m")]
    pub depth_m: Option<f64>,
    #[arg(long = "duration-s", default_value_t = 1.0)]
    pub duration_s: f64,
    #[arg(long = "sample-rate-hz", default_value_t = 64_000.0)]
    pub sample_rate_hz: f64,
    /// Seed of the cage slip (enabled with --cage-slip).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Enable 1-2 % random cage slip.
    #[arg(long = "cage-slip")]
    pub cage_slip: bool,
    /// Radial clearance in metres (negative: preload).
    #[arg(long = "radial-clearance-m", default_value_t = 0.0, allow_hyphen_values = true)]
    pub radial_clearance_m: f64,
    /// Send the whole static load through the bearing instead of sharing it with the housing's support (thesis
    /// eq. 67): with clearance, the shared reading leaves the bearing unloaded above `load / K_h`.
    #[arg(long = "load-through-bearing")]
    pub load_through_bearing: bool,
    /// Output: `.npy` (f64), `.wav` (f32) or `.csv`.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct DatasetArgs {
    #[command(subcommand)]
    pub action: Option<DatasetAction>,
    /// A built-in spec: thesis-table6 or cwru-de.
    #[arg(long, conflicts_with = "spec")]
    pub preset: Option<String>,
    /// A spec file (TOML); relative paths in it are taken from its folder.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Make only part K of N of the records (for batch engines); join the parts with `spall dataset merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// The real healthy recording to mix in and cut the healthy class from, `FILE[:CHANNEL]` (the cwru-de preset
    /// needs one). It replaces the spec's healthy sources; its rate and speed come from --healthy-sample-rate-hz /
    /// --healthy-rpm, else from the file, else from the spec's first healthy source, whose part of the record (the
    /// first half, say) is kept.
    #[arg(long)]
    pub healthy: Option<String>,
    #[arg(long = "healthy-rpm")]
    pub healthy_rpm: Option<f64>,
    #[arg(long = "healthy-sample-rate-hz")]
    pub healthy_sample_rate_hz: Option<f64>,
    /// Override the spec's seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Debug, Subcommand)]
pub enum DatasetAction {
    /// Join the shard outputs of one spec into one manifest.
    Merge {
        /// Folders holding `manifest-shard-K-of-N.csv` files.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Run one parsed command (everything but `serve`), writing its result to `out`.
pub fn run(cli: Cli, out: &mut dyn Write) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(_) => anyhow::bail!("`serve` is started by the binary's main, not by cli::run"),
        Command::Bearing(args) => bearing(&args, out),
        Command::Speed(args) => speed::speed(&args, out),
        Command::Envelope(args) => envelope(&args, out),
        Command::Features(args) => features(&args, out),
        Command::Diagnose(args) => diagnose_files(&args, out),
        Command::Simulate(args) => simulate(&args, out),
        Command::Dataset(args) => dataset(&args, out),
        Command::Train(args) => train::train(&args, out),
        Command::Evaluate(args) => train::evaluate(&args, out),
        Command::Model(command) => train::model(&command, out),
        Command::Commission(args) => commission::commission(&args, out),
    }
}

/// A preset name, or the numbers `Z,ball_mm,pitch_mm[,contact_deg]` (the text form of [`crate::bearing::BearingSpec`]).
pub fn parse_geometry(text: &str) -> anyhow::Result<BearingGeometry> {
    Ok(BearingGeometry::parse(text)?)
}

/// `auto`, `LOW:HIGH` (Hz) or nothing (whole band).
pub fn parse_band(text: Option<&str>) -> anyhow::Result<BandSelection> {
    let Some(text) = text.map(str::trim) else { return Ok(BandSelection::WholeBand) };
    if text.eq_ignore_ascii_case("auto") {
        return Ok(BandSelection::Auto(Default::default()));
    }
    if text.eq_ignore_ascii_case("whole") {
        return Ok(BandSelection::WholeBand);
    }
    let (low, high) = text
        .split_once(':')
        .with_context(|| format!("--band '{text}': expected auto or LOW:HIGH in Hz, e.g. 2000:4500"))?;
    let parse = |s: &str| s.trim().parse::<f64>().with_context(|| format!("--band '{text}': '{s}' is not a number"));
    Ok(BandSelection::BandPass { low_hz: parse(low)?, high_hz: parse(high)? })
}

#[derive(Debug, Serialize)]
struct BearingReport {
    /// In mm and degrees, the units the bearing was written in.
    geometry: BearingTable,
    preset: Option<&'static str>,
    shaft_speed_rpm: f64,
    shaft_hz: f64,
    orders: CharacteristicOrders,
    frequencies_hz: CharacteristicOrders,
}

fn bearing(args: &BearingArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let geometry = parse_geometry(&args.geometry)?;
    let speed = ShaftSpeed::from_rpm(args.rpm).context("--rpm")?;
    let report = BearingReport {
        geometry: BearingTable::from(geometry),
        preset: geometry.preset_name(),
        shaft_speed_rpm: speed.rpm(),
        shaft_hz: speed.hz(),
        orders: geometry.characteristic_orders(),
        frequencies_hz: geometry.characteristic_frequencies_hz(speed),
    };
    serde_json::to_writer_pretty(&mut *out, &report)?;
    writeln!(out)?;
    Ok(())
}

fn envelope(args: &EnvelopeArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let signal = LoadedSignal::load(&args.file, &args.input)?;
    let band = parse_band(args.band.as_deref())?;
    let spectrum = envelope_spectrum(&signal.samples, signal.sample_rate, signal.shaft, &band)
        .with_context(|| format!("envelope spectrum of {}", args.file.display()))?;
    if let Some(b) = spectrum.band {
        eprintln!("demodulation band: centre {:.1} Hz, bandwidth {:.1} Hz", b.centre_hz, b.bandwidth_hz);
    }
    if let Some(path) = &args.plot {
        let svg = envelope_picture(args, &signal, &spectrum).context("--plot")?;
        std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
        if args.out.is_none() {
            return Ok(());
        }
    }
    let mut text = String::with_capacity(spectrum.amplitude.len() * 64);
    text.push_str("frequency_hz,order,amplitude,normalised_amplitude\n");
    for (i, (a, n)) in spectrum.amplitude.iter().zip(&spectrum.normalised).enumerate() {
        use std::fmt::Write as _;
        let _ = writeln!(text, "{},{},{a},{n}", spectrum.frequency_hz(i), spectrum.order(i));
    }
    match &args.out {
        Some(path) => std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?,
        None => out.write_all(text.as_bytes())?,
    }
    Ok(())
}

/// The envelope spectrum as a picture: the bearing's lines (with --geometry) marked with the peak-to-background the
/// diagnosis' line evidence reads (harmonics 1-3, as many as the record reaches).
fn envelope_picture(
    args: &EnvelopeArgs,
    signal: &LoadedSignal,
    spectrum: &crate::dsp::EnvelopeSpectrum,
) -> anyhow::Result<String> {
    use crate::diagnosis::{EVIDENCE_BACKGROUND_ORDERS, EVIDENCE_TOLERANCE};
    use crate::plot::{Caption, EnvelopePicture, MarkedLines};
    let geometry = args.geometry.as_deref().map(parse_geometry).transpose().context("--geometry")?;
    let orders = geometry.map(|g| g.characteristic_orders());
    let encoder = orders.and_then(|o| {
        crate::features::LineValidParams::reaching(o, spectrum, EVIDENCE_TOLERANCE, EVIDENCE_BACKGROUND_ORDERS, 3)
    });
    let lines = match (&encoder, orders) {
        (Some(encoder), _) => MarkedLines::Encoder(encoder),
        (None, Some(orders)) => MarkedLines::Orders(orders),
        (None, None) => MarkedLines::None,
    };
    let title = args.file.file_name().map_or_else(|| args.file.display().to_string(), |n| n.to_string_lossy().into());
    let mut notes = vec![format!(
        "{} samples at {} Hz ({:.2} s), {:.1} rpm; the whole record, no model (spall diagnose gives the verdict)",
        signal.samples.len(),
        signal.sample_rate.hz(),
        signal.samples.len() as f64 / signal.sample_rate.hz(),
        signal.shaft.rpm()
    )];
    if let Some(encoder) = &encoder {
        notes.push(format!(
            "bearing {}: each label's ratio is the peak within {} % of its order over the median of {} order either side",
            args.geometry.as_deref().unwrap_or_default(),
            100.0 * encoder.params().tolerance,
            encoder.params().background_orders
        ));
    }
    let picture = EnvelopePicture {
        title: &title,
        spectrum,
        sample_rate_hz: signal.sample_rate.hz(),
        lines,
        max_order: args.max_order,
        caption: Caption { verdict: None, scores: Vec::new(), notes },
    };
    Ok(picture.render()?)
}

#[derive(Debug, Serialize)]
struct FeaturesReport {
    centre_orders: Vec<f64>,
    features: Vec<f64>,
}

fn features(args: &FeaturesArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let encoder = BandParams::new(args.span, args.n_features, args.overlap).check()?;
    let signal = LoadedSignal::load(&args.file, &args.input)?;
    let band = parse_band(args.band.as_deref())?;
    let spectrum = envelope_spectrum(&signal.samples, signal.sample_rate, signal.shaft, &band)
        .with_context(|| format!("envelope spectrum of {}", args.file.display()))?;
    let encoded = encoder.encode(&spectrum).with_context(|| format!("encoding {}", args.file.display()))?;
    serde_json::to_writer_pretty(
        &mut *out,
        &FeaturesReport { centre_orders: encoded.centre_orders, features: encoded.features },
    )?;
    writeln!(out)?;
    Ok(())
}

#[derive(Debug, Serialize)]
struct FileDiagnosis {
    file: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    diagnosis: Option<crate::diagnosis::RecordDiagnosis>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

fn diagnose_files(args: &DiagnoseArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    use rayon::prelude::*;
    let model =
        crate::model_file::load(&args.model).with_context(|| format!("loading model {}", args.model.display()))?;
    let plots = PlotTargets::new(args)?;
    let options = DiagnoseOptions {
        window_s: args.window_s,
        evidence: plots.as_ref().map(|_| args.plot_window.map_or(EvidenceScope::Mean, EvidenceScope::Window)),
        severity: SeverityInputs::new(args.units, args.iso_group),
    };
    let range = args.range_rpm.as_deref().map(speed::parse_range_rpm).transpose()?;
    let results: Vec<FileDiagnosis> = args
        .files
        .par_iter()
        .map(|path| {
            let outcome = diagnose_file(&model, path, args, range, options).and_then(|diagnosis| match &plots {
                Some(targets) => targets.write(path, diagnosis),
                None => Ok(diagnosis),
            });
            match outcome {
                Ok(d) => FileDiagnosis { file: path.display().to_string(), diagnosis: Some(d), error: None },
                Err(e) => {
                    let error = Some(crate::error_text::one_line(e.as_ref()));
                    FileDiagnosis { file: path.display().to_string(), diagnosis: None, error }
                }
            }
        })
        .collect();
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &results)?;
        writeln!(out)?;
    } else {
        write_diagnosis_table(model.pipeline.classes(), &results, out)?;
    }
    let failed = results.iter().filter(|r| r.error.is_some()).count();
    if failed > 0 {
        anyhow::bail!("{failed} of {} files could not be diagnosed (see above)", results.len());
    }
    Ok(())
}

/// One file diagnosed at the speed its file or `--rpm` states, else at the speed estimated from it.
fn diagnose_file(
    model: &ModelFile,
    path: &Path,
    args: &DiagnoseArgs,
    range: Option<SpeedPrior>,
    options: DiagnoseOptions,
) -> anyhow::Result<RecordDiagnosis> {
    let opts = ReadOptions { channel: args.input.channel.clone(), ..ReadOptions::default() };
    let recording = read_recording(path, &opts)?;
    let window_s = args.window_s.unwrap_or(model.metadata.training.window_s);
    let (sample_rate, stated) =
        resolve_rate_and_speed(recording.sample_rate, recording.shaft_speed, &args.input.caller(), window_s)
            .map_err(|e| signal::operating_point_error(path, e))?;
    let stated = stated.map(|(op, by)| {
        let source = match by {
            StatedBy::File => SpeedSource::File,
            StatedBy::Caller => SpeedSource::Given,
        };
        (op.shaft, source)
    });
    let speed = SpeedInput { stated, range };
    diagnose_with_speed(model, &recording.samples, sample_rate, speed, options)
        .with_context(|| format!("{}", path.display()))
}

/// Where `spall diagnose --plot` writes each file's picture.
#[derive(Debug)]
enum PlotTargets {
    /// One file: its picture goes here.
    File(PathBuf),
    /// Several files: one `<stem>.svg` each in this folder.
    Folder(PathBuf),
}

impl PlotTargets {
    fn new(args: &DiagnoseArgs) -> anyhow::Result<Option<Self>> {
        let Some(path) = &args.plot else { return Ok(None) };
        if args.files.len() == 1 {
            return Ok(Some(Self::File(path.clone())));
        }
        let mut stems = std::collections::BTreeSet::new();
        for file in &args.files {
            let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            if !stems.insert(stem.clone()) {
                anyhow::bail!(
                    "--plot {}: two files are named {stem}; their pictures would overwrite each other (diagnose \
                     them separately)",
                    path.display()
                );
            }
        }
        std::fs::create_dir_all(path).with_context(|| format!("--plot: creating folder {}", path.display()))?;
        Ok(Some(Self::Folder(path.clone())))
    }

    /// Draw `diagnosis` of `file` and write it; the answer goes on without its evidence spectrum (the picture
    /// shows it), as the table and JSON did before.
    fn write(&self, file: &Path, mut diagnosis: RecordDiagnosis) -> anyhow::Result<RecordDiagnosis> {
        let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let target = match self {
            Self::File(path) => path.clone(),
            Self::Folder(folder) => {
                folder.join(format!("{}.svg", file.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()))
            }
        };
        let svg = crate::plot::diagnosis_svg(&name, &diagnosis).with_context(|| format!("--plot of {name}"))?;
        std::fs::write(&target, svg).with_context(|| format!("writing {}", target.display()))?;
        diagnosis.evidence = None;
        Ok(diagnosis)
    }
}

/// The `spall diagnose` table: per file its label, scores, windows, fault lines, severity and warnings.
fn write_diagnosis_table(classes: &[FaultLabel], results: &[FileDiagnosis], out: &mut dyn Write) -> anyhow::Result<()> {
    {
        write!(out, "{:<48} {:<11} {:<11}", "file", "label", "verdict")?;
        for c in classes {
            write!(out, " {:>10}", c.as_str())?;
        }
        // The shape deviation from the healthy baseline over its threshold, then the level deviation (z).
        write!(out, " {:>11} {:>6}", "deviation", "level")?;
        writeln!(
            out,
            " agreement  windows  fault lines (x background, 1st harmonic)  severity  speed (source)          warnings"
        )?;
        for r in results {
            match (&r.diagnosis, &r.error) {
                (Some(d), _) => {
                    write!(out, "{:<48} {:<11} {:<11}", r.file, d.label.as_str(), d.verdict.as_str())?;
                    for c in classes {
                        write!(out, " {:>10.3}", d.scores.get(c).copied().unwrap_or(0.0))?;
                    }
                    match &d.baseline {
                        Some(b) => write!(
                            out,
                            " {:>11} {:>6.1}",
                            format!("{:.2}/{:.2}", b.deviation, b.threshold),
                            b.level_deviation
                        )?,
                        None => write!(out, " {:>11} {:>6}", "-", "-")?,
                    }
                    write!(out, " {:>9.2}", d.agreement)?;
                    let warnings: Vec<&str> = d.warnings.iter().map(|w| w.code.as_str()).collect();
                    let lines: Vec<String> = d
                        .lines
                        .iter()
                        .filter(|l| {
                            matches!(
                                l.line,
                                CharacteristicLine::Bpfo | CharacteristicLine::Bpfi | CharacteristicLine::TwoBsf
                            )
                        })
                        .filter_map(|l| Some(format!("{} {:.1}", l.line, l.peak_to_background.first()?)))
                        .collect();
                    let severity = match &d.severity {
                        Some(s) => {
                            let zone = s.zone.map(|z| format!(" zone {z:?}")).unwrap_or_default();
                            format!("{:.2} mm/s{zone}", s.velocity_rms_mm_s)
                        }
                        None => "-".to_string(),
                    };
                    let speed = format!("{:.1} rpm {}", d.speed.rpm, d.speed.source.as_str());
                    write!(out, "  {:>7}  {:<42}  {severity:<8}  {speed:<22}", d.windows.len(), lines.join(" "))?;
                    writeln!(out, "  {}", warnings.join(","))?;
                }
                (None, Some(e)) => writeln!(out, "{:<48} error: {e}", r.file)?,
                (None, None) => {}
            }
        }
    }
    Ok(())
}

fn simulate(args: &SimulateArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let simulation = simulation_params(args)?.check()?;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(args.seed);
    let record = simulation.run(&mut rng)?;
    let simulated_s = started.elapsed().as_secs_f64();
    signal::write_signal(&args.out, &record.acceleration_m_s2, record.sample_rate)?;
    #[derive(Serialize)]
    struct Report<'a> {
        out: String,
        wall_time_s: f64,
        real_time_factor: f64,
        effective: &'a crate::simulation::EffectiveParams,
    }
    let report = Report {
        out: args.out.display().to_string(),
        wall_time_s: simulated_s,
        real_time_factor: record.effective.duration_s / simulated_s,
        effective: &record.effective,
    };
    serde_json::to_writer_pretty(&mut *out, &report)?;
    writeln!(out)?;
    Ok(())
}

/// The simulation `spall simulate` describes: a Paderborn condition or a speed and load, then the spall and the
/// rest of the flags.
fn simulation_params(args: &SimulateArgs) -> anyhow::Result<crate::simulation::SimulationParams> {
    use crate::simulation::{
        CageSlip, ContactLaw, DepthSpec, PaderbornCondition, SimulationParams, Spall, StaticLoadPath,
    };
    let mut params = match (args.condition, args.rpm, args.load_n) {
        (Some(c), _, _) => {
            let condition = PaderbornCondition::from_index(c)
                .with_context(|| format!("--condition {c}: the Paderborn conditions are 0, 1, 2 and 3"))?;
            SimulationParams::paderborn(condition)
        }
        (None, Some(rpm), Some(load)) => {
            let geometry = parse_geometry(args.geometry.as_deref().unwrap_or("6203"))?;
            let contact = if geometry.preset_name() == Some("6203") {
                ContactLaw::PaderbornTable3 { condition: PaderbornCondition::N15M07F10 }
            } else {
                ContactLaw::DryHertz { damping_n_s_per_m: 20.0, groove_conformity: Default::default() }
            };
            SimulationParams::new(geometry, contact, rpm, load)
        }
        (None, None, None) => SimulationParams::paderborn(PaderbornCondition::N15M07F10),
        _ => anyhow::bail!("give --condition, or both --rpm and --load-n"),
    };
    if args.condition.is_some() {
        if let Some(g) = &args.geometry {
            params.bearing = parse_geometry(g)?;
        }
    }
    let depth = match (args.depth_ratio, args.depth_m) {
        (_, Some(m)) => DepthSpec::Metres(m),
        (Some(r), None) => DepthSpec::Ratio(r),
        (None, None) => DepthSpec::Ratio(0.9),
    };
    let span_rad = args.span_deg.to_radians();
    params = params
        .duration_s(args.duration_s)
        .sample_rate_hz(args.sample_rate_hz)
        .radial_clearance_m(args.radial_clearance_m)
        .cage_slip(args.cage_slip.then(CageSlip::default));
    if args.load_through_bearing {
        params.rig.static_load_path = StaticLoadPath::ThroughBearing;
    }
    Ok(match args.fault {
        FaultArg::Healthy => params,
        FaultArg::Outer => params.spall(Spall::outer_race(span_rad, depth)),
        FaultArg::Inner => params.spall(Spall::inner_race(span_rad, depth)),
        FaultArg::Ball => params.spall(Spall::ball(span_rad, depth)),
    })
}

fn dataset(args: &DatasetArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    if let Some(DatasetAction::Merge { parts, out: out_dir }) = &args.action {
        let summary = crate::dataset::merge_shards(parts, out_dir)?;
        serde_json::to_writer_pretty(&mut *out, &summary)?;
        writeln!(out)?;
        return Ok(());
    }
    let out_dir = args.out.clone().context("--out DIR is required")?;
    let (mut spec, base_dir) = match (&args.preset, &args.spec) {
        (Some(name), None) => (DatasetSpec::preset(name)?, std::env::current_dir()?),
        (None, Some(path)) => {
            let (spec, dir) = DatasetSpec::load(path)?;
            (spec, if dir.as_os_str().is_empty() { PathBuf::from(".") } else { dir })
        }
        _ => anyhow::bail!("give --preset NAME or --spec FILE"),
    };
    if let Some(seed) = args.seed {
        spec.seed = seed;
    }
    let shard = match &args.shard {
        Some(text) => Shard::parse(text)?,
        None => Shard::WHOLE,
    };
    match (&args.healthy, &args.preset, spec.healthy.first()) {
        (Some(text), _, template) => spec.healthy = vec![healthy_source(args, text, template, &base_dir)?],
        (None, Some(preset), Some(wanted)) => return Err(missing_healthy(preset, wanted)),
        (None, _, _) => {}
    }
    let options = GenerateOptions { base_dir, out_dir, shard, threads: args.threads };
    let cancel = AtomicBool::new(false);
    let progress = progress_printer("simulating");
    let summary = crate::dataset::generate(&spec.check()?, &options, &progress, &cancel)?;
    eprintln!();
    if summary.fault_records_without_loaded_balls > 0 {
        eprintln!(
            "spall: warning: {} of {} simulated fault records have no ball loaded at rest (radial clearance above the \
             static deflection): their spalls leave no trace, so they are fault labels on signals without a fault's \
             evidence. Removing them is not a measured improvement: on CWRU's protocol 2 (docs/results.md) capping \
             that group's clearance gave 64.9-86.4 % over seeds 0-2 and static_load_path = \"through_bearing\" \
             53.3-85.1 %, against 85.1 % for the cwru-de preset with them; check any such change on held-out \
             recordings of the machine before adopting it",
            summary.fault_records_without_loaded_balls,
            summary.fault_records()
        );
    }
    serde_json::to_writer_pretty(&mut *out, &summary)?;
    writeln!(out)?;
    Ok(())
}

/// A preset's healthy table names the recording it was made for and the part of it used; the recording itself is
/// not in the program, so the caller gives it.
fn missing_healthy(preset: &str, wanted: &HealthySource) -> anyhow::Error {
    let file = wanted.file.display();
    let channel = wanted.channel.as_deref().unwrap_or("CHANNEL");
    anyhow::anyhow!(
        "preset {preset} mixes its simulated faults with a real healthy recording ({file}, channel {channel}): give \
         it with --healthy FILE:CHANNEL, e.g. --healthy DIR/{file}:{channel} where DIR is the folder holding {file}"
    )
}

/// The `--healthy FILE[:CHANNEL]` recording as a healthy source. What neither the flags nor the file state (the
/// rate of a CWRU file, say) comes from `template`, the spec's own first healthy source, and so does the part of
/// the record used.
fn healthy_source(
    args: &DatasetArgs,
    text: &str,
    template: Option<&HealthySource>,
    base_dir: &Path,
) -> anyhow::Result<HealthySource> {
    // `FILE:CHANNEL`, but a Windows drive letter or a path with ':' in a folder name is still a file.
    let (file, channel) = match text.rsplit_once(':') {
        Some((file, channel)) if !channel.contains('/') && Path::new(file).exists() => {
            (file, Some(channel.to_string()))
        }
        _ => (text, None),
    };
    let path = PathBuf::from(file);
    let recording = crate::formats::read_recording(
        &path,
        &crate::formats::ReadOptions { channel: channel.clone(), ..Default::default() },
    )
    .with_context(|| format!("--healthy {text}"))?;
    let rpm = args
        .healthy_rpm
        .or(recording.shaft_speed.map(ShaftSpeed::rpm))
        .or(template.map(|t| t.rpm))
        .with_context(|| format!("--healthy {text}: the file states no shaft speed; give --healthy-rpm"))?;
    let sample_rate_hz = args
        .healthy_sample_rate_hz
        .or(recording.sample_rate.map(|r| r.hz()))
        .or(template.and_then(|t| t.sample_rate_hz))
        .with_context(|| format!("--healthy {text}: the file states no sample rate; give --healthy-sample-rate-hz"))?;
    // The path is the caller's, from the working folder. A preset reads its paths from there too: keep it as
    // written, so the manifest names it as given. A spec file's paths are read from its own folder.
    let cwd = std::env::current_dir()?;
    let file = if path.is_absolute() || base_dir == cwd || base_dir == Path::new(".") { path } else { cwd.join(path) };
    Ok(HealthySource {
        file,
        channel: Some(recording.channel),
        sample_rate_hz: Some(sample_rate_hz),
        rpm,
        part: template.map(|t| t.part).unwrap_or_default(),
        start_s: template.and_then(|t| t.start_s),
        end_s: template.and_then(|t| t.end_s),
    })
}

/// A progress line on stderr: a bar on a terminal, a line every 10 % otherwise.
pub fn progress_printer(what: &'static str) -> impl Fn(u64, u64) + Sync {
    use std::io::IsTerminal;
    let terminal = std::io::stderr().is_terminal();
    let started = std::time::Instant::now();
    move |done: u64, total: u64| {
        let total = total.max(1);
        let elapsed = started.elapsed().as_secs_f64();
        let remaining = if done > 0 { elapsed / done as f64 * (total - done.min(total)) as f64 } else { 0.0 };
        if terminal {
            let width = 30usize;
            let filled = usize::try_from(done.min(total) * width as u64 / total).unwrap_or(width);
            eprint!(
                "\r{what} [{}{}] {done}/{total}  {elapsed:.0} s elapsed, {remaining:.0} s left ",
                "#".repeat(filled),
                " ".repeat(width - filled.min(width))
            );
        } else if done == total || (done * 10 / total) != ((done.saturating_sub(1)) * 10 / total) {
            eprintln!("{what}: {done}/{total} ({elapsed:.1} s elapsed, {remaining:.0} s left)");
        }
    }
}

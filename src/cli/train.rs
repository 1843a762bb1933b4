//! `spall train`, `spall evaluate` and `spall model inspect`: thin wrappers over [`crate::training::run`],
//! [`crate::training::ensemble`] and [`crate::model_file`].

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serde::Serialize;

use crate::features::EncoderKind;
use crate::training::ensemble::train_ensemble;
use crate::training::run::{
    evaluate_manifests, fit_baseline, BaselineRows, EvaluateOptions, EvaluationReport, TrainOptions, TrainValidOptions,
    TrainedModel,
};
use crate::training::search::{CandidateParams, KernelKind, LineRanges, SearchBounds};

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// A dataset manifest (CSV); repeat for several. Optional columns `start_s`/`end_s` restrict each record.
    /// With `--members N`, the manifests are N equal consecutive groups, one member's training set each.
    #[arg(long = "data", required = true)]
    pub data: Vec<PathBuf>,
    /// Members of the ensemble: one per simulated-set draw (`spall dataset --preset P --seed S` per draw), each
    /// searched and trained on its group of `--data` manifests; the model answers the members' mean probability.
    #[arg(long, default_value_t = 1)]
    pub members: usize,
    /// Where to write the model (`.spall`).
    #[arg(long)]
    pub out: PathBuf,
    /// Calls of the Bayesian search.
    #[arg(long, default_value_t = 20)]
    pub calls: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Window length in seconds; each window is one training sample.
    #[arg(long = "window-s", default_value_t = 1.0)]
    pub window_s: f64,
    /// Bearing: a preset (6203, 6203-cwru-fe, 6205-cwru-de) or `Z,ball_mm,pitch_mm[,contact_deg]`; default the
    /// manifests' `geometry` or `bearing` column.
    #[arg(long)]
    pub geometry: Option<String>,
    /// The machine or rig the model is for, free text.
    #[arg(long, default_value = "")]
    pub rig: String,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Rate every record is resampled down to before windowing (default: the lowest rate of the set).
    #[arg(long = "sample-rate-hz")]
    pub sample_rate_hz: Option<f64>,
    /// Search bounds as a JSON file (the fields of `SearchBounds`); default: the thesis' ranges for the bearing.
    #[arg(long)]
    pub bounds: Option<PathBuf>,
    /// Weight of the mean inner log-loss added to the mean inner error in the search objective.
    #[arg(long = "tie-break-weight", default_value_t = 0.01)]
    pub tie_break_weight: f64,
    /// Encoder: `bands` (the thesis' order bands) or `lines` (the bearing's characteristic lines against their
    /// local background).
    #[arg(long, value_enum, default_value_t = EncoderKind::Bands)]
    pub encoder: EncoderKind,
    /// Kernels the search may choose, comma-separated: `polynomial`, `rbf`, `linear` (default: the bounds' list,
    /// polynomial and rbf). `linear` for models trained on simulated faults: a stronger line never lowers its
    /// class's score.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub kernels: Option<Vec<KernelKind>>,
    /// With `--encoder lines`: whether to read the FTF, 1x and 2x lines. `false` for models trained on simulated
    /// faults, whose shaft lines are the simulated rig's, not the machine's.
    #[arg(long = "shaft-lines", default_value_t = true, action = clap::ArgAction::Set)]
    pub shaft_lines: bool,
    /// Band demodulated before each envelope spectrum, stored in the model: `whole` (default), `auto` (fast
    /// kurtogram per window) or `LOW:HIGH` in Hz.
    #[arg(long)]
    pub demodulation: Option<String>,
    /// With `--encoder lines`: the harmonics searched, `LOW:HIGH` or one count to fix it (default 2:5).
    #[arg(long = "line-harmonics")]
    pub line_harmonics: Option<String>,
    /// With `--encoder lines`: a line's tolerance searched, as a fraction of its order, `LOW:HIGH` or one value to
    /// fix it (default 0.01:0.05; a machine's known slip bounds it).
    #[arg(long = "line-tolerance")]
    pub line_tolerance: Option<String>,
    /// With `--encoder lines`: the background searched, orders on each side of a line, `LOW:HIGH` or one value
    /// (default 0.5:2).
    #[arg(long = "line-background-orders")]
    pub line_background_orders: Option<String>,
    /// A manifest of healthy recordings as recorded (optional `start_s`/`end_s`) the model's healthy baseline is
    /// fitted from; default: the `--data` manifests' healthy rows not made by `spall dataset` (none: no baseline).
    #[arg(long)]
    pub baseline: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct EvaluateArgs {
    /// The model file (`.spall`).
    #[arg(long)]
    pub model: PathBuf,
    /// A dataset manifest; repeat for several.
    #[arg(long = "data", required = true)]
    pub data: Vec<PathBuf>,
    /// Window length in seconds (default: the model's training window).
    #[arg(long = "window-s")]
    pub window_s: Option<f64>,
    /// Also write the full report as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Rate records are resampled down to (default: the model's training rate).
    #[arg(long = "sample-rate-hz")]
    pub sample_rate_hz: Option<f64>,
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also draw the window confusion matrix (counts and row percentages) as an SVG to this file.
    #[arg(long = "plot-confusion")]
    pub plot_confusion: Option<PathBuf>,
    /// Score the model even on manifests whose `geometry` or `bearing` column names another bearing than the
    /// model's (by default such a manifest is refused: the model would read its lines at the wrong orders).
    #[arg(long = "allow-other-bearing")]
    pub allow_other_bearing: bool,
    /// `estimated`: diagnose every record at the speed its file states and again with the speed withheld
    /// (estimated from the record), and compare the two; `file` (the default): the evaluation at the file's speed.
    #[arg(long, value_enum, default_value_t = EvaluateSpeed::File)]
    pub speed: EvaluateSpeed,
}

/// Which shaft speed `spall evaluate` diagnoses at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EvaluateSpeed {
    File,
    Estimated,
}

#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Check a model file and print its metadata as JSON.
    Inspect {
        /// The model file (`.spall`).
        file: PathBuf,
    },
    /// Fit a healthy baseline from a manifest of healthy recordings as recorded (optional `start_s`/`end_s`) and
    /// write the model with it (the pipeline unchanged), so an existing model gets a verdict without retraining.
    Baseline {
        /// The model file (`.spall`).
        #[arg(long)]
        model: PathBuf,
        /// The manifest of healthy recordings.
        #[arg(long)]
        baseline: PathBuf,
        /// Where to write the model with its baseline.
        #[arg(long)]
        out: PathBuf,
    },
}

fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> anyhow::Result<T> {
    match threads {
        None => Ok(f()),
        Some(n) => {
            if n == 0 {
                anyhow::bail!("--threads must be at least 1");
            }
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().context("--threads")?;
            Ok(pool.install(f))
        }
    }
}

#[derive(Debug, Serialize)]
struct CallSummary {
    call: usize,
    objective: f64,
    mean_error: Option<f64>,
    infeasible: Option<String>,
}

#[derive(Debug, Serialize)]
struct TrainReport<'a> {
    model: &'a PathBuf,
    best: CandidateParams,
    needed_order: f64,
    cross_validation: &'a crate::model_file::CrossValidationScores,
    members: usize,
    /// Each member's leave-one-group-out error at its chosen parameters (ensembles only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    member_errors: Vec<f64>,
    windows_per_label: &'a std::collections::BTreeMap<crate::domain::FaultLabel, usize>,
    windows_per_group: &'a std::collections::BTreeMap<String, usize>,
    calls: Vec<CallSummary>,
}

pub fn train(args: &TrainArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let opts = train_options(args)?;
    let terminal = std::io::stderr().is_terminal();
    let draws = draws(&args.data, args.members)?;
    let bar = progress_bar(args.calls * draws.len(), terminal);
    let progress = |done: usize, total: usize| {
        if terminal {
            bar.set_position(done as u64);
        } else if done > 0 {
            eprintln!("spall: train: call {done}/{total}");
        }
    };
    let cancel = AtomicBool::new(false);
    let mut model = with_threads(args.threads, || train_ensemble(&draws, &opts, &progress, &cancel))??;
    bar.finish_and_clear();
    let baseline = with_threads(args.threads, || healthy_baseline(args, &model, &cancel))??;
    if let Some(baseline) = baseline {
        model.metadata = model.metadata.with_baseline(baseline);
    } else {
        eprintln!(
            "spall: train: no healthy recording as recorded among the manifests and no --baseline: the model carries \
             no healthy baseline, so its verdict is its label"
        );
    }
    warn_about_ball_lines(&model);
    model.save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    serde_json::to_writer_pretty(&mut *out, &train_report(&args.out, &model))?;
    writeln!(out)?;
    Ok(())
}

/// A model trained with a ball class on a bearing whose 2 x BSF sits next to a race line: the warning
/// `spall commission` gives (`ball_line_near_race_line`), for models trained from manifests.
fn warn_about_ball_lines(model: &TrainedModel) {
    let training = &model.metadata.training;
    if !training.windows_per_label.contains_key(&crate::domain::FaultLabel::Ball) {
        return;
    }
    let lowest = training.shaft_speed_rpm_range.low();
    let order_step = 1.0 / (training.window_s * lowest.hz());
    let orders = model.metadata.bearing.characteristic_orders();
    let conflicts = crate::features::ball_line_conflicts(&orders, 1, crate::features::BEARING_SLIP, order_step);
    if let Some(c) = conflicts.first() {
        eprintln!("spall: train: warning: ball: {}", c.describe(training.window_s, lowest.rpm()));
    }
}

/// The healthy baseline of `--baseline` (every row healthy) or of the training manifests' healthy rows as recorded,
/// at the model's rate.
fn healthy_baseline(
    args: &TrainArgs,
    model: &TrainedModel,
    cancel: &AtomicBool,
) -> anyhow::Result<Option<crate::baseline::HealthyBaseline>> {
    let params = crate::baseline::BaselineParams::default().check()?;
    let rate = model.metadata.training.sample_rate_hz_range.low();
    let baseline = match &args.baseline {
        Some(path) => fit_baseline(std::slice::from_ref(path), BaselineRows::Every, rate, &params, cancel)
            .with_context(|| format!("--baseline {}", path.display()))?,
        None => fit_baseline(&args.data, BaselineRows::AsRecorded, rate, &params, cancel)?,
    };
    Ok(baseline)
}

/// The `--data` manifests as `members` equal consecutive groups, one per member.
fn draws(data: &[PathBuf], members: usize) -> anyhow::Result<Vec<Vec<PathBuf>>> {
    if members == 0 || !data.len().is_multiple_of(members) {
        anyhow::bail!(
            "--members {members}: give the same number of --data manifests for every member ({} given, not a \
             multiple of {members})",
            data.len()
        );
    }
    Ok(data.chunks(data.len() / members).map(<[PathBuf]>::to_vec).collect())
}

/// The training settings the flags give, checked.
fn train_options(args: &TrainArgs) -> anyhow::Result<TrainValidOptions> {
    if !args.shaft_lines && args.encoder != EncoderKind::Lines {
        anyhow::bail!("--shaft-lines false applies to the line encoder only; add --encoder lines");
    }
    let bearing = args
        .geometry
        .as_deref()
        .map(|g| crate::bearing::BearingGeometry::parse(g).map_err(|e| anyhow::anyhow!("--geometry: {e}")))
        .transpose()?;
    let bounds = match &args.bounds {
        None => None,
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("--bounds {}", path.display()))?;
            Some(
                serde_json::from_str::<SearchBounds>(&text)
                    .with_context(|| format!("--bounds {}: not a valid set of search bounds", path.display()))?,
            )
        }
    };
    let line_ranges = line_ranges(args)?;
    let opts = TrainOptions {
        calls: args.calls,
        seed: args.seed,
        window_s: args.window_s,
        bearing,
        rig: args.rig.clone(),
        target_sample_rate_hz: args.sample_rate_hz,
        bounds,
        kernels: args.kernels.clone(),
        tie_break_weight: args.tie_break_weight,
        encoder: args.encoder,
        shaft_lines: args.shaft_lines,
        demodulation: super::parse_band(args.demodulation.as_deref()).context("--demodulation")?,
        line_ranges,
        ..TrainOptions::default()
    };
    Ok(opts.check()?)
}

/// The `--line-*` ranges; any of them without `--encoder lines` is refused (the band encoder has no lines).
fn line_ranges(args: &TrainArgs) -> anyhow::Result<LineRanges> {
    let given = [
        ("--line-harmonics", &args.line_harmonics),
        ("--line-tolerance", &args.line_tolerance),
        ("--line-background-orders", &args.line_background_orders),
    ];
    if let Some((flag, _)) = given.iter().find(|(_, v)| v.is_some()) {
        if args.encoder != EncoderKind::Lines {
            anyhow::bail!("{flag} applies to the line encoder only; add --encoder lines");
        }
    }
    Ok(LineRanges {
        harmonics: args.line_harmonics.as_deref().map(|t| range_of("--line-harmonics", t)).transpose()?,
        tolerance: args.line_tolerance.as_deref().map(|t| range_of("--line-tolerance", t)).transpose()?,
        background_orders: args
            .line_background_orders
            .as_deref()
            .map(|t| range_of("--line-background-orders", t))
            .transpose()?,
    })
}

/// `LOW:HIGH`, or one value for both ends.
fn range_of<T: std::str::FromStr + Copy>(flag: &str, text: &str) -> anyhow::Result<[T; 2]> {
    let parse = |part: &str| {
        part.trim()
            .parse::<T>()
            .map_err(|_| anyhow::anyhow!("{flag}: '{part}' is not a number (expected LOW:HIGH or one value)"))
    };
    match text.split_once(':') {
        Some((low, high)) => Ok([parse(low)?, parse(high)?]),
        None => {
            let value = parse(text)?;
            Ok([value, value])
        }
    }
}

/// A bar of the search's calls on a terminal, nothing otherwise (progress then goes to stderr as lines).
fn progress_bar(calls: usize, terminal: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(calls as u64);
    if terminal {
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} calls, {elapsed} elapsed")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_message("search");
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

fn train_report<'a>(path: &'a PathBuf, model: &'a TrainedModel) -> TrainReport<'a> {
    TrainReport {
        model: path,
        best: model.best,
        needed_order: model.needed_order,
        cross_validation: &model.metadata.cross_validation,
        members: 1 + model.other_members.len(),
        member_errors: model
            .metadata
            .ensemble
            .iter()
            .flat_map(|e| e.members.iter().map(|m| m.cross_validation.mean_error))
            .collect(),
        windows_per_label: &model.metadata.training.windows_per_label,
        windows_per_group: &model.metadata.training.windows_per_group,
        calls: model
            .history
            .iter()
            .map(|r| CallSummary {
                call: r.call,
                objective: r.objective,
                mean_error: r.scores.as_ref().map(|s| s.mean_error),
                infeasible: r.infeasible.clone(),
            })
            .collect(),
    }
}

fn percent(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{:.1} %", 100.0 * v))
}

/// The report as a plain-text table.
pub fn format_report(r: &EvaluationReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let e = &r.overall;
    let known = e.confusion.total();
    let _ = writeln!(
        s,
        "windows: {} ({} with a label the model knows), {} s at {} Hz",
        r.windows, known, r.window_s, r.sample_rate_hz
    );
    let _ = writeln!(s, "accuracy: {}   balanced accuracy: {}", percent(e.accuracy), percent(e.balanced_accuracy));
    let d = &e.detection;
    let _ = writeln!(
        s,
        "missed detection rate: {} ({}/{} fault windows with verdict healthy)   false alarm rate: {} ({}/{} healthy \
         windows with another verdict)",
        percent(d.missed_detection_rate),
        d.missed_detections,
        d.fault_windows,
        percent(d.false_alarm_rate),
        d.false_alarms,
        d.healthy_windows
    );
    write_confusion(&mut s, &e.confusion);
    write_verdict_confusion(&mut s, &d.verdict_confusion);
    let _ = writeln!(s, "\nper group:");
    for (k, v) in &e.per_key {
        let _ = writeln!(s, "  {k:<16} {:>4}/{:<4} {}", v.correct, v.total, percent(Some(v.accuracy())));
    }
    let _ = writeln!(s, "per rpm:");
    for (k, v) in &r.per_rpm {
        let _ = writeln!(s, "  {k:<16} {:>4}/{:<4} {}", v.correct, v.total, percent(Some(v.accuracy())));
    }
    write_files(&mut s, r);
    if !e.unknown_labels.is_empty() {
        let _ = writeln!(s, "labels the model does not know (not scored), windows by predicted label:");
        for (label, by) in &e.unknown_labels {
            let parts: Vec<String> = by.iter().map(|(p, n)| format!("{p} {n}")).collect();
            let _ = writeln!(s, "  {:<12} {}", label.as_str(), parts.join(", "));
        }
    }
    s
}

fn write_confusion(s: &mut String, confusion: &crate::training::evaluate::ConfusionMatrix) {
    use std::fmt::Write as _;
    let _ = writeln!(s, "\nconfusion (rows true, columns predicted):");
    let _ = write!(s, "{:>12}", "");
    for c in &confusion.classes {
        let _ = write!(s, " {:>11}", c.as_str());
    }
    let _ = writeln!(s);
    for (c, row) in confusion.classes.iter().zip(&confusion.counts) {
        let _ = write!(s, "{:>12}", c.as_str());
        for v in row {
            let _ = write!(s, " {v:>11}");
        }
        let _ = writeln!(s);
    }
}

fn write_verdict_confusion(s: &mut String, confusion: &crate::training::evaluate::VerdictConfusion) {
    use std::fmt::Write as _;
    let _ = writeln!(s, "\nverdicts (rows true, columns verdict):");
    let _ = write!(s, "{:>12}", "");
    for v in &confusion.verdicts {
        let _ = write!(s, " {:>11}", v.as_str());
    }
    let _ = writeln!(s);
    for (label, row) in confusion.labels.iter().zip(&confusion.counts) {
        let _ = write!(s, "{:>12}", label.as_str());
        for v in row {
            let _ = write!(s, " {v:>11}");
        }
        let _ = writeln!(s);
    }
}

fn write_files(s: &mut String, r: &EvaluationReport) {
    use std::fmt::Write as _;
    let per_file = (r.per_file.total > 0).then(|| r.per_file.accuracy());
    let _ = writeln!(
        s,
        "per file (majority of windows): {}/{} {}",
        r.per_file.correct,
        r.per_file.total,
        percent(per_file)
    );
    for f in &r.files {
        let mark = if !f.known_label {
            "unknown label"
        } else if f.majority == f.label {
            "ok"
        } else {
            "WRONG"
        };
        let _ = writeln!(
            s,
            "  {:<36} {:<10} {:>3}/{:<3} -> {:<10} {mark}",
            std::path::Path::new(&f.file).file_name().map_or(f.file.as_str(), |n| n.to_str().unwrap_or(&f.file)),
            f.label.as_str(),
            f.correct_windows,
            f.windows,
            f.majority.as_str()
        );
    }
}

pub fn evaluate(args: &EvaluateArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let model = crate::model_file::load(&args.model)?;
    if !args.allow_other_bearing {
        check_bearings(&model.metadata.bearing, &args.data)?;
    }
    if args.speed == EvaluateSpeed::Estimated {
        let mut text = Vec::new();
        with_threads(args.threads, || {
            super::evaluate_speed::evaluate_speed(&model, &args.data, args.window_s, &mut text)
        })??;
        out.write_all(&text)?;
        return Ok(());
    }
    let opts = EvaluateOptions { window_s: args.window_s, target_sample_rate_hz: args.sample_rate_hz };
    let cancel = AtomicBool::new(false);
    let report = with_threads(args.threads, || evaluate_manifests(&model, &args.data, &opts, &cancel))??;
    out.write_all(format_report(&report).as_bytes())?;
    if let Some(path) = &args.json {
        let json = serde_json::to_vec_pretty(&report)?;
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.plot_confusion {
        let svg = confusion_picture(args, &report).context("--plot-confusion")?;
        std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The window confusion matrix of `report` as a picture, titled with the model and subtitled with its accuracy.
fn confusion_picture(args: &EvaluateArgs, report: &EvaluationReport) -> anyhow::Result<String> {
    let confusion = report.confusion();
    let classes = confusion.classes.iter().map(|c| c.as_str().to_string()).collect();
    let counts = confusion.counts.iter().map(|row| row.iter().map(|&c| c as u64).collect()).collect();
    let accuracy = report.overall.accuracy.map(|a| format!(", window accuracy {:.1} %", 100.0 * a)).unwrap_or_default();
    let subtitle = format!(
        "{} windows of {:.2} s at {:.0} Hz{accuracy}; rows: true class, columns: predicted",
        report.windows, report.window_s, report.sample_rate_hz
    );
    let title = format!("confusion matrix: {}", args.model.display());
    Ok(crate::plot::ConfusionFigure::new(title, subtitle, classes, counts)?.render())
}

/// Refuse a manifest row that states another bearing than the model's.
fn check_bearings(model_bearing: &crate::bearing::BearingGeometry, manifests: &[PathBuf]) -> anyhow::Result<()> {
    for path in manifests {
        let manifest = crate::formats::manifest::Manifest::load(path)?;
        for entry in &manifest.entries {
            let Some(bearing) = manifest.entry_bearing(entry)? else { continue };
            if crate::diagnosis::bearings_differ(model_bearing, &bearing) {
                anyhow::bail!(
                    "{}: line {}: the row's bearing ({} elements, ball {:.2} mm, pitch {:.2} mm, contact {:.1} deg) \
                     is not the model's ({} elements, ball {:.2} mm, pitch {:.2} mm, contact {:.1} deg); give \
                     --allow-other-bearing to score it anyway",
                    path.display(),
                    entry.line,
                    bearing.rolling_elements(),
                    bearing.ball_diameter_mm(),
                    bearing.pitch_diameter_mm(),
                    bearing.contact_angle_deg(),
                    model_bearing.rolling_elements(),
                    model_bearing.ball_diameter_mm(),
                    model_bearing.pitch_diameter_mm(),
                    model_bearing.contact_angle_deg()
                );
            }
        }
    }
    Ok(())
}

pub fn model(command: &ModelCommand, out: &mut dyn Write) -> anyhow::Result<()> {
    match command {
        ModelCommand::Inspect { file } => {
            let text = crate::model_file::inspect(file)?;
            out.write_all(text.as_bytes())?;
            Ok(())
        }
        ModelCommand::Baseline { model, baseline, out: path } => {
            let loaded = crate::model_file::load(model)?;
            let params = crate::baseline::BaselineParams::default().check()?;
            let rate = loaded.metadata.training.sample_rate_hz_range.low();
            let cancel = AtomicBool::new(false);
            let fitted = fit_baseline(std::slice::from_ref(baseline), BaselineRows::Every, rate, &params, &cancel)
                .with_context(|| format!("--baseline {}", baseline.display()))?
                .context("the baseline manifest lists no recording")?;
            serde_json::to_writer_pretty(&mut *out, &fitted)?;
            writeln!(out)?;
            let metadata = loaded.metadata.with_baseline(fitted);
            crate::model_file::save(path, &metadata, &loaded.pipeline)
                .with_context(|| format!("writing {}", path.display()))?;
            Ok(())
        }
    }
}

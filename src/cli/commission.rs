//! `spall commission`: a machine description and a manifest of healthy recordings in, a model file and its
//! validation report out; a thin wrapper over [`crate::commission::run`].

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use anyhow::Context;

use crate::commission::{self, CommissionParams, Phase, Progress};
use crate::dataset::DatasetSpec;
use crate::formats::manifest::Manifest;
use crate::machine::MachineParams;

#[derive(Debug, clap::Args)]
pub struct CommissionArgs {
    /// The machine description (TOML: id, bearing, speeds_rpm or speed_range_rpm, sample_rate_hz, ...).
    #[arg(long)]
    pub machine: PathBuf,
    /// A manifest of healthy recordings (file relative to the CSV, label healthy, group, rpm, sample_rate_hz,
    /// channel, optional start_s/end_s).
    #[arg(long)]
    pub healthy: PathBuf,
    /// Where to write the model (`.spall`).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Calls of the Bayesian search (of each member).
    #[arg(long, default_value_t = 20)]
    pub calls: usize,
    /// Members of the model, one per draw of the simulated set (1 for a single model; each member costs a draw
    /// and a search).
    #[arg(long, default_value_t = 3)]
    pub members: usize,
    /// Write the validation report as JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Window length in seconds.
    #[arg(long = "window-s", default_value_t = 1.0)]
    pub window_s: f64,
    /// Simulated records per configuration of the planned set.
    #[arg(long = "samples-per-configuration", default_value_t = 2)]
    pub samples_per_configuration: u32,
    /// Keep the generated sets in this folder (default: a temporary folder, removed after).
    #[arg(long = "work-dir")]
    pub work_dir: Option<PathBuf>,
    /// For experts: a dataset spec (TOML) in place of the one planned from the machine; its healthy sources are
    /// replaced by the healthy recordings' training parts.
    #[arg(long)]
    pub spec: Option<PathBuf>,
}

pub fn commission(args: &CommissionArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.machine).with_context(|| format!("reading {}", args.machine.display()))?;
    let machine = MachineParams::from_toml(&args.machine.display().to_string(), &text)?
        .check()
        .with_context(|| format!("machine description {}", args.machine.display()))?;
    let manifest = Manifest::load(&args.healthy)?;
    let healthy = commission::from_manifest(&manifest)?;
    let spec =
        args.spec.as_ref().map(|path| DatasetSpec::load(path).map(|(spec, _)| spec)).transpose().context("--spec")?;
    let params = CommissionParams {
        seed: args.seed,
        calls: args.calls,
        members: args.members,
        threads: args.threads.unwrap_or(0),
        window_s: args.window_s,
        samples_per_configuration: args.samples_per_configuration,
        work_dir: args.work_dir.clone(),
        spec,
    }
    .check()?;
    let bar = ProgressBars::new(std::io::stderr().is_terminal());
    let cancel = AtomicBool::new(false);
    let result = commission::run(&machine, &healthy, &params, &|p| bar.update(p), &cancel);
    bar.finish();
    let commissioned = result?;
    crate::persist::write_atomically(&args.out, &commissioned.model_bytes)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.report {
        let json = serde_json::to_vec_pretty(&commissioned.report)?;
        crate::persist::write_atomically(path, &json).with_context(|| format!("writing {}", path.display()))?;
    }
    write!(out, "{}", commissioned.report.table())?;
    writeln!(out, "model written to {}", args.out.display())?;
    Ok(())
}

/// One bar per phase on a terminal; a line per tenth of a phase otherwise.
struct ProgressBars {
    terminal: bool,
    current: Mutex<Option<(Phase, indicatif::ProgressBar)>>,
}

impl ProgressBars {
    fn new(terminal: bool) -> Self {
        Self { terminal, current: Mutex::new(None) }
    }

    fn update(&self, progress: Progress) {
        let Ok(mut current) = self.current.lock() else { return };
        if current.as_ref().map(|(phase, _)| *phase) != Some(progress.phase) {
            if let Some((_, bar)) = current.take() {
                bar.finish();
            }
            *current = Some((progress.phase, self.bar(progress)));
        }
        if let Some((_, bar)) = current.as_ref() {
            bar.set_length(progress.total.max(1));
            bar.set_position(progress.done);
            if !self.terminal {
                let total = progress.total.max(1);
                let tenth = |done: u64| done * 10 / total;
                if progress.done == total || tenth(progress.done) != tenth(progress.done.saturating_sub(1)) {
                    eprintln!("{}: {}/{}", progress.phase.as_str(), progress.done, total);
                }
            }
        }
    }

    fn bar(&self, progress: Progress) -> indicatif::ProgressBar {
        let bar = indicatif::ProgressBar::new(progress.total.max(1));
        if self.terminal {
            bar.set_style(
                indicatif::ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len}, {elapsed} elapsed")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_message(progress.phase.as_str());
        } else {
            bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        bar
    }

    fn finish(&self) {
        if let Ok(mut current) = self.current.lock() {
            if let Some((_, bar)) = current.take() {
                bar.finish();
            }
        }
    }
}

//! The `spall` command line: argument types and one function per subcommand, all synchronous.
//!
//! `main.rs` parses [`Cli`] and calls [`run`]; every failure comes back as an `anyhow::Error` whose chain says
//! which file, field or value was wrong, printed to stderr with a non-zero exit.

use std::io::Write;

use anyhow::Context;
use clap::{Parser, Subcommand};
use serde::Serialize;

use crate::bearing::{BearingGeometry, CharacteristicOrders};
use crate::domain::ShaftSpeed;

#[derive(Debug, Parser)]
#[command(name = "spall", version, about = "Rolling-element bearing diagnosis from vibration")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a bearing's characteristic frequencies in Hz and in shaft orders.
    Bearing(BearingArgs),
}

#[derive(Debug, clap::Args)]
pub struct BearingArgs {
    /// A preset (6203, 6203-cwru-fe, 6205-cwru-de) or `Z,ball_mm,pitch_mm[,contact_deg]`.
    pub geometry: String,
    /// Shaft speed in revolutions per minute.
    #[arg(long)]
    pub rpm: f64,
}

/// Run one parsed command, writing its result to `out`.
pub fn run(cli: Cli, out: &mut dyn Write) -> anyhow::Result<()> {
    match cli.command {
        Command::Bearing(args) => bearing(&args, out),
    }
}

/// A preset name, or the numbers `Z,ball_mm,pitch_mm[,contact_deg]`.
pub fn parse_geometry(text: &str) -> anyhow::Result<BearingGeometry> {
    if !text.contains(',') {
        return Ok(BearingGeometry::preset(text)?);
    }
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if !(3..=4).contains(&parts.len()) {
        anyhow::bail!("bearing geometry '{text}': expected a preset name or Z,ball_mm,pitch_mm[,contact_deg]");
    }
    let number = |i: usize, what: &str| -> anyhow::Result<f64> {
        parts[i]
            .parse::<f64>()
            .with_context(|| format!("bearing geometry '{text}': {what} '{}' is not a number", parts[i]))
    };
    let z: u32 = parts[0]
        .parse()
        .with_context(|| format!("bearing geometry '{text}': rolling elements '{}' is not a whole number", parts[0]))?;
    let contact_deg = if parts.len() == 4 { number(3, "contact angle")? } else { 0.0 };
    Ok(BearingGeometry::new(
        z,
        number(1, "ball diameter (mm)")? * 1e-3,
        number(2, "pitch diameter (mm)")? * 1e-3,
        contact_deg.to_radians(),
    )?)
}

#[derive(Debug, Serialize)]
struct BearingReport {
    geometry: BearingGeometry,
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
        geometry,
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

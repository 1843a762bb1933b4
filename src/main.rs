//! The `spall` binary: parse the command line, start the service or run a command, report failure on stderr with a
//! non-zero exit.

#![warn(clippy::unwrap_used, clippy::cast_possible_truncation)]

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use spall::cli::{Cli, Command};
use spall::http::{LogFormat, ServerLimits, ServiceConfig};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Serve(config) => serve(config),
        command => {
            let stdout = std::io::stdout();
            let mut out = stdout.lock();
            spall::cli::run(Cli { command }, &mut out)
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("spall: error: {}", spall::error_text::one_line(err.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn init_tracing(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_env("SPALL_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,tower_http=info"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    match format {
        LogFormat::Json => builder.json().init(),
        LogFormat::Text => builder.init(),
    }
}

fn serve(config: ServiceConfig) -> anyhow::Result<()> {
    init_tracing(config.log_format);
    let addr = config.addr;
    let state = spall::http::AppState::build(config).context("starting the service")?;
    let limits = ServerLimits::of(&state);
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    let router = spall::http::router(state.clone());
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr).await.with_context(|| format!("binding {addr}"))?;
        tracing::info!(addr = %listener.local_addr()?, "spall listening");
        spall::http::serve(listener, router, limits, spall::http::shutdown_signal()).await?;
        anyhow::Ok(())
    })?;
    // Connections are closed; running jobs get the same grace period to record how they ended.
    let stopped = state.shutdown(limits.shutdown_grace);
    tracing::info!(jobs_stopped_in_time = stopped, "stopped");
    Ok(())
}

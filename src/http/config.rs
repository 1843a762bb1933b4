//! Service configuration: every setting is a flag and an environment variable, with a documented default.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// A secret read from the command line or the environment; its `Debug` and `Display` never show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl std::str::FromStr for Secret {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(Self(s.to_string()))
    }
}

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(<redacted>)")
    }
}

/// Settings of `spall serve`. Flags win over the environment; both fall back to the defaults shown.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceConfig {
    /// Address to listen on.
    #[arg(long, env = "SPALL_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Folder of `.spall` model files loaded at start; uploaded models are written here.
    #[arg(long, env = "SPALL_MODELS_DIR", default_value = "models")]
    pub models_dir: PathBuf,
    /// Look for new, changed and removed models and a changed DEFAULT in the models folder every this many
    /// seconds (replicas sharing one folder); 0 turns it off.
    #[arg(long = "models-poll-s", env = "SPALL_MODELS_POLL_S", default_value_t = 0.0)]
    pub models_poll_s: f64,
    /// Id of the model to make the default (the file `<id>.spall` in the models folder).
    #[arg(long, env = "SPALL_DEFAULT_MODEL", default_value = "default")]
    pub default_model: String,
    /// Folder for job records, generated datasets, upload scratch space and machines with their recordings
    /// (`machines/`).
    #[arg(long, env = "SPALL_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    /// Bearer token for the admin routes. Unset: admin routes answer 403.
    #[arg(long, env = "SPALL_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<Secret>,
    /// File holding the admin token (first line), for secrets mounted as files.
    #[arg(long, env = "SPALL_ADMIN_TOKEN_FILE")]
    pub admin_token_file: Option<PathBuf>,
    /// Largest request body in bytes (JSON, binary or a whole multipart batch).
    #[arg(long, env = "SPALL_MAX_BODY_BYTES", default_value_t = 64 * 1024 * 1024)]
    pub max_body_bytes: usize,
    /// Largest number of samples in one record.
    #[arg(long, env = "SPALL_MAX_SAMPLES", default_value_t = 4_000_000)]
    pub max_samples: usize,
    /// Largest number of files in one batch.
    #[arg(long, env = "SPALL_MAX_FILES", default_value_t = 64)]
    pub max_files_per_batch: usize,
    /// Diagnoses (single records or batches) running at once; more wait for a turn (see --diagnosis-wait-s).
    #[arg(long, env = "SPALL_MAX_CONCURRENT_DIAGNOSES", default_value_t = 256)]
    pub max_concurrent_diagnoses: usize,
    /// How long a diagnosis request waits for a turn, before its body is read, until it gets 503 + Retry-After.
    #[arg(long = "diagnosis-wait-s", env = "SPALL_DIAGNOSIS_WAIT_S", default_value_t = 5.0)]
    pub diagnosis_wait_s: f64,
    /// Threads doing diagnosis arithmetic (0: one per core).
    #[arg(long, env = "SPALL_DIAGNOSIS_THREADS", default_value_t = 0)]
    pub diagnosis_threads: usize,
    /// Background jobs running at once; the rest wait in the queue.
    #[arg(long, env = "SPALL_MAX_RUNNING_JOBS", default_value_t = 1)]
    pub max_running_jobs: usize,
    /// Jobs waiting in the queue before new ones get 429.
    #[arg(long, env = "SPALL_MAX_QUEUED_JOBS", default_value_t = 16)]
    pub max_queued_jobs: usize,
    /// Threads of the one pool all background jobs compute on (0: one per core).
    #[arg(long, env = "SPALL_JOB_THREADS", default_value_t = 0)]
    pub job_threads: usize,
    /// Scratch space for uploaded batch files, in bytes, shared by all requests.
    #[arg(long, env = "SPALL_UPLOAD_SPACE_BYTES", default_value_t = 1024 * 1024 * 1024)]
    pub upload_space_bytes: u64,
    /// Disk space one machine's uploaded recordings may take, in bytes (`PUT /v1/admin/machines/{id}/recordings/..`).
    #[arg(long, env = "SPALL_MACHINE_QUOTA_BYTES", default_value_t = 1024 * 1024 * 1024)]
    pub machine_quota_bytes: u64,
    /// Disk space all machines' recordings may take together, in bytes.
    #[arg(long, env = "SPALL_RECORDINGS_QUOTA_BYTES", default_value_t = 8 * 1024 * 1024 * 1024)]
    pub recordings_quota_bytes: u64,
    /// Seconds a connection has to send a request's headers, counted from when it opens or its previous response
    /// ends: also how long an idle keep-alive connection is kept.
    #[arg(long = "header-timeout-s", env = "SPALL_HEADER_TIMEOUT_S", default_value_t = 10.0)]
    pub header_timeout_s: f64,
    /// Seconds a request body may take before it must keep up --min-body-rate; slower bodies get 408.
    #[arg(long = "body-timeout-s", env = "SPALL_BODY_TIMEOUT_S", default_value_t = 10.0)]
    pub body_timeout_s: f64,
    /// Slowest average body rate accepted after --body-timeout-s, in bytes per second.
    #[arg(long = "min-body-rate", env = "SPALL_MIN_BODY_RATE", default_value_t = 64 * 1024)]
    pub min_body_rate: u64,
    /// Open connections at most (also kept below the process' file limit); beyond it the longest-idle connection
    /// is closed to make room, or a new one gets 503 when none is idle.
    #[arg(long, env = "SPALL_MAX_CONNECTIONS", default_value_t = 1024)]
    pub max_connections: usize,
    /// Seconds a shutdown (SIGTERM) waits for requests and jobs in progress before it closes what is left.
    #[arg(long = "shutdown-grace-s", env = "SPALL_SHUTDOWN_GRACE_S", default_value_t = 10.0)]
    pub shutdown_grace_s: f64,
    /// Log format.
    #[arg(long, env = "SPALL_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// A setting that cannot be used, named by its flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--{flag} must be {expected}, got {value}")]
pub struct ConfigError {
    pub flag: &'static str,
    pub expected: &'static str,
    pub value: String,
}

/// Seconds as a duration, or the flag's error.
fn seconds(flag: &'static str, value: f64, allow_zero: bool) -> Result<Duration, ConfigError> {
    let ok = value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0)) && value <= 86_400.0;
    if !ok {
        let expected = if allow_zero { "0 or a number of seconds up to 86400" } else { "seconds in (0, 86400]" };
        return Err(ConfigError { flag, expected, value: value.to_string() });
    }
    Ok(Duration::from_secs_f64(value))
}

/// The time limits of the connection layer, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    pub header: Duration,
    pub body_grace: Duration,
    pub min_body_rate: u64,
    pub shutdown_grace: Duration,
    pub diagnosis_wait: Duration,
    /// `None`: the models folder is not polled.
    pub models_poll: Option<Duration>,
}

impl ServiceConfig {
    /// The admin token from the flag/variable, or else the first line of the token file.
    pub fn resolve_admin_token(&self) -> std::io::Result<Option<Secret>> {
        if let Some(token) = self.admin_token.as_ref().map(|t| t.expose().trim()).filter(|t| !t.is_empty()) {
            return Ok(Some(Secret(token.to_string())));
        }
        match &self.admin_token_file {
            None => Ok(None),
            Some(path) => {
                let text = std::fs::read_to_string(path)?;
                Ok(text.lines().next().map(str::trim).filter(|t| !t.is_empty()).map(|t| Secret(t.to_string())))
            }
        }
    }

    /// The durations of the settings given in seconds, each checked.
    pub fn timeouts(&self) -> Result<Timeouts, ConfigError> {
        if self.min_body_rate == 0 {
            let value = "0".to_string();
            return Err(ConfigError { flag: "min-body-rate", expected: "at least 1 byte per second", value });
        }
        let poll = seconds("models-poll-s", self.models_poll_s, true)?;
        Ok(Timeouts {
            header: seconds("header-timeout-s", self.header_timeout_s, false)?,
            body_grace: seconds("body-timeout-s", self.body_timeout_s, false)?,
            min_body_rate: self.min_body_rate,
            shutdown_grace: seconds("shutdown-grace-s", self.shutdown_grace_s, true)?,
            diagnosis_wait: seconds("diagnosis-wait-s", self.diagnosis_wait_s, true)?,
            models_poll: (!poll.is_zero()).then_some(poll),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_token_never_shows_in_debug_output() {
        use clap::Parser;
        #[derive(Parser)]
        struct Args {
            #[command(flatten)]
            config: ServiceConfig,
        }
        let config = Args::parse_from(["spall", "--admin-token", "hunter2-s3cret"]).config;
        assert_eq!(config.resolve_admin_token().unwrap().unwrap().expose(), "hunter2-s3cret");
        let shown = format!("{config:?} {:?}", config.resolve_admin_token().unwrap());
        assert!(!shown.contains("hunter2"), "{shown}");
        assert!(shown.contains("<redacted>"), "{shown}");
    }

    #[test]
    fn durations_are_checked_by_flag() {
        use clap::Parser;
        #[derive(Parser)]
        struct Args {
            #[command(flatten)]
            config: ServiceConfig,
        }
        let config = Args::parse_from(["spall"]).config;
        let t = config.timeouts().unwrap();
        assert_eq!((t.header, t.models_poll), (Duration::from_secs(10), None));
        let bad = Args::parse_from(["spall", "--header-timeout-s", "0"]).config;
        assert_eq!(bad.timeouts().unwrap_err().flag, "header-timeout-s");
        let bad = Args::parse_from(["spall", "--models-poll-s=-1"]).config;
        assert_eq!(bad.timeouts().unwrap_err().flag, "models-poll-s");
        let poll = Args::parse_from(["spall", "--models-poll-s", "0.5"]).config.timeouts().unwrap().models_poll;
        assert_eq!(poll, Some(Duration::from_millis(500)));
    }
}

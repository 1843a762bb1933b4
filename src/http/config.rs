//! Service configuration: every setting is a flag and an environment variable, with a documented default.

use std::net::SocketAddr;
use std::path::PathBuf;

/// Settings of `spall serve`. Flags win over the environment; both fall back to the defaults shown.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceConfig {
    /// Address to listen on.
    #[arg(long, env = "SPALL_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// Folder of `.spall` model files loaded at start; uploaded models are written here.
    #[arg(long, env = "SPALL_MODELS_DIR", default_value = "models")]
    pub models_dir: PathBuf,
    /// Id of the model to make the default (the file `<id>.spall` in the models folder).
    #[arg(long, env = "SPALL_DEFAULT_MODEL", default_value = "default")]
    pub default_model: String,
    /// Folder for job records, generated datasets and upload scratch space.
    #[arg(long, env = "SPALL_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,
    /// Bearer token for the admin routes. Unset: admin routes answer 403.
    #[arg(long, env = "SPALL_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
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
    /// Diagnoses accepted at once (running or waiting for a core); more get 503 with Retry-After.
    #[arg(long, env = "SPALL_MAX_CONCURRENT_DIAGNOSES", default_value_t = 256)]
    pub max_concurrent_diagnoses: usize,
    /// Threads doing diagnosis arithmetic (0: one per core).
    #[arg(long, env = "SPALL_DIAGNOSIS_THREADS", default_value_t = 0)]
    pub diagnosis_threads: usize,
    /// Background jobs running at once; the rest wait in the queue.
    #[arg(long, env = "SPALL_MAX_RUNNING_JOBS", default_value_t = 1)]
    pub max_running_jobs: usize,
    /// Jobs waiting in the queue before new ones get 429.
    #[arg(long, env = "SPALL_MAX_QUEUED_JOBS", default_value_t = 16)]
    pub max_queued_jobs: usize,
    /// Scratch space for uploaded batch files, in bytes, shared by all requests.
    #[arg(long, env = "SPALL_UPLOAD_SPACE_BYTES", default_value_t = 1024 * 1024 * 1024)]
    pub upload_space_bytes: u64,
    /// Log format.
    #[arg(long, env = "SPALL_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

impl ServiceConfig {
    /// The admin token from the flag/variable, or else the first line of the token file.
    pub fn resolve_admin_token(&self) -> std::io::Result<Option<String>> {
        if let Some(token) = self.admin_token.as_deref().map(str::trim).filter(|t| !t.is_empty()) {
            return Ok(Some(token.to_string()));
        }
        match &self.admin_token_file {
            None => Ok(None),
            Some(path) => {
                let text = std::fs::read_to_string(path)?;
                Ok(text.lines().next().map(str::trim).filter(|t| !t.is_empty()).map(str::to_string))
            }
        }
    }
}

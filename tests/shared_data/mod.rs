//! Where the whole shared data set is, for the few tests that need more than `tests/fixtures/`.
//!
//! One setting names it: `SPALL_CWRU_DIR`, the CWRU folder (with its `MANIFEST.csv`), default
//! `../shared/data/cwru`, relative paths taken from the project root (where `cargo test` runs the tests). The
//! Paderborn-layout files and the numpy/scipy goldens are where the data set's own tree has them:
//! `<SPALL_CWRU_DIR>/../paderborn-layout` and `<SPALL_CWRU_DIR>/../../golden`.
//!
//! A test asks with [`cwru`], [`paderborn`] or [`golden`]. When the folder is not there it gets `None` after
//! `skipped: <test>: <reason>` is printed, and returns; with `SPALL_REQUIRE_DATA=1` (as CI sets it) a missing data set
//! fails the test with the same reason instead.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};

pub const CWRU_DIR_VAR: &str = "SPALL_CWRU_DIR";
pub const DEFAULT_CWRU_DIR: &str = "../shared/data/cwru";
pub const REQUIRE_VAR: &str = "SPALL_REQUIRE_DATA";

/// The CWRU folder, when it holds the data set's `MANIFEST.csv`.
pub fn cwru() -> Option<PathBuf> {
    let dir = cwru_dir();
    found(&dir, "MANIFEST.csv", "the CWRU folder")
}

/// The Paderborn-layout folder beside the CWRU folder, when it holds the file every Paderborn test reads.
pub fn paderborn() -> Option<PathBuf> {
    let dir = cwru_dir().join("..").join("paderborn-layout");
    found(&dir, "N15_M07_F10_KA99_1.mat", "the Paderborn-layout folder beside the CWRU folder,")
}

/// The golden folder of the data set (numpy/scipy outputs for its whole records), two levels above the CWRU folder.
pub fn golden() -> Option<PathBuf> {
    let dir = cwru_dir().join("..").join("..").join("golden");
    found(&dir, "features_IR007_0_105.json", "the golden folder two levels above the CWRU folder,")
}

fn cwru_dir() -> PathBuf {
    match std::env::var_os(CWRU_DIR_VAR) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => PathBuf::from(DEFAULT_CWRU_DIR),
    }
}

fn found(dir: &Path, marker: &str, what: &str) -> Option<PathBuf> {
    if dir.join(marker).is_file() {
        return Some(dir.to_path_buf());
    }
    let setting = match std::env::var_os(CWRU_DIR_VAR) {
        Some(value) if !value.is_empty() => format!("{CWRU_DIR_VAR}={}", value.to_string_lossy()),
        _ => format!("{CWRU_DIR_VAR} unset: default {DEFAULT_CWRU_DIR}"),
    };
    let reason = format!(
        "{what} {} has no {marker} ({setting}); set {CWRU_DIR_VAR} to the CWRU folder of the whole data set",
        dir.display()
    );
    let test = std::thread::current().name().unwrap_or("a test").to_string();
    if std::env::var(REQUIRE_VAR).is_ok_and(|v| v == "1") {
        panic!("{test}: {reason} ({REQUIRE_VAR}=1 requires the data set)");
    }
    // Straight to the process's stderr: the test harness captures print macros of passing tests.
    let _ = writeln!(std::io::stderr(), "skipped: {test}: {reason}");
    None
}

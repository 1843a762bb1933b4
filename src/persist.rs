//! Durable files: the one atomic writer, the timestamps written into records and file names, and the clean-up of
//! what a killed process leaves behind. Synchronous and free of locks, so callers decide where the disk waits.
//!
//! A write goes to a temporary file in the destination's own folder (so the rename cannot cross file systems), is
//! fsynced, renamed over the destination, and the folder is fsynced so the rename itself survives a power cut: a
//! crash leaves either the old file or the whole new one. Temporary names are `.<name>.tmp-<process>-<serial>`,
//! unique per process and call, so two writers of one path (two threads, or two replicas on a shared volume) never
//! share a temporary file, and none of them ends in the destination's extension (a folder scan for `*.spall` or
//! `*.json` never sees a half-written file).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, SystemTime};

/// What marks a temporary file of [`write_atomically`] (after the leading `.` and the destination's name).
pub const TEMP_MARKER: &str = ".tmp-";

/// A per-process token: the pid alone repeats across containers (every container's first process is pid 1).
fn process_token() -> &'static str {
    static TOKEN: OnceLock<String> = OnceLock::new();
    TOKEN.get_or_init(|| format!("{}-{:08x}", std::process::id(), rand::random::<u32>()))
}

/// Write `bytes` to `path` so that a crash leaves either the old file or the whole new one.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    let dir = parent_dir(path);
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let serial = SERIAL.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}{TEMP_MARKER}{}-{serial}", process_token()));
    let written = (|| {
        let mut file = fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        // Best effort: the write already failed, and a leftover is swept by `remove_stale_temps` later.
        let _ = fs::remove_file(&tmp);
    }
    written?;
    sync_dir(dir);
    Ok(())
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// Make a rename or removal in `dir` durable. Some file systems cannot fsync a folder; the data itself is synced.
fn sync_dir(dir: &Path) {
    if let Ok(handle) = fs::File::open(dir) {
        let _ = handle.sync_all();
    }
}

/// Whether `name` is a temporary file of [`write_atomically`].
pub fn is_temp_name(name: &str) -> bool {
    name.starts_with('.') && name.contains(TEMP_MARKER)
}

/// Remove the files of `dir` whose names `is_leftover` accepts and that nobody has written for `older_than`: what a
/// killed process left. The age keeps a live writer's file (another replica's upload in progress) safe. Answers the
/// names removed; a missing folder has none.
pub fn remove_stale_files(
    dir: &Path,
    older_than: Duration,
    is_leftover: impl Fn(&str) -> bool,
) -> std::io::Result<Vec<String>> {
    let listing = match fs::read_dir(dir) {
        Ok(listing) => listing,
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(err) => return Err(err),
    };
    let now = SystemTime::now();
    let mut removed = Vec::new();
    for entry in listing.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !is_leftover(&name) {
            continue;
        }
        let Ok(meta) = entry.metadata() else { continue };
        let age = meta.modified().ok().and_then(|m| now.duration_since(m).ok()).unwrap_or_default();
        if meta.is_file() && age >= older_than && fs::remove_file(entry.path()).is_ok() {
            removed.push(name);
        }
    }
    if !removed.is_empty() {
        sync_dir(dir);
    }
    Ok(removed)
}

/// [`remove_stale_files`] for the temporary files of [`write_atomically`].
pub fn remove_stale_temps(dir: &Path, older_than: Duration) -> std::io::Result<Vec<String>> {
    remove_stale_files(dir, older_than, is_temp_name)
}

/// Rename `path` to `<path><suffix>-<time>` without ever replacing an existing file (a counter is added when that
/// name is taken), and answer the new path. Two calls within one clock tick get two names.
pub fn move_aside(path: &Path, suffix: &str) -> std::io::Result<PathBuf> {
    let stamp = file_stamp();
    let base = path.as_os_str().to_string_lossy().into_owned();
    for attempt in 0u32..1000 {
        let aside = if attempt == 0 {
            PathBuf::from(format!("{base}{suffix}-{stamp}"))
        } else {
            PathBuf::from(format!("{base}{suffix}-{stamp}-{attempt}"))
        };
        // A hard link fails when the target exists, so no earlier copy is ever overwritten (a plain rename would).
        match fs::hard_link(path, &aside) {
            Ok(()) => {
                fs::remove_file(path)?;
                sync_dir(parent_dir(path));
                return Ok(aside);
            }
            Err(err) if err.kind() == std::io::ErrorKind::AlreadyExists => continue,
            // A file system without hard links (some network shares): a rename to a name that is free now.
            Err(_) if path.exists() && !aside.exists() => {
                fs::rename(path, &aside)?;
                sync_dir(parent_dir(path));
                return Ok(aside);
            }
            Err(err) => return Err(err),
        }
    }
    Err(std::io::Error::new(std::io::ErrorKind::AlreadyExists, format!("{base}{suffix}-{stamp}-*: no free name")))
}

/// The current time as RFC 3339 in UTC, to the second: what records show.
pub fn now_rfc3339() -> String {
    jiff::Timestamp::now().round(jiff::Unit::Second).map(|t| t.to_string()).unwrap_or_default()
}

/// The current time for a file name: `20260101T120000.123Z` (UTC, milliseconds, no `:`).
pub fn file_stamp() -> String {
    jiff::Timestamp::now().strftime("%Y%m%dT%H%M%S%.3fZ").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> =
            fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        names
    }

    #[test]
    fn atomic_write_replaces_whole_files_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.json");
        write_atomically(&path, b"one").unwrap();
        write_atomically(&path, b"two").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"two");
        assert_eq!(names(dir.path()), ["x.json"]);
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.json");
        write_atomically(&path, b"old").unwrap();
        // A folder in the way of the rename makes the write fail after the temporary file was made.
        let blocked = dir.path().join("blocked");
        fs::create_dir(&blocked).unwrap();
        fs::write(blocked.join("inside"), b"").unwrap();
        assert!(write_atomically(&blocked, b"new").is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["blocked", "x.json"]);
    }

    #[test]
    fn only_old_leftovers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let old = dir.path().join(".a.spall.tmp-1-0");
        let fresh = dir.path().join(".b.spall.tmp-1-1");
        let model = dir.path().join("a.spall");
        for path in [&old, &fresh, &model] {
            fs::write(path, b"x").unwrap();
        }
        let long_ago = SystemTime::now() - Duration::from_secs(3600);
        fs::File::options().write(true).open(&old).unwrap().set_modified(long_ago).unwrap();
        fs::File::options().write(true).open(&model).unwrap().set_modified(long_ago).unwrap();
        let removed = remove_stale_temps(dir.path(), Duration::from_secs(60)).unwrap();
        assert_eq!(removed, [".a.spall.tmp-1-0"]);
        assert_eq!(names(dir.path()), [".b.spall.tmp-1-1", "a.spall"]);
        assert!(remove_stale_temps(&dir.path().join("missing"), Duration::ZERO).unwrap().is_empty());
    }

    #[test]
    fn moving_aside_twice_within_a_tick_keeps_both_copies() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.spall");
        let mut asides = Vec::new();
        for content in [b"first".as_slice(), b"second", b"third"] {
            fs::write(&path, content).unwrap();
            asides.push(move_aside(&path, ".unloaded").unwrap());
        }
        assert!(!path.exists());
        let kept: Vec<Vec<u8>> = asides.iter().map(|p| fs::read(p).unwrap()).collect();
        assert_eq!(kept, [b"first".to_vec(), b"second".to_vec(), b"third".to_vec()]);
        assert_eq!(names(dir.path()).len(), 3);
    }

    #[test]
    fn stamps_sort_as_time_and_carry_no_colon() {
        let stamp = file_stamp();
        assert_eq!(stamp.len(), "20260101T120000.123Z".len(), "{stamp}");
        assert!(!stamp.contains(':'));
        assert!(now_rfc3339().parse::<jiff::Timestamp>().is_ok());
    }
}

//! Joining the outputs of a sharded run (`spall dataset --shard k/n`, one folder per shard or one shared folder)
//! into the one set an unsharded run would have written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::generate::{write_summary, EXTRA_COLUMNS};
use super::{write_file_atomically, DatasetError, DatasetSpec, DatasetSummary, Shard};
use crate::formats::manifest::{Manifest, ManifestEntry};

/// What the shards read so far add up to.
#[derive(Debug, Default)]
struct Merged {
    /// The first part's `spec.toml`: where it is and its text.
    spec: Option<(PathBuf, String)>,
    /// The folder each shard was found in, by shard index.
    shards: BTreeMap<u32, PathBuf>,
    /// How many shards the run was cut into.
    count: Option<u32>,
    wall_time_s: f64,
    unloaded: u64,
    /// Rows by record number.
    entries: Vec<(u64, ManifestEntry)>,
}

fn merge_error(message: String) -> DatasetError {
    DatasetError::Merge { message }
}

/// Join the shard manifests found in `parts` (folders written by `generate` with `--shard k/n`) into one
/// `manifest.csv`, `spec.toml` and `summary.json` in `out_dir`. Every shard of one spec must be present exactly once;
/// signal files of parts in other folders are copied into `out_dir`.
pub fn merge_shards(parts: &[PathBuf], out_dir: &Path) -> Result<DatasetSummary, DatasetError> {
    std::fs::create_dir_all(out_dir).map_err(|source| DatasetError::Io { path: out_dir.to_path_buf(), source })?;
    let mut merged = Merged::default();
    for part in parts {
        merged.add_spec(part)?;
        let shards = shard_manifests(part)?;
        if shards.is_empty() {
            return Err(merge_error(format!(
                "{} holds no manifest-shard-*.csv (an unfinished or unsharded run)",
                part.display()
            )));
        }
        for (shard, name) in shards {
            merged.add_shard(part, shard, &name, out_dir)?;
        }
    }
    merged.finish(out_dir)
}

/// The shard manifests in a folder, in name order.
fn shard_manifests(part: &Path) -> Result<Vec<(Shard, String)>, DatasetError> {
    let listing = std::fs::read_dir(part).map_err(|source| DatasetError::Io { path: part.to_path_buf(), source })?;
    let mut names: Vec<String> = listing.flatten().filter_map(|e| e.file_name().to_str().map(str::to_string)).collect();
    names.sort();
    let mut found = Vec::new();
    for name in names {
        if let Some(shard) = Shard::from_manifest_name(&name).map_err(|e| in_folder(part, e))? {
            found.push((shard, name));
        }
    }
    Ok(found)
}

fn in_folder(part: &Path, error: DatasetError) -> DatasetError {
    match error {
        DatasetError::Merge { message } => merge_error(format!("{}: {message}", part.display())),
        other => other,
    }
}

impl Merged {
    /// Every part must hold the same spec, byte for byte.
    fn add_spec(&mut self, part: &Path) -> Result<(), DatasetError> {
        let spec_path = part.join("spec.toml");
        let text = std::fs::read_to_string(&spec_path)
            .map_err(|source| DatasetError::Io { path: spec_path.clone(), source })?;
        match &self.spec {
            None => self.spec = Some((spec_path, text)),
            Some((first, first_text)) if *first_text != text => {
                return Err(merge_error(format!(
                    "{} and {} describe different specs; only shards of one spec can be merged",
                    first.display(),
                    spec_path.display()
                )))
            }
            Some(_) => {}
        }
        Ok(())
    }

    fn add_shard(&mut self, part: &Path, shard: Shard, name: &str, out_dir: &Path) -> Result<(), DatasetError> {
        let of = shard.count();
        let count = *self.count.get_or_insert(of);
        if count != of {
            return Err(merge_error(format!("{name} is a shard of {of}, others are shards of {count}")));
        }
        if let Some(previous) = self.shards.insert(shard.index(), part.to_path_buf()) {
            return Err(merge_error(format!(
                "shard {}/{of} appears twice: in {} and {}",
                shard.index(),
                previous.display(),
                part.display()
            )));
        }
        let summary = read_summary(&part.join(shard.summary_name()))?;
        self.wall_time_s += summary.wall_time_s;
        self.unloaded += summary.fault_records_without_loaded_balls;
        let manifest = Manifest::load(&part.join(name))?;
        for entry in manifest.entries {
            let record: u64 = entry
                .metadata_value("record")
                .and_then(|r| r.parse().ok())
                .ok_or_else(|| merge_error(format!("{name}: line {} has no record number", entry.line)))?;
            if part != out_dir {
                copy_signal(&part.join(&entry.file), &out_dir.join(&entry.file))?;
            }
            self.entries.push((record, entry));
        }
        Ok(())
    }

    /// Check that every shard is there and no record came twice, then write the merged set.
    fn finish(mut self, out_dir: &Path) -> Result<DatasetSummary, DatasetError> {
        let count = self.count.unwrap_or(0);
        let missing: Vec<String> =
            (0..count).filter(|k| !self.shards.contains_key(k)).map(|k| format!("{k}/{count}")).collect();
        if !missing.is_empty() {
            return Err(merge_error(format!("shards {} are missing", missing.join(", "))));
        }
        self.entries.sort_by_key(|(record, _)| *record);
        if let Some(w) = self.entries.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(merge_error(format!("record {} appears in two shards", w[0].0)));
        }
        let (_, text) = self.spec.ok_or_else(|| merge_error("no parts given".to_string()))?;
        let spec = DatasetSpec::from_toml("spec.toml", &text)?;
        let manifest = Manifest {
            path: out_dir.join(Shard::WHOLE.manifest_name()),
            root: out_dir.to_path_buf(),
            extra_columns: EXTRA_COLUMNS.iter().map(|c| c.to_string()).collect(),
            entries: self.entries.into_iter().map(|(_, e)| e).collect(),
        };
        write_file_atomically(&out_dir.join("spec.toml"), text.as_bytes())?;
        write_file_atomically(&manifest.path, manifest.to_csv()?.as_bytes())?;
        let mut summary = DatasetSummary::of_manifest(&spec, Shard::WHOLE, &manifest, 0, self.wall_time_s);
        summary.fault_records_without_loaded_balls = self.unloaded;
        write_summary(&out_dir.join(Shard::WHOLE.summary_name()), &summary)?;
        Ok(summary)
    }
}

fn read_summary(path: &Path) -> Result<DatasetSummary, DatasetError> {
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
    serde_json::from_slice(&bytes).map_err(|e| merge_error(format!("{}: not a shard summary: {e}", path.display())))
}

fn copy_signal(from: &Path, to: &Path) -> Result<(), DatasetError> {
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).map_err(|source| DatasetError::Io { path: dir.to_path_buf(), source })?;
    }
    std::fs::copy(from, to).map_err(|source| DatasetError::Io { path: from.to_path_buf(), source })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::FaultLabel;

    /// A shard's output folder as `generate` leaves it: spec, manifest, summary and one small file per record.
    fn write_shard(dir: &Path, spec_text: &str, shard: Shard, records: &[u64]) {
        let spec = DatasetSpec::from_toml("spec", spec_text).unwrap();
        std::fs::write(dir.join("spec.toml"), spec_text).unwrap();
        let entries = records
            .iter()
            .map(|&record| {
                let file = format!("signals/g/{record:06}-healthy.npy");
                std::fs::create_dir_all(dir.join("signals/g")).unwrap();
                std::fs::write(dir.join(&file), record.to_le_bytes()).unwrap();
                let mut entry = ManifestEntry::new(file, FaultLabel::Healthy, "g");
                entry.metadata = vec![("record".to_string(), record.to_string())];
                entry
            })
            .collect();
        let manifest = Manifest {
            path: dir.join(shard.manifest_name()),
            root: dir.to_path_buf(),
            extra_columns: vec!["record".to_string()],
            entries,
        };
        std::fs::write(&manifest.path, manifest.to_csv().unwrap()).unwrap();
        let mut summary = DatasetSummary::of_manifest(&spec, shard, &manifest, 1, 1.5);
        summary.fault_records_without_loaded_balls = records.len() as u64;
        write_summary(&dir.join(shard.summary_name()), &summary).unwrap();
    }

    fn spec_text(seed: u64) -> String {
        let mut spec = DatasetSpec::preset("thesis-table6").unwrap();
        spec.seed = seed;
        spec.to_toml().unwrap()
    }

    fn shard(k: u32, n: u32) -> Shard {
        Shard::new(k, n).unwrap()
    }

    #[test]
    fn shards_in_separate_folders_merge_in_record_order() {
        let (a, b, out) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        write_shard(a.path(), &spec_text(1), shard(0, 2), &[0, 2, 4]);
        write_shard(b.path(), &spec_text(1), shard(1, 2), &[1, 3]);
        let summary = merge_shards(&[b.path().to_path_buf(), a.path().to_path_buf()], out.path()).unwrap();
        assert_eq!((summary.records, summary.shard, summary.threads), (5, Shard::WHOLE, 0));
        assert_eq!(summary.per_label[&FaultLabel::Healthy], 5);
        assert_eq!(summary.wall_time_s, 3.0, "the shards' wall times add up");
        assert_eq!(summary.fault_records_without_loaded_balls, 5);
        let manifest = Manifest::load(&out.path().join("manifest.csv")).unwrap();
        let records: Vec<&str> = manifest.entries.iter().filter_map(|e| e.metadata_value("record")).collect();
        assert_eq!(records, ["0", "1", "2", "3", "4"]);
        for record in 0..5u64 {
            let copied = std::fs::read(out.path().join(format!("signals/g/{record:06}-healthy.npy"))).unwrap();
            assert_eq!(copied, record.to_le_bytes());
        }
        assert_eq!(std::fs::read_to_string(out.path().join("spec.toml")).unwrap(), spec_text(1));
        let written: DatasetSummary =
            serde_json::from_slice(&std::fs::read(out.path().join("summary.json")).unwrap()).unwrap();
        assert_eq!(written, summary);
    }

    #[test]
    fn shards_sharing_one_folder_merge_in_place() {
        let dir = tempfile::tempdir().unwrap();
        write_shard(dir.path(), &spec_text(1), shard(0, 2), &[0, 2]);
        write_shard(dir.path(), &spec_text(1), shard(1, 2), &[1]);
        let summary = merge_shards(&[dir.path().to_path_buf()], dir.path()).unwrap();
        assert_eq!(summary.records, 3);
        assert!(dir.path().join("manifest.csv").is_file());
    }

    #[test]
    fn what_cannot_be_merged_is_an_error_naming_it() {
        // (seed of the spec, shard, records) per part, and what the error says.
        type Part<'a> = (u64, Shard, &'a [u64]);
        let cases: [(&[Part<'_>], &str); 5] = [
            (&[(1, shard(0, 3), &[0]), (1, shard(2, 3), &[2])], "shards 1/3 are missing"),
            (&[(1, shard(0, 2), &[0]), (1, shard(0, 2), &[2])], "shard 0/2 appears twice"),
            (&[(1, shard(0, 2), &[0]), (1, shard(1, 3), &[1])], "is a shard of 3, others are shards of 2"),
            (&[(1, shard(0, 2), &[0]), (2, shard(1, 2), &[1])], "describe different specs"),
            (&[(1, shard(0, 2), &[0, 1]), (1, shard(1, 2), &[1])], "record 1 appears in two shards"),
        ];
        for (parts, says) in cases {
            let dirs: Vec<tempfile::TempDir> = parts.iter().map(|_| tempfile::tempdir().unwrap()).collect();
            for ((seed, shard, records), dir) in parts.iter().zip(&dirs) {
                write_shard(dir.path(), &spec_text(*seed), *shard, records);
            }
            let paths: Vec<PathBuf> = dirs.iter().map(|d| d.path().to_path_buf()).collect();
            let err = merge_shards(&paths, tempfile::tempdir().unwrap().path()).unwrap_err();
            assert!(err.to_string().contains(says), "expected '{says}' in: {err}");
        }
    }

    #[test]
    fn an_unsharded_folder_a_bad_file_name_or_summary_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("spec.toml"), spec_text(1)).unwrap();
        let out = tempfile::tempdir().unwrap();
        let err = merge_shards(&[dir.path().to_path_buf()], out.path()).unwrap_err();
        assert!(err.to_string().contains("holds no manifest-shard-*.csv"), "{err}");
        std::fs::write(dir.path().join("manifest-shard-0002-of-0002.csv"), "").unwrap();
        let err = merge_shards(&[dir.path().to_path_buf()], out.path()).unwrap_err();
        assert!(err.to_string().contains("manifest-shard-0002-of-0002.csv: cannot read the shard number"), "{err}");

        let dir = tempfile::tempdir().unwrap();
        write_shard(dir.path(), &spec_text(1), shard(0, 2), &[0]);
        std::fs::write(dir.path().join(shard(0, 2).summary_name()), "{\"records\": 1}").unwrap();
        let err = merge_shards(&[dir.path().to_path_buf()], out.path()).unwrap_err();
        assert!(err.to_string().contains("not a shard summary"), "{err}");
    }
}

//! The protocol-1 manifests of `docs/protocols/` name the records of the CWRU data set as they lie in its default
//! place (`../shared/data/cwru/`, seen from the project root), and, read from wherever `SPALL_CWRU_DIR` puts the
//! data set, cut the healthy record where `docs/results.md` says (first half for training, second half for testing).

mod shared_data;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use spall::domain::FaultLabel;
use spall::training::run::{load_windows, LoadOptions};

/// How the committed manifests name a record: relative to `docs/protocols/`, in the data set's default place.
const COMMITTED_PREFIX: &str = "../../../shared/data/cwru/";

/// The committed manifest `name` with its files moved into `cwru`, written into `dir`.
fn manifest_for(name: &str, cwru: &Path, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new("docs/protocols").join(name)).unwrap();
    let cwru = std::path::absolute(cwru).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let (file, rest) = line.split_once(',').unwrap();
        let record = file.strip_prefix(COMMITTED_PREFIX).unwrap_or_else(|| panic!("{name}: {file}"));
        out.push_str(&format!("{},{rest}\n", cwru.join(record).display()));
    }
    let path = dir.join(name);
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn protocol_1_manifests_split_the_healthy_record_in_time() {
    let Some(cwru) = shared_data::cwru() else { return };
    let dir = tempfile::tempdir().unwrap();
    let load = |name: &str| {
        let path = manifest_for(name, &cwru, dir.path());
        load_windows(&[path], &LoadOptions::default(), &AtomicBool::new(false)).unwrap()
    };
    for k in ["007", "014", "021"] {
        let train = load(&format!("cwru-p1-hold{k}-train.csv"));
        let test = load(&format!("cwru-p1-hold{k}-test.csv"));
        assert!(train.info.iter().chain(&test.info).all(|w| w.sample_rate.hz() == 12_000.0), "healthy decimated");
        let healthy = |set: &spall::training::run::LoadedSet| -> Vec<(String, f64)> {
            set.info.iter().filter(|w| w.label == FaultLabel::Healthy).map(|w| (w.group.clone(), w.start_s)).collect()
        };
        assert_eq!(healthy(&train), vec![("normal-a".to_string(), 0.0), ("normal-b".to_string(), 1.27)], "fold {k}");
        assert_eq!(healthy(&test), vec![("normal-test".to_string(), 2.541), ("normal-test".to_string(), 3.541)]);
        assert!(train.info.iter().all(|w| !w.group.ends_with(k) && w.label != FaultLabel::Ball), "fold {k}");
        assert!(test.info.iter().filter(|w| w.label != FaultLabel::Healthy).all(|w| w.group.ends_with(k)));
        assert_eq!(train.len(), 16 * 10 + 2, "fold {k}: 16 fault records of 10 whole seconds, 2 healthy windows");
        assert_eq!(test.bearing, Some(spall::bearing::BearingGeometry::preset("6205-cwru-de").unwrap()));
    }
}

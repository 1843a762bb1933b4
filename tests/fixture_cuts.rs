//! The cuts in `tests/fixtures/` (written by `tests/fixtures/make_cuts.py`) read as their manifest says, and, when
//! the shared data set is here, are exactly the first seconds of the records they were cut from.

mod shared_data;

use std::path::Path;

use spall::formats::manifest::Manifest;
use spall::formats::{read_recording, FileFormat, Layout, PaderbornDamage, ReadLimits, ReadOptions, Recording};

const CWRU_CUTS: &str = "tests/fixtures/cwru";
const PADERBORN_CUT: &str = "tests/fixtures/paderborn-layout/N15_M07_F10_KA99_1.mat";

/// Every cut with its manifest row's `cut_seconds`, read through the manifest.
fn cuts() -> Vec<(String, f64, Recording)> {
    let manifest = Manifest::load(&Path::new(CWRU_CUTS).join("MANIFEST.csv")).unwrap();
    assert_eq!(manifest.entries.len(), 5, "the cuts the tests read");
    manifest
        .entries
        .iter()
        .map(|entry| {
            let seconds: f64 = entry.metadata_value("cut_seconds").unwrap().parse().unwrap();
            let recording = manifest.load_recording(entry, &ReadLimits::default()).unwrap();
            (entry.file.clone(), seconds, recording)
        })
        .collect()
}

#[test]
fn every_cwru_cut_reads_as_a_cwru_record_of_its_stated_length() {
    for (file, seconds, recording) in cuts() {
        let rate = recording.sample_rate.unwrap().hz();
        assert_eq!(recording.samples.len() as f64, seconds * rate, "{file}");
        assert_eq!((recording.format, recording.layout), (FileFormat::Mat, Layout::Cwru), "{file}");
        assert!(recording.channel.ends_with("_DE_time"), "{file}: {}", recording.channel);
        assert!(recording.shaft_speed.is_some(), "{file}: the cut keeps its X<no>RPM");
        assert!(recording.samples.iter().all(|v| v.is_finite()), "{file}");
        // The file alone names its drive-end channel and speed, as the original does.
        let alone = read_recording(&Path::new(CWRU_CUTS).join(&file), &ReadOptions::default()).unwrap();
        assert_eq!((alone.channel, alone.samples), (recording.channel.clone(), recording.samples), "{file}");
        assert_eq!(alone.shaft_speed, recording.shaft_speed, "{file}");
    }
}

#[test]
fn every_cwru_cut_is_the_first_seconds_of_its_record() {
    let Some(cwru) = shared_data::cwru() else { return };
    for (file, _, cut) in cuts() {
        let original = read_recording(&cwru.join(&file), &ReadOptions::with_channel(&cut.channel)).unwrap();
        assert_eq!(cut.samples[..], original.samples[..cut.samples.len()], "{file}");
        assert_eq!(cut.shaft_speed, original.shaft_speed, "{file}");
    }
}

#[test]
fn the_paderborn_cut_keeps_the_layout_and_its_names() {
    let path = Path::new(PADERBORN_CUT);
    let rec = read_recording(path, &ReadOptions::default()).unwrap();
    assert_eq!((rec.layout, rec.channel.as_str()), (Layout::Paderborn, "vibration_1"));
    // An eighth of the 32,000 samples of the 0.5 s original at 64 kHz.
    assert_eq!(rec.samples.len(), 4_000);
    assert_eq!(rec.sample_rate.unwrap().hz(), 64_000.0);
    assert_eq!(rec.shaft_speed.unwrap().rpm(), 1500.0);
    assert_eq!((rec.torque_nm, rec.radial_load_n), (Some(0.7), Some(1000.0)));
    let bearing = rec.paderborn.clone().unwrap();
    assert_eq!((bearing.bearing_code.as_str(), bearing.damage), ("KA99", PaderbornDamage::OuterRace));
    let force = read_recording(path, &ReadOptions::with_channel("force")).unwrap();
    assert_eq!((force.samples.len(), force.sample_rate.unwrap().hz()), (250, 4_000.0));
}

#[test]
fn the_paderborn_cut_is_the_start_of_every_signal_of_its_file() {
    let Some(paderborn) = shared_data::paderborn() else { return };
    let original = paderborn.join("N15_M07_F10_KA99_1.mat");
    for channel in ["vibration_1", "force", "phase_current_1", "speed", "torque"] {
        let cut = read_recording(Path::new(PADERBORN_CUT), &ReadOptions::with_channel(channel)).unwrap();
        let whole = read_recording(&original, &ReadOptions::with_channel(channel)).unwrap();
        assert_eq!(cut.samples[..], whole.samples[..cut.samples.len()], "{channel}");
        assert_eq!(cut.samples.len() * 8, whole.samples.len(), "{channel}");
    }
}

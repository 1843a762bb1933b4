//! The numerics held against numpy/scipy, with the definitions in the goldens' `note`: always on the fixture cut of
//! one CWRU record (`tests/fixtures/golden/`, written by `tests/fixtures/make_golden.py` from
//! `tests/fixtures/cwru/12k_Drive_End_IR007_0_105.mat`), and on the whole record against the data set's own
//! goldens when the shared data set is here (`tests/shared_data`).

mod shared_data;

use std::path::Path;

use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::{envelope_spectrum, BandSelection, EnvelopeSpectrum};
use spall::features::BandParams;
use spall::formats::{read_recording, ReadOptions};

const RECORD: &str = "12k_Drive_End_IR007_0_105.mat";
const FIXTURE_RECORD_DIR: &str = "tests/fixtures/cwru";
const FIXTURE_GOLDEN_DIR: &str = "tests/fixtures/golden";

fn spectrum_of(record: &Path) -> EnvelopeSpectrum {
    let recording = read_recording(record, &ReadOptions::with_channel("X105_DE_time")).unwrap();
    let shaft = ShaftSpeed::from_rpm(1797.0).unwrap();
    envelope_spectrum(&recording.samples, SampleRate::new(12_000.0).unwrap(), shaft, &BandSelection::WholeBand).unwrap()
}

/// Every bin of the envelope spectrum of `record` against `golden_dir`'s CSV.
fn envelope_spectrum_matches_numpy_at_every_bin(record: &Path, golden_dir: &Path, bins: usize) {
    let spectrum = spectrum_of(record);
    let text = std::fs::read_to_string(golden_dir.join("envelope_IR007_0_105.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|line| line.split(',').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    assert_eq!(rows.len(), bins, "bins of the golden CSV");
    assert_eq!(rows.len(), spectrum.amplitude.len(), "bin count");
    let peak = spectrum.amplitude.iter().fold(0.0f64, |m, &a| m.max(a));
    // Bin 0 is the DC of an envelope whose mean was removed: zero, but for rounding, which numpy's and spall's sums
    // round differently (1.6e-16 against 2.2e-17 on the cut); on both sides it must be rounding, not a DC left in.
    assert!(spectrum.amplitude[0] <= 1e-14 * peak && rows[0][2] <= 1e-14 * peak, "bin 0 is not zero to rounding");
    let mut worst = 0.0f64;
    for (bin, row) in rows.iter().enumerate() {
        let diff = (spectrum.normalised[bin] - row[3]).abs();
        worst = worst.max(diff);
        assert!(diff <= 1e-9, "bin {bin}: normalised {} vs numpy {}", spectrum.normalised[bin], row[3]);
        // The CSV keeps 11 significant digits; the axes and raw amplitude must agree to that precision.
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
        assert!(bin == 0 || rel(spectrum.frequency_hz(bin), row[0]) < 1e-9, "bin {bin} frequency");
        assert!(bin == 0 || rel(spectrum.order(bin), row[1]) < 1e-9, "bin {bin} order");
        let amplitude_diff = (spectrum.amplitude[bin] - row[2]).abs();
        assert!(bin == 0 || amplitude_diff <= 1e-10 * row[2].abs().max(1e-6), "bin {bin} amplitude");
    }
    eprintln!("{}: largest normalised difference from numpy over {bins} bins: {worst:e}", record.display());
}

/// The encoder's features of `record` for each of the golden JSON's settings.
fn encoder_reproduces_the_golden_features(record: &Path, golden_dir: &Path) {
    let spectrum = spectrum_of(record);
    let text = std::fs::read_to_string(golden_dir.join("features_IR007_0_105.json")).unwrap();
    let golden: serde_json::Value = serde_json::from_str(&text).unwrap();
    let sets = golden["features"].as_object().unwrap();
    assert_eq!(sets.len(), 3);
    for (key, values) in sets {
        // Keys read `span=0.48,n=44,overlap=-1.0`.
        let field = |name: &str| -> f64 {
            key.split(',').find_map(|kv| kv.strip_prefix(&format!("{name}="))).unwrap().parse().unwrap()
        };
        let encoder = BandParams::new(field("span"), field("n") as usize, field("overlap")).check().unwrap();
        let features = encoder.encode(&spectrum).unwrap().features;
        let want: Vec<f64> = values.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(features.len(), want.len(), "{key}");
        for (i, (got, want)) in features.iter().zip(&want).enumerate() {
            assert!((got - want).abs() <= 1e-9, "{key}: feature {i}: {got} vs {want}");
        }
    }
}

#[test]
fn the_cut_envelope_spectrum_matches_numpy_at_every_bin() {
    let record = Path::new(FIXTURE_RECORD_DIR).join(RECORD);
    // 2 s at 12 kHz: 24,000 samples, 12,001 one-sided bins.
    envelope_spectrum_matches_numpy_at_every_bin(&record, Path::new(FIXTURE_GOLDEN_DIR), 12_001);
}

#[test]
fn the_encoder_reproduces_the_cut_golden_features() {
    encoder_reproduces_the_golden_features(&Path::new(FIXTURE_RECORD_DIR).join(RECORD), Path::new(FIXTURE_GOLDEN_DIR));
}

#[test]
fn the_whole_record_envelope_spectrum_matches_numpy_at_every_bin() {
    let Some(cwru) = shared_data::cwru() else { return };
    let Some(golden) = shared_data::golden() else { return };
    envelope_spectrum_matches_numpy_at_every_bin(&cwru.join(RECORD), &golden, 60_633);
}

#[test]
fn the_encoder_reproduces_the_whole_record_golden_features() {
    let Some(cwru) = shared_data::cwru() else { return };
    let Some(golden) = shared_data::golden() else { return };
    encoder_reproduces_the_golden_features(&cwru.join(RECORD), &golden);
}

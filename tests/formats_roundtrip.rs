//! Writers and readers agree: what the `.npy`, WAV and CSV writers write reads back (through files, so detection
//! by magic and by extension is exercised), over many sizes of seeded random signals; and a Paderborn file of the
//! real files' size (a 4 s record at 64 kHz, several channels, zlib-compressed) reads with its metadata.

mod formats_common;

use formats_common::{Mat, MATLAB_HEADER};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::domain::SampleRate;
use spall::formats::csv_signal::write_csv;
use spall::formats::npy::{write_npy, NpyDtype};
use spall::formats::wav::write_wav_f32;
use spall::formats::{
    read_recording, read_recording_bytes, FileFormat, FormatError, PaderbornDamage, ReadLimits, ReadOptions,
};

const SIZES: [usize; 7] = [1, 2, 3, 7, 64, 1000, 4097];

fn random_signal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-6..3))).collect()
}

fn assert_same(n: usize, what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what} size {n}: length");
    if let Some(i) = got.iter().zip(want).position(|(a, b)| a != b) {
        panic!("{what} size {n}: first difference at {i}: {} != {}", got[i], want[i]);
    }
}

#[test]
fn writers_round_trip_through_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let rate = SampleRate::new(25_600.0).unwrap();
    for n in SIZES {
        let signal = random_signal(&mut rng, n);
        let as_f32: Vec<f64> = signal.iter().map(|&x| f64::from(x as f32)).collect();

        // Extensions that lie: detection goes by magic bytes for WAV and .npy.
        let npy64 = dir.path().join(format!("s{n}.dat"));
        write_npy(&npy64, &signal, NpyDtype::F64).unwrap();
        let rec = read_recording(&npy64, &ReadOptions::default()).unwrap();
        assert_eq!(rec.format, FileFormat::Npy);
        assert_same(n, "npy f64", &rec.samples, &signal);

        let npy32 = dir.path().join(format!("s{n}_32.npy"));
        write_npy(&npy32, &signal, NpyDtype::F32).unwrap();
        assert_same(n, "npy f32", &read_recording(&npy32, &ReadOptions::default()).unwrap().samples, &as_f32);

        let wav = dir.path().join(format!("s{n}.bin"));
        write_wav_f32(&wav, &signal, rate).unwrap();
        let rec = read_recording(&wav, &ReadOptions::default()).unwrap();
        assert_eq!((rec.format, rec.sample_rate), (FileFormat::Wav, Some(rate)));
        assert_same(n, "wav f32", &rec.samples, &as_f32);

        let csv = dir.path().join(format!("s{n}.csv"));
        write_csv(&csv, "accel_g", &signal).unwrap();
        let rec = read_recording(&csv, &ReadOptions::with_channel("accel_g")).unwrap();
        assert_eq!((rec.format, rec.channel.as_str()), (FileFormat::Csv, "accel_g"));
        assert_same(n, "csv", &rec.samples, &signal);
        assert_eq!(rec.source, csv);
    }
}

#[test]
fn paderborn_file_of_real_size_reads_with_its_metadata() {
    let mat = Mat::LE;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let long = 256_000;
    let entry = |name: &str, n: usize, raster: &str, rng: &mut ChaCha8Rng| -> (Vec<Vec<u8>>, Vec<f64>) {
        let data = random_signal(rng, n);
        let fields = vec![
            mat.chars("", name),
            mat.chars("", "double"),
            mat.doubles("", &data),
            mat.chars("", "V"),
            mat.chars("", raster),
        ];
        (fields, data)
    };
    let mut entries = Vec::new();
    let mut vibration = Vec::new();
    for (name, n, raster) in [
        ("force", 16_000, "Mech_4kHz"),
        ("phase_current_1", long, "HostService"),
        ("phase_current_2", long, "HostService"),
        ("speed", 16_000, "Mech_4kHz"),
        ("temp_2_bearing_module", 4, "Temp_1Hz"),
        ("torque", 16_000, "Mech_4kHz"),
        ("vibration_1", long, "HostService"),
    ] {
        let (fields, data) = entry(name, n, raster, &mut rng);
        if name == "vibration_1" {
            vibration = data;
        }
        entries.push(fields);
    }
    let y = mat.structure("", &["Name", "Type", "Data", "Unit", "Raster"], &entries);
    let top = mat.structure(
        "N09_M01_F04_KB23_5",
        &["Info", "X", "Y", "Description"],
        &[vec![mat.chars("", "made in a test"), mat.doubles("", &[0.0]), y, mat.chars("", "")]],
    );
    let bytes = mat.file(MATLAB_HEADER, &[mat.compressed(&top)]);
    assert!(bytes.len() > 6_000_000, "{} bytes", bytes.len());
    // Uploaded under another name: the metadata comes from the struct's name.
    let rec = read_recording_bytes("upload.mat", &bytes, &ReadOptions::default()).unwrap();
    assert_same(long, "vibration_1", &rec.samples, &vibration);
    assert_eq!(rec.duration_s(), Some(4.0));
    assert_eq!(rec.shaft_speed.unwrap().rpm(), 900.0);
    assert_eq!((rec.torque_nm, rec.radial_load_n), (Some(0.1), Some(400.0)));
    let bearing = rec.paderborn.unwrap();
    assert_eq!((bearing.bearing_code.as_str(), bearing.damage), ("KB23", PaderbornDamage::OuterAndInner));
    assert_eq!(bearing.measurement, 5);
    // Damage on both rings has no four-class label.
    assert_eq!(rec.label_hint, None);
}

#[test]
fn non_finite_and_empty_signals_are_refused_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let rate = SampleRate::new(1000.0).unwrap();
    for (i, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY].into_iter().enumerate() {
        let signal = [0.0, 1.0, bad, 2.0];
        let paths = [
            dir.path().join(format!("{i}.npy")),
            dir.path().join(format!("{i}.wav")),
            dir.path().join(format!("{i}.csv")),
        ];
        write_npy(&paths[0], &signal, NpyDtype::F64).unwrap();
        write_wav_f32(&paths[1], &signal, rate).unwrap();
        write_csv(&paths[2], "g", &signal).unwrap();
        for path in &paths {
            let err = read_recording(path, &ReadOptions::default()).unwrap_err();
            assert!(matches!(err, FormatError::NonFiniteSample { index: 2, .. }), "{}: {err}", path.display());
        }
    }
    let empty = [dir.path().join("e.npy"), dir.path().join("e.wav"), dir.path().join("e.csv")];
    write_npy(&empty[0], &[], NpyDtype::F32).unwrap();
    write_wav_f32(&empty[1], &[], rate).unwrap();
    write_csv(&empty[2], "g", &[]).unwrap();
    for path in &empty {
        let err = read_recording(path, &ReadOptions::default()).unwrap_err();
        assert!(matches!(err, FormatError::EmptySignal { .. }), "{}: {err}", path.display());
    }
}

#[test]
fn files_over_the_size_limit_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.npy");
    write_npy(&path, &[0.5; 1000], NpyDtype::F64).unwrap();
    let limits = ReadLimits { max_file_bytes: 4096, ..ReadLimits::default() };
    let err = read_recording(&path, &ReadOptions { channel: None, limits }).unwrap_err();
    assert!(matches!(err, FormatError::LimitExceeded { declared: 8128, limit: 4096, .. }), "{err}");
    assert!(err.to_string().contains("big.npy"), "{err}");
}

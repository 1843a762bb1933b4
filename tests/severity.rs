//! Severity: velocity r.m.s. by frequency-domain integration against closed forms (sines of known velocity,
//! `v = a / (2 pi f)`), against a slow direct DFT of the same estimator, and against scipy on a real CWRU cut.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::domain::SampleRate;
use spall::severity::{AccelerationUnit, IsoGroup, SeverityParams, Zone, ISO_BAND_HZ, ISO_NOTE, MAX_SEGMENT_SAMPLES};

const TAU: f64 = std::f64::consts::TAU;

fn velocity_mm_s(acceleration: &[f64], fs: f64, unit: AccelerationUnit) -> f64 {
    let analysis = SeverityParams::new(unit).check().unwrap();
    analysis.run(acceleration, SampleRate::new(fs).unwrap()).unwrap().velocity_rms_mm_s
}

/// `amplitude * sin(2 pi f t + phase)` plus seeded white noise of r.m.s. `noise_rms`.
fn sine(fs: f64, n: usize, f: f64, amplitude: f64, noise_rms: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phase = rng.random_range(0.0..TAU);
    let noise_half_width = noise_rms * 3f64.sqrt();
    (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            amplitude * (TAU * f * t + phase).sin() + noise_half_width * rng.random_range(-1.0..1.0)
        })
        .collect()
}

/// Velocity r.m.s. of `amplitude * sin(2 pi f t)` m/s², in mm/s.
fn closed_form_mm_s(amplitude_m_s2: f64, f: f64) -> f64 {
    amplitude_m_s2 / (TAU * f) / 2f64.sqrt() * 1000.0
}

/// Tones anywhere inside the band, three bins or more from its edges, at several rates and record lengths, in
/// seeded noise: within 1 % of the closed form. (The noise, 1 % of the tone's acceleration spread over the whole
/// band up to Nyquist, adds under 0.01 % of the tone's velocity.)
#[test]
fn sines_inside_the_band_have_their_closed_form_velocity() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst: f64 = 0.0;
    for fs in [2_500.0, 5_120.0, 12_000.0, 48_000.0] {
        for duration_s in [0.5, 1.3, 7.0] {
            let n = (fs * duration_s) as usize;
            let df = fs / n as f64;
            let mut frequencies = vec![ISO_BAND_HZ[0] + 3.0 * df, ISO_BAND_HZ[1] - 3.0 * df, 60.0, 157.3];
            frequencies.extend((0..4).map(|_| rng.random_range(ISO_BAND_HZ[0] + 3.0 * df..ISO_BAND_HZ[1] - 3.0 * df)));
            for (k, &f) in frequencies.iter().enumerate() {
                let amplitude = rng.random_range(0.1..50.0);
                let x = sine(fs, n, f, amplitude, 0.01 * amplitude, k as u64);
                let got = velocity_mm_s(&x, fs, AccelerationUnit::MetresPerSecondSquared);
                let expected = closed_form_mm_s(amplitude, f);
                let error = (got / expected - 1.0).abs();
                worst = worst.max(error);
                assert!(error < 0.01, "{f} Hz at {fs} Hz for {duration_s} s: {got} mm/s, expected {expected}");
            }
        }
    }
    eprintln!("worst relative error inside the band: {worst:.2e}");
}

/// A tone with a whole number of cycles falls on one bin, and the Hann window spreads it over that bin (power 1/4
/// of the window's 3/8) and its two neighbours (1/16 each). Inside the band all three count; on an edge the one
/// outside does not. Each case's exact share, with each bin's own 1/f^2, is checked without noise.
#[test]
fn bin_centred_tones_on_and_beside_the_edges_keep_their_exact_share() {
    for (fs, n) in [(12_000.0, 24_000), (2_500.0, 5_000), (48_000.0, 96_000)] {
        let df = fs / n as f64;
        let share = |f: f64, below: bool, above: bool| {
            let side = |g: f64| 0.0625 * (f / g).powi(2);
            ((0.25 + if below { side(f - df) } else { 0.0 } + if above { side(f + df) } else { 0.0 }) / 0.375).sqrt()
        };
        for (f, expected_share) in [
            (ISO_BAND_HZ[0], share(ISO_BAND_HZ[0], false, true)),
            (ISO_BAND_HZ[1], share(ISO_BAND_HZ[1], true, false)),
            (ISO_BAND_HZ[0] + df, share(ISO_BAND_HZ[0] + df, true, true)),
            (ISO_BAND_HZ[1] - df, share(ISO_BAND_HZ[1] - df, true, true)),
            (250.0, share(250.0, true, true)),
        ] {
            let x = sine(fs, n, f, 3.0, 0.0, 1);
            let got = velocity_mm_s(&x, fs, AccelerationUnit::MetresPerSecondSquared);
            let expected = closed_form_mm_s(3.0, f) * expected_share;
            assert!((got / expected - 1.0).abs() < 1e-9, "{f} Hz at {fs} Hz: {got} mm/s, expected {expected}");
        }
        // On the edge a tone keeps about 5/6 of its power.
        assert!((share(ISO_BAND_HZ[0], false, true) - (5.0f64 / 6.0).sqrt()).abs() < 0.01);
    }
}

/// Tones outside the band, five bins or more from an edge and anywhere between bins, leave under 0.5 % of their
/// velocity in it (the Hann window's skirt; three bins out it is about 2 %).
#[test]
fn sines_outside_the_band_are_left_out() {
    for (fs, duration_s) in [(5_120.0, 2.0), (12_000.0, 1.0), (48_000.0, 0.5)] {
        let n = (fs * duration_s) as usize;
        let df = fs / n as f64;
        let mut frequencies = vec![ISO_BAND_HZ[1] + 5.0 * df, 2_000.0];
        frequencies.extend(
            [3.0, ISO_BAND_HZ[0] - 5.0 * df].into_iter().filter(|&f| f > 0.0 && f <= ISO_BAND_HZ[0] - 5.0 * df),
        );
        for base in frequencies {
            for eighth in 0..8 {
                let f = base + if base < ISO_BAND_HZ[0] { -1.0 } else { 1.0 } * eighth as f64 / 8.0 * df;
                let x = sine(fs, n, f, 5.0, 0.0, eighth);
                let got = velocity_mm_s(&x, fs, AccelerationUnit::MetresPerSecondSquared);
                let tone = closed_form_mm_s(5.0, f);
                assert!(got < 5e-3 * tone, "{f} Hz at {fs} Hz: {got} mm/s of the tone's {tone}");
            }
        }
    }
}

/// Peak and r.m.s. acceleration are of the record as given (mean removed); a record in g gives 9.80665 times the
/// velocity of the same numbers in m/s², and its acceleration in g.
#[test]
fn units_scale_velocity_and_acceleration_stays_in_the_records_unit() {
    let fs = 12_000.0;
    let x: Vec<f64> = sine(fs, 24_000, 120.0, 0.8, 0.0, 5).into_iter().map(|v| v + 0.3).collect();
    let rate = SampleRate::new(fs).unwrap();
    let in_g = SeverityParams::new(AccelerationUnit::G).check().unwrap().run(&x, rate).unwrap();
    let in_si = SeverityParams::new(AccelerationUnit::MetresPerSecondSquared).check().unwrap().run(&x, rate).unwrap();
    assert!((in_g.velocity_rms_mm_s / in_si.velocity_rms_mm_s - 9.80665).abs() < 1e-9);
    assert!((in_g.acceleration_rms - 0.8 / 2f64.sqrt()).abs() < 1e-6, "{in_g:?}");
    assert!((in_g.acceleration_peak - 0.8).abs() < 1e-3, "{in_g:?}");
    assert_eq!(in_g.acceleration_rms, in_si.acceleration_rms);
    assert_eq!((in_g.unit, in_g.band_hz, in_g.note), (AccelerationUnit::G, ISO_BAND_HZ, ISO_NOTE));
    assert_eq!((in_g.zone, in_g.zone_limits_mm_s, in_g.iso_group), (None, None, None));
}

/// A machine group gives the zone and the limits it was read against: 120 Hz at 0.8 g is 7.36 mm/s.
#[test]
fn a_machine_group_gives_the_zone_and_its_limits() {
    let fs = 12_000.0;
    let x = sine(fs, 24_000, 120.0, 0.8, 0.0, 5);
    let rate = SampleRate::new(fs).unwrap();
    let expected = closed_form_mm_s(0.8 * 9.80665, 120.0);
    assert!((expected - 7.36).abs() < 0.01);
    for (group, zone) in [
        (IsoGroup::LargeRigid, Zone::D),
        (IsoGroup::LargeFlexible, Zone::C),
        (IsoGroup::MediumRigid, Zone::D),
        (IsoGroup::MediumFlexible, Zone::D),
    ] {
        let s = SeverityParams::new(AccelerationUnit::G).iso_group(Some(group)).check().unwrap().run(&x, rate).unwrap();
        assert!((s.velocity_rms_mm_s / expected - 1.0).abs() < 0.01);
        assert_eq!(
            (s.zone, s.zone_limits_mm_s, s.iso_group),
            (Some(zone), Some(group.zone_limits_mm_s()), Some(group))
        );
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["iso_group"], group.number());
        assert_eq!(json["unit"], "g");
        assert_eq!(json["zone"], format!("{zone:?}"));
    }
    // Ten times weaker: 0.736 mm/s is zone A for every group.
    let weak: Vec<f64> = x.iter().map(|v| v / 10.0).collect();
    for group in IsoGroup::ALL {
        let s =
            SeverityParams::new(AccelerationUnit::G).iso_group(Some(group)).check().unwrap().run(&weak, rate).unwrap();
        assert_eq!(s.zone, Some(Zone::A));
    }
}

/// A record longer than one segment is averaged over segments: still the closed form.
#[test]
fn records_longer_than_a_segment_are_averaged_over_segments() {
    let fs = 20_000.0;
    let n = 2 * MAX_SEGMENT_SAMPLES + 12_345;
    let x = sine(fs, n, 83.0, 2.0, 0.02, 9);
    let got = velocity_mm_s(&x, fs, AccelerationUnit::MetresPerSecondSquared);
    let expected = closed_form_mm_s(2.0, 83.0);
    assert!((got / expected - 1.0).abs() < 1e-3, "{got} vs {expected}");
}

/// The slow, obviously right estimator: the Hann-windowed DFT summed bin by bin, `sum |A_k|^2 / (2 pi f_k)^2`.
fn direct_dft_velocity_mm_s(x: &[f64], fs: f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n).map(|i| 0.5 - 0.5 * (TAU * i as f64 / n as f64).cos()).collect();
    let y: Vec<f64> = x.iter().zip(&w).map(|(v, w)| (v - mean) * w).collect();
    let window_power = w.iter().map(|w| w * w).sum::<f64>() / n as f64;
    let df = fs / n as f64;
    let mut sum = 0.0;
    for k in 1..=n / 2 {
        let f = k as f64 * df;
        if !(ISO_BAND_HZ[0]..=ISO_BAND_HZ[1]).contains(&f) {
            continue;
        }
        let (mut re, mut im) = (0.0, 0.0);
        for (i, &v) in y.iter().enumerate() {
            let angle = TAU * ((k * i) % n) as f64 / n as f64;
            re += v * angle.cos();
            im -= v * angle.sin();
        }
        let one_sided = if 2 * k == n { 1.0 } else { 2.0 };
        sum += one_sided * (re * re + im * im) / (TAU * f).powi(2);
    }
    (sum / (n as f64 * n as f64 * window_power)).sqrt() * 1000.0
}

/// The FFT path equals the direct DFT over many record lengths (odd, even, prime), seeded random records.
#[test]
fn the_fft_path_matches_a_direct_dft_over_many_lengths() {
    let fs = 2_500.0;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut lengths: Vec<usize> = vec![1_250, 1_251, 1_259, 1_280, 2_048, 2_003];
    lengths.extend((0..14).map(|_| rng.random_range(1_250..2_600)));
    for n in lengths {
        let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0) + 0.2).collect();
        let fast = velocity_mm_s(&x, fs, AccelerationUnit::MetresPerSecondSquared);
        let slow = direct_dft_velocity_mm_s(&x, fs);
        assert!((fast / slow - 1.0).abs() < 1e-9, "n = {n}: fast {fast}, direct {slow}");
    }
}

/// The shipped answers' CWRU cut against scipy's periodogram (same estimator, scipy's code), and against the
/// time-domain route the script also records (a Butterworth band-pass and trapezoidal integration).
/// `python3 tests/fixtures/severity/velocity_scipy.py > tests/fixtures/severity/ir007_0_105_0s_2s.json` rewrites it.
#[test]
fn a_cwru_cut_agrees_with_scipy() {
    let golden: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("tests/fixtures/severity/ir007_0_105_0s_2s.json").unwrap())
            .unwrap();
    let record = std::path::Path::new("tests/fixtures/answers").join(golden["record"].as_str().unwrap());
    let samples = spall::formats::read_recording(&record, &Default::default()).unwrap().samples;
    assert_eq!(samples.len() as u64, golden["samples"].as_u64().unwrap());
    let fs = golden["sample_rate_hz"].as_f64().unwrap();
    let s =
        SeverityParams::new(AccelerationUnit::G).check().unwrap().run(&samples, SampleRate::new(fs).unwrap()).unwrap();
    let close = |got: f64, key: &str, tolerance: f64| {
        let want = golden[key].as_f64().unwrap();
        assert!((got / want - 1.0).abs() < tolerance, "{key}: spall {got}, scipy {want}");
    };
    close(s.velocity_rms_mm_s, "velocity_rms_mm_s", 1e-9);
    close(s.acceleration_rms, "acceleration_rms", 1e-12);
    close(s.acceleration_peak, "acceleration_peak", 1e-12);
    // A different route to the same quantity (filter skirts, integration): within 1 %.
    close(s.velocity_rms_mm_s, "time_domain_velocity_rms_mm_s", 0.01);
}

//! The shaft speed estimator (`dsp::speed`) on seeded synthetic harmonics, its refinement against a brute-force DFT
//! comb, its drift check, its errors, `spall speed` as a user runs it, and (when the data set is here) every real
//! CWRU record.

use std::f64::consts::TAU;
use std::path::PathBuf;
use std::process::{Command, Output};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::FftPlanCache;
use spall::dsp::{
    estimate_shaft_speed, estimate_shaft_speed_from_rfft, estimate_speed_drift, SpeedError, SpeedEstimate,
    SpeedEstimatorParams, SpeedEstimatorValidParams, SpeedPrior,
};

const FS_HZ: f64 = 12_000.0;

/// The prior the CWRU measurement uses: the shipped model's training range (1725-1802 rpm) widened by 10 %.
fn cwru_prior() -> SpeedPrior {
    SpeedPrior::from_rpm(1724.96, 1802.31).unwrap().widened(0.10).unwrap()
}

fn rate() -> SampleRate {
    SampleRate::new(FS_HZ).unwrap()
}

/// A tone: frequency, amplitude, phase.
#[derive(Debug, Clone, Copy)]
struct Tone {
    hz: f64,
    amplitude: f64,
    phase: f64,
}

/// Harmonics `harmonics` of `f0_hz` with amplitudes `1 / sqrt(h)` and random phases.
fn shaft_tones(f0_hz: f64, harmonics: impl IntoIterator<Item = usize>, rng: &mut ChaCha8Rng) -> Vec<Tone> {
    harmonics
        .into_iter()
        .map(|h| Tone { hz: h as f64 * f0_hz, amplitude: 1.0 / (h as f64).sqrt(), phase: rng.random_range(0.0..TAU) })
        .collect()
}

/// `n` samples of `tones` plus white Gaussian noise of standard deviation `noise`.
fn record(tones: &[Tone], n: usize, fs_hz: f64, noise: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let normal = Normal::new(0.0, noise.max(f64::MIN_POSITIVE)).unwrap();
    (0..n)
        .map(|i| {
            let t = i as f64 / fs_hz;
            let signal: f64 = tones.iter().map(|tone| tone.amplitude * (TAU * tone.hz * t + tone.phase).sin()).sum();
            signal + if noise > 0.0 { normal.sample(rng) } else { 0.0 }
        })
        .collect()
}

fn estimate(samples: &[f64], prior: SpeedPrior) -> SpeedEstimate {
    estimate_shaft_speed(samples, rate(), prior, &SpeedEstimatorValidParams::default()).unwrap()
}

fn relative_error(estimate: &SpeedEstimate, truth_hz: f64) -> f64 {
    (estimate.speed.hz() - truth_hz) / truth_hz
}

/// A speed drawn uniformly inside the CWRU prior, away from its edges by 1 %.
fn speed_in_prior(rng: &mut ChaCha8Rng) -> f64 {
    let prior = cwru_prior();
    rng.random_range(prior.low().hz() * 1.01..prior.high().hz() * 0.99)
}

#[test]
fn known_speed_in_noise_over_many_seeds() {
    // 15 harmonics of unit-ish amplitude in noise of standard deviation 3: in a 1 s spectrum each harmonic stands
    // 13-25 dB above the noise floor, a time signal in which the shaft is hard to see by eye (SNR about -12 dB).
    let mut worst: f64 = 0.0;
    for seed in 0..40 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f0 = speed_in_prior(&mut rng);
        let tones = shaft_tones(f0, 1..=15, &mut rng);
        let x = record(&tones, 12_000, FS_HZ, 3.0, &mut rng);
        let e = estimate(&x, cwru_prior());
        let error = relative_error(&e, f0);
        assert!(error.abs() < 5e-4, "seed {seed}: {f0} Hz estimated as {} Hz ({e:?})", e.speed.hz());
        assert!(e.confident, "seed {seed}: {e:?}");
        worst = worst.max(error.abs());
    }
    eprintln!("worst relative error over 40 seeds: {worst:.2e}");
}

#[test]
fn missing_fundamental_is_not_read_as_its_octave() {
    // Harmonics 2-16 only, and a prior from 0.7x to 2.4x the speed: twice the speed is inside it and explains every
    // line there is; the octave guard must come back down.
    for seed in 0..30 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let f0 = rng.random_range(22.0..32.0);
        let tones = shaft_tones(f0, 2..=16, &mut rng);
        let x = record(&tones, 12_000, FS_HZ, 1.0, &mut rng);
        let prior = SpeedPrior::from_rpm(f0 * 60.0 * 0.7, f0 * 60.0 * 2.4).unwrap();
        let e = estimate(&x, prior);
        assert!(relative_error(&e, f0).abs() < 5e-4, "seed {seed}: {f0} Hz estimated as {} Hz ({e:?})", e.speed.hz());
        assert!(e.confident, "seed {seed}: {e:?}");
    }
}

#[test]
fn a_true_double_speed_is_not_halved() {
    // All harmonics present and a prior reaching down to half the speed: the guard must not go down.
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
        // Away from the 50 and 60 Hz supply lines, whose harmonics are masked (see the next test).
        let f0 = rng.random_range(36.0..47.0);
        let tones = shaft_tones(f0, 1..=12, &mut rng);
        let x = record(&tones, 12_000, FS_HZ, 1.0, &mut rng);
        let prior = SpeedPrior::from_rpm(f0 * 60.0 * 0.4, f0 * 60.0 * 1.2).unwrap();
        let e = estimate(&x, prior);
        assert!(relative_error(&e, f0).abs() < 5e-4, "seed {seed}: {f0} Hz estimated as {} Hz ({e:?})", e.speed.hz());
    }
}

#[test]
fn a_shaft_on_the_supply_frequency_is_not_confidently_wrong() {
    // A 2-pole motor at no load: 1x within 0.2 % of 50 Hz, every harmonic inside the supply mask.
    for seed in 0..10 {
        let mut rng = ChaCha8Rng::seed_from_u64(250 + seed);
        let f0 = rng.random_range(49.9..50.1);
        let x = record(&shaft_tones(f0, 1..=12, &mut rng), 12_000, FS_HZ, 1.0, &mut rng);
        let e = estimate(&x, SpeedPrior::from_rpm(2400.0, 3300.0).unwrap());
        assert!(!e.confident || relative_error(&e, f0).abs() < 1e-3, "seed {seed}: {f0} Hz: {e:?}");
    }
}

#[test]
fn strong_non_shaft_lines_do_not_win() {
    // A bearing-like line at 4.93 orders 30 times stronger than any harmonic, its harmonic at 9.86, a resonance
    // tone at 3 kHz, and the supply at 60 and 120 Hz (close to 2x and 4x at this speed) 10 times stronger.
    for seed in 0..30 {
        let mut rng = ChaCha8Rng::seed_from_u64(300 + seed);
        let f0 = speed_in_prior(&mut rng);
        let mut tones = shaft_tones(f0, 1..=12, &mut rng);
        for (hz, amplitude) in [(4.93 * f0, 30.0), (9.86 * f0, 10.0), (3000.0, 50.0), (60.0, 10.0), (120.0, 10.0)] {
            tones.push(Tone { hz, amplitude, phase: rng.random_range(0.0..TAU) });
        }
        let x = record(&tones, 12_000, FS_HZ, 1.0, &mut rng);
        let e = estimate(&x, cwru_prior());
        assert!(relative_error(&e, f0).abs() < 1e-3, "seed {seed}: {f0} Hz estimated as {} Hz ({e:?})", e.speed.hz());
    }
}

#[test]
fn short_and_long_records() {
    // 0.4 s holds 10 revolutions at the prior's low end; the error bound shrinks with the record's resolution.
    for (seconds, bound) in [(0.4, 2.5e-3), (1.0, 5e-4), (4.0, 1.5e-4), (10.0, 5e-5)] {
        for seed in 0..8 {
            let mut rng = ChaCha8Rng::seed_from_u64(400 + seed);
            let f0 = speed_in_prior(&mut rng);
            let tones = shaft_tones(f0, 1..=15, &mut rng);
            let x = record(&tones, (seconds * FS_HZ) as usize, FS_HZ, 1.0, &mut rng);
            let e = estimate(&x, cwru_prior());
            let error = relative_error(&e, f0);
            assert!(error.abs() < bound, "{seconds} s, seed {seed}: {f0} Hz estimated as {} Hz", e.speed.hz());
        }
    }
}

#[test]
fn speeds_at_the_edges_of_the_prior() {
    let prior = cwru_prior();
    for (i, f0) in [prior.low().hz(), prior.low().hz() * 1.002, prior.high().hz() * 0.998, prior.high().hz()]
        .into_iter()
        .enumerate()
    {
        let mut rng = ChaCha8Rng::seed_from_u64(500 + i as u64);
        let tones = shaft_tones(f0, 1..=15, &mut rng);
        let x = record(&tones, 12_000, FS_HZ, 1.0, &mut rng);
        let e = estimate(&x, prior);
        assert!(relative_error(&e, f0).abs() < 5e-4, "{f0} Hz estimated as {} Hz ({e:?})", e.speed.hz());
        assert!(e.speed.hz() >= prior.low().hz() && e.speed.hz() <= prior.high().hz());
    }
}

#[test]
fn noise_alone_is_not_confident() {
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(600 + seed);
        let x = record(&[], 12_000, FS_HZ, 1.0, &mut rng);
        let e = estimate(&x, cwru_prior());
        assert!(!e.confident, "seed {seed}: {e:?}");
    }
}

/// `|sum_t w_t (x_t - mean) e^{-i 2 pi f t / fs}|` under the periodic Hann window: the spectrum evaluated directly at
/// one frequency, no FFT, no interpolation.
fn hann_dtft_magnitude(x: &[f64], fs_hz: f64, hz: f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let (mut re, mut im) = (0.0, 0.0);
    let step = TAU * hz / fs_hz;
    for (t, &v) in x.iter().enumerate() {
        let w = 0.5 * (1.0 - (TAU * t as f64 / n as f64).cos());
        let (s, c) = (step * t as f64).sin_cos();
        re += w * (v - mean) * c;
        im -= w * (v - mean) * s;
    }
    (re * re + im * im).sqrt()
}

/// The harmonic-sum comb `sum_h |X(h f)|^2` maximised over `f` by brute force: a grid of 21 points over
/// `centre +- half_width`, then around its best point on a grid 10 times finer, five times over
/// (a resolution of `half_width / 10^5`).
fn brute_force_comb_speed(x: &[f64], fs_hz: f64, harmonics: usize, centre: f64, half_width: f64) -> f64 {
    let comb = |f: f64| -> f64 { (1..=harmonics).map(|h| hann_dtft_magnitude(x, fs_hz, h as f64 * f).powi(2)).sum() };
    let (mut best, mut width) = (centre, half_width);
    for _ in 0..5 {
        let step = width / 10.0;
        best = (-10..=10).map(|i| best + i as f64 * step).max_by(|a, b| comb(*a).total_cmp(&comb(*b))).unwrap();
        width = step;
    }
    best
}

#[test]
fn refinement_matches_a_brute_force_dft_comb_over_many_sizes() {
    // The comb's maximum is the least-squares speed of equal-noise harmonics (the maximum-likelihood estimate for
    // harmonics in white noise); with every harmonic well above the noise the estimator's refinement must find the
    // same speed to a small fraction of a bin over its top harmonic, whatever the record length (odd, even, prime).
    let harmonics = 10;
    let mut worst_bins: f64 = 0.0;
    for (i, n) in [4_001, 4_096, 5_003, 7_919, 9_000, 12_000, 12_007, 16_384].into_iter().enumerate() {
        for seed in 0..2 {
            let mut rng = ChaCha8Rng::seed_from_u64(700 + 10 * i as u64 + seed);
            let f0 = speed_in_prior(&mut rng);
            let tones: Vec<Tone> = (1..=harmonics)
                .map(|h| Tone { hz: h as f64 * f0, amplitude: 1.0, phase: rng.random_range(0.0..TAU) })
                .collect();
            let x = record(&tones, n, FS_HZ, 0.05, &mut rng);
            let params = SpeedEstimatorParams::default().refine_harmonics(harmonics).check().unwrap();
            let fast = estimate_shaft_speed(&x, rate(), cwru_prior(), &params).unwrap();
            let bin_hz = FS_HZ / n as f64;
            let slow = brute_force_comb_speed(&x, FS_HZ, harmonics, fast.speed.hz(), bin_hz / harmonics as f64);
            // Difference at the top harmonic, in bins.
            let bins = (fast.speed.hz() - slow).abs() * harmonics as f64 / bin_hz;
            assert!(
                bins < 0.01,
                "n = {n}, seed {seed}: fast {} Hz, brute force {slow} Hz ({bins} bins)",
                fast.speed.hz()
            );
            worst_bins = worst_bins.max(bins);
        }
    }
    eprintln!("largest fast - brute force difference at the top harmonic: {worst_bins:.2e} bins");
}

#[test]
fn an_envelope_spectrum_s_transform_gives_the_same_estimate() {
    // The one-sided DFT of the record as given (unscaled, mean included), as the envelope spectrum's forward
    // transform has it: the estimate from it is the estimate from the record, to the bit.
    let params = SpeedEstimatorValidParams::default();
    for (seed, n) in [(0, 12_000), (1, 12_345), (2, 48_000)] {
        let mut rng = ChaCha8Rng::seed_from_u64(1100 + seed);
        let f0 = speed_in_prior(&mut rng);
        let x: Vec<f64> = record(&shaft_tones(f0, 1..=15, &mut rng), n, FS_HZ, 1.0, &mut rng)
            .into_iter()
            .map(|v| 1e-3 * v + 0.25)
            .collect();
        let plan = FftPlanCache::global().real_forward(n);
        let mut rfft = plan.make_output_vec();
        plan.process(&mut x.clone(), &mut rfft).unwrap();
        let from_record = estimate_shaft_speed(&x, rate(), cwru_prior(), &params).unwrap();
        let from_rfft = estimate_shaft_speed_from_rfft(&rfft, n, rate(), cwru_prior(), &params).unwrap();
        assert_eq!(from_rfft, from_record, "n = {n}");
        assert!(matches!(
            estimate_shaft_speed_from_rfft(&rfft[1..], n, rate(), cwru_prior(), &params),
            Err(SpeedError::SpectrumLength { .. })
        ));
        // Only the bins the search reads must be finite: one past 40 harmonics of the prior's high end is not read.
        rfft[n / 2].re = f64::NAN;
        assert!(estimate_shaft_speed_from_rfft(&rfft, n, rate(), cwru_prior(), &params).is_ok());
        rfft[40].im = f64::INFINITY;
        assert!(matches!(
            estimate_shaft_speed_from_rfft(&rfft, n, rate(), cwru_prior(), &params),
            Err(SpeedError::NonFiniteSpectrum { bin: 40 })
        ));
    }
}

/// The transform an envelope spectrum hands over on its way (`EnvelopeWorkspace::envelope_spectrum_with_transform`:
/// the mean-removed record divided by a power of two, before any band-pass) gives the estimate the record gives,
/// over many lengths and offsets, whole band and band-passed, and the envelope spectrum is the one computed without
/// the hook.
#[test]
fn the_transform_an_envelope_spectrum_hands_over_gives_the_record_s_estimate() {
    use spall::dsp::{BandSelection, EnvelopeWorkspace};
    let params = SpeedEstimatorValidParams::default();
    let mut workspace = EnvelopeWorkspace::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1200);
    let bands = [BandSelection::WholeBand, BandSelection::BandPass { low_hz: 2000.0, high_hz: 5000.0 }];
    for case in 0..12 {
        let n = rng.random_range(9_000..30_000);
        let f0 = speed_in_prior(&mut rng);
        let offset = rng.random_range(-5.0..5.0);
        let gain = 10f64.powi(rng.random_range(-6..6));
        let x: Vec<f64> = record(&shaft_tones(f0, 1..=15, &mut rng), n, FS_HZ, 1.0, &mut rng)
            .into_iter()
            .map(|v| gain * (v + offset))
            .collect();
        let shaft = ShaftSpeed::from_hz(f0).unwrap();
        let band = &bands[case % 2];
        let mut handed = None;
        let spectrum = workspace
            .envelope_spectrum_with_transform(&x, rate(), shaft, band, &mut |rfft| {
                handed = Some(estimate_shaft_speed_from_rfft(rfft, n, rate(), cwru_prior(), &params).unwrap());
            })
            .unwrap();
        assert_eq!(spectrum, spall::dsp::envelope_spectrum(&x, rate(), shaft, band).unwrap(), "case {case}");
        let handed = handed.expect("the hook ran");
        let direct = estimate_shaft_speed(&x, rate(), cwru_prior(), &params).unwrap();
        let off = (handed.speed.hz() - direct.speed.hz()).abs() / direct.speed.hz();
        assert!(off < 1e-9, "case {case}, n = {n}: {} Hz against {} Hz", handed.speed.hz(), direct.speed.hz());
        assert!((handed.confidence - direct.confidence).abs() < 1e-9, "case {case}: {handed:?} {direct:?}");
        assert_eq!(handed.confident, direct.confident, "case {case}");
    }
}

#[test]
fn drift_sees_a_ramp_and_not_a_steady_speed() {
    let params = SpeedEstimatorValidParams::default();
    let prior = cwru_prior();
    let n = 6 * 12_000;
    let ramp_fraction = 0.08;
    for seed in 0..4 {
        let mut rng = ChaCha8Rng::seed_from_u64(800 + seed);
        let f0 = 29.0;
        let phases: Vec<f64> = (0..12).map(|_| rng.random_range(0.0..TAU)).collect();
        let normal = Normal::new(0.0, 1.0).unwrap();
        // Steady; and a ramp from 29 Hz to 29 Hz x 1.08 over 6 s (instantaneous phase = integral of the speed).
        let mut steady = Vec::with_capacity(n);
        let mut ramp = Vec::with_capacity(n);
        for i in 0..n {
            let t = i as f64 / FS_HZ;
            let ramp_turns = f0 * (t + ramp_fraction * t * t / (2.0 * 6.0));
            let (mut s, mut r) = (0.0, 0.0);
            for (k, phase) in phases.iter().enumerate() {
                let h = (k + 1) as f64;
                s += (TAU * h * f0 * t + phase).sin() / h.sqrt();
                r += (TAU * h * ramp_turns + phase).sin() / h.sqrt();
            }
            steady.push(s + normal.sample(&mut rng));
            ramp.push(r + normal.sample(&mut rng));
        }
        let steady = estimate_speed_drift(&steady, rate(), prior, &params, 1.0).unwrap().unwrap();
        assert_eq!(steady.windows.len(), 6);
        assert!(!steady.varies(0.0176), "seed {seed}: {steady:?}");
        assert!(steady.drift_fraction.unwrap() < 1e-3, "seed {seed}: {steady:?}");
        let ramp = estimate_speed_drift(&ramp, rate(), prior, &params, 1.0).unwrap().unwrap();
        assert!(ramp.varies(0.0176), "seed {seed}: {ramp:?}");
        // Windows centred at 0.5 .. 5.5 s run at 29 (1 + 0.08 t / 6) Hz on average, and within each the speed sweeps
        // 0.08 / 6 = 1.3 % of itself: an estimate must lie within that sweep.
        let half_sweep = ramp_fraction / 6.0 / 2.0;
        for w in ramp.windows.iter().filter(|w| w.confident) {
            let centre_hz = f0 * (1.0 + ramp_fraction * (w.start_s + 0.5) / 6.0);
            assert!((w.rpm / 60.0 - centre_hz).abs() / centre_hz < half_sweep, "seed {seed}: {w:?} vs {centre_hz} Hz");
        }
    }
    let one_window = vec![0.0; 15_000];
    assert_eq!(estimate_speed_drift(&one_window, rate(), prior, &params, 1.0).unwrap(), None);
    assert!(matches!(
        estimate_speed_drift(&one_window, rate(), prior, &params, 0.0),
        Err(SpeedError::DriftWindow { .. })
    ));
}

#[test]
fn bad_records_ranges_and_settings_are_typed_errors() {
    let params = SpeedEstimatorValidParams::default();
    let prior = cwru_prior();
    let short = vec![1.0; 1000];
    assert!(matches!(estimate_shaft_speed(&short, rate(), prior, &params), Err(SpeedError::TooShort { .. })));
    let slow_rate = SampleRate::new(200.0).unwrap();
    assert!(matches!(
        estimate_shaft_speed(&vec![0.5; 400], slow_rate, prior, &params),
        Err(SpeedError::SampleRateTooLow { .. })
    ));
    let mut rng = ChaCha8Rng::seed_from_u64(900);
    let mut x = record(&shaft_tones(29.0, 1..=5, &mut rng), 12_000, FS_HZ, 1.0, &mut rng);
    x[77] = f64::NAN;
    let err = estimate_shaft_speed(&x, rate(), prior, &params).unwrap_err();
    assert!(err.to_string().contains("sample 77"), "{err}");
    let constant = vec![2.0; 12_000];
    assert!(matches!(estimate_shaft_speed(&constant, rate(), prior, &params), Err(SpeedError::Signal { .. })));

    assert!(matches!(SpeedPrior::from_rpm(2000.0, 1500.0), Err(SpeedError::PriorInverted { .. })));
    assert!(matches!(SpeedPrior::from_rpm(-1.0, 1500.0), Err(SpeedError::PriorSpeed { .. })));
    assert!(matches!(SpeedPrior::from_rpm(1000.0, f64::NAN), Err(SpeedError::PriorSpeed { .. })));
    let nominal = ShaftSpeed::from_rpm(1800.0).unwrap();
    assert!(matches!(SpeedPrior::around(nominal, 1.0), Err(SpeedError::PriorFraction { .. })));
    let around = SpeedPrior::around(nominal, 0.15).unwrap();
    assert!((around.low().rpm() - 1530.0).abs() < 1e-9 && (around.high().rpm() - 2070.0).abs() < 1e-9);
    let json: SpeedPrior = serde_json::from_str("[1500, 2000]").unwrap();
    assert_eq!(serde_json::to_string(&json).unwrap(), "[1500.0,2000.0]");
    assert!(serde_json::from_str::<SpeedPrior>("[2000, 1500]").is_err());

    for (params, field) in [
        (SpeedEstimatorParams::default().search_harmonics(2), "search_harmonics"),
        (SpeedEstimatorParams::default().refine_harmonics(1000), "refine_harmonics"),
        (SpeedEstimatorParams::default().detect_ratio(1.0), "detect_ratio"),
        (SpeedEstimatorParams::default().harmonic_cap_ratio(1.5), "harmonic_cap_ratio"),
        (SpeedEstimatorParams::default().background_hz(f64::NAN), "background_hz"),
        (SpeedEstimatorParams::default().mains_hz(vec![60.0, 0.001]), "mains_hz"),
        (SpeedEstimatorParams::default().min_confidence(1.5), "min_confidence"),
        (SpeedEstimatorParams::default().min_harmonic_fraction(-0.1), "min_harmonic_fraction"),
    ] {
        match params.check() {
            Err(SpeedError::InvalidParam { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    let from_json: SpeedEstimatorParams = serde_json::from_str(r#"{"mains_hz": [60]}"#).unwrap();
    assert_eq!(from_json.mains_hz, vec![60.0]);
    assert_eq!(from_json.search_harmonics, SpeedEstimatorParams::default().search_harmonics);
    assert!(serde_json::from_str::<SpeedEstimatorParams>(r#"{"harmonics": 3}"#).is_err());
}

fn spall(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spall")).args(args).output().expect("the spall binary runs")
}

#[test]
fn spall_speed_prints_the_estimate_as_json_and_text() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shaft.npy");
    let mut rng = ChaCha8Rng::seed_from_u64(1000);
    let f0 = 1772.0 / 60.0;
    let x = record(&shaft_tones(f0, 1..=15, &mut rng), 3 * 12_000, FS_HZ, 1.0, &mut rng);
    spall::formats::npy::write_npy(&path, &x, spall::formats::npy::NpyDtype::F64).unwrap();
    let file = path.to_str().unwrap();

    let out = spall(&["speed", file, "--sample-rate-hz", "12000", "--range-rpm", "1550:1985", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((report["rpm"].as_f64().unwrap() - 1772.0).abs() < 1.0, "{report}");
    assert!(report["confidence"].as_f64().unwrap() >= 0.2, "{report}");
    assert_eq!(report["confident"], true);
    assert_eq!(report["range_rpm"], serde_json::json!([1550.0, 1985.0]));
    assert_eq!(report["sample_rate_hz"], 12_000.0);
    assert_eq!(report["drift"]["windows"].as_array().unwrap().len(), 3);
    assert!(report["drift"]["drift_fraction"].as_f64().unwrap() < 0.002, "{report}");

    let text = spall(&["speed", file, "--sample-rate-hz", "12000", "--range-rpm", "1550:1985", "--mains-hz", "60"]);
    assert!(text.status.success(), "{}", String::from_utf8_lossy(&text.stderr));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("speed 177") && text.contains("(confident)"), "{text}");
    assert!(text.contains("over 1 s windows: 3 windows"), "{text}");

    let no_range = spall(&["speed", file, "--sample-rate-hz", "12000"]);
    assert!(!no_range.status.success());
    assert!(String::from_utf8_lossy(&no_range.stderr).contains("--range-rpm"));
    let inverted = spall(&["speed", file, "--sample-rate-hz", "12000", "--range-rpm", "2000:1500"]);
    assert!(String::from_utf8_lossy(&inverted.stderr).contains("low end must be below the high end"));
    let no_rate = spall(&["speed", file, "--range-rpm", "1500:2000"]);
    assert!(String::from_utf8_lossy(&no_rate.stderr).contains("--sample-rate-hz"));
    let bad_mains = spall(&["speed", file, "--sample-rate-hz", "12000", "--range-rpm", "1500:2000", "--mains-hz", "x"]);
    assert!(String::from_utf8_lossy(&bad_mains.stderr).contains("--mains-hz 'x'"));
}

/// The whole CWRU data set: `SPALL_CWRU_DIR` (default `../shared/data/cwru`), or `None` after printing why the test
/// is skipped; with `SPALL_REQUIRE_DATA=1` a missing data set fails the test instead.
fn cwru_dir(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(std::env::var_os("SPALL_CWRU_DIR").unwrap_or_else(|| "../shared/data/cwru".into()));
    if dir.join("MANIFEST.csv").is_file() {
        return Some(dir);
    }
    let reason = format!("{} has no MANIFEST.csv; set SPALL_CWRU_DIR to the CWRU data set", dir.display());
    if std::env::var("SPALL_REQUIRE_DATA").is_ok_and(|v| v == "1") {
        panic!("{test}: {reason}");
    }
    eprintln!("skipped: {test}: {reason}");
    None
}

#[test]
fn every_cwru_record_is_estimated_within_half_a_percent_of_its_file_speed() {
    let Some(dir) = cwru_dir("every_cwru_record_is_estimated_within_half_a_percent_of_its_file_speed") else {
        return;
    };
    let manifest = spall::formats::manifest::Manifest::load(&dir.join("MANIFEST.csv")).unwrap();
    let params = SpeedEstimatorValidParams::default();
    for entry in &manifest.entries {
        let recording = manifest.load_recording(entry, &Default::default()).unwrap();
        let rate = recording.sample_rate.unwrap();
        let stated = recording.shaft_speed.unwrap();
        let e = estimate_shaft_speed(&recording.samples, rate, cwru_prior(), &params).unwrap();
        let error = (e.speed.rpm() - stated.rpm()) / stated.rpm();
        assert!(error.abs() < 0.005, "{}: {} rpm estimated as {:.1} rpm", entry.file, stated.rpm(), e.speed.rpm());
        assert!(e.confident, "{}: {e:?}", entry.file);
    }
}

//! The envelope path held to slow, obviously right references: a textbook O(n^2) DFT, eq. 53 applied by hand, and
//! closed forms (the Hilbert transform of a cosine, the envelope of an amplitude-modulated carrier).

use std::f64::consts::TAU;
use std::sync::Arc;

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::{
    analytic_signal, envelope, envelope_spectrum, BandSelection, DspError, EnvelopeWorkspace, FftPlanCache,
    MIN_RECORD_SAMPLES,
};

/// Lengths the fast path is checked at: every small length, primes, powers of two and their neighbours.
fn lengths() -> Vec<usize> {
    let mut lengths: Vec<usize> = (1..=64).collect();
    lengths.extend([97, 101, 127, 255, 256, 257, 1000, 1009]);
    lengths
}

/// Textbook DFT with an exact twiddle table (indices reduced mod n, so no phase drift at large k t).
fn naive_dft(x: &[Complex64], inverse: bool) -> Vec<Complex64> {
    let n = x.len();
    let sign = if inverse { 1.0 } else { -1.0 };
    let twiddle: Vec<Complex64> =
        (0..n).map(|j| Complex64::from_polar(1.0, sign * TAU * j as f64 / n as f64)).collect();
    let scale = if inverse { 1.0 / n as f64 } else { 1.0 };
    (0..n).map(|k| x.iter().enumerate().map(|(t, &v)| v * twiddle[(k * t) % n]).sum::<Complex64>() * scale).collect()
}

fn to_complex(x: &[f64]) -> Vec<Complex64> {
    x.iter().map(|&v| Complex64::new(v, 0.0)).collect()
}

/// Eq. 53 weights: 1 at bin 0 and (even n) n/2, 2 below the middle, 0 above.
fn eq53_weight(k: usize, n: usize) -> f64 {
    if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
        1.0
    } else if k < n.div_ceil(2) {
        2.0
    } else {
        0.0
    }
}

/// Analytic signal by DFT, eq. 53, inverse DFT; bins outside `keep` zeroed first (the band-pass).
fn naive_analytic(x: &[f64], keep: impl Fn(usize) -> bool) -> Vec<Complex64> {
    let n = x.len();
    let spectrum = naive_dft(&to_complex(x), false);
    let weighted: Vec<Complex64> = spectrum
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            // Bin k and bin n - k are the same frequency; the band-pass decides on the one-sided index.
            let one_sided = k.min(n - k);
            if keep(one_sided) {
                v * eq53_weight(k, n)
            } else {
                Complex64::new(0.0, 0.0)
            }
        })
        .collect();
    naive_dft(&weighted, true)
}

/// The envelope spectrum exactly as the module docs define it, the slow way. Returns (amplitude, normalised).
fn naive_envelope_spectrum(x: &[f64], keep: impl Fn(usize) -> bool) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let centred: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let env: Vec<f64> = naive_analytic(&centred, keep).iter().map(|z| z.norm()).collect();
    let env_mean = env.iter().sum::<f64>() / n as f64;
    let spectrum = naive_dft(&to_complex(&env.iter().map(|e| e - env_mean).collect::<Vec<_>>()), false);
    let amplitude: Vec<f64> = spectrum[..=n / 2].iter().map(|z| z.norm() / n as f64).collect();
    let min = amplitude.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = amplitude.iter().cloned().fold(0.0, f64::max);
    let normalised = amplitude.iter().map(|a| (a - min) / max).collect();
    (amplitude, normalised)
}

fn seeded_record(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(-1.0..1.0) + 0.25).collect()
}

/// Fails with the size and the first index where `fast` and `slow` differ by more than `tol` times the largest
/// magnitude of `slow`, so the test reads as relative precision.
fn assert_close(what: &str, n: usize, fast: &[f64], slow: &[f64], tol: f64) {
    let scale = slow.iter().fold(1e-300_f64, |m, v| m.max(v.abs()));
    assert_close_scaled(what, n, fast, slow, tol * scale);
}

/// As [`assert_close`] with an absolute tolerance, for parts that may be zero (the Hilbert transform of n = 2).
fn assert_close_scaled(what: &str, n: usize, fast: &[f64], slow: &[f64], tol: f64) {
    assert_eq!(fast.len(), slow.len(), "{what}, n = {n}: lengths differ");
    if let Some(i) = (0..fast.len()).find(|&i| (fast[i] - slow[i]).abs() > tol) {
        panic!("{what}, n = {n}: first difference at index {i}: fast {} vs naive {}", fast[i], slow[i]);
    }
}

fn rate(hz: f64) -> SampleRate {
    SampleRate::new(hz).unwrap()
}

fn shaft(rpm: f64) -> ShaftSpeed {
    ShaftSpeed::from_rpm(rpm).unwrap()
}

#[test]
fn cached_real_fft_matches_naive_dft() {
    let cache = FftPlanCache::new();
    for n in lengths() {
        let x = seeded_record(n, 1000 + n as u64);
        let plan = cache.real_forward(n);
        let mut input = x.clone();
        let mut output = plan.make_output_vec();
        plan.process(&mut input, &mut output).unwrap();
        let slow = naive_dft(&to_complex(&x), false);
        let scale = n as f64;
        if let Some(k) = (0..=n / 2).find(|&k| (output[k] - slow[k]).norm() > 1e-12 * scale) {
            panic!("real FFT, n = {n}: first difference at bin {k}: fast {} vs naive {}", output[k], slow[k]);
        }
    }
}

/// The inverse plans against the naive inverse DFT, from one cache that planned every forward length first, so the
/// inverse plans share the direction's planner (and its sub-plans) with every length before them.
#[test]
fn cached_inverse_real_fft_matches_naive_dft() {
    let cache = FftPlanCache::new();
    for n in lengths() {
        cache.real_forward(n);
    }
    for n in lengths() {
        let x = seeded_record(n, 2000 + n as u64);
        // The one-sided spectrum of a real record: exactly Hermitian, so the inverse must give back n times the record.
        let mut spectrum: Vec<Complex64> = naive_dft(&to_complex(&x), false)[..=n / 2].to_vec();
        spectrum[0].im = 0.0;
        if n.is_multiple_of(2) {
            spectrum[n / 2].im = 0.0;
        }
        let plan = cache.real_inverse(n);
        let mut output = plan.make_output_vec();
        plan.process(&mut spectrum.clone(), &mut output).unwrap();
        let mut full = spectrum.clone();
        full.extend(spectrum.iter().skip(1).take((n - 1) / 2).rev().map(|z| z.conj()));
        let slow: Vec<f64> = naive_dft(&full, true).iter().map(|z| z.re * n as f64).collect();
        assert_close("inverse real FFT", n, &output, &slow, 1e-12);
        assert_close(
            "inverse real FFT round trip",
            n,
            &output,
            &x.iter().map(|v| v * n as f64).collect::<Vec<_>>(),
            1e-10,
        );
    }
}

#[test]
fn analytic_signal_and_envelope_match_naive_eq53() {
    let mut workspace = EnvelopeWorkspace::new();
    for n in lengths() {
        let x = seeded_record(n, n as u64);
        let slow = naive_analytic(&x, |_| true);
        let fast = analytic_signal(&x).unwrap();
        let re: Vec<f64> = fast.iter().map(|z| z.re).collect();
        let im: Vec<f64> = fast.iter().map(|z| z.im).collect();
        let tol = 1e-12 * slow.iter().fold(0.0_f64, |m, z| m.max(z.norm()));
        assert_close_scaled("analytic real part", n, &re, &slow.iter().map(|z| z.re).collect::<Vec<_>>(), tol);
        assert_close_scaled("analytic imaginary part", n, &im, &slow.iter().map(|z| z.im).collect::<Vec<_>>(), tol);
        let slow_env: Vec<f64> = slow.iter().map(|z| z.norm()).collect();
        assert_close("envelope", n, &envelope(&x).unwrap(), &slow_env, 1e-12);
        assert_close("envelope (workspace)", n, &workspace.envelope(&x).unwrap(), &slow_env, 1e-12);
    }
}

#[test]
fn envelope_spectrum_matches_naive_definition() {
    let mut workspace = EnvelopeWorkspace::new();
    for n in lengths().into_iter().filter(|&n| n >= MIN_RECORD_SAMPLES) {
        let x = seeded_record(n, 77 * n as u64);
        let spectrum = workspace.envelope_spectrum(&x, rate(1000.0), shaft(600.0), &BandSelection::WholeBand).unwrap();
        let (amplitude, normalised) = naive_envelope_spectrum(&x, |_| true);
        assert_eq!(spectrum.amplitude.len(), n / 2 + 1, "n = {n}");
        assert_close("envelope spectrum amplitude", n, &spectrum.amplitude, &amplitude, 1e-10);
        assert_close("envelope spectrum normalised", n, &spectrum.normalised, &normalised, 1e-10);
        assert_eq!(spectrum.frequency_step_hz, 1000.0 / n as f64);
        assert_eq!(spectrum.order_step(), 1000.0 / n as f64 / 10.0);
        assert_eq!(spectrum.band, None);
    }
}

#[test]
fn band_pass_matches_naive_zeroed_bins() {
    for n in [64, 97, 255, 256, 1000, 1009] {
        let x = seeded_record(n, 5 * n as u64);
        let fs = 1000.0;
        let (low_hz, high_hz) = (120.0, 310.0);
        let bin_hz = fs / n as f64;
        let keep = |k: usize| (low_hz..=high_hz).contains(&(k as f64 * bin_hz));
        let band = BandSelection::BandPass { low_hz, high_hz };
        let spectrum = envelope_spectrum(&x, rate(fs), shaft(1200.0), &band).unwrap();
        let (amplitude, normalised) = naive_envelope_spectrum(&x, keep);
        assert_close("band-passed amplitude", n, &spectrum.amplitude, &amplitude, 1e-10);
        assert_close("band-passed normalised", n, &spectrum.normalised, &normalised, 1e-10);
        let demodulation = spectrum.band.unwrap();
        assert_eq!((demodulation.centre_hz, demodulation.bandwidth_hz), (215.0, 190.0));
        assert_eq!(demodulation.kurtogram, None);
    }
}

#[test]
fn hilbert_transform_of_a_cosine_is_the_sine() {
    for (n, periods) in [(64, 1), (64, 31), (255, 7), (1000, 13), (1009, 100), (4096, 1000)] {
        let phase = 0.3;
        let x: Vec<f64> = (0..n).map(|t| (TAU * periods as f64 * t as f64 / n as f64 + phase).cos()).collect();
        let sine: Vec<f64> = (0..n).map(|t| (TAU * periods as f64 * t as f64 / n as f64 + phase).sin()).collect();
        let analytic = analytic_signal(&x).unwrap();
        let im: Vec<f64> = analytic.iter().map(|z| z.im).collect();
        assert_close(&format!("Hilbert of cos, {periods} periods"), n, &im, &sine, 1e-12);
        let env = envelope(&x).unwrap();
        assert_close("envelope of cos", n, &env, &vec![1.0; n], 1e-12);
    }
}

/// `(1 + m cos(2 pi fm t)) cos(2 pi fc t)` plus seeded Gaussian noise.
fn am_carrier(n: usize, fs: f64, carrier_hz: f64, modulation_hz: f64, noise_std: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_std).unwrap();
    (0..n)
        .map(|t| {
            let time_s = t as f64 / fs;
            (1.0 + 0.5 * (TAU * modulation_hz * time_s).cos()) * (TAU * carrier_hz * time_s).cos()
                + noise.sample(&mut rng)
        })
        .collect()
}

fn peak_bin(values: &[f64], from: usize) -> usize {
    (from..values.len()).max_by(|&a, &b| values[a].total_cmp(&values[b])).unwrap()
}

#[test]
fn am_carrier_peaks_at_the_modulation_frequency() {
    let (fs, n) = (12_000.0, 12_000);
    let x = am_carrier(n, fs, 3_000.0, 97.0, 0.5, 42);
    let spectrum = envelope_spectrum(&x, rate(fs), shaft(1797.0), &BandSelection::WholeBand).unwrap();
    let peak = peak_bin(&spectrum.amplitude, 1);
    assert_eq!(spectrum.frequency_hz(peak), 97.0, "peak at bin {peak}");
    assert!((spectrum.order(peak) - 97.0 / 29.95).abs() < 1e-12);
    let min = spectrum.amplitude.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(spectrum.normalised[peak], (spectrum.amplitude[peak] - min) / spectrum.amplitude[peak]);
}

#[test]
fn normalisation_is_exactly_eq59() {
    let x = am_carrier(5_000, 10_000.0, 2_000.0, 60.0, 0.2, 3);
    let spectrum = envelope_spectrum(&x, rate(10_000.0), shaft(1500.0), &BandSelection::WholeBand).unwrap();
    let min = spectrum.amplitude.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = spectrum.amplitude.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(min >= 0.0 && max > min);
    for (k, (&a, &s)) in spectrum.amplitude.iter().zip(&spectrum.normalised).enumerate() {
        assert_eq!(s, (a - min) / max, "bin {k}");
    }
    // Eq. 59 divides by max X, not by its range: the top is 1 - min/max, not 1.
    let top = spectrum.normalised.iter().cloned().fold(0.0, f64::max);
    assert_eq!(top, (max - min) / max);
}

#[test]
fn band_pass_removes_out_of_band_lines() {
    // Two carriers with different modulations: 3 kHz modulated at 50 Hz, 1 kHz modulated at 130 Hz.
    let (fs, n) = (12_000.0, 12_000);
    let a = am_carrier(n, fs, 3_000.0, 50.0, 0.0, 0);
    let b = am_carrier(n, fs, 1_000.0, 130.0, 0.0, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let x: Vec<f64> = a.iter().zip(&b).map(|(p, q)| p + q + noise.sample(&mut rng)).collect();
    let at = |s: &spall::dsp::EnvelopeSpectrum, hz: f64| s.normalised[(hz / s.frequency_step_hz).round() as usize];

    let whole = envelope_spectrum(&x, rate(fs), shaft(1797.0), &BandSelection::WholeBand).unwrap();
    assert!(at(&whole, 50.0) > 0.3 && at(&whole, 130.0) > 0.3, "both lines should show without a band-pass");

    let upper = BandSelection::BandPass { low_hz: 2_500.0, high_hz: 3_500.0 };
    let upper = envelope_spectrum(&x, rate(fs), shaft(1797.0), &upper).unwrap();
    assert_eq!(upper.frequency_hz(peak_bin(&upper.amplitude, 1)), 50.0);
    assert!(at(&upper, 130.0) < 0.01, "130 Hz line left after band-passing around 3 kHz: {}", at(&upper, 130.0));

    let lower = BandSelection::BandPass { low_hz: 700.0, high_hz: 1_300.0 };
    let lower = envelope_spectrum(&x, rate(fs), shaft(1797.0), &lower).unwrap();
    assert_eq!(lower.frequency_hz(peak_bin(&lower.amplitude, 1)), 130.0);
    assert!(at(&lower, 50.0) < 0.01, "50 Hz line left after band-passing around 1 kHz: {}", at(&lower, 50.0));
}

#[test]
fn bad_records_and_bands_are_typed_errors() {
    let ok = seeded_record(100, 1);
    let (fs, rpm) = (rate(1000.0), shaft(600.0));
    let whole = BandSelection::WholeBand;
    assert_eq!(envelope_spectrum(&[], fs, rpm, &whole), Err(DspError::EmptyRecord));
    assert!(matches!(envelope_spectrum(&ok[..15], fs, rpm, &whole), Err(DspError::TooFewSamples { samples: 15, .. })));
    let mut bad = ok.clone();
    bad[42] = f64::NEG_INFINITY;
    let err = envelope_spectrum(&bad, fs, rpm, &whole).unwrap_err();
    assert!(err.to_string().contains("sample 42"), "{err}");
    assert!(matches!(analytic_signal(&bad), Err(DspError::NonFiniteSample { index: 42, .. })));
    assert_eq!(envelope_spectrum(&[0.5; 100], fs, rpm, &whole), Err(DspError::ConstantRecord { value: 0.5 }));
    for (low_hz, high_hz) in [(0.0, 100.0), (-5.0, 100.0), (100.0, 500.0), (100.0, f64::INFINITY)] {
        let band = BandSelection::BandPass { low_hz, high_hz };
        let err = envelope_spectrum(&ok, fs, rpm, &band).unwrap_err();
        assert!(matches!(err, DspError::BandOutsideNyquist { .. }), "{low_hz}..{high_hz}: {err}");
    }
    let inverted = BandSelection::BandPass { low_hz: 300.0, high_hz: 200.0 };
    assert!(matches!(envelope_spectrum(&ok, fs, rpm, &inverted), Err(DspError::BandInverted { .. })));
    let between_bins = BandSelection::BandPass { low_hz: 101.0, high_hz: 109.0 };
    assert!(matches!(envelope_spectrum(&ok, fs, rpm, &between_bins), Err(DspError::BandNarrowerThanBin { .. })));
}

#[test]
fn plan_cache_serves_several_threads() {
    let cache = FftPlanCache::global();
    let x = am_carrier(4_410, 44_100.0, 5_000.0, 33.0, 0.3, 11);
    let expected = envelope_spectrum(&x, rate(44_100.0), shaft(1797.0), &BandSelection::WholeBand).unwrap();
    let plan = cache.real_forward(x.len());
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|_| {
                scope.spawn(|| {
                    let mut workspace = EnvelopeWorkspace::new();
                    let spectra: Vec<_> = (0..3)
                        .map(|_| {
                            workspace
                                .envelope_spectrum(&x, rate(44_100.0), shaft(1797.0), &BandSelection::WholeBand)
                                .unwrap()
                        })
                        .collect();
                    (FftPlanCache::global().real_forward(x.len()), spectra)
                })
            })
            .collect();
        for handle in handles {
            let (thread_plan, spectra) = handle.join().unwrap();
            assert!(Arc::ptr_eq(&plan, &thread_plan), "a thread got its own plan");
            for spectrum in spectra {
                assert_eq!(spectrum, expected);
            }
        }
    });
}

#[test]
fn any_finite_scale_gives_the_same_spectrum() {
    // Records in any unit, from 1e-300 to 1e300, give the same normalised spectrum and amplitudes that scale with
    // the record: nothing overflows or underflows on the way.
    let x = am_carrier(2_000, 8_000.0, 1_500.0, 45.0, 0.3, 21);
    let reference = envelope_spectrum(&x, rate(8_000.0), shaft(1800.0), &BandSelection::WholeBand).unwrap();
    let band = BandSelection::BandPass { low_hz: 1_000.0, high_hz: 2_000.0 };
    let reference_band = envelope_spectrum(&x, rate(8_000.0), shaft(1800.0), &band).unwrap();
    for factor in [1e-300, 3.7e-150, 2f64.powi(600), 1e300] {
        let scaled: Vec<f64> = x.iter().map(|v| v * factor).collect();
        for (selection, expected) in [(BandSelection::WholeBand, &reference), (band, &reference_band)] {
            let spectrum = envelope_spectrum(&scaled, rate(8_000.0), shaft(1800.0), &selection).unwrap();
            let expected_amplitude: Vec<f64> = expected.amplitude.iter().map(|a| a * factor).collect();
            assert_close(&format!("amplitude x {factor:e}"), x.len(), &spectrum.amplitude, &expected_amplitude, 1e-12);
            assert_close(
                &format!("normalised x {factor:e}"),
                x.len(),
                &spectrum.normalised,
                &expected.normalised,
                1e-12,
            );
        }
        let env = envelope(&scaled).unwrap();
        let expected_env: Vec<f64> = envelope(&x).unwrap().iter().map(|e| e * factor).collect();
        assert_close(&format!("envelope x {factor:e}"), x.len(), &env, &expected_env, 1e-12);
    }
}

#[test]
fn automatic_band_needs_a_long_enough_record_and_valid_params() {
    let x = am_carrier(1_000, 12_000.0, 3_000.0, 50.0, 0.2, 4);
    let auto = BandSelection::Auto(spall::dsp::KurtogramParams::new(6));
    let err = envelope_spectrum(&x, rate(12_000.0), shaft(1797.0), &auto).unwrap_err();
    assert!(matches!(err, DspError::TooShortForKurtogram { samples: 1_000, max_level: 6, .. }), "{err}");
    assert!(err.to_string().contains("lower max_level"), "{err}");
    let zero_levels = BandSelection::Auto(spall::dsp::KurtogramParams::new(0));
    let err = envelope_spectrum(&x, rate(12_000.0), shaft(1797.0), &zero_levels).unwrap_err();
    assert!(matches!(err, DspError::InvalidKurtogramParam { field: "max_level", .. }), "{err}");
}

#[test]
fn band_selection_round_trips_through_json() {
    for band in [
        BandSelection::WholeBand,
        BandSelection::BandPass { low_hz: 2_000.0, high_hz: 4_500.5 },
        BandSelection::Auto(spall::dsp::KurtogramParams::new(5)),
    ] {
        let json = serde_json::to_string(&band).unwrap();
        assert_eq!(serde_json::from_str::<BandSelection>(&json).unwrap(), band, "{json}");
    }
    assert_eq!(serde_json::to_string(&BandSelection::WholeBand).unwrap(), "\"whole_band\"");
    let demodulation = spall::dsp::DemodulationBand { centre_hz: 3_000.0, bandwidth_hz: 750.0, kurtogram: None };
    let json = serde_json::to_string(&demodulation).unwrap();
    assert_eq!(serde_json::from_str::<spall::dsp::DemodulationBand>(&json).unwrap(), demodulation, "{json}");
    // A band written before the kurtogram field existed still reads.
    let old = r#"{"centre_hz":3000.0,"bandwidth_hz":750.0}"#;
    assert_eq!(serde_json::from_str::<spall::dsp::DemodulationBand>(old).unwrap(), demodulation);
}

//! The fast kurtogram on seeded synthetic records whose answer is known: repeated impacts ringing a 3 kHz resonance
//! under heavy noise (the band must contain 3 kHz), and white noise alone (no band is impulsive).

use std::f64::consts::TAU;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::{envelope_spectrum, fast_kurtogram, BandSelection, KurtogramParams};

const FS_HZ: f64 = 12_000.0;
const RESONANCE_HZ: f64 = 3_000.0;
const IMPACT_RATE_HZ: f64 = 37.0;
const DAMPING: f64 = 0.05;
const NOISE_STD: f64 = 0.3;

/// Impacts every 1 / 37 s (rounded to the sample), each a unit decaying sine at 3 kHz with 5 % damping, plus white
/// Gaussian noise of standard deviation `noise_std`. With `noise_std = 0.3` the noise carries about 9 times the
/// power of the impacts (-9.6 dB SNR): the impacts are invisible in the raw record.
fn impacts_in_noise(n: usize, noise_std: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_std).unwrap();
    let mut x: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
    let decay_per_s = DAMPING * TAU * RESONANCE_HZ;
    let ring_samples = (10.0 / decay_per_s * FS_HZ) as usize;
    let mut impact = 0;
    loop {
        let start = (impact as f64 * FS_HZ / IMPACT_RATE_HZ).round() as usize;
        if start >= n {
            break;
        }
        for (t, v) in x[start..].iter_mut().take(ring_samples).enumerate() {
            let time_s = t as f64 / FS_HZ;
            *v += (-decay_per_s * time_s).exp() * (TAU * RESONANCE_HZ * time_s).sin();
        }
        impact += 1;
    }
    x
}

fn white_noise(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 1.0).unwrap();
    (0..n).map(|_| noise.sample(&mut rng)).collect()
}

fn rate() -> SampleRate {
    SampleRate::new(FS_HZ).unwrap()
}

#[test]
fn kurtogram_finds_the_resonance_under_noise() {
    for seed in 0..5 {
        let x = impacts_in_noise(24_000, NOISE_STD, seed);
        let kurtogram = fast_kurtogram(&x, rate(), &KurtogramParams::default()).unwrap();
        let best = kurtogram.best;
        assert!(
            best.low_hz() <= RESONANCE_HZ && RESONANCE_HZ <= best.high_hz(),
            "seed {seed}: chosen band {} .. {} Hz misses the 3 kHz resonance ({best:?})",
            best.low_hz(),
            best.high_hz()
        );
        // The impacts are buried: the whole band looks nearly Gaussian, the chosen band clearly does not.
        let whole_band = kurtogram.levels[0].kurtosis[0];
        assert!(whole_band < 0.5, "seed {seed}: whole-band kurtosis {whole_band}, the impacts are not buried");
        assert!(best.level >= 1.0, "seed {seed}: the whole band was chosen ({best:?})");
        assert!(
            best.kurtosis > 1.0 && best.kurtosis > 3.0 * whole_band,
            "seed {seed}: {best:?} vs whole band {whole_band}"
        );
    }
}

#[test]
fn white_noise_has_a_low_maximum_kurtosis() {
    for seed in 0..5 {
        let x = white_noise(24_000, 100 + seed);
        let kurtogram = fast_kurtogram(&x, rate(), &KurtogramParams::default()).unwrap();
        // About 700 bands, the deepest with ~340 samples each: the largest estimate stays well below the impacts'.
        let best = kurtogram.best;
        assert!(best.kurtosis < 0.8, "noise seed {seed}: {best:?}");
        let rows = &kurtogram.levels;
        let mean = rows.iter().flat_map(|r| &r.kurtosis).sum::<f64>()
            / rows.iter().map(|r| r.kurtosis.len()).sum::<usize>() as f64;
        assert!(mean.abs() < 0.1, "noise seed {seed}: mean kurtosis {mean} over all bands, expected about 0");
    }
}

#[test]
fn auto_band_reveals_the_impact_rate() {
    let n = 24_000;
    let x = impacts_in_noise(n, NOISE_STD, 7);
    let shaft = ShaftSpeed::from_rpm(1797.0).unwrap();
    let auto = envelope_spectrum(&x, rate(), shaft, &BandSelection::Auto(KurtogramParams::default())).unwrap();
    let band = auto.band.expect("an automatic band is reported");
    let peak = band.kurtogram.expect("the kurtogram's level and kurtosis are reported");
    assert!((band.centre_hz - RESONANCE_HZ).abs() <= band.bandwidth_hz / 2.0, "{band:?}");
    assert!(peak.level >= 1.0 && peak.kurtosis > 1.0, "{band:?}");
    // The strongest envelope line below 100 Hz is the impact rate (bin spacing 0.5 Hz).
    let step = auto.frequency_step_hz;
    let below_100_hz = (100.0 / step) as usize;
    let strongest = (1..below_100_hz).max_by(|&a, &b| auto.amplitude[a].total_cmp(&auto.amplitude[b])).unwrap();
    assert_eq!(auto.frequency_hz(strongest), IMPACT_RATE_HZ, "{band:?}");
}

#[test]
fn kurtogram_does_not_depend_on_the_record_units() {
    let x = impacts_in_noise(24_000, NOISE_STD, 11);
    let reference = fast_kurtogram(&x, rate(), &KurtogramParams::default()).unwrap();
    for factor in [1e-200, 1e-3, 1e200] {
        let scaled: Vec<f64> = x.iter().map(|v| v * factor).collect();
        let kurtogram = fast_kurtogram(&scaled, rate(), &KurtogramParams::default()).unwrap();
        assert_eq!(
            (kurtogram.best.level, kurtogram.best.centre_hz, kurtogram.best.bandwidth_hz),
            (reference.best.level, reference.best.centre_hz, reference.best.bandwidth_hz),
            "x {factor:e}"
        );
        for (row, reference_row) in kurtogram.levels.iter().zip(&reference.levels) {
            for (i, (k, r)) in row.kurtosis.iter().zip(&reference_row.kurtosis).enumerate() {
                assert!((k - r).abs() < 1e-9, "x {factor:e}: level {}, band {i}: {k} vs {r}", row.level);
            }
        }
    }
}

//! Turning a clean simulated record into a training signal (thesis section 3.6, Fig. 23, and section 5.5):
//! white noise at a target SNR, and mixing with a real healthy record of the same operating condition.
//!
//! Conventions:
//! - RMS and signal power are of the mean-removed signal (the AC part; a sensor's DC offset is not vibration).
//! - SNR in dB is `10 log10(P_signal / P_noise)`.
//! - Mixing adds the spectra: `mixed = IFFT(FFT(sim) + g FFT(healthy'))`, with `healthy'` the healthy record
//!   resampled to the simulation's rate and length, its DC removed, and `g` chosen so that
//!   `rms(g healthy') = healthy_rms_ratio * rms(sim)`. The simulation keeps its physical scale (m/s^2).
//! - Resampling is band-limited and FFT-based: the record is treated as one period, its spectrum truncated (down) or
//!   zero-padded (up) to the new length, which is the ideal sinc interpolator for periodic signals. Content above the
//!   lower of the two Nyquist frequencies is removed, so nothing aliases.

use num_complex::Complex64;
use rand::Rng;
use rand_distr::StandardNormal;

use super::SimulationError;
use crate::domain::SampleRate;

/// Real FFT and its inverse; the one place this module calls realfft.
mod fft {
    use num_complex::Complex64;
    use realfft::RealFftPlanner;

    /// One-sided spectrum, bins 0..=n/2, unnormalised.
    pub(super) fn forward(x: &[f64]) -> Vec<Complex64> {
        let mut planner = RealFftPlanner::<f64>::new();
        let plan = planner.plan_fft_forward(x.len());
        let mut input = x.to_vec();
        let mut spectrum = plan.make_output_vec();
        plan.process(&mut input, &mut spectrum).expect("buffer lengths come from the plan");
        spectrum
    }

    /// Inverse of `forward` for a length-n signal, including the 1/n.
    pub(super) fn inverse(mut spectrum: Vec<Complex64>, n: usize) -> Vec<f64> {
        let mut planner = RealFftPlanner::<f64>::new();
        let plan = planner.plan_fft_inverse(n);
        // A real signal's DC and (even n) Nyquist bins are real; drop rounding residue there.
        spectrum[0].im = 0.0;
        if n.is_multiple_of(2) {
            spectrum[n / 2].im = 0.0;
        }
        let mut out = plan.make_output_vec();
        plan.process(&mut spectrum, &mut out).expect("buffer lengths come from the plan");
        let scale = 1.0 / n as f64;
        out.iter_mut().for_each(|v| *v *= scale);
        out
    }
}

/// RMS of the mean-removed signal; 0 for an empty slice.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

/// The signal plus seeded white Gaussian noise at `snr_db` (the thesis draws -5 to 0 dB).
pub fn add_white_noise<R: Rng + ?Sized>(signal: &[f64], snr_db: f64, rng: &mut R) -> Result<Vec<f64>, SimulationError> {
    if signal.is_empty() {
        return Err(SimulationError::Empty { what: "the signal to add noise to" });
    }
    if !(snr_db.is_finite() && (-100.0..=200.0).contains(&snr_db)) {
        return Err(SimulationError::invalid("snr_db", "between -100 and 200 dB", snr_db));
    }
    let signal_rms = rms(signal);
    if !(signal_rms.is_finite() && signal_rms > 0.0) {
        return Err(SimulationError::Silent { what: "the signal to add noise to" });
    }
    let noise_rms = signal_rms * 10f64.powf(-snr_db / 20.0);
    Ok(signal.iter().map(|&v| v + noise_rms * rng.sample::<f64, _>(StandardNormal)).collect())
}

/// Spectrum of a length-`m` signal turned into the spectrum of its band-limited length-`n` version.
fn resize_spectrum(x: &[Complex64], m: usize, n: usize) -> Vec<Complex64> {
    let mut y = vec![Complex64::new(0.0, 0.0); n / 2 + 1];
    let scale = n as f64 / m as f64;
    let last = (m / 2).min(n / 2);
    for k in 0..=last {
        y[k] = x[k] * scale;
    }
    if n > m && m.is_multiple_of(2) && m > 0 {
        // The input's Nyquist bin stood for +f and -f at once; in the longer record they are two bins.
        y[m / 2] *= 0.5;
    }
    if n < m && n.is_multiple_of(2) {
        // The output's Nyquist bin cannot carry a phase; leave it empty rather than fold content onto it.
        y[n / 2] = Complex64::new(0.0, 0.0);
    }
    y
}

fn check_finite(x: &[f64], what: &'static str) -> Result<(), SimulationError> {
    if x.is_empty() {
        return Err(SimulationError::Empty { what });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(SimulationError::Silent { what });
    }
    Ok(())
}

/// The simulated record plus a real healthy record in the frequency domain (thesis Fig. 23), the healthy part
/// scaled so its RMS is `healthy_rms_ratio` times the simulation's. The healthy record is resampled to the
/// simulation's rate when they differ; its first `duration` seconds are used, and a shorter record is an error.
pub fn mix_with_healthy(
    simulated: &[f64],
    simulated_rate: SampleRate,
    healthy: &[f64],
    healthy_rate: SampleRate,
    healthy_rms_ratio: f64,
) -> Result<Vec<f64>, SimulationError> {
    check_finite(simulated, "the simulated record")?;
    if healthy.is_empty() {
        return Err(SimulationError::Empty { what: "the healthy record" });
    }
    if !(healthy_rms_ratio.is_finite() && (0.0..=1e3).contains(&healthy_rms_ratio)) {
        return Err(SimulationError::invalid("healthy_rms_ratio", "between 0 and 1000", healthy_rms_ratio));
    }
    let n = simulated.len();
    let needed_s = n as f64 / simulated_rate.hz();
    #[allow(clippy::cast_possible_truncation, reason = "a record's length at another valid rate: finite, >= 1")]
    let needed = (needed_s * healthy_rate.hz()).round().max(1.0) as usize;
    if healthy.len() < needed {
        return Err(SimulationError::HealthyTooShort {
            got_samples: healthy.len(),
            healthy_rate_hz: healthy_rate.hz(),
            got_s: healthy.len() as f64 / healthy_rate.hz(),
            needed_samples: needed,
            needed_s,
        });
    }
    let segment = &healthy[..needed];
    check_finite(segment, "the healthy record")?;
    let sim_rms = rms(simulated);
    if sim_rms.is_nan() || sim_rms <= 0.0 {
        return Err(SimulationError::Silent { what: "the simulated record" });
    }
    let mut sim_spectrum = fft::forward(simulated);
    let mut healthy_spectrum = resize_spectrum(&fft::forward(segment), needed, n);
    healthy_spectrum[0] = Complex64::new(0.0, 0.0);
    let healthy_rms = spectrum_rms(&healthy_spectrum, n);
    if healthy_rms.is_nan() || healthy_rms <= 0.0 {
        return Err(SimulationError::Silent { what: "the healthy record" });
    }
    let gain = healthy_rms_ratio * sim_rms / healthy_rms;
    for (s, h) in sim_spectrum.iter_mut().zip(&healthy_spectrum) {
        *s += h * gain;
    }
    Ok(fft::inverse(sim_spectrum, n))
}

/// RMS (AC part) of the length-n signal with this one-sided spectrum, by Parseval.
fn spectrum_rms(spectrum: &[Complex64], n: usize) -> f64 {
    let mut power = 0.0;
    for (k, v) in spectrum.iter().enumerate().skip(1) {
        let both_sides = !(n.is_multiple_of(2) && k == n / 2);
        power += v.norm_sqr() * if both_sides { 2.0 } else { 1.0 };
    }
    (power / (n as f64 * n as f64)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;

    fn rate(hz: f64) -> SampleRate {
        SampleRate::new(hz).unwrap()
    }

    #[test]
    fn noise_hits_the_requested_snr_and_is_seeded() {
        let signal: Vec<f64> = (0..64_000).map(|i| (TAU * 100.0 * i as f64 / 64_000.0).sin()).collect();
        for snr_db in [-5.0, 0.0, 10.0] {
            let noisy = add_white_noise(&signal, snr_db, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
            let noise: Vec<f64> = noisy.iter().zip(&signal).map(|(a, b)| a - b).collect();
            let measured = 20.0 * (rms(&signal) / rms(&noise)).log10();
            assert!((measured - snr_db).abs() < 0.05, "asked {snr_db} dB, got {measured}");
            let again = add_white_noise(&signal, snr_db, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
            assert_eq!(noisy, again);
        }
        assert!(add_white_noise(&[0.0; 10], 0.0, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
        assert!(add_white_noise(&signal, f64::NAN, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
    }

    #[test]
    fn mixing_sets_the_rms_ratio_and_keeps_both_spectra() {
        let fs = 8_000.0;
        let sim: Vec<f64> = (0..8000).map(|i| (TAU * 300.0 * i as f64 / fs).sin()).collect();
        // Healthy at 16 kHz, longer than needed, with a DC offset that must not count.
        let healthy: Vec<f64> = (0..20_000).map(|i| 5.0 + 2.0 * (TAU * 50.0 * i as f64 / 16_000.0).cos()).collect();
        for ratio in [0.0, 0.7, 0.9, 2.0] {
            let mixed = mix_with_healthy(&sim, rate(fs), &healthy, rate(16_000.0), ratio).unwrap();
            assert_eq!(mixed.len(), sim.len());
            let part: Vec<f64> = mixed.iter().zip(&sim).map(|(m, s)| m - s).collect();
            assert!((rms(&part) / rms(&sim) - ratio).abs() < 1e-9, "ratio {ratio}: {}", rms(&part) / rms(&sim));
            // The healthy part is the 50 Hz tone at the simulation's rate.
            if ratio > 0.0 {
                let amp = ratio * rms(&sim) * 2f64.sqrt();
                for (i, v) in part.iter().enumerate() {
                    let expected = amp * (TAU * 50.0 * i as f64 / fs).cos();
                    assert!((v - expected).abs() < 1e-9, "ratio {ratio}, index {i}");
                }
            }
        }
    }

    #[test]
    fn a_short_healthy_record_is_an_error_that_says_so() {
        let sim = vec![1.0, -1.0, 1.0, -1.0];
        let err = mix_with_healthy(&sim, rate(4.0), &[1.0, 2.0, 3.0], rate(2.0), 0.5);
        assert!(err.is_ok(), "2 samples needed, 3 given");
        let err = mix_with_healthy(&sim, rate(4.0), &[1.0, 2.0, 3.0], rate(8.0), 0.5).unwrap_err();
        assert!(matches!(err, SimulationError::HealthyTooShort { got_samples: 3, needed_samples: 8, .. }), "{err}");
        assert!(err.to_string().contains("too short"), "{err}");
        let silent = mix_with_healthy(&sim, rate(4.0), &[3.0; 8], rate(8.0), 0.5).unwrap_err();
        assert!(matches!(silent, SimulationError::Silent { .. }), "{silent}");
    }
}

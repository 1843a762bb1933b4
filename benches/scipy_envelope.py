"""The envelope spectrum of benches/envelope.rs done with scipy/numpy, for a speed ratio measured in the same run.

Same record length (256,000 samples, 4 s at 64 kHz, seeded noise plus decaying impacts) and the same definition:
envelope = |scipy.signal.hilbert(x - mean x)|, spectrum = |numpy.fft.rfft(env - mean env)| / n, then eq. 59.
Prints the median wall time of repeated runs. Usage: python3 benches/scipy_envelope.py [repeats]
"""

import sys
import time

import numpy as np
import scipy.signal

SAMPLES = 256_000
FS_HZ = 64_000.0


def record():
    rng = np.random.default_rng(2024)
    x = rng.standard_normal(SAMPLES)
    decay_per_s = 0.03 * 2 * np.pi * 8_000.0
    ring = int(10.0 / decay_per_s * FS_HZ)
    t = np.arange(ring) / FS_HZ
    impact = 2.0 * np.exp(-decay_per_s * t) * np.sin(2 * np.pi * 8_000.0 * t)
    start = 0.0
    while int(start) < SAMPLES:
        s = int(start)
        end = min(s + ring, SAMPLES)
        x[s:end] += impact[: end - s]
        start += FS_HZ / 105.0
    return x


def envelope_spectrum(x):
    n = len(x)
    env = np.abs(scipy.signal.hilbert(x - x.mean()))
    amplitude = np.abs(np.fft.rfft(env - env.mean())) / n
    normalised = (amplitude - amplitude.min()) / amplitude.max()
    return amplitude, normalised


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    x = record()
    envelope_spectrum(x)  # warm-up: scipy caches FFT plans and twiddles too
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        envelope_spectrum(x)
        times.append(time.perf_counter() - start)
    print(
        f"scipy envelope spectrum, n = {SAMPLES}: median {np.median(times) * 1e3:.3f} ms over {repeats} runs "
        f"(min {min(times) * 1e3:.3f} ms); numpy {np.__version__}, scipy {scipy.__version__}"
    )


if __name__ == "__main__":
    main()

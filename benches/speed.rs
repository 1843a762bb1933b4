//! What the shaft speed estimate adds to a diagnosis, on seeded synthetic records at 12 kHz (12 shaft harmonics at
//! 1772 rpm, an inner race fault's impacts ringing a 3 kHz resonance, white noise), with the shipped model
//! (`models/default.spall`), single-threaded. Run with `cargo bench --bench speed`.
//!
//! The goal figure (issue 14: under 10 %) is the **speed work of a diagnosis at a stated speed over the time of that
//! diagnosis**. A diagnosis at a stated speed checks it against the record's estimate (for `speed_mismatch`) and,
//! when the record holds two of the model's windows or more, estimates each window (for `speed_varies`). For a
//! record at the model's rate each window's estimate starts from the forward transform the window's envelope
//! spectrum computes (`diagnosis::speed::WindowSpeeds`), so what the speed adds is one search per window, plus the
//! whole-record estimate when the record is more than one window. So:
//! - 1 s record (one 1 s window, which is the record): `speed_1s_12k/estimate_from_rfft` over
//!   `speed_1s_12k/diagnose_default_model`;
//! - 10 s record (ten windows): `speed_10s_12k/estimate_shaft_speed` plus
//!   `speed_10s_12k/drift_from_window_transforms`, over `speed_10s_12k/diagnose_default_model`.
//!
//! The diagnoses include their speed work, so the ratio is the share of the diagnosis' time it takes. Beside them:
//! `estimate_shaft_speed` at 1 s, the estimate with its own transform (what a record at another rate than the
//! model's pays, whose windows are resampled); `estimate_speed_drift` at 10 s, the drift check with a transform per
//! window; `diagnose_speed_withheld`, a diagnosis whose speed is the estimate (made first, on the record).
//! On a machine other jobs share, compare figures from one run: they move together with the machine's load.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::diagnosis::{diagnose, diagnose_with_speed, DiagnoseOptions, SpeedInput};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::FftPlanCache;
use spall::dsp::{
    estimate_shaft_speed, estimate_shaft_speed_from_rfft, estimate_speed_drift, SpeedEstimatorValidParams, SpeedPrior,
};

const FS_HZ: f64 = 12_000.0;
const RPM: f64 = 1772.0;
/// BPFI of the CWRU drive-end bearing, in shaft orders.
const BPFI_ORDER: f64 = 5.4152;

fn record(seconds: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let f0 = RPM / 60.0;
    let phases: Vec<f64> = (0..12).map(|_| rng.random_range(0.0..TAU)).collect();
    let impact_hz = BPFI_ORDER * f0;
    (0..12_000 * seconds)
        .map(|i| {
            let t = i as f64 / FS_HZ;
            let shaft: f64 = phases.iter().enumerate().map(|(h, p)| (TAU * (h + 1) as f64 * f0 * t + p).sin()).sum();
            let since = (t * impact_hz).fract() / impact_hz;
            let impact = (-since * 900.0).exp() * (TAU * 3000.0 * since).sin();
            0.1 * shaft + 2.0 * impact + rng.random_range(-1.0..1.0)
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let x = record(1);
    let rate = SampleRate::new(FS_HZ).unwrap();
    let shaft = ShaftSpeed::from_rpm(RPM).unwrap();
    let model = spall::model_file::load(std::path::Path::new("models/default.spall")).unwrap();
    let range = model.metadata.training.shaft_speed_rpm_range.rpm();
    // The prior diagnosis would use: the model's training range widened by 10 %.
    let prior = SpeedPrior::from_rpm(range[0], range[1]).unwrap().widened(0.10).unwrap();
    let params = SpeedEstimatorValidParams::default();
    let estimate = estimate_shaft_speed(&x, rate, prior, &params).unwrap();
    assert!((estimate.speed.rpm() - RPM).abs() < 2.0, "the bench record's speed: {estimate:?}");
    let options = DiagnoseOptions::default();

    let mut group = c.benchmark_group("speed_1s_12k");
    group.bench_function("estimate_shaft_speed", |b| {
        b.iter(|| estimate_shaft_speed(black_box(&x), rate, prior, &params).unwrap())
    });
    // The search alone, from the record's transform: what a caller pays that has the transform already (an envelope
    // spectrum starts with it).
    let plan = FftPlanCache::global().real_forward(x.len());
    let mut rfft = plan.make_output_vec();
    plan.process(&mut x.clone(), &mut rfft).unwrap();
    group.bench_function("estimate_from_rfft", |b| {
        b.iter(|| estimate_shaft_speed_from_rfft(black_box(&rfft), x.len(), rate, prior, &params).unwrap())
    });
    group.bench_function("diagnose_default_model", |b| {
        b.iter(|| diagnose(&model, black_box(&x), rate, shaft, options).unwrap())
    });
    group.bench_function("diagnose_speed_withheld", |b| {
        b.iter(|| diagnose_with_speed(&model, black_box(&x), rate, SpeedInput::default(), options).unwrap())
    });
    group.finish();

    let long = record(10);
    let window_s = model.metadata.training.window_s;
    let mut group = c.benchmark_group("speed_10s_12k");
    group.sample_size(20);
    group.bench_function("estimate_shaft_speed", |b| {
        b.iter(|| estimate_shaft_speed(black_box(&long), rate, prior, &params).unwrap())
    });
    group.bench_function("estimate_speed_drift", |b| {
        b.iter(|| estimate_speed_drift(black_box(&long), rate, prior, &params, window_s).unwrap().unwrap())
    });
    // The drift check inside a diagnosis: one search per window from the transform the window's envelope spectrum
    // computed (the record is at the model's rate).
    let window = (window_s * FS_HZ).round() as usize;
    let window_transforms: Vec<_> = long
        .chunks_exact(window)
        .map(|chunk| {
            let plan = FftPlanCache::global().real_forward(window);
            let mut rfft = plan.make_output_vec();
            plan.process(&mut chunk.to_vec(), &mut rfft).unwrap();
            rfft
        })
        .collect();
    group.bench_function("drift_from_window_transforms", |b| {
        b.iter(|| {
            for rfft in &window_transforms {
                black_box(estimate_shaft_speed_from_rfft(black_box(rfft), window, rate, prior, &params).unwrap());
            }
        })
    });
    group.bench_function("diagnose_default_model", |b| {
        b.iter(|| diagnose(&model, black_box(&long), rate, shaft, options).unwrap())
    });
    group.finish();
}

criterion_group!(group, benches);
criterion_main!(group);

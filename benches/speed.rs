//! The shaft speed estimate of a 1 s, 12 kHz record beside one diagnosis of the same record with the shipped model
//! (`models/default.spall`): the estimate's goal is under 10 % of a diagnosis. The record is seeded and synthetic:
//! 12 shaft harmonics at 1772 rpm, an inner race fault's impacts ringing a 3 kHz resonance, white noise.
//! Single-threaded. `estimate_from_rfft` times the search alone, from the record's transform, which an envelope
//! spectrum computes anyway. A diagnosis runs the estimate itself (to check a stated speed, or to find one):
//! `diagnose_default_model` is at a stated speed, `diagnose_speed_withheld` with none. Run with
//! `cargo bench --bench speed`.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spall::diagnosis::{diagnose, diagnose_with_speed, DiagnoseOptions, SpeedInput};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::FftPlanCache;
use spall::dsp::{estimate_shaft_speed, estimate_shaft_speed_from_rfft, SpeedEstimatorValidParams, SpeedPrior};

const FS_HZ: f64 = 12_000.0;
const RPM: f64 = 1772.0;
/// BPFI of the CWRU drive-end bearing, in shaft orders.
const BPFI_ORDER: f64 = 5.4152;

fn record() -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let f0 = RPM / 60.0;
    let phases: Vec<f64> = (0..12).map(|_| rng.random_range(0.0..TAU)).collect();
    let impact_hz = BPFI_ORDER * f0;
    (0..12_000)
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
    let x = record();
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
}

criterion_group!(group, benches);
criterion_main!(group);

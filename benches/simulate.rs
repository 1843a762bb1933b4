//! Speed of the simulator: a 4 s Paderborn record at 64 kHz (256,000 samples plus 0.1 s of settling) on one core.
//! Target: at least 20x real time, i.e. at most 0.2 s per record.
//!
//! Run: `cargo bench --bench simulate`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use spall::simulation::{CageSlip, DepthSpec, PaderbornCondition, SimulationParams, Spall, Unbalance};

fn four_seconds(c: &mut Criterion) {
    let span = 1.8f64.to_radians();
    let base = SimulationParams::paderborn(PaderbornCondition::N15M07F10)
        .duration_s(4.0)
        .sample_rate_hz(64_000.0)
        .unbalance(Some(Unbalance::MassEccentricityKgM(1e-4)))
        .cage_slip(Some(CageSlip::default()));
    let cases = [
        ("healthy", base.clone()),
        ("outer_race", base.clone().spall(Spall::outer_race(span, DepthSpec::Ratio(0.9)))),
        ("inner_race", base.clone().spall(Spall::inner_race(span, DepthSpec::Ratio(0.9)))),
        ("ball", base.clone().spall(Spall::ball(span, DepthSpec::Ratio(0.9)))),
    ];
    let mut group = c.benchmark_group("simulate_4s_64khz");
    group.sample_size(10);
    for (name, params) in cases {
        let sim = params.check().expect("valid parameters");
        group.bench_with_input(BenchmarkId::from_parameter(name), &sim, |b, sim| {
            b.iter(|| sim.run(&mut ChaCha8Rng::seed_from_u64(1)).expect("simulation runs"))
        });
    }
    group.finish();
}

criterion_group!(benches, four_seconds);
criterion_main!(benches);

//! SVM cost on the problem the project sized its choice on: seeded 3 classes, 800 rows x 60 features, polynomial
//! kernel of degree 5 (gamma 0.05, coef0 1), C = 4.
//!
//! - `svm/fit_calibrated`: what the pipeline does per fit, LIBSVM one-vs-one training plus the seeded Platt
//!   calibration (5-fold CV per class pair);
//! - `svm/fit_libsvm_only`: libsvm-rs' `svm_train` alone, the figure comparable with other crates' plain fits;
//! - `svm/predict_one`: one diagnosis from an encoded feature row (scaling + SVM + pairwise coupling);
//! - `default_model/predict_one_window`: one diagnosis from an encoded feature row with the shipped
//!   `models/default.spall` (its encoder's width, its support vectors);
//! - `search/cross_validate_480_windows`: one call of the search objective, 480 windows of 1 s at 12 kHz
//!   (6001 bins) in 8 groups, 3 classes, poly-5, N = 60: encoding plus 8 leave-one-group-out folds on rayon.
//!
//! `cargo bench --bench svm`. The linfa-svm 0.8.1 comparison (one-vs-rest as 3 binary fits on the same rows, kernel
//! on sqrt(gamma)-scaled rows since its polynomial kernel has no gamma) was measured in a scratch crate outside
//! this repository so linfa stays out of the dependency tree; see the classifier module docs for the figures.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use spall::classifier::{Pipeline, SvmKernel, SvmParams};
use spall::domain::FaultLabel;
use spall::features::BandParams;

fn problem() -> (Vec<Vec<f64>>, Vec<FaultLabel>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let noise = Normal::new(0.0, 1.0).expect("unit normal");
    let classes = [FaultLabel::Healthy, FaultLabel::OuterRace, FaultLabel::InnerRace];
    let means: Vec<Vec<f64>> = classes.iter().map(|_| (0..60).map(|_| rng.random_range(-0.6..0.6)).collect()).collect();
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for i in 0..800 {
        let c = i % 3;
        rows.push((0..60).map(|j| means[c][j] + noise.sample(&mut rng)).collect());
        labels.push(classes[c]);
    }
    (rows, labels)
}

fn bench(c: &mut Criterion) {
    let (rows, labels) = problem();
    let params = SvmParams::new(SvmKernel::Polynomial { gamma: 0.05, coef0: 1.0, degree: 5 }, 4.0);
    let spec = params.check().expect("valid parameters");
    let mut group = c.benchmark_group("svm");
    group.sample_size(10);
    group.bench_function("fit_calibrated", |b| b.iter(|| spec.fit(&rows, &labels).expect("fit")));
    let problem = libsvm_rs::SvmProblem {
        labels: labels.iter().map(|&l| l as u8 as f64).collect(),
        instances: rows
            .iter()
            .map(|r| {
                r.iter().enumerate().map(|(i, &value)| libsvm_rs::SvmNode { index: i as i32 + 1, value }).collect()
            })
            .collect(),
    };
    let raw = libsvm_rs::SvmParameterBuilder::new()
        .kernel_type(libsvm_rs::KernelType::Polynomial)
        .degree(5)
        .gamma(0.05)
        .coef0(1.0)
        .c(4.0)
        .build()
        .expect("valid parameters");
    libsvm_rs::set_quiet(true);
    group.bench_function("fit_libsvm_only", |b| b.iter(|| libsvm_rs::train::svm_train(&problem, &raw)));
    let encoder = BandParams::new(0.4, 60, 0.0).check().expect("valid encoder");
    let pipeline = Pipeline::fit_features(encoder, &spec, &rows, &labels).expect("fit");
    let row = rows[7].clone();
    group.sample_size(100);
    group.bench_function("predict_one", |b| b.iter(|| pipeline.predict_features(&row).expect("predict")));
    group.finish();
}

fn search_call(c: &mut Criterion) {
    use spall::training::search::{cross_validate, CandidateParams, TrainingSet, WindowSpectrum};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let classes =
        [(FaultLabel::Healthy, None), (FaultLabel::OuterRace, Some(3.585)), (FaultLabel::InnerRace, Some(5.415))];
    let order_step = 1.0 / 29.95;
    let (mut windows, mut labels, mut groups) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..480 {
        let (label, line) = classes[i % 3];
        let mut x: Vec<f64> = (0..6001).map(|_| rng.random_range(0.0..0.4)).collect();
        if let Some(order) = line {
            let bin = (order / order_step) as usize;
            x[bin] += rng.random_range(0.2..0.8);
        }
        let max = x.iter().copied().fold(0.0, f64::max);
        windows.push(WindowSpectrum { normalised: x.iter().map(|v| v / max).collect(), order_step });
        labels.push(label);
        groups.push(format!("bearing-{}", (i / 3) % 8));
    }
    let set = TrainingSet::new(windows, labels, groups).expect("consistent set");
    let point = CandidateParams {
        encoder: BandParams::new(0.4, 60, 0.0).into(),
        svm: SvmParams::new(SvmKernel::Polynomial { gamma: 0.05, coef0: 1.0, degree: 5 }, 4.0),
    };
    let mut group = c.benchmark_group("search");
    group.sample_size(10);
    group.bench_function("cross_validate_480_windows", |b| {
        b.iter(|| cross_validate(&set, &point, 5.415, 0.01).expect("feasible point"))
    });
    group.finish();
}

fn default_model(c: &mut Criterion) {
    let model = spall::model_file::load(std::path::Path::new("models/default.spall")).expect("models/default.spall");
    let n = model.pipeline.encoder().n_features();
    // A seeded row in the line features' range (ln ratios 0-3); the kernel's cost does not depend on the values.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let row: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..3.0)).collect();
    let mut group = c.benchmark_group("default_model");
    group.sample_size(100);
    group.bench_function("predict_one_window", |b| b.iter(|| model.pipeline.predict_features(&row).expect("predict")));
    group.finish();
}

criterion_group!(benches, bench, search_call, default_model);
criterion_main!(benches);

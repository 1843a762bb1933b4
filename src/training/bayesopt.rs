//! Bayesian optimisation with a Gaussian-process surrogate and the gp_hedge choice of acquisition, after
//! scikit-optimize's `gp_minimize` (the optimiser the thesis used).
//!
//! - Search space: real (optionally log-uniform), integer and categorical dimensions. The GP works in the unit
//!   hypercube: reals map linearly (or by log) to [0, 1], integer `k` of `low..=high` to the centre of its
//!   1/(high-low+1) cell, a categorical to a one-hot block.
//! - Surrogate: Matern 5/2 kernel with one length scale per unit coordinate, times an amplitude, plus a white noise
//!   term, on objective values standardised to mean 0 and variance 1. Hyperparameters (log amplitude, log length
//!   scales in [0.01, 100], log noise in [1e-8, 1]) maximise the log marginal likelihood by projected gradient
//!   ascent with analytic gradients, from the previous optimum and a few seeded random starts.
//! - Acquisitions, all minimised, on the original objective scale: LCB `mu - kappa sigma`, minus the probability of
//!   improvement and minus the expected improvement over the best value seen, both with margin `xi`.
//! - gp_hedge: each step every acquisition proposes its minimiser; one is picked with probabilities
//!   `softmax(eta * gains)`, and after the evaluation every acquisition's gain decreases by the refitted GP's mean at
//!   its proposal (so acquisitions whose proposals look good gain weight). Unlike scikit-optimize the gains are
//!   counted in units of the objective's standard deviation, so the choice does not depend on the objective's
//!   units: on Branin, raw-unit gains made PI win every draw after two steps and creep (best 0.87 for one seed in
//!   30 calls); standardised gains keep all three in play (all of seeds 0-11 within 5 % of the optimum).
//! - Acquisition minimisation: `n_candidates` random points, then a shrinking random local search from the best few.
//! - The first `n_initial_points` calls are random. Everything is seeded; equal seeds give equal runs.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::ControlFlow;

use super::TrainingError;

/// One axis of the search space.
#[derive(Debug, Clone, PartialEq)]
pub enum Dimension {
    Real { name: String, low: f64, high: f64, log: bool },
    Integer { name: String, low: i64, high: i64 },
    Categorical { name: String, choices: Vec<String> },
}

impl Dimension {
    pub fn real(name: &str, low: f64, high: f64) -> Self {
        Dimension::Real { name: name.to_string(), low, high, log: false }
    }
    pub fn log_real(name: &str, low: f64, high: f64) -> Self {
        Dimension::Real { name: name.to_string(), low, high, log: true }
    }
    pub fn integer(name: &str, low: i64, high: i64) -> Self {
        Dimension::Integer { name: name.to_string(), low, high }
    }
    pub fn categorical(name: &str, choices: &[&str]) -> Self {
        Dimension::Categorical { name: name.to_string(), choices: choices.iter().map(|c| c.to_string()).collect() }
    }

    pub fn name(&self) -> &str {
        match self {
            Dimension::Real { name, .. } | Dimension::Integer { name, .. } | Dimension::Categorical { name, .. } => {
                name
            }
        }
    }

    fn unit_width(&self) -> usize {
        match self {
            Dimension::Categorical { choices, .. } => choices.len(),
            _ => 1,
        }
    }
}

/// A coordinate of a point: a real, an integer or the index of a category.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Categorical(usize),
}

impl Value {
    /// The real value (integers converted); `None` for a category.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Real(v) => Some(v),
            Value::Integer(v) => Some(v as f64),
            Value::Categorical(_) => None,
        }
    }
}

pub type Point = Vec<Value>;

/// A point of a space read by dimension name, so that its reader does not depend on the dimensions' order; a name
/// the space lacks or a value of the wrong kind is a typed error, never a stand-in value.
#[derive(Debug, Clone, Copy)]
pub struct NamedPoint<'a> {
    space: &'a Space,
    values: &'a [Value],
}

impl<'a> NamedPoint<'a> {
    pub fn new(space: &'a Space, values: &'a [Value]) -> Self {
        Self { space, values }
    }

    /// The error for dimension `name` of this point.
    pub fn impossible(&self, name: &str, reason: String) -> TrainingError {
        TrainingError::ImpossiblePoint { dimension: name.to_string(), reason }
    }

    fn value(&self, name: &str) -> Result<(&'a Dimension, Value), TrainingError> {
        let index = self.space.dims.iter().position(|d| d.name() == name);
        match index.and_then(|i| Some((&self.space.dims[i], *self.values.get(i)?))) {
            Some(found) => Ok(found),
            None => Err(self.impossible(name, "is not a dimension of the point".into())),
        }
    }

    /// The value of the real dimension `name`.
    pub fn real(&self, name: &str) -> Result<f64, TrainingError> {
        match self.value(name)? {
            (Dimension::Real { .. }, Value::Real(v)) => Ok(v),
            (_, other) => Err(self.impossible(name, format!("is {other:?}, expected a real value"))),
        }
    }

    /// The value of the integer dimension `name`.
    pub fn integer(&self, name: &str) -> Result<i64, TrainingError> {
        match self.value(name)? {
            (Dimension::Integer { .. }, Value::Integer(k)) => Ok(k),
            (_, other) => Err(self.impossible(name, format!("is {other:?}, expected an integer"))),
        }
    }

    /// The value of the integer dimension `name` as a `T` (a count, a degree).
    pub fn integer_as<T: TryFrom<i64>>(&self, name: &str) -> Result<T, TrainingError> {
        let k = self.integer(name)?;
        T::try_from(k).map_err(|_| self.impossible(name, format!("{k} is out of range")))
    }

    /// The name of the choice of the categorical dimension `name`.
    pub fn category(&self, name: &str) -> Result<&'a str, TrainingError> {
        match self.value(name)? {
            (Dimension::Categorical { choices, .. }, Value::Categorical(i)) => match choices.get(i) {
                Some(choice) => Ok(choice.as_str()),
                None => Err(self.impossible(name, format!("choice {i} of {}", choices.len()))),
            },
            (_, other) => Err(self.impossible(name, format!("is {other:?}, expected a category"))),
        }
    }
}

/// A checked search space.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    dims: Vec<Dimension>,
}

impl Space {
    pub fn new(dims: Vec<Dimension>) -> Result<Self, TrainingError> {
        if dims.is_empty() {
            return Err(TrainingError::BadDimension {
                name: String::new(),
                reason: "the space has no dimensions".into(),
            });
        }
        for d in &dims {
            let bad = |reason: String| Err(TrainingError::BadDimension { name: d.name().to_string(), reason });
            match d {
                Dimension::Real { low, high, log, .. } => {
                    if !(low.is_finite() && high.is_finite() && low <= high) {
                        return bad(format!("bounds [{low}, {high}] must be finite with low <= high"));
                    }
                    if *log && *low <= 0.0 {
                        return bad(format!("a log-uniform dimension needs low > 0, got {low}"));
                    }
                }
                Dimension::Integer { low, high, .. } => {
                    if low > high || high.saturating_sub(*low) > 1 << 40 {
                        return bad(format!("bounds [{low}, {high}] must have low <= high and a span below 2^40"));
                    }
                }
                Dimension::Categorical { choices, .. } => {
                    if choices.is_empty() || choices.len() > 1000 {
                        return bad(format!("needs between 1 and 1000 choices, got {}", choices.len()));
                    }
                }
            }
        }
        Ok(Self { dims })
    }

    pub fn dims(&self) -> &[Dimension] {
        &self.dims
    }

    fn unit_width(&self) -> usize {
        self.dims.iter().map(Dimension::unit_width).sum()
    }

    /// A uniformly random point (log-uniform on log dimensions).
    pub fn sample(&self, rng: &mut impl Rng) -> Point {
        self.dims
            .iter()
            .map(|d| match d {
                Dimension::Real { low, high, log, .. } => {
                    if low == high {
                        Value::Real(*low)
                    } else if *log {
                        Value::Real(rng.random_range(low.ln()..=high.ln()).exp().clamp(*low, *high))
                    } else {
                        Value::Real(rng.random_range(*low..=*high))
                    }
                }
                Dimension::Integer { low, high, .. } => Value::Integer(rng.random_range(*low..=*high)),
                Dimension::Categorical { choices, .. } => Value::Categorical(rng.random_range(0..choices.len())),
            })
            .collect()
    }

    /// Whether the point has one value of the right kind within bounds per dimension.
    pub fn contains(&self, point: &[Value]) -> bool {
        point.len() == self.dims.len()
            && self.dims.iter().zip(point).all(|(d, v)| match (d, v) {
                (Dimension::Real { low, high, .. }, Value::Real(x)) => (*low..=*high).contains(x),
                (Dimension::Integer { low, high, .. }, Value::Integer(k)) => (*low..=*high).contains(k),
                (Dimension::Categorical { choices, .. }, Value::Categorical(i)) => *i < choices.len(),
                _ => false,
            })
    }

    fn to_unit(&self, point: &[Value]) -> Vec<f64> {
        let mut u = Vec::with_capacity(self.unit_width());
        for (d, v) in self.dims.iter().zip(point) {
            match (d, v) {
                (Dimension::Real { low, high, log, .. }, Value::Real(x)) => u.push(if low == high {
                    0.5
                } else if *log {
                    (x.ln() - low.ln()) / (high.ln() - low.ln())
                } else {
                    (x - low) / (high - low)
                }),
                (Dimension::Integer { low, high, .. }, Value::Integer(k)) => {
                    u.push(((k - low) as f64 + 0.5) / ((high - low) as f64 + 1.0))
                }
                (Dimension::Categorical { choices, .. }, Value::Categorical(i)) => {
                    u.extend((0..choices.len()).map(|j| if j == *i { 1.0 } else { 0.0 }))
                }
                // `contains` is checked before any point reaches here; a mismatch maps to the centre.
                _ => u.extend(std::iter::repeat_n(0.5, d.unit_width())),
            }
        }
        u
    }

    fn point_at_unit(&self, u: &[f64]) -> Point {
        let mut at = 0;
        self.dims
            .iter()
            .map(|d| {
                let width = d.unit_width();
                let block = &u[at..at + width];
                at += width;
                let x = block[0].clamp(0.0, 1.0);
                match d {
                    Dimension::Real { low, high, log, .. } => Value::Real(if *log {
                        (low.ln() + x * (high.ln() - low.ln())).exp().clamp(*low, *high)
                    } else {
                        (low + x * (high - low)).clamp(*low, *high)
                    }),
                    Dimension::Integer { low, high, .. } => {
                        let cells = (high - low) as f64 + 1.0;
                        #[allow(
                            clippy::cast_possible_truncation,
                            reason = "x is in [0, 1] and the span below 2^40 (Space::new), so the cell is a whole \
                                      number in 0..=cells"
                        )]
                        let cell = (x * cells).floor() as i64;
                        Value::Integer((low + cell).min(*high))
                    }
                    Dimension::Categorical { .. } => {
                        let best = (0..width).fold(0, |b, j| if block[j] > block[b] { j } else { b });
                        Value::Categorical(best)
                    }
                }
            })
            .collect()
    }
}

/// The acquisition functions gp_hedge chooses among.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Acquisition {
    Lcb,
    Pi,
    Ei,
}

const ACQUISITIONS: [Acquisition; 3] = [Acquisition::Lcb, Acquisition::Pi, Acquisition::Ei];

/// Unchecked optimiser settings (scikit-optimize's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BayesOptParams {
    pub n_calls: usize,
    pub n_initial_points: usize,
    pub seed: u64,
    /// Random candidates scored per acquisition minimisation.
    pub n_candidates: usize,
    /// LCB's exploration weight.
    pub kappa: f64,
    /// Margin of PI and EI over the best value seen.
    pub xi: f64,
    /// gp_hedge's softmax temperature.
    pub eta: f64,
    /// Random restarts of the GP hyperparameter fit (besides the previous optimum).
    pub gp_restarts: usize,
}

impl Default for BayesOptParams {
    fn default() -> Self {
        Self {
            n_calls: 20,
            n_initial_points: 10,
            seed: 0,
            n_candidates: 2000,
            kappa: 1.96,
            xi: 0.01,
            eta: 1.0,
            gp_restarts: 3,
        }
    }
}

impl BayesOptParams {
    pub fn check(self) -> Result<BayesOptValidParams, TrainingError> {
        let bad = |field, expected, value: f64| Err(TrainingError::BadSetting { field, expected, value });
        if !(1..=10_000).contains(&self.n_calls) {
            return bad("n_calls", "between 1 and 10000", self.n_calls as f64);
        }
        if self.n_initial_points == 0 {
            return bad("n_initial_points", "at least 1", 0.0);
        }
        if !(1..=1_000_000).contains(&self.n_candidates) {
            return bad("n_candidates", "between 1 and 1e6", self.n_candidates as f64);
        }
        for (field, value) in [("kappa", self.kappa), ("xi", self.xi), ("eta", self.eta)] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(field, "a finite number >= 0", value);
            }
        }
        if self.gp_restarts > 100 {
            return bad("gp_restarts", "at most 100", self.gp_restarts as f64);
        }
        Ok(BayesOptValidParams { params: self })
    }
}

/// Checked optimiser settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BayesOptValidParams {
    params: BayesOptParams,
}

/// One call of the objective.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub point: Point,
    pub value: f64,
    /// The acquisition that proposed the point; `None` for the initial random points.
    pub acquisition: Option<Acquisition>,
}

/// Every call, in order, and which was best.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizationResult {
    pub trials: Vec<Trial>,
    pub best: usize,
}

impl OptimizationResult {
    pub fn best_trial(&self) -> &Trial {
        &self.trials[self.best]
    }
}

impl BayesOptValidParams {
    pub fn params(&self) -> BayesOptParams {
        self.params
    }

    /// Minimise `objective` over `space`. A non-finite value is kept in the history but the surrogate sees the
    /// worst finite value instead (so an infeasible region reads as bad, not as a hole).
    pub fn minimize(&self, space: &Space, mut objective: impl FnMut(&Point) -> f64) -> OptimizationResult {
        let run = self.minimize_until(space, || false, |point| ControlFlow::Continue(objective(point)));
        run.unwrap_or_else(|| unreachable!("an objective that never breaks never stops the run"))
    }

    /// As [`BayesOptValidParams::minimize`], but the run can be stopped (a cancelled job): `stop` is asked before
    /// every call, ahead of the surrogate fit and proposal that would precede it, and the objective may stop the run
    /// from inside a call by returning `ControlFlow::Break`. A stopped run answers `None`; one never stopped is the
    /// same, call for call, as `minimize`'s.
    pub fn minimize_until(
        &self,
        space: &Space,
        stop: impl Fn() -> bool,
        mut objective: impl FnMut(&Point) -> ControlFlow<(), f64>,
    ) -> Option<OptimizationResult> {
        let p = self.params;
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let mut trials: Vec<Trial> = Vec::with_capacity(p.n_calls);
        let mut gains = [0.0; 3];
        let mut proposals: Option<[Vec<f64>; 3]> = None;
        let mut theta: Option<Vec<f64>> = None;
        for call in 0..p.n_calls {
            if stop() {
                return None;
            }
            let (point, acquisition) = if call < p.n_initial_points.min(p.n_calls) {
                (space.sample(&mut rng), None)
            } else {
                let x: Vec<Vec<f64>> = trials.iter().map(|t| space.to_unit(&t.point)).collect();
                let y = surrogate_targets(&trials);
                let gp = Gp::fit(&x, &y, theta.as_deref(), p.gp_restarts, &mut rng);
                theta = Some(gp.theta.clone());
                if let Some(previous) = proposals.take() {
                    for (g, u) in gains.iter_mut().zip(&previous) {
                        *g -= (gp.predict(u).0 - gp.y_mean) / gp.y_std;
                    }
                }
                let y_best = y.iter().copied().fold(f64::INFINITY, f64::min);
                let next = self.propose(space, &gp, y_best, &trials, &mut rng);
                let max_gain = gains.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let weights: Vec<f64> = gains.iter().map(|g| (p.eta * (g - max_gain)).exp()).collect();
                let total: f64 = weights.iter().sum();
                let mut draw = rng.random::<f64>() * total;
                let mut chosen = 2;
                for (i, w) in weights.iter().enumerate() {
                    if draw < *w {
                        chosen = i;
                        break;
                    }
                    draw -= w;
                }
                let point = space.point_at_unit(&next[chosen]);
                proposals = Some(next);
                (point, Some(ACQUISITIONS[chosen]))
            };
            let ControlFlow::Continue(value) = objective(&point) else { return None };
            trials.push(Trial { point, value, acquisition });
        }
        let best = (0..trials.len())
            .filter(|&i| trials[i].value.is_finite())
            .min_by(|&a, &b| trials[a].value.total_cmp(&trials[b].value))
            .unwrap_or(0);
        Some(OptimizationResult { trials, best })
    }

    /// Each acquisition's minimiser, in unit coordinates of valid points, not already evaluated when avoidable.
    fn propose(&self, space: &Space, gp: &Gp, y_best: f64, trials: &[Trial], rng: &mut ChaCha8Rng) -> [Vec<f64>; 3] {
        let p = self.params;
        let score = |u: &[f64], a: Acquisition| -> f64 {
            let (mu, sigma) = gp.predict(u);
            acquisition_value(a, mu, sigma, y_best, p.kappa, p.xi)
        };
        let seen = |u: &[f64]| {
            let point = space.point_at_unit(u);
            trials.iter().any(|t| t.point == point)
        };
        let candidates: Vec<Vec<f64>> = (0..p.n_candidates).map(|_| space.to_unit(&space.sample(rng))).collect();
        let stats: Vec<(f64, f64)> = candidates.iter().map(|u| gp.predict(u)).collect();
        let mut out: [Vec<f64>; 3] = Default::default();
        for (slot, &a) in out.iter_mut().zip(&ACQUISITIONS) {
            let values: Vec<f64> =
                stats.iter().map(|&(mu, sigma)| acquisition_value(a, mu, sigma, y_best, p.kappa, p.xi)).collect();
            let mut order: Vec<usize> = (0..candidates.len()).collect();
            order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
            let mut best_u = candidates[order[0]].clone();
            let mut best_v = f64::INFINITY;
            for &start in order.iter().take(5) {
                let (u, v) = local_search(space, &candidates[start], values[start], |u| score(u, a), rng);
                if v < best_v && !seen(&u) {
                    best_u = u;
                    best_v = v;
                }
            }
            if best_v == f64::INFINITY {
                if let Some(&i) = order.iter().find(|&&i| !seen(&candidates[i])) {
                    best_u = candidates[i].clone();
                }
            }
            *slot = best_u;
        }
        out
    }
}

/// Random local search in unit coordinates, each step snapped to a valid point, with a shrinking radius.
fn local_search(
    space: &Space,
    start: &[f64],
    start_value: f64,
    f: impl Fn(&[f64]) -> f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, f64) {
    let mut best = start.to_vec();
    let mut best_v = start_value;
    let mut radius = 0.1;
    for _ in 0..80 {
        let trial: Vec<f64> = best.iter().map(|&x| x + radius * (rng.random::<f64>() * 2.0 - 1.0)).collect();
        let snapped = space.to_unit(&space.point_at_unit(&trial));
        let v = f(&snapped);
        if v < best_v {
            best = snapped;
            best_v = v;
            radius = (radius * 1.3).min(0.3);
        } else {
            radius *= 0.9;
        }
    }
    (best, best_v)
}

/// The GP's targets: non-finite values replaced by the worst finite one.
fn surrogate_targets(trials: &[Trial]) -> Vec<f64> {
    let worst = trials.iter().map(|t| t.value).filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    let fallback = if worst.is_finite() { worst } else { 0.0 };
    trials.iter().map(|t| if t.value.is_finite() { t.value } else { fallback }).collect()
}

/// An acquisition's value to minimise at a GP prediction.
pub fn acquisition_value(a: Acquisition, mu: f64, sigma: f64, y_best: f64, kappa: f64, xi: f64) -> f64 {
    match a {
        Acquisition::Lcb => mu - kappa * sigma,
        Acquisition::Pi | Acquisition::Ei => {
            let improvement = y_best - xi - mu;
            if sigma <= 1e-300 {
                return if a == Acquisition::Pi {
                    -f64::from(u8::from(improvement > 0.0))
                } else {
                    -improvement.max(0.0)
                };
            }
            let z = improvement / sigma;
            match a {
                Acquisition::Pi => -normal_cdf(z),
                _ => -(improvement * normal_cdf(z) + sigma * normal_pdf(z)),
            }
        }
    }
}

fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// Complementary error function, Chebyshev fit with fractional error below 1.2e-7 everywhere (Numerical Recipes'
/// `erfcc`); ample for ranking acquisition values.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98 + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Lower Cholesky factor of a symmetric positive-definite n x n matrix (row-major); `None` if not positive definite.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solve L x = b (forward substitution).
fn solve_lower(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut x = b.to_vec();
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * x[k]).sum();
        x[i] = (x[i] - s) / l[i * n + i];
    }
    x
}

/// Solve L^T x = b (back substitution).
fn solve_upper_t(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut x = b.to_vec();
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
        x[i] = (x[i] - s) / l[i * n + i];
    }
    x
}

const SQRT5: f64 = 2.236_067_977_499_79;
const LOG_AMP_BOUNDS: (f64, f64) = (-4.605_170_185_988_091, 6.907_755_278_982_137); // amplitude^2 in [0.01, 1000]
const LOG_LS_BOUNDS: (f64, f64) = (-4.605_170_185_988_091, 4.605_170_185_988_091); // [0.01, 100]
const LOG_NOISE_BOUNDS: (f64, f64) = (-18.420_680_743_952_367, 0.0); // [1e-8, 1]
const JITTER: f64 = 1e-10;

/// Matern 5/2 as a function of the scaled distance r.
fn matern52(r: f64) -> f64 {
    (1.0 + SQRT5 * r + 5.0 / 3.0 * r * r) * (-SQRT5 * r).exp()
}

fn theta_bounds(d: usize) -> Vec<(f64, f64)> {
    let mut b = vec![LOG_AMP_BOUNDS];
    b.extend(std::iter::repeat_n(LOG_LS_BOUNDS, d));
    b.push(LOG_NOISE_BOUNDS);
    b
}

/// Log marginal likelihood of standardised targets `y` at hyperparameters
/// `theta = [log amplitude^2, log length scales.., log noise]`, and its gradient when asked.
fn log_marginal_likelihood(x: &[Vec<f64>], y: &[f64], theta: &[f64], gradient: bool) -> (f64, Option<Vec<f64>>) {
    let n = x.len();
    let d = theta.len() - 2;
    let amp2 = theta[0].exp();
    let ls: Vec<f64> = theta[1..=d].iter().map(|t| t.exp()).collect();
    let noise = theta[d + 1].exp();
    let mut k = vec![0.0; n * n];
    let mut r = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let rij = x[i].iter().zip(&x[j]).zip(&ls).map(|((a, b), l)| ((a - b) / l).powi(2)).sum::<f64>().sqrt();
            let kij = amp2 * matern52(rij);
            k[i * n + j] = kij;
            k[j * n + i] = kij;
            r[i * n + j] = rij;
            r[j * n + i] = rij;
        }
    }
    let mut ky = k.clone();
    for i in 0..n {
        ky[i * n + i] += noise + JITTER;
    }
    let Some(l) = cholesky(&ky, n) else {
        return (f64::NEG_INFINITY, None);
    };
    let alpha = solve_upper_t(&l, n, &solve_lower(&l, n, y));
    let lml = -0.5 * y.iter().zip(&alpha).map(|(a, b)| a * b).sum::<f64>()
        - (0..n).map(|i| l[i * n + i].ln()).sum::<f64>()
        - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    if !gradient {
        return (lml, None);
    }
    let kernel = KernelMatrices { k, r, ls, amp2, noise };
    (lml, Some(lml_gradient(x, &l, &alpha, &kernel)))
}

/// The kernel matrix at some hyperparameters and what its gradient needs: the scaled distances and the parameters.
struct KernelMatrices {
    /// `amplitude^2 matern52(r)`, n x n, without the noise.
    k: Vec<f64>,
    /// Scaled distances, n x n.
    r: Vec<f64>,
    ls: Vec<f64>,
    amp2: f64,
    noise: f64,
}

/// dLML/dtheta_p = 1/2 tr((alpha alpha^T - K^-1) dK/dtheta_p), from the Cholesky factor `l` of K and
/// `alpha = K^-1 y`.
fn lml_gradient(x: &[Vec<f64>], l: &[f64], alpha: &[f64], kernel: &KernelMatrices) -> Vec<f64> {
    let n = x.len();
    let KernelMatrices { k, r, ls, amp2, noise } = kernel;
    let d = ls.len();
    let mut kinv = vec![0.0; n * n];
    for c in 0..n {
        let mut e = vec![0.0; n];
        e[c] = 1.0;
        let col = solve_upper_t(l, n, &solve_lower(l, n, &e));
        for i in 0..n {
            kinv[i * n + c] = col[i];
        }
    }
    let w: Vec<f64> = (0..n * n).map(|ij| alpha[ij / n] * alpha[ij % n] - kinv[ij]).collect();
    let mut g = vec![0.0; d + 2];
    g[0] = 0.5 * w.iter().zip(k).map(|(a, b)| a * b).sum::<f64>();
    for (p, lp) in ls.iter().enumerate() {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let rij = r[i * n + j];
                let dk = (x[i][p] - x[j][p]) / lp;
                s += w[i * n + j] * amp2 * 5.0 / 3.0 * (1.0 + SQRT5 * rij) * (-SQRT5 * rij).exp() * dk * dk;
            }
        }
        g[p + 1] = 0.5 * s;
    }
    g[d + 1] = 0.5 * noise * (0..n).map(|i| w[i * n + i]).sum::<f64>();
    g
}

/// A fitted Gaussian process on unit coordinates.
#[derive(Debug, Clone)]
struct Gp {
    x: Vec<Vec<f64>>,
    theta: Vec<f64>,
    chol: Vec<f64>,
    alpha: Vec<f64>,
    y_mean: f64,
    y_std: f64,
}

impl Gp {
    fn fit(x: &[Vec<f64>], y: &[f64], previous: Option<&[f64]>, restarts: usize, rng: &mut ChaCha8Rng) -> Gp {
        let n = y.len();
        let d = x[0].len();
        let y_mean = y.iter().sum::<f64>() / n as f64;
        let var = y.iter().map(|v| (v - y_mean).powi(2)).sum::<f64>() / n as f64;
        let y_std = if var.sqrt() > 1e-12 { var.sqrt() } else { 1.0 };
        let ys: Vec<f64> = y.iter().map(|v| (v - y_mean) / y_std).collect();
        let bounds = theta_bounds(d);
        let mut starts: Vec<Vec<f64>> = Vec::new();
        let mut default = vec![0.0; d + 2];
        default[1..=d].iter_mut().for_each(|t| *t = 0.3f64.ln());
        default[d + 1] = 1e-4f64.ln();
        starts.push(default);
        if let Some(prev) = previous.filter(|p| p.len() == d + 2) {
            starts.push(prev.to_vec());
        }
        for _ in 0..restarts {
            let mut t: Vec<f64> = bounds.iter().map(|&(lo, hi)| rng.random_range(lo..=hi)).collect();
            // Length scales drawn where the unit cube has structure, not at the 100-wide extremes.
            t[1..=d].iter_mut().for_each(|v| *v = rng.random_range(0.03f64.ln()..=3.0f64.ln()));
            t[0] = rng.random_range(-1.0..=1.0);
            starts.push(t);
        }
        let mut best = (f64::NEG_INFINITY, starts[0].clone());
        for start in starts {
            let (v, t) = maximise_lml(x, &ys, start, &bounds);
            if v > best.0 {
                best = (v, t);
            }
        }
        let theta = best.1;
        Gp::with_theta(x, &ys, theta, y_mean, y_std)
    }

    fn with_theta(x: &[Vec<f64>], ys: &[f64], theta: Vec<f64>, y_mean: f64, y_std: f64) -> Gp {
        let n = x.len();
        let d = theta.len() - 2;
        let mut noise_boost = 0.0;
        for _ in 0..12 {
            let mut ky = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    ky[i * n + j] = kernel(&x[i], &x[j], &theta);
                }
                ky[i * n + i] += theta[d + 1].exp() + JITTER + noise_boost;
            }
            if let Some(chol) = cholesky(&ky, n) {
                let alpha = solve_upper_t(&chol, n, &solve_lower(&chol, n, ys));
                return Gp { x: x.to_vec(), theta, chol, alpha, y_mean, y_std };
            }
            // Only reachable with duplicate points and no noise: add noise until the matrix is positive definite.
            noise_boost = if noise_boost == 0.0 { 1e-8 } else { noise_boost * 10.0 };
        }
        // Still not positive definite with noise 1e3 times the amplitude (only non-finite inputs do that): a GP
        // that knows nothing, prior mean and prior spread everywhere.
        let mut chol = vec![0.0; n * n];
        (0..n).for_each(|i| chol[i * n + i] = 1.0);
        let theta = {
            let mut t = theta;
            t[1..=d].iter_mut().for_each(|v| *v = LOG_LS_BOUNDS.0);
            t
        };
        let x = x.iter().map(|row| row.iter().map(|&v| if v.is_finite() { v } else { 0.0 }).collect()).collect();
        Gp { x, theta, chol, alpha: vec![0.0; n], y_mean, y_std }
    }

    /// Mean and standard deviation at a unit point, on the original objective scale.
    fn predict(&self, u: &[f64]) -> (f64, f64) {
        let n = self.x.len();
        let ks: Vec<f64> = self.x.iter().map(|xi| kernel(xi, u, &self.theta)).collect();
        let mean = ks.iter().zip(&self.alpha).map(|(a, b)| a * b).sum::<f64>();
        let v = solve_lower(&self.chol, n, &ks);
        let var = (self.theta[0].exp() - v.iter().map(|x| x * x).sum::<f64>()).max(0.0);
        (self.y_mean + self.y_std * mean, self.y_std * var.sqrt())
    }
}

fn kernel(a: &[f64], b: &[f64], theta: &[f64]) -> f64 {
    let d = theta.len() - 2;
    let r = a.iter().zip(b).zip(&theta[1..=d]).map(|((p, q), t)| ((p - q) / t.exp()).powi(2)).sum::<f64>().sqrt();
    theta[0].exp() * matern52(r)
}

/// Projected gradient ascent with an adaptive step along the normalised gradient.
fn maximise_lml(x: &[Vec<f64>], ys: &[f64], start: Vec<f64>, bounds: &[(f64, f64)]) -> (f64, Vec<f64>) {
    let project = |t: &mut Vec<f64>| t.iter_mut().zip(bounds).for_each(|(v, &(lo, hi))| *v = v.clamp(lo, hi));
    let mut theta = start;
    project(&mut theta);
    let (mut value, mut grad) = log_marginal_likelihood(x, ys, &theta, true);
    let mut step = 0.5;
    for _ in 0..150 {
        let Some(g) = grad.as_ref() else { break };
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 1e-9) || step < 1e-4 {
            break;
        }
        let mut trial: Vec<f64> = theta.iter().zip(g).map(|(t, gi)| t + step * gi / norm).collect();
        project(&mut trial);
        let (v, gr) = log_marginal_likelihood(x, ys, &trial, true);
        if v > value {
            theta = trial;
            value = v;
            grad = gr;
            step *= 1.3;
        } else {
            step *= 0.5;
        }
    }
    (value, theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn branin(x1: f64, x2: f64) -> f64 {
        let pi = std::f64::consts::PI;
        let (a, b, c, r, s, t) = (1.0, 5.1 / (4.0 * pi * pi), 5.0 / pi, 6.0, 10.0, 1.0 / (8.0 * pi));
        a * (x2 - b * x1 * x1 + c * x1 - r).powi(2) + s * (1.0 - t) * x1.cos() + s
    }

    #[test]
    fn branin_within_five_percent_of_its_optimum_in_30_calls() {
        let space = Space::new(vec![Dimension::real("x1", -5.0, 10.0), Dimension::real("x2", 0.0, 15.0)]).unwrap();
        for seed in 0..5 {
            let opt = BayesOptParams { n_calls: 30, seed, ..BayesOptParams::default() }.check().unwrap();
            let result = opt.minimize(&space, |p| branin(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()));
            let best = result.best_trial().value;
            assert!(best <= 0.397887 * 1.05, "seed {seed}: best {best} at {:?}", result.best_trial().point);
            assert_eq!(result.trials.len(), 30);
            assert!(result.trials[10..].iter().all(|t| t.acquisition.is_some()));
        }
    }

    #[test]
    fn a_planted_optimum_on_a_mixed_space_is_found() {
        let space = Space::new(vec![
            Dimension::real("x", 0.0, 1.0),
            Dimension::integer("n", 0, 20),
            Dimension::categorical("kind", &["a", "b", "c", "d"]),
            Dimension::log_real("g", 0.01, 1.0),
        ])
        .unwrap();
        let f = |p: &Point| {
            let x = p[0].as_f64().unwrap();
            let n = p[1].as_f64().unwrap();
            let kind = if p[2] == Value::Categorical(2) { 0.0 } else { 1.0 };
            let g = p[3].as_f64().unwrap();
            (x - 0.3).powi(2) + (n - 7.0).powi(2) / 20.0 + kind + (g.ln() - 0.1f64.ln()).powi(2) / 10.0
        };
        let opt = BayesOptParams { n_calls: 40, seed: 5, ..BayesOptParams::default() }.check().unwrap();
        let result = opt.minimize(&space, f);
        let best = &result.best_trial().point;
        assert_eq!(best[1], Value::Integer(7), "{best:?}");
        assert_eq!(best[2], Value::Categorical(2), "{best:?}");
        assert!((best[0].as_f64().unwrap() - 0.3).abs() < 0.1, "{best:?}");
        assert!(result.trials.iter().all(|t| space.contains(&t.point)));
    }

    #[test]
    fn runs_are_deterministic_and_seeds_matter() {
        let space = Space::new(vec![Dimension::real("x", -2.0, 2.0), Dimension::integer("k", 0, 3)]).unwrap();
        let f = |p: &Point| (p[0].as_f64().unwrap() - 0.5).powi(2) + p[1].as_f64().unwrap();
        let run =
            |seed| BayesOptParams { n_calls: 14, n_initial_points: 5, seed, ..Default::default() }.check().unwrap();
        let a = run(3).minimize(&space, f);
        assert_eq!(a, run(3).minimize(&space, f));
        assert_ne!(a.trials[0].point, run(4).minimize(&space, f).trials[0].point);
    }

    /// A run the objective stops proposes nothing more (the objective is not called again) and answers `None`; a
    /// run never stopped is `minimize`'s, call for call.
    #[test]
    fn an_objective_can_stop_the_run_and_otherwise_changes_nothing() {
        let space = Space::new(vec![Dimension::real("x", -2.0, 2.0), Dimension::integer("k", 0, 3)]).unwrap();
        let f = |p: &Point| (p[0].as_f64().unwrap() - 0.5).powi(2) + p[1].as_f64().unwrap();
        let opt = BayesOptParams { n_calls: 12, n_initial_points: 4, seed: 3, ..Default::default() }.check().unwrap();
        let plain = opt.minimize(&space, f);
        let until = opt.minimize_until(&space, || false, |p| ControlFlow::Continue(f(p))).unwrap();
        assert_eq!(until, plain);
        for stop_at in [0, 1, 4, 7, 11] {
            // Stopped from inside the call after `stop_at` calls ...
            let mut calls = 0;
            let stopped = opt.minimize_until(
                &space,
                || false,
                |p| {
                    calls += 1;
                    if calls > stop_at {
                        return ControlFlow::Break(());
                    }
                    assert_eq!(*p, plain.trials[calls - 1].point, "call {calls} of a run stopped at {stop_at}");
                    ControlFlow::Continue(f(p))
                },
            );
            assert!(stopped.is_none(), "stop at {stop_at}");
            assert_eq!(calls, stop_at + 1, "the objective is not called after it stopped the run");
            // ... or by `stop` before the next one: the objective is never called again.
            let calls = std::cell::Cell::new(0);
            let stopped = opt.minimize_until(
                &space,
                || calls.get() >= stop_at,
                |p| {
                    calls.set(calls.get() + 1);
                    ControlFlow::Continue(f(p))
                },
            );
            assert!(stopped.is_none() && calls.get() == stop_at, "stop before call {stop_at}: {} calls", calls.get());
        }
    }

    #[test]
    fn infeasible_calls_do_not_break_the_search() {
        let space = Space::new(vec![Dimension::real("x", 0.0, 1.0)]).unwrap();
        let opt = BayesOptParams { n_calls: 15, n_initial_points: 4, ..Default::default() }.check().unwrap();
        let result = opt.minimize(&space, |p| {
            let x = p[0].as_f64().unwrap();
            if x > 0.8 {
                f64::NAN
            } else {
                (x - 0.6).powi(2)
            }
        });
        assert!(result.best_trial().value.is_finite());
        assert!((result.best_trial().point[0].as_f64().unwrap() - 0.6).abs() < 0.1);
    }

    #[test]
    fn unit_coordinates_round_trip() {
        let space = Space::new(vec![
            Dimension::log_real("g", 0.01, 0.6),
            Dimension::integer("n", 50, 100),
            Dimension::categorical("k", &["poly", "rbf"]),
            Dimension::real("fixed", 2.0, 2.0),
        ])
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for i in 0..500 {
            let p = space.sample(&mut rng);
            assert!(space.contains(&p), "sample {i}: {p:?}");
            let u = space.to_unit(&p);
            assert!(u.iter().all(|v| (0.0..=1.0).contains(v)), "sample {i}: {u:?}");
            let back = space.point_at_unit(&u);
            assert_eq!(back[1..], p[1..], "sample {i}");
            let (a, b) = (back[0].as_f64().unwrap(), p[0].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12 * b, "sample {i}: {a} vs {b}");
        }
        assert!(Space::new(vec![Dimension::log_real("g", 0.0, 1.0)]).is_err());
        assert!(Space::new(vec![Dimension::real("x", 1.0, 0.0)]).is_err());
        assert!(Space::new(vec![Dimension::categorical("k", &[])]).is_err());
    }

    #[test]
    fn cholesky_reconstructs_random_spd_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for n in 1..25 {
            let b: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] =
                        (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>() + if i == j { 0.5 } else { 0.0 };
                }
            }
            let l = cholesky(&a, n).unwrap();
            for i in 0..n {
                for j in 0..n {
                    let llt: f64 = (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum();
                    assert!((llt - a[i * n + j]).abs() < 1e-10, "n {n}: first differing index ({i}, {j})");
                }
            }
            let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let x = solve_upper_t(&l, n, &solve_lower(&l, n, &rhs));
            for i in 0..n {
                let ax: f64 = (0..n).map(|k| a[i * n + k] * x[k]).sum();
                assert!((ax - rhs[i]).abs() < 1e-8, "n {n}: solve row {i}");
            }
        }
        assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2).is_none());
    }

    #[test]
    fn lml_gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for case in 0..20 {
            let n = rng.random_range(2..15);
            let d = rng.random_range(1..5);
            let x: Vec<Vec<f64>> = (0..n).map(|_| (0..d).map(|_| rng.random::<f64>()).collect()).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut theta: Vec<f64> = (0..d + 2).map(|_| rng.random_range(-1.5..0.5)).collect();
            theta[d + 1] = rng.random_range(-6.0..-1.0);
            let (_, g) = log_marginal_likelihood(&x, &y, &theta, true);
            let g = g.unwrap();
            for p in 0..d + 2 {
                let h = 1e-5;
                let mut up = theta.clone();
                up[p] += h;
                let mut down = theta.clone();
                down[p] -= h;
                let fd = (log_marginal_likelihood(&x, &y, &up, false).0
                    - log_marginal_likelihood(&x, &y, &down, false).0)
                    / (2.0 * h);
                assert!(
                    (fd - g[p]).abs() < 1e-4 * (1.0 + fd.abs()),
                    "case {case} n {n} d {d}: parameter {p}: {} vs {fd}",
                    g[p]
                );
            }
        }
    }

    #[test]
    fn gp_interpolates_smooth_data_and_is_unsure_far_away() {
        let x: Vec<Vec<f64>> = (0..8).map(|i| vec![i as f64 / 20.0]).collect();
        let y: Vec<f64> = x.iter().map(|u| (6.0 * u[0]).sin()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let gp = Gp::fit(&x, &y, None, 3, &mut rng);
        for (u, v) in x.iter().zip(&y) {
            let (m, s) = gp.predict(u);
            assert!((m - v).abs() < 1e-2 && s < 0.05, "at {u:?}: {m} +- {s} vs {v}");
        }
        let (_, far) = gp.predict(&[1.0]);
        let (_, near) = gp.predict(&[0.175]);
        assert!(far > 5.0 * near, "far {far}, near {near}");
    }

    /// EI and PI against tiny-step integration over the GP's normal predictive distribution.
    #[test]
    fn ei_and_pi_match_numerical_integration() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for case in 0..200 {
            let mu: f64 = rng.random_range(-3.0..3.0);
            let sigma = rng.random_range(0.01..2.0);
            let y_best: f64 = rng.random_range(-3.0..3.0);
            let xi = rng.random_range(0.0..0.1);
            let threshold = y_best - xi;
            let (mut ei, mut pi) = (0.0, 0.0);
            let steps = 20_000;
            // Integrate up to the threshold exactly, so the cut-off does not fall inside a step.
            let lo = mu - 10.0 * sigma;
            let hi = threshold.min(mu + 10.0 * sigma);
            let h = (hi - lo).max(0.0) / steps as f64;
            for k in 0..steps {
                let y = lo + (k as f64 + 0.5) * h;
                let density = normal_pdf((y - mu) / sigma) / sigma;
                ei += (threshold - y) * density * h;
                pi += density * h;
            }
            let got_ei = -acquisition_value(Acquisition::Ei, mu, sigma, y_best, 1.96, xi);
            let got_pi = -acquisition_value(Acquisition::Pi, mu, sigma, y_best, 1.96, xi);
            assert!((got_ei - ei).abs() < 1e-5 * (1.0 + sigma), "case {case}: EI {got_ei} vs {ei}");
            assert!((got_pi - pi).abs() < 1e-5, "case {case}: PI {got_pi} vs {pi}");
        }
    }

    /// Golden values from scikit-learn 1.9.1: `ConstantKernel * Matern(nu=2.5, 2 length scales) + WhiteKernel`,
    /// `log_marginal_likelihood(log [0.8, 0.3, 0.6, 0.05], eval_gradient=True)` and `predict` at (0.5, 0.5)
    /// (whose std includes the white noise, which ours leaves out as scikit-optimize does).
    #[test]
    fn lml_gradient_and_prediction_match_scikit_learn() {
        let x =
            vec![vec![0.1, 0.9], vec![0.4, 0.2], vec![0.75, 0.5], vec![0.3, 0.65], vec![0.95, 0.05], vec![0.55, 0.8]];
        let y = [0.3, -1.2, 0.8, 0.1, 1.5, -0.4];
        let theta: Vec<f64> = [0.8f64, 0.3, 0.6, 0.05].iter().map(|v| v.ln()).collect();
        let (lml, grad) = log_marginal_likelihood(&x, &y, &theta, true);
        assert!((lml - -7.94076879765379).abs() < 1e-9, "{lml}");
        let want = [0.8052243716665861, -2.1695480157299465, 0.10355425516528483, 0.18646897310436228];
        for (p, (g, w)) in grad.unwrap().iter().zip(want).enumerate() {
            assert!((g - w).abs() < 1e-8, "parameter {p}: {g} vs {w}");
        }
        let gp = Gp::with_theta(&x, &y, theta, 0.0, 1.0);
        let (m, s) = gp.predict(&[0.5, 0.5]);
        assert!((m - -0.5239606834364672).abs() < 1e-9, "{m}");
        assert!(((s * s + 0.05).sqrt() - 0.41159062432785753).abs() < 1e-9, "{s}");
    }

    #[test]
    fn duplicate_and_broken_inputs_give_a_usable_gp() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let gp = Gp::fit(&[vec![0.5], vec![0.5], vec![0.5]], &[1.0, 2.0, 3.0], None, 2, &mut rng);
        let (m, s) = gp.predict(&[0.5]);
        assert!((m - 2.0).abs() < 0.1 && s.is_finite(), "{m} +- {s}");
        let gp = Gp::fit(&[vec![f64::NAN], vec![0.2]], &[1.0, 2.0], None, 1, &mut rng);
        let (m, s) = gp.predict(&[0.7]);
        assert!((m - 1.5).abs() < 1e-9 && s > 0.0, "{m} +- {s}");
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        for (z, want) in
            [(0.0, 0.5), (1.0, 0.841_344_746_068_543), (-1.96, 0.024_997_895_148_220_435), (3.0, 0.998_650_101_968_37)]
        {
            assert!((normal_cdf(z) - want).abs() < 2e-7, "{z}: {} vs {want}", normal_cdf(z));
        }
        // EI is never negative and grows with uncertainty.
        let ei = |s| -acquisition_value(Acquisition::Ei, 1.0, s, 1.0, 1.96, 0.0);
        assert!(ei(0.5) > ei(0.1) && ei(0.1) > 0.0);
    }
}

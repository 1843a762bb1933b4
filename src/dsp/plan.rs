//! A thread-safe cache of real-input FFT plans, one forward (real to complex) and one inverse (complex to real) plan
//! per record length.
//!
//! Planning a length costs far more than running it once (twiddle tables, choosing a factorisation; prime lengths go
//! through Rader or Bluestein), and a service sees the same few record lengths over and over. So plans are made once
//! per length and shared, behind [`FftPlanCache::global`] for the whole process. Each direction keeps:
//! - a map from length to plan behind its own `Mutex`, held only to look a plan up or to insert a new one;
//! - one `RealFftPlanner` behind a second `Mutex`, so that every plan of the direction is made by the same planner
//!   and shares its sub-plans (the inner complex FFTs and their twiddles: the half-length FFT of an even length, the
//!   power-of-two FFT inside a Bluestein plan) with the plans of other lengths.
//!
//! The planner needs `&mut` to plan, so making a new plan holds the planner's lock: two threads planning two new
//! lengths of one direction take turns. The map's lock is never held while planning, so a thread that finds its
//! length cached never waits for one that plans, and the transforms themselves run outside both locks, on the
//! caller's buffers. When both locks are held (only to plan), the planner's is taken first.
//!
//! Only real transforms are cached: the analytic signal of a real record is built from a real forward transform and
//! real inverse transforms (see the `analytic` module), half the work of complex transforms of the same length.
//!
//! The cache is bounded in count and in size, because a plan's memory grows with its length (a prime length's
//! Bluestein plan holds a power-of-two transform of twice its length): a direction is emptied, together with its
//! planner (which holds every plan and sub-plan it made), before an insertion that would pass
//! [`FftPlanCache::MAX_LENGTHS`] lengths or [`FftPlanCache::MAX_CACHED_POINTS`] points in all, and a length above
//! [`FftPlanCache::MAX_CACHED_LEN`] (a whole long record being resampled, which a service rarely sees twice) is
//! planned by a planner of its own for its caller and never kept. So a stream of records of ever-new lengths cannot
//! grow memory without bound. Plans already handed out stay valid (they are reference counted).

use std::collections::HashMap;
use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock, PoisonError};

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

/// Forward real-to-complex plan: `n` reals to `n / 2 + 1` complex bins, unnormalised.
pub type RealForward = Arc<dyn RealToComplex<f64>>;
/// Inverse complex-to-real plan: `n / 2 + 1` bins to `n` reals, unnormalised (the result is `n` times the inverse DFT).
pub type RealInverse = Arc<dyn ComplexToReal<f64>>;

/// Real FFT plans keyed by length, shared across threads. See the module docs.
pub struct FftPlanCache {
    forward: Direction<RealForward>,
    inverse: Direction<RealInverse>,
}

/// One direction's plans and the planner that makes them.
struct Direction<P> {
    plans: Mutex<Plans<P>>,
    planner: Mutex<RealFftPlanner<f64>>,
    /// Makes the plan of a length with a planner.
    plan: fn(&mut RealFftPlanner<f64>, usize) -> P,
}

/// The plans kept and the sum of their lengths.
struct Plans<P> {
    by_len: HashMap<usize, P>,
    points: usize,
}

/// A poisoned lock only means another thread panicked while holding it; a map or a planner is still valid then.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<P: Clone> Direction<P> {
    fn new(plan: fn(&mut RealFftPlanner<f64>, usize) -> P) -> Self {
        Self {
            plans: Mutex::new(Plans { by_len: HashMap::new(), points: 0 }),
            planner: Mutex::new(RealFftPlanner::new()),
            plan,
        }
    }

    fn cached(&self, len: usize) -> Option<P> {
        lock(&self.plans).by_len.get(&len).cloned()
    }

    fn get_or_plan(&self, len: usize) -> P {
        if let Some(p) = self.cached(len) {
            return p;
        }
        if len > FftPlanCache::MAX_CACHED_LEN {
            return (self.plan)(&mut RealFftPlanner::new(), len);
        }
        let mut planner = lock(&self.planner);
        // Another thread may have planned this length while this one waited for the planner.
        if let Some(p) = self.cached(len) {
            return p;
        }
        if self.full_for(len) {
            *planner = RealFftPlanner::new();
            let mut plans = lock(&self.plans);
            plans.by_len.clear();
            plans.points = 0;
        }
        let p = (self.plan)(&mut planner, len);
        let mut plans = lock(&self.plans);
        plans.by_len.insert(len, p.clone());
        plans.points += len;
        p
    }

    /// Whether keeping one more plan of `len` would pass the bounds.
    fn full_for(&self, len: usize) -> bool {
        let plans = lock(&self.plans);
        plans.by_len.len() >= FftPlanCache::MAX_LENGTHS || plans.points + len > FftPlanCache::MAX_CACHED_POINTS
    }

    fn lengths(&self) -> usize {
        lock(&self.plans).by_len.len()
    }
}

impl fmt::Debug for FftPlanCache {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FftPlanCache")
            .field("forward_lengths", &self.forward_lengths())
            .field("inverse_lengths", &self.inverse_lengths())
            .finish()
    }
}

impl Default for FftPlanCache {
    fn default() -> Self {
        Self::new()
    }
}

impl FftPlanCache {
    /// Lengths kept per direction before the cache is emptied.
    pub const MAX_LENGTHS: usize = 256;
    /// Longest length whose plans are kept (2^20: a 16 s window at 64 kHz).
    pub const MAX_CACHED_LEN: usize = 1 << 20;
    /// Most points (the sum of the kept lengths) per direction: at most a few hundred MB of plans.
    pub const MAX_CACHED_POINTS: usize = 1 << 23;

    /// An empty cache. Most callers want [`FftPlanCache::global`]; a private cache is for tests and for callers that
    /// want their plans freed with the cache.
    pub fn new() -> Self {
        Self {
            forward: Direction::new(|planner, len| planner.plan_fft_forward(len)),
            inverse: Direction::new(|planner, len| planner.plan_fft_inverse(len)),
        }
    }

    /// The process-wide cache every envelope computation uses by default.
    pub fn global() -> &'static FftPlanCache {
        static GLOBAL: OnceLock<FftPlanCache> = OnceLock::new();
        GLOBAL.get_or_init(FftPlanCache::new)
    }

    /// The forward real FFT of length `len`, planned on first use.
    pub fn real_forward(&self, len: usize) -> RealForward {
        self.forward.get_or_plan(len)
    }

    /// The inverse real FFT of length `len`, planned on first use.
    pub fn real_inverse(&self, len: usize) -> RealInverse {
        self.inverse.get_or_plan(len)
    }

    /// Number of lengths with a cached forward plan.
    pub fn forward_lengths(&self) -> usize {
        self.forward.lengths()
    }

    /// Number of lengths with a cached inverse plan.
    pub fn inverse_lengths(&self) -> usize {
        self.inverse.lengths()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_length_gives_the_same_plan() {
        let cache = FftPlanCache::new();
        let a = cache.real_forward(1009);
        let b = cache.real_forward(1009);
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(a.len(), 1009);
        let c = cache.real_forward(1000);
        assert!(!Arc::ptr_eq(&a, &c));
        let i1 = cache.real_inverse(1000);
        let i2 = cache.real_inverse(1000);
        assert!(Arc::ptr_eq(&i1, &i2));
        assert_eq!((cache.forward_lengths(), cache.inverse_lengths()), (2, 1));
    }

    #[test]
    fn cache_is_bounded_and_old_plans_stay_usable() {
        let cache = FftPlanCache::new();
        let first = cache.real_forward(1);
        for len in 2..=FftPlanCache::MAX_LENGTHS + 1 {
            cache.real_forward(len);
        }
        assert_eq!(cache.forward_lengths(), 1, "the cache should have been emptied once full");
        let mut input = vec![3.0];
        let mut output = first.make_output_vec();
        first.process(&mut input, &mut output).unwrap();
        assert_eq!(output[0].re, 3.0);
    }

    #[test]
    fn long_lengths_are_planned_but_not_kept_and_the_points_are_bounded() {
        let cache = FftPlanCache::new();
        let long = FftPlanCache::MAX_CACHED_LEN + 1;
        let plan = cache.real_forward(long);
        assert_eq!(plan.len(), long);
        assert_eq!(cache.forward_lengths(), 0, "a length above MAX_CACHED_LEN is not kept");
        // Lengths of MAX_CACHED_LEN each: the budget holds MAX_CACHED_POINTS / MAX_CACHED_LEN of them at once.
        let per_budget = FftPlanCache::MAX_CACHED_POINTS / FftPlanCache::MAX_CACHED_LEN;
        for k in 0..=per_budget {
            cache.real_inverse(FftPlanCache::MAX_CACHED_LEN - k);
            assert!(cache.inverse_lengths() <= per_budget, "after {} lengths", k + 1);
        }
        assert_eq!(cache.inverse_lengths(), 1, "the cache was emptied when the next length passed the budget");
    }

    #[test]
    fn plans_are_shared_across_threads() {
        let cache = FftPlanCache::new();
        let plans: Vec<RealForward> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..4).map(|_| scope.spawn(|| cache.real_forward(4096))).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for plan in &plans[1..] {
            assert!(Arc::ptr_eq(&plans[0], plan), "threads got different plans for one length");
        }
        assert_eq!(cache.forward_lengths(), 1);
    }
}

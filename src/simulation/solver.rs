//! The equations of motion (thesis eq. 67 with the frame of the module docs) and their fixed-step RK4 integration.
//!
//! Hot-loop choices (measured by `benches/simulate.rs`): the cage and shaft angles advance by exact rotations per half
//! step, so each stage costs no sin/cos; the balls' directions come from a precomputed table of `2 pi j / Z`
//! rotations; `K d^e` comes from a table and a short polynomial (`power.rs`; `exp(e ln d)` was 40 % of the profile)
//! and only for compressed balls; each spall's angle is
//! reduced once per stage, not once per ball; nothing allocates inside the loop. The rotation recurrences are
//! re-seeded from `sin_cos` of the exact angles every 64 output samples, so rounding cannot drift.

use std::f64::consts::{PI, TAU};

use rand::Rng;

use super::power::ScaledPower;
use super::rig::StaticLoadPath;
use super::spall::{profile_at, SpallLocation, SpallProfile};
use super::{EffectiveParams, EffectiveSpall, SimulationError};

/// The rotation recurrences restart from exact `sin_cos` of the angles every this many output samples (and whenever
/// the cage speed changes); in between they drift by about 1e-16 per step.
const RESEED_SAMPLES: usize = 64;

/// State: housing x, y; shaft x, y; then their velocities.
pub(crate) type State = [f64; 8];

#[derive(Debug, Clone, Copy)]
enum SpallKind {
    /// Azimuth where the spall starts (at t = 0 for an inner race spall, which then turns with the shaft).
    Race { start: f64, turns_with_shaft: bool },
    /// `psi_outer = wrap(offset + spin)`; the inner contact is half a turn further.
    Ball { ball: usize, offset: f64, depth_inner: f64 },
}

#[derive(Debug, Clone, Copy)]
struct SpallModel {
    kind: SpallKind,
    span: f64,
    depth: f64,
    profile: SpallProfile,
}

/// Angles and their trigonometry at one RK4 stage.
#[derive(Debug, Clone, Copy)]
struct Stage {
    cage: f64,
    cage_cs: (f64, f64),
    shaft: f64,
    shaft_cs: (f64, f64),
    spin: f64,
    cage_rate: f64,
    spin_rate: f64,
}

impl Stage {
    /// The stage `dt` later: angles advanced at their rates, their cos/sin by the matching rotations `(cos, sin)`.
    #[inline]
    fn advanced(&self, dt: f64, shaft_rate: f64, cage_rotation: (f64, f64), shaft_rotation: (f64, f64)) -> Stage {
        Stage {
            cage: self.cage + self.cage_rate * dt,
            cage_cs: rotate(self.cage_cs, cage_rotation),
            shaft: self.shaft + shaft_rate * dt,
            shaft_cs: rotate(self.shaft_cs, shaft_rotation),
            spin: self.spin + self.spin_rate * dt,
            ..*self
        }
    }
}

#[derive(Debug)]
pub(crate) struct Model {
    balls: usize,
    /// cos, sin and angle of 2 pi j / Z.
    ball_cos: Vec<f64>,
    ball_sin: Vec<f64>,
    ball_angle: Vec<f64>,
    stiffness: f64,
    exponent: f64,
    /// `K d^e` by table and polynomial, for the hot loop.
    power: ScaledPower,
    offset_force: f64,
    damping: f64,
    clearance: f64,
    m_h: f64,
    m_s: f64,
    k_h: f64,
    k_s: f64,
    d_h: f64,
    d_s: f64,
    static_load: f64,
    static_load_path: StaticLoadPath,
    /// Housing position where `K_h` exerts no force: 0 when it shares the static load (thesis eq. 67), the loaded
    /// rest position when the load goes through the bearing.
    housing_rest: f64,
    shaft_rate: f64,
    cage_rate_nominal: f64,
    spin_rate_nominal: f64,
    unbalance: f64,
    /// (force, cos phase, sin phase, cos plane, sin plane)
    misalignment: Option<(f64, f64, f64, f64, f64)>,
    /// (force, clip, cos phase, sin phase)
    looseness: Option<(f64, f64, f64, f64)>,
    slip: Option<(f64, f64)>,
    spalls: Vec<SpallModel>,
    sample_period: f64,
    substeps: u32,
    cage_phase: f64,
    /// (cos, sin) of the sensor's direction from the load axis.
    sensor_cs: (f64, f64),
}

/// `x` reduced to `[0, 2 pi)`. A truncating cast instead of `floor`: on the x86-64 baseline `floor` is a libm
/// call, and it was 5 % of a run's profile.
#[inline]
#[allow(
    clippy::cast_possible_truncation,
    reason = "truncating toward zero is the point; the phases are far below 2^63"
)]
fn wrap(x: f64) -> f64 {
    let w = x - TAU * ((x * (1.0 / TAU)) as i64 as f64);
    if w < 0.0 {
        w + TAU
    } else if w >= TAU {
        w - TAU
    } else {
        w
    }
}

/// Most spalls one simulation may carry (their per-stage angles live in a fixed stack array).
pub(crate) const MAX_SPALLS: usize = 16;

#[inline]
fn rotate((c, s): (f64, f64), (rc, rs): (f64, f64)) -> (f64, f64) {
    (c * rc - s * rs, s * rc + c * rs)
}

impl SpallModel {
    fn new(e: &EffectiveSpall) -> Self {
        let span = e.spall.span_rad;
        let kind = match e.spall.location {
            SpallLocation::OuterRace { position_rad } => {
                SpallKind::Race { start: position_rad - span / 2.0, turns_with_shaft: false }
            }
            SpallLocation::InnerRace { phase_rad } => {
                SpallKind::Race { start: phase_rad - span / 2.0, turns_with_shaft: true }
            }
            SpallLocation::Ball { ball_index, phase_rad } => SpallKind::Ball {
                ball: ball_index as usize,
                offset: span / 2.0 - phase_rad,
                depth_inner: e.depth_inner_contact_m,
            },
        };
        SpallModel { kind, span, depth: e.depth_m, profile: e.spall.profile }
    }
}

impl Model {
    pub(crate) fn new(eff: &EffectiveParams) -> Self {
        let z = eff.bearing.rolling_elements() as usize;
        let ball_angle: Vec<f64> = (0..z).map(|j| TAU * j as f64 / z as f64).collect();
        let shaft_rate = eff.shaft_hz * TAU;
        let orders = eff.bearing.characteristic_orders();
        let spalls = eff.spalls.iter().map(SpallModel::new).collect();
        let mut model = Model {
            balls: z,
            ball_cos: ball_angle.iter().map(|a| a.cos()).collect(),
            ball_sin: ball_angle.iter().map(|a| a.sin()).collect(),
            ball_angle,
            stiffness: eff.contact.stiffness,
            exponent: eff.contact.exponent,
            power: ScaledPower::new(eff.contact.stiffness, eff.contact.exponent),
            offset_force: eff.contact.offset_force_n,
            damping: eff.contact.damping_n_s_per_m,
            clearance: eff.radial_clearance_m,
            m_h: eff.rig.housing_mass_kg,
            m_s: eff.rig.shaft_mass_kg,
            k_h: eff.rig.housing_stiffness_n_per_m,
            k_s: eff.rig.shaft_stiffness_n_per_m,
            d_h: eff.rig.housing_damping_n_s_per_m,
            d_s: eff.rig.shaft_damping_n_s_per_m,
            static_load: eff.static_load_n,
            static_load_path: eff.rig.static_load_path,
            housing_rest: 0.0,
            shaft_rate,
            cage_rate_nominal: orders.ftf * shaft_rate,
            spin_rate_nominal: orders.bsf * shaft_rate,
            unbalance: eff.unbalance_force_n,
            misalignment: eff.misalignment.map(|m| {
                let (s, c) = m.phase_rad.sin_cos();
                let (ps, pc) = m.plane_rad.sin_cos();
                (m.force_n, c, s, pc, ps)
            }),
            looseness: eff.looseness.map(|l| {
                let (s, c) = l.phase_rad.sin_cos();
                (l.force_n, l.clip, c, s)
            }),
            slip: eff.cage_slip.map(|s| (s.min_fraction, s.max_fraction)),
            spalls,
            sample_period: 1.0 / eff.sample_rate_hz,
            substeps: eff.substeps_per_sample,
            cage_phase: eff.cage_phase_rad,
            sensor_cs: {
                let (s, c) = eff.sensor_angle_deg.to_radians().sin_cos();
                (c, s)
            },
        };
        if model.static_load_path == StaticLoadPath::ThroughBearing {
            model.housing_rest = model.static_equilibrium()[0];
        }
        model
    }

    /// Radial force of the healthy bearing along x when the shaft sits `u` from the housing centre along +x,
    /// with the balls at the initial cage angle.
    fn static_bearing_force(&self, u: f64) -> f64 {
        let (s0, c0) = self.cage_phase.sin_cos();
        (0..self.balls)
            .map(|j| {
                let c = c0 * self.ball_cos[j] - s0 * self.ball_sin[j];
                let d = u * c - self.clearance;
                if d > 0.0 {
                    (self.stiffness * d.powf(self.exponent) + self.offset_force) * c
                } else {
                    0.0
                }
            })
            .sum()
    }

    /// Load carried by the healthy bearing at rest, its radial stiffness there (`sum K e d^(e-1) cos^2 phi`), and
    /// how many balls carry load: compressed by more than 1e-9 of the most compressed one, so that a ball at exactly
    /// +-90 deg without clearance, touched only by the rounding of `cos`, does not count.
    pub(crate) fn static_bearing(&self) -> (f64, f64, u32) {
        let state = self.static_equilibrium();
        let u = state[2] - state[0];
        let (s0, c0) = self.cage_phase.sin_cos();
        let compression = |j: usize| {
            let c = c0 * self.ball_cos[j] - s0 * self.ball_sin[j];
            (u * c - self.clearance, c)
        };
        let deepest = (0..self.balls).map(|j| compression(j).0).fold(0.0, f64::max);
        let mut stiffness = 0.0;
        let mut loaded = 0;
        for j in 0..self.balls {
            let (d, c) = compression(j);
            if d > 0.0 {
                stiffness += self.stiffness * self.exponent * d.powf(self.exponent - 1.0) * c * c;
                if d > 1e-9 * deepest {
                    loaded += 1;
                }
            }
        }
        (-state[2] * self.k_s, stiffness, loaded)
    }

    /// Static equilibrium along the load axis (y = 0) of the healthy bearing at the initial cage angle, by bisection
    /// on `u = x_s - x_h`, with `x_s = -F_b / K_s` and
    /// - load shared with the housing: `x_h = (F_b - F_static) / K_h`, so `u + F_b / K_s + (F_b - F_static) / K_h = 0`;
    /// - load through the bearing: `F_b(u) = F_static`, and the housing rests at `x_h = x_s - u` (where `K_h` is
    ///   relaxed). Without load the shaft is centred in the clearance.
    pub(crate) fn static_equilibrium(&self) -> State {
        let residual = |u: f64| {
            let f = self.static_bearing_force(u);
            match self.static_load_path {
                StaticLoadPath::SharedWithHousing => u + f / self.k_s + (f - self.static_load) / self.k_h,
                StaticLoadPath::ThroughBearing => f - self.static_load,
            }
        };
        let through_bearing = self.static_load_path == StaticLoadPath::ThroughBearing;
        let u = if through_bearing && self.static_load <= 0.0 {
            // F_b vanishes on the whole of |u| <= C_r; bisection would stop at an edge of it.
            0.0
        } else {
            let (mut lo, mut hi) = (-1e-2, 1e-2);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if residual(mid) < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let f = self.static_bearing_force(u);
        let x_s = -f / self.k_s;
        let x_h = if through_bearing { x_s - u } else { (f - self.static_load) / self.k_h };
        [x_h, 0.0, x_s, 0.0, 0.0, 0.0, 0.0, 0.0]
    }

    /// Per spall, the spall coordinate of ball 0 at this stage (for a ball spall, of its contact with the outer race).
    #[inline]
    fn spall_bases(&self, st: &Stage, bases: &mut [f64; MAX_SPALLS]) {
        for (base, sp) in bases.iter_mut().zip(&self.spalls) {
            *base = match sp.kind {
                SpallKind::Race { start, turns_with_shaft: false } => wrap(st.cage - start),
                SpallKind::Race { start, turns_with_shaft: true } => wrap(st.cage - start - st.shaft),
                SpallKind::Ball { offset, .. } => wrap(offset + st.spin),
            };
        }
    }

    /// The relief `C_d beta` of ball `j` and its rate, summed over the spalls.
    #[inline]
    fn relief(&self, j: usize, st: &Stage, bases: &[f64; MAX_SPALLS]) -> (f64, f64) {
        let mut relief = 0.0;
        let mut rate = 0.0;
        for (sp, &base) in self.spalls.iter().zip(bases) {
            match sp.kind {
                SpallKind::Race { turns_with_shaft, .. } => {
                    let mut psi = base + self.ball_angle[j];
                    if psi >= TAU {
                        psi -= TAU;
                    }
                    if psi < sp.span {
                        let (b, db) = profile_at(sp.profile, psi, sp.span);
                        let psi_rate = if turns_with_shaft { st.cage_rate - self.shaft_rate } else { st.cage_rate };
                        relief += sp.depth * b;
                        rate += sp.depth * db * psi_rate;
                    }
                }
                SpallKind::Ball { ball, depth_inner, .. } => {
                    if ball == j {
                        if base < sp.span {
                            let (b, db) = profile_at(sp.profile, base, sp.span);
                            relief += sp.depth * b;
                            rate += sp.depth * db * st.spin_rate;
                        }
                        let mut psi_inner = base + PI;
                        if psi_inner >= TAU {
                            psi_inner -= TAU;
                        }
                        if psi_inner < sp.span {
                            let (b, db) = profile_at(sp.profile, psi_inner, sp.span);
                            relief += depth_inner * b;
                            rate += depth_inner * db * st.spin_rate;
                        }
                    }
                }
            }
        }
        (relief, rate)
    }

    /// Time derivative of the state; its elements 4 and 5 are the housing acceleration along x and y.
    #[inline]
    fn derivative(&self, y: &State, st: &Stage) -> State {
        let [xh, yh, xs, ys, vxh, vyh, vxs, vys] = *y;
        let (drx, dry) = (xs - xh, ys - yh);
        let (vrx, vry) = (vxs - vxh, vys - vyh);
        let (cc, cs) = st.cage_cs;
        let mut fx = 0.0;
        let mut fy = 0.0;
        let no_spalls = self.spalls.is_empty();
        let mut bases = [0.0; MAX_SPALLS];
        if !no_spalls {
            self.spall_bases(st, &mut bases);
        }
        for j in 0..self.balls {
            let c = cc * self.ball_cos[j] - cs * self.ball_sin[j];
            let s = cs * self.ball_cos[j] + cc * self.ball_sin[j];
            let (relief, relief_rate) = if no_spalls { (0.0, 0.0) } else { self.relief(j, st, &bases) };
            let d = drx * c + dry * s - self.clearance - relief;
            if d > 0.0 {
                let dv = vrx * c + vry * s + st.cage_rate * (dry * c - drx * s) - relief_rate;
                let mut q = self.power.eval(d) + self.offset_force;
                if dv > 0.0 {
                    q += self.damping * dv;
                }
                fx += q * c;
                fy += q * s;
            }
        }
        let (sc, ss) = st.shaft_cs;
        let mut shaft_fx = self.unbalance * sc;
        let mut shaft_fy = self.unbalance * ss;
        if let Some((f, pc, ps, plc, pls)) = self.misalignment {
            // cos(2 theta + phase) from the shaft's cos/sin.
            let c2 = sc * sc - ss * ss;
            let s2 = 2.0 * sc * ss;
            let amp = f * (c2 * pc - s2 * ps);
            shaft_fx += amp * plc;
            shaft_fy += amp * pls;
        }
        let mut housing_fx = fx - self.static_load;
        if let Some((f, clip, pc, ps)) = self.looseness {
            let c = sc * pc - ss * ps;
            if c > clip {
                housing_fx += f * (c - clip) / (1.0 - clip);
            }
        }
        [
            vxh,
            vyh,
            vxs,
            vys,
            (housing_fx - self.d_h * vxh - self.k_h * (xh - self.housing_rest)) / self.m_h,
            (fy - self.d_h * vyh - self.k_h * yh) / self.m_h,
            (-fx + shaft_fx - self.d_s * vxs - self.k_s * xs) / self.m_s,
            (-fy + shaft_fy - self.d_s * vys - self.k_s * ys) / self.m_s,
        ]
    }

    /// Integrates `skip + keep` output samples from `initial`, pushing the sensor's reading of the last `keep`
    /// onto `out`; returns the state at the end of the run.
    pub(crate) fn integrate<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        initial: State,
        skip: usize,
        out: &mut Vec<f64>,
        keep: usize,
    ) -> Result<State, SimulationError> {
        let dt = self.sample_period;
        let h = dt / f64::from(self.substeps);
        let half = 0.5 * h;
        let shaft_half = (self.shaft_rate * half).sin_cos();
        let shaft_half = (shaft_half.1, shaft_half.0);
        // Slip is redrawn once per shaft revolution, at the output sample nearest to it.
        #[allow(
            clippy::cast_possible_truncation,
            reason = "samples per turn of a checked speed and rate: finite, >= 1"
        )]
        let samples_per_rev = ((1.0 / (self.shaft_rate / TAU)) / dt).round().max(1.0) as usize;
        let mut slip = 0.0;
        let (mut cage, mut shaft, mut spin) = (wrap(self.cage_phase), 0.0_f64, 0.0_f64);
        let mut y = initial;
        out.reserve(keep);
        let (mut cage_rate, mut spin_rate, mut cage_half) = self.slipped_rates(0.0, half);
        let (mut cage_cs, mut shaft_cs) = ((1.0, 0.0), (1.0, 0.0));
        for n in 0..skip + keep {
            let redraw = n % samples_per_rev == 0;
            if redraw {
                if let Some((lo, hi)) = self.slip {
                    slip = if hi > lo { rng.random_range(lo..=hi) } else { lo };
                }
                (cage_rate, spin_rate, cage_half) = self.slipped_rates(slip, half);
            }
            if redraw || n % RESEED_SAMPLES == 0 {
                let (cs, cc) = cage.sin_cos();
                let (ss, sc) = shaft.sin_cos();
                cage_cs = (cc, cs);
                shaft_cs = (sc, ss);
            }
            let mut st0 = Stage { cage, cage_cs, shaft, shaft_cs, spin, cage_rate, spin_rate };
            for k in 0..self.substeps {
                let mid = st0.advanced(half, self.shaft_rate, cage_half, shaft_half);
                let end = mid.advanced(half, self.shaft_rate, cage_half, shaft_half);
                let reading = self.rk4_step(&mut y, [&st0, &mid, &end], h, half);
                if k == 0 && n >= skip {
                    out.push(reading);
                }
                st0 = end;
            }
            if !y.iter().all(|v| v.is_finite()) {
                return Err(SimulationError::Diverged { time_s: (n + 1) as f64 * dt, step_s: h });
            }
            cage_cs = st0.cage_cs;
            shaft_cs = st0.shaft_cs;
            cage = wrap(cage + cage_rate * dt);
            shaft = wrap(shaft + self.shaft_rate * dt);
            spin = wrap(spin + spin_rate * dt);
        }
        Ok(y)
    }

    /// Cage and spin rates under a cage slip, and the cage's rotation over half a step as (cos, sin).
    fn slipped_rates(&self, slip: f64, half: f64) -> (f64, f64, (f64, f64)) {
        let cage_rate = self.cage_rate_nominal * (1.0 - slip);
        let spin_rate = self.spin_rate_nominal * (1.0 - slip);
        let (s, c) = (cage_rate * half).sin_cos();
        (cage_rate, spin_rate, (c, s))
    }

    /// One classic RK4 step of length `h` (`half` = h / 2) from the stages at its start, middle and end; returns the
    /// sensor's reading (the housing acceleration along its direction) at the start.
    #[inline]
    fn rk4_step(&self, y: &mut State, [start, mid, end]: [&Stage; 3], h: f64, half: f64) -> f64 {
        let k1 = self.derivative(y, start);
        let mut tmp = [0.0; 8];
        for i in 0..8 {
            tmp[i] = y[i] + half * k1[i];
        }
        let k2 = self.derivative(&tmp, mid);
        for i in 0..8 {
            tmp[i] = y[i] + half * k2[i];
        }
        let k3 = self.derivative(&tmp, mid);
        for i in 0..8 {
            tmp[i] = y[i] + h * k3[i];
        }
        let k4 = self.derivative(&tmp, end);
        for i in 0..8 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        // At angle 0 (cos 1, sin 0 exactly) this is k1[4] bit for bit.
        k1[4] * self.sensor_cs.0 + k1[5] * self.sensor_cs.1
    }
}

//! The physics simulator: a radial ball bearing with the reduced EHD contact law and localised spalls, on the 4-DOF
//! Paderborn test rig (thesis chapter 3 and section 4.3, read through `model-notes.md`).
//!
//! Conventions:
//! - SI units (m, s, N, kg, rad) unless a name says otherwise (`_deg`, `_rpm`, `_hz`).
//! - Frame of `model-notes.md`: ball `j` at azimuth `phi_j = phi_c + 2 pi j / Z` (j from 0, `phi_c` the cage angle),
//!   compression `d_j = drx cos phi_j + dry sin phi_j - C_r - relief_j` with `drx = x_s - x_h`; the balls push the
//!   housing with `+sum Q_j (cos, sin)` and the shaft with the opposite.
//! - The static load presses the housing toward -x, so the shaft bears on the balls around `phi = 0`: the load zone
//!   is centred at azimuth 0, where thesis eq. 3-4 and Fig. 2 put the most loaded ball (eq. 67 writes `+F_static`
//!   on an axis whose direction it leaves open). The output is the housing acceleration a sensor mounted at
//!   `sensor_angle_deg` from the load axis reads, `a_x cos a + a_y sin a` (0, the default, is along the load).
//!   By default the housing's support `K_h` shares that load with the bearing (eq. 67); [`StaticLoadPath`] on the
//!   rig sends it all through the bearing instead, as in a machine whose rotor loads its bearings.
//! - Time 0 is the start of the settling time: then the unbalance points along +x, the cage (ball 0) is at
//!   `cage_phase_rad`, and inner race and ball spalls are at their `phase_rad`.
//! - Integration: classic RK4 with a fixed step, a whole number of steps per output sample (see `simulate.rs`
//!   benches and the step-halving test for the measurements behind the automatic step). The record starts from the
//!   static equilibrium of the healthy bearing; `settling_s` of response is computed and discarded first.
//! - Readings where the thesis is loose: the cage slip of eq. A1.21 is a lag (the cage runs slower than rolling),
//!   a fraction drawn once per shaft revolution, and the ball spin slows with it; a ball spall meets a race while
//!   the spin angle is within the spall's own span on the ball (eq. 35 compares the spin angle with race-frame
//!   spans, which would shorten the passage by `de/d_o`); misalignment and looseness follow the force models
//!   documented on [`Misalignment`] and [`Looseness`].
//!
//! Use: [`SimulationParams`] (plain data, serde) -> [`SimulationParams::check`] -> [`Simulation`] ->
//! [`Simulation::run`] with a seeded RNG (used for cage slip) -> [`SimulatedRecord`]. Noise and mixing with a real
//! healthy record are pure functions on slices: [`add_white_noise`], [`mix_with_healthy`] (resampling a record on
//! its own is [`crate::dsp::resample()`]).
//!
//! ```
//! use rand::SeedableRng;
//! use spall::simulation::{add_white_noise, DepthSpec, PaderbornCondition, SimulationParams, Spall};
//!
//! let sim = SimulationParams::paderborn(PaderbornCondition::N15M07F10)
//!     .spall(Spall::outer_race(1.8f64.to_radians(), DepthSpec::Ratio(0.9)))
//!     .duration_s(0.05)
//!     .check()?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let record = sim.run(&mut rng)?;
//! assert_eq!(record.acceleration_m_s2.len(), 3200);
//! assert!((record.effective.characteristic_hz.bpfo - 76.36).abs() < 0.01);
//! let noisy = add_white_noise(&record.acceleration_m_s2, -5.0, &mut rng)?;
//! # let _ = noisy;
//! # Ok::<(), spall::simulation::SimulationError>(())
//! ```

mod contact;
mod power;
mod rig;
mod signal;
mod solver;
mod spall;

use serde::{Deserialize, Serialize};

pub use contact::{
    hertz_stiffness, ContactLaw, GrooveConformity, PaderbornCondition, ReducedContact, DEFAULT_GROOVE_CONFORMITY,
    STEEL_POISSON_RATIO, STEEL_YOUNG_MODULUS_PA,
};
pub use rig::{CageSlip, Looseness, Misalignment, Mode, RigParams, StaticLoadPath, Unbalance};
pub use signal::{add_white_noise, mix_with_healthy, rms};
pub use spall::{max_depth_m, DepthSpec, EffectiveSpall, Spall, SpallLocation, SpallProfile};

use crate::bearing::{BearingGeometry, CharacteristicOrders};
use crate::domain::{DomainError, SampleRate, ShaftSpeed};

/// Errors from describing or running a simulation, mixing or adding noise. Each names the field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    #[error("simulation parameter '{field}' must be {expected}, got {value}")]
    InvalidField { field: String, expected: &'static str, value: f64 },
    #[error(
        "sample_rate_hz {sample_rate_hz} Hz is below twice the rig's highest mode ({highest_mode_hz:.0} Hz); \
         sample at {min_rate_hz:.0} Hz or more"
    )]
    SampleRateBelowRigModes { sample_rate_hz: f64, highest_mode_hz: f64, min_rate_hz: f64 },
    #[error("spalls[{spall_index}].ball_index {ball_index} is out of range: the bearing has {rolling_elements} balls")]
    BallIndex { spall_index: usize, ball_index: u32, rolling_elements: u32 },
    #[error("simulation parameter '{field}': {source}")]
    Domain { field: &'static str, source: DomainError },
    #[error(
        "the record would have {samples} samples (duration_s + settling_s at sample_rate_hz), above the {max} allowed"
    )]
    TooManySamples { samples: u64, max: u64 },
    #[error(
        "the run would take {steps} RK4 steps (samples x substeps_per_sample), above the {max} allowed; shorten \
         duration_s or lower substeps_per_sample"
    )]
    TooManySteps { steps: u64, max: u64 },
    #[error(
        "the integration diverged at t = {time_s} s (step {step_s} s); raise substeps_per_sample or check the rig and \
         contact parameters"
    )]
    Diverged { time_s: f64, step_s: f64 },
    #[error(
        "the healthy record is too short: {got_samples} samples at {healthy_rate_hz} Hz ({got_s:.4} s), the simulated \
         record needs {needed_samples} samples ({needed_s:.4} s)"
    )]
    HealthyTooShort { got_samples: usize, healthy_rate_hz: f64, got_s: f64, needed_samples: usize, needed_s: f64 },
    #[error("{what} is empty")]
    Empty { what: &'static str },
    #[error("{what} has zero RMS (or non-finite samples); cannot scale against it")]
    Silent { what: &'static str },
}

impl SimulationError {
    pub(crate) fn invalid(field: impl Into<String>, expected: &'static str, value: f64) -> Self {
        SimulationError::InvalidField { field: field.into(), expected, value }
    }
}

/// Most samples one run may produce (settling included): 2^26, 17 minutes at 64 kHz, 512 MiB of f64.
pub const MAX_SAMPLES: u64 = 1 << 26;
/// Most RK4 steps one run may take: 2^30, a few minutes of one core, so no parameter set can hang a caller.
pub const MAX_STEPS: u64 = 1 << 30;

/// Unchecked description of one simulation (linfa style: set fields or use the builder, then `check`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationParams {
    pub bearing: BearingGeometry,
    #[serde(default)]
    pub rig: RigParams,
    pub contact: ContactLaw,
    pub shaft_rpm: f64,
    /// Static radial load on the housing, N.
    pub static_load_n: f64,
    /// Load torque, N m: a label carried to the output, not part of the model.
    #[serde(default)]
    pub torque_nm: Option<f64>,
    /// Radial clearance C_r, m; negative is an interference fit (preload).
    #[serde(default)]
    pub radial_clearance_m: f64,
    #[serde(default)]
    pub cage_slip: Option<CageSlip>,
    #[serde(default)]
    pub unbalance: Option<Unbalance>,
    #[serde(default)]
    pub misalignment: Option<Misalignment>,
    #[serde(default)]
    pub looseness: Option<Looseness>,
    #[serde(default)]
    pub spalls: Vec<Spall>,
    pub duration_s: f64,
    pub sample_rate_hz: f64,
    #[serde(default = "default_settling_s")]
    pub settling_s: f64,
    /// Cage angle at t = 0, rad.
    #[serde(default)]
    pub cage_phase_rad: f64,
    /// RK4 steps per output sample; `None` chooses from [`Simulation::MAX_STEP_S`] and the rig's modes.
    #[serde(default)]
    pub substeps_per_sample: Option<u32>,
    /// Direction the sensor reads, degrees from the load axis (+x) toward +y: it reads `a_x cos a + a_y sin a`.
    #[serde(default)]
    pub sensor_angle_deg: f64,
}

fn default_settling_s() -> f64 {
    SimulationParams::DEFAULT_SETTLING_S
}

impl SimulationParams {
    /// Settling time discarded by default: 0.1 s is 40 time constants of the lowest Paderborn mode (1312 Hz at
    /// 4.9 %), far more than the start from static equilibrium needs.
    pub const DEFAULT_SETTLING_S: f64 = 0.1;

    /// A healthy bearing on a rig, 1 s at 64 kHz, no clearance and no extra excitation.
    pub fn new(bearing: BearingGeometry, contact: ContactLaw, shaft_rpm: f64, static_load_n: f64) -> Self {
        Self {
            bearing,
            rig: RigParams::paderborn(),
            contact,
            shaft_rpm,
            static_load_n,
            torque_nm: None,
            radial_clearance_m: 0.0,
            cage_slip: None,
            unbalance: None,
            misalignment: None,
            looseness: None,
            spalls: Vec::new(),
            duration_s: 1.0,
            sample_rate_hz: 64_000.0,
            settling_s: Self::DEFAULT_SETTLING_S,
            cage_phase_rad: 0.0,
            substeps_per_sample: None,
            sensor_angle_deg: 0.0,
        }
    }

    /// Bearing 6203 on the Paderborn rig at one of the data set's conditions, with its Table 3 contact law.
    pub fn paderborn(condition: PaderbornCondition) -> Self {
        let bearing = BearingGeometry::preset("6203").expect("the 6203 preset is built in");
        let mut params = Self::new(
            bearing,
            ContactLaw::PaderbornTable3 { condition },
            condition.shaft_rpm(),
            condition.static_load_n(),
        );
        params.torque_nm = Some(condition.torque_nm());
        params
    }

    pub fn rig(mut self, rig: RigParams) -> Self {
        self.rig = rig;
        self
    }
    pub fn contact(mut self, contact: ContactLaw) -> Self {
        self.contact = contact;
        self
    }
    pub fn shaft_rpm(mut self, rpm: f64) -> Self {
        self.shaft_rpm = rpm;
        self
    }
    pub fn static_load_n(mut self, load_n: f64) -> Self {
        self.static_load_n = load_n;
        self
    }
    pub fn radial_clearance_m(mut self, clearance_m: f64) -> Self {
        self.radial_clearance_m = clearance_m;
        self
    }
    pub fn cage_slip(mut self, slip: Option<CageSlip>) -> Self {
        self.cage_slip = slip;
        self
    }
    pub fn unbalance(mut self, unbalance: Option<Unbalance>) -> Self {
        self.unbalance = unbalance;
        self
    }
    pub fn misalignment(mut self, misalignment: Option<Misalignment>) -> Self {
        self.misalignment = misalignment;
        self
    }
    pub fn looseness(mut self, looseness: Option<Looseness>) -> Self {
        self.looseness = looseness;
        self
    }
    /// Adds a spall (several may be present at once).
    pub fn spall(mut self, spall: Spall) -> Self {
        self.spalls.push(spall);
        self
    }
    pub fn duration_s(mut self, duration_s: f64) -> Self {
        self.duration_s = duration_s;
        self
    }
    pub fn sample_rate_hz(mut self, sample_rate_hz: f64) -> Self {
        self.sample_rate_hz = sample_rate_hz;
        self
    }
    pub fn settling_s(mut self, settling_s: f64) -> Self {
        self.settling_s = settling_s;
        self
    }
    pub fn cage_phase_rad(mut self, phase_rad: f64) -> Self {
        self.cage_phase_rad = phase_rad;
        self
    }
    pub fn sensor_angle_deg(mut self, angle_deg: f64) -> Self {
        self.sensor_angle_deg = angle_deg;
        self
    }

    pub fn substeps_per_sample(mut self, substeps: Option<u32>) -> Self {
        self.substeps_per_sample = substeps;
        self
    }

    /// Validates everything and prepares the run.
    pub fn check(&self) -> Result<Simulation, SimulationError> {
        let speed = ShaftSpeed::from_rpm(self.shaft_rpm)
            .map_err(|source| SimulationError::Domain { field: "shaft_rpm", source })?;
        let sample_rate = SampleRate::new(self.sample_rate_hz)
            .map_err(|source| SimulationError::Domain { field: "sample_rate_hz", source })?;
        self.rig.check()?;
        let contact = self.contact.resolve(&self.bearing)?;
        self.check_scalars()?;
        let unbalance_force_n = self.unbalance_force_n(speed)?;
        self.check_forces()?;
        if self.spalls.len() > solver::MAX_SPALLS {
            return Err(SimulationError::invalid("spalls", "at most 16 spalls", self.spalls.len() as f64));
        }
        let spalls = self
            .spalls
            .iter()
            .enumerate()
            .map(|(i, s)| spall::effective_spall(&self.bearing, s, i))
            .collect::<Result<Vec<_>, _>>()?;
        let rig_modes = self.rig.linear_modes();
        let highest_mode_hz = rig_modes[1].natural_hz;
        if sample_rate.hz() < 2.0 * highest_mode_hz {
            return Err(SimulationError::SampleRateBelowRigModes {
                sample_rate_hz: sample_rate.hz(),
                highest_mode_hz,
                min_rate_hz: 2.0 * highest_mode_hz,
            });
        }
        let counts = self.sample_counts(sample_rate)?;
        let checked = Checked { speed, sample_rate, contact, unbalance_force_n, spalls, rig_modes };
        let mut effective = self.effective_params(checked, &counts);
        (effective.bearing_load_n, effective.bearing_stiffness_n_per_m, effective.loaded_balls) =
            solver::Model::new(&effective).static_bearing();
        let substeps = self.substeps_per_sample.unwrap_or_else(|| self.automatic_substeps(&effective, speed));
        let steps = counts.total_n * u64::from(substeps);
        if steps > MAX_STEPS {
            return Err(SimulationError::TooManySteps { steps, max: MAX_STEPS });
        }
        effective.substeps_per_sample = substeps;
        effective.step_s = counts.sample_period_s / f64::from(substeps);
        Ok(Simulation { sample_rate, effective })
    }

    /// What the run uses, before the static bearing and the step are known (one substep per sample, no load).
    fn effective_params(&self, checked: Checked, counts: &SampleCounts) -> EffectiveParams {
        let Checked { speed, sample_rate, contact, unbalance_force_n, spalls, rig_modes } = checked;
        let orders = self.bearing.characteristic_orders();
        EffectiveParams {
            shaft_rpm: speed.rpm(),
            shaft_hz: speed.hz(),
            static_load_n: self.static_load_n,
            torque_nm: self.torque_nm,
            bearing: self.bearing,
            characteristic_orders: orders,
            characteristic_hz: orders.scaled(speed.hz()),
            contact_law: self.contact.describe(),
            contact,
            bearing_load_n: 0.0,
            bearing_stiffness_n_per_m: 0.0,
            loaded_balls: 0,
            radial_clearance_m: self.radial_clearance_m,
            cage_slip: self.cage_slip,
            unbalance_force_n,
            misalignment: self.misalignment,
            looseness: self.looseness,
            spalls,
            rig: self.rig,
            rig_modes,
            sample_rate_hz: sample_rate.hz(),
            duration_s: counts.samples / sample_rate.hz(),
            samples: counts.samples_n,
            settling_s: counts.settling_samples / sample_rate.hz(),
            settling_samples: counts.settling_samples_n,
            cage_phase_rad: self.cage_phase_rad,
            sensor_angle_deg: self.sensor_angle_deg,
            integrator: "rk4, fixed step".to_string(),
            step_s: counts.sample_period_s,
            substeps_per_sample: 1,
        }
    }

    /// The plain numbers: load, torque, clearance, times, the cage's phase and slip.
    fn check_scalars(&self) -> Result<(), SimulationError> {
        finite_in("static_load_n", self.static_load_n, 0.0, 1e7, "between 0 and 1e7 N")?;
        if let Some(t) = self.torque_nm {
            finite_in("torque_nm", t, -1e6, 1e6, "a finite torque within +-1e6 N m")?;
        }
        finite_in("radial_clearance_m", self.radial_clearance_m, -1e-4, 1e-3, "between -1e-4 and 1e-3 m")?;
        finite_in("duration_s", self.duration_s, f64::MIN_POSITIVE, 3600.0, "above 0 and at most 3600 s")?;
        finite_in("settling_s", self.settling_s, 0.0, 3600.0, "between 0 and 3600 s")?;
        finite_in("cage_phase_rad", self.cage_phase_rad, -1e3, 1e3, "a finite angle within +-1000 rad")?;
        finite_in("sensor_angle_deg", self.sensor_angle_deg, -360.0, 360.0, "an angle within +-360 degrees")?;
        if let Some(slip) = self.cage_slip {
            finite_in("cage_slip.min_fraction", slip.min_fraction, 0.0, 0.2, "between 0 and 0.2")?;
            finite_in(
                "cage_slip.max_fraction",
                slip.max_fraction,
                slip.min_fraction,
                0.2,
                "between min_fraction and 0.2",
            )?;
        }
        Ok(())
    }

    /// Amplitude of the unbalance force at `speed`, N.
    fn unbalance_force_n(&self, speed: ShaftSpeed) -> Result<f64, SimulationError> {
        let w = speed.rad_per_s();
        let force_n = match self.unbalance {
            None => 0.0,
            Some(Unbalance::MassEccentricityKgM(me)) => {
                finite_in("unbalance.mass_eccentricity_kg_m", me, 0.0, 10.0, "between 0 and 10 kg m")? * w * w
            }
            Some(Unbalance::ForceN(f)) => finite_in("unbalance.force_n", f, 0.0, 1e7, "between 0 and 1e7 N")?,
        };
        finite_in("unbalance force m_e eps W^2", force_n, 0.0, 1e7, "at most 1e7 N")
    }

    fn check_forces(&self) -> Result<(), SimulationError> {
        if let Some(m) = self.misalignment {
            finite_in("misalignment.force_n", m.force_n, 0.0, 1e7, "between 0 and 1e7 N")?;
            finite_in("misalignment.phase_rad", m.phase_rad, -1e3, 1e3, "a finite angle within +-1000 rad")?;
            finite_in("misalignment.plane_rad", m.plane_rad, -1e3, 1e3, "a finite angle within +-1000 rad")?;
        }
        if let Some(l) = self.looseness {
            finite_in("looseness.force_n", l.force_n, 0.0, 1e7, "between 0 and 1e7 N")?;
            finite_in("looseness.clip", l.clip, 0.0, 0.99, "in [0, 0.99]")?;
            finite_in("looseness.phase_rad", l.phase_rad, -1e3, 1e3, "a finite angle within +-1000 rad")?;
        }
        Ok(())
    }

    /// Output and settling samples at `sample_rate`, within [`MAX_SAMPLES`], and a valid fixed substep count.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "whole numbers of samples, counted as integers once checked against MAX_SAMPLES (2^26); the \
                  error reports a larger count saturated"
    )]
    fn sample_counts(&self, sample_rate: SampleRate) -> Result<SampleCounts, SimulationError> {
        let samples = (self.duration_s * sample_rate.hz()).round().max(1.0);
        let settling_samples = (self.settling_s * sample_rate.hz()).round();
        let total = samples + settling_samples;
        if total > MAX_SAMPLES as f64 {
            return Err(SimulationError::TooManySamples { samples: total as u64, max: MAX_SAMPLES });
        }
        if let Some(n) = self.substeps_per_sample {
            if !(1..=1024).contains(&n) {
                return Err(SimulationError::invalid("substeps_per_sample", "between 1 and 1024", f64::from(n)));
            }
        }
        Ok(SampleCounts {
            samples,
            settling_samples,
            samples_n: samples as usize,
            settling_samples_n: settling_samples as usize,
            total_n: total as u64,
            sample_period_s: 1.0 / sample_rate.hz(),
        })
    }

    /// The RK4 steps per output sample that follow the fastest rig mode at this load and the shortest spall passage.
    fn automatic_substeps(&self, effective: &EffectiveParams, speed: ShaftSpeed) -> u32 {
        let shaft_rate = speed.rad_per_s();
        let orders = effective.characteristic_orders;
        let shortest_passage_s = effective
            .spalls
            .iter()
            .map(|e| {
                let rate = match e.spall.location {
                    SpallLocation::OuterRace { .. } => orders.ftf * shaft_rate,
                    SpallLocation::InnerRace { .. } => (1.0 - orders.ftf) * shaft_rate,
                    SpallLocation::Ball { .. } => orders.bsf * shaft_rate,
                };
                e.spall.span_rad / rate
            })
            .fold(f64::INFINITY, f64::min);
        // The step must also follow the contact as it is at this load, when it is stiffer than K_bl says.
        let loaded_rig = RigParams {
            linearised_bearing_stiffness_n_per_m: self
                .rig
                .linearised_bearing_stiffness_n_per_m
                .max(effective.bearing_stiffness_n_per_m),
            ..self.rig
        };
        let fastest_mode_hz = loaded_rig.linear_modes()[1].natural_hz.max(effective.rig_modes[1].natural_hz);
        Simulation::automatic_substeps(1.0 / effective.sample_rate_hz, fastest_mode_hz, shortest_passage_s)
    }
}

/// The parsed and derived values `check` hands to [`SimulationParams::effective_params`].
struct Checked {
    speed: ShaftSpeed,
    sample_rate: SampleRate,
    contact: ReducedContact,
    unbalance_force_n: f64,
    spalls: Vec<EffectiveSpall>,
    rig_modes: [Mode; 2],
}

/// Sample counts of a run, as `f64` for the arithmetic of times and as integers.
struct SampleCounts {
    samples: f64,
    settling_samples: f64,
    samples_n: usize,
    settling_samples_n: usize,
    /// Output and settling samples together.
    total_n: u64,
    sample_period_s: f64,
}

/// `value` if it is finite and within `[lo, hi]`, else an error naming `field`.
fn finite_in(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<f64, SimulationError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(SimulationError::invalid(field, expected, value))
    }
}

/// Everything a run used, in the units its names say; serialisable for `spall simulate` to print.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EffectiveParams {
    pub shaft_rpm: f64,
    pub shaft_hz: f64,
    pub static_load_n: f64,
    pub torque_nm: Option<f64>,
    pub bearing: BearingGeometry,
    pub characteristic_orders: CharacteristicOrders,
    pub characteristic_hz: CharacteristicOrders,
    pub contact_law: String,
    pub contact: ReducedContact,
    /// Static load the bearing carries at rest, N: all of it when the rig sends it through the bearing, a share when
    /// the housing's support takes the rest ([`StaticLoadPath`]).
    pub bearing_load_n: f64,
    /// Radial stiffness of the contact law at that load, along the load, N/m (compare K_bl, eq. 70).
    pub bearing_stiffness_n_per_m: f64,
    /// Balls compressed at rest at the initial cage angle: the load zone; 0 means the shaft floats in the clearance.
    pub loaded_balls: u32,
    pub radial_clearance_m: f64,
    pub cage_slip: Option<CageSlip>,
    /// Amplitude of the unbalance force at this speed, N.
    pub unbalance_force_n: f64,
    pub misalignment: Option<Misalignment>,
    pub looseness: Option<Looseness>,
    pub spalls: Vec<EffectiveSpall>,
    pub rig: RigParams,
    /// Modes of the linearised rig (eq. 68).
    pub rig_modes: [Mode; 2],
    pub sample_rate_hz: f64,
    pub duration_s: f64,
    pub samples: usize,
    pub settling_s: f64,
    pub settling_samples: usize,
    pub cage_phase_rad: f64,
    /// The sensor's direction, degrees from the load axis.
    pub sensor_angle_deg: f64,
    pub integrator: String,
    pub step_s: f64,
    pub substeps_per_sample: u32,
}

/// A checked simulation, ready to run any number of times.
#[derive(Debug, Clone)]
pub struct Simulation {
    sample_rate: SampleRate,
    effective: EffectiveParams,
}

/// A simulated housing acceleration record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulatedRecord {
    /// Housing acceleration along the sensor's direction (`sensor_angle_deg`), m/s^2, settling removed.
    pub acceleration_m_s2: Vec<f64>,
    pub sample_rate: SampleRate,
    pub effective: EffectiveParams,
}

impl Simulation {
    /// Longest RK4 step the automatic choice allows. Measured with `tests/simulation.rs` (step halving against a
    /// 1/32-step reference, Paderborn condition 0): at 64 kHz one step per sample moves the RMS by at most 0.07 %
    /// for smooth race spalls and 0.24 % for a step profile.
    pub const MAX_STEP_S: f64 = 1.0 / 64_000.0;
    /// The automatic step also keeps `step * 2 pi f_max` at or below this, far inside RK4's stability limit of 2.78.
    pub const MAX_STEP_TIMES_OMEGA: f64 = 0.5;
    /// ... and resolves the shortest spall passage (span over the relative speed) with at least this many steps:
    /// a 1.8 deg ball spall passes in 0.1 ms, 6 samples at 64 kHz, and one step per sample left it 0.33 % off
    /// when halved.
    pub const MIN_STEPS_PER_PASSAGE: f64 = 8.0;

    fn automatic_substeps(sample_period_s: f64, highest_mode_hz: f64, shortest_passage_s: f64) -> u32 {
        let max_step = Self::MAX_STEP_S
            .min(Self::MAX_STEP_TIMES_OMEGA / (std::f64::consts::TAU * highest_mode_hz))
            .min(shortest_passage_s / Self::MIN_STEPS_PER_PASSAGE);
        #[allow(clippy::cast_possible_truncation, reason = "clamped to 1..=1024")]
        let substeps = ((sample_period_s / max_step) * (1.0 - 1e-9)).ceil().clamp(1.0, 1024.0) as u32;
        substeps
    }

    pub fn effective(&self) -> &EffectiveParams {
        &self.effective
    }

    pub fn sample_rate(&self) -> SampleRate {
        self.sample_rate
    }

    /// Runs the simulation. The RNG draws the cage slip (when enabled); the same RNG state gives the same record,
    /// bit for bit.
    pub fn run<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Result<SimulatedRecord, SimulationError> {
        let model = solver::Model::new(&self.effective);
        let initial = model.static_equilibrium();
        let mut acceleration_m_s2 = Vec::with_capacity(self.effective.samples);
        model.integrate(
            rng,
            initial,
            self.effective.settling_samples,
            &mut acceleration_m_s2,
            self.effective.samples,
        )?;
        Ok(SimulatedRecord { acceleration_m_s2, sample_rate: self.sample_rate, effective: self.effective.clone() })
    }
}

#[cfg(test)]
mod tests;

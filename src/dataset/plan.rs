//! The plan: a checked spec expanded into its records, each with every random draw it needs made in advance from
//! its own stream, so that a record is the same whatever else runs.

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{DatasetValidSpec, Draw, GroupSpec};
use crate::domain::FaultLabel;
use crate::simulation::{
    CageSlip, DepthSpec, Looseness, Misalignment, SimulationParams, Spall, SpallLocation, Unbalance,
};

/// What one record is before it is made.
#[derive(Debug, Clone)]
pub(super) enum RecordKind {
    Simulated(Box<SimulatedPlan>),
    RealHealthy,
}

/// A simulated record's parameters and what the manifest says about them.
#[derive(Debug, Clone)]
pub(super) struct SimulatedPlan {
    pub params: SimulationParams,
    pub span_deg: f64,
    pub depth_ratio: f64,
    pub healthy_rms_ratio: f64,
    /// An outer race spall's position as drawn, degrees from the load zone's centre (negative: the other side).
    pub outer_race_position_deg: Option<f64>,
    /// Nuisance parameters as drawn.
    pub nuisance: Nuisance,
}

#[derive(Debug, Clone)]
pub(super) struct PlannedRecord {
    pub index: u64,
    pub group: usize,
    pub label: FaultLabel,
    pub kind: RecordKind,
    pub snr_db: f64,
}

/// The nuisance factors drawn for one simulated record.
#[derive(Debug, Clone, Copy)]
pub(super) struct Nuisance {
    pub rpm: f64,
    pub static_load_n: f64,
    pub unbalance_kg_m: f64,
    pub misalignment_force_n: f64,
    pub looseness_force_n: f64,
    pub radial_clearance_m: f64,
    pub rig_stiffness_scale: f64,
    pub rig_damping_scale: f64,
}

/// One configuration of a group: one value of each of its lists.
#[derive(Debug, Clone, Copy)]
struct Configuration {
    fault: FaultLabel,
    rpm: f64,
    static_load_n: f64,
    span_deg: f64,
    depth_ratio: f64,
    /// Where an outer race spall is put, degrees from the load zone's centre: `Some` exactly for outer race faults.
    outer_race_position: Option<Draw>,
}

/// The rng of one record: independent of every other record.
pub(super) fn record_rng(seed: u64, record: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(record);
    rng
}

/// The configurations of a group in the plan's order: faults, then speeds, loads, spans, depths and (for outer race
/// faults) positions.
fn configurations(group: &GroupSpec) -> Vec<Configuration> {
    let mut out = Vec::new();
    for &fault in &group.faults {
        let positions: Vec<Option<Draw>> = match fault {
            FaultLabel::OuterRace => group.outer_race_positions().iter().copied().map(Some).collect(),
            _ => vec![None],
        };
        for &rpm in &group.speeds_rpm {
            for &static_load_n in &group.static_loads_n {
                for &span_deg in &group.spans_deg {
                    for &depth_ratio in &group.depth_ratios {
                        out.extend(positions.iter().map(|&outer_race_position| Configuration {
                            fault,
                            rpm,
                            static_load_n,
                            span_deg,
                            depth_ratio,
                            outer_race_position,
                        }));
                    }
                }
            }
        }
    }
    out
}

/// Expand a checked spec into its records, in a fixed order (groups, then configurations, then repeats, then the
/// group's healthy records).
pub(super) fn plan(spec: &DatasetValidSpec) -> Vec<PlannedRecord> {
    let mut records = Vec::new();
    let mut index = 0u64;
    for (g, group) in spec.groups.iter().enumerate() {
        for configuration in configurations(group) {
            for _ in 0..spec.samples_per_configuration {
                let mut rng = record_rng(spec.seed, index);
                let (simulated, snr_db) = plan_simulated(spec, group, configuration, &mut rng);
                let kind = RecordKind::Simulated(Box::new(simulated));
                records.push(PlannedRecord { index, group: g, label: configuration.fault, kind, snr_db });
                index += 1;
            }
        }
        for _ in 0..group.healthy_samples {
            let mut rng = record_rng(spec.seed, index);
            let snr_db = group.snr_db.sample(&mut rng);
            records.push(PlannedRecord {
                index,
                group: g,
                label: FaultLabel::Healthy,
                kind: RecordKind::RealHealthy,
                snr_db,
            });
            index += 1;
        }
    }
    records
}

/// One simulated record of a configuration and its noise level (dB SNR). The draws happen in a fixed order:
/// nuisance factors, noise, mixing ratio, spall location, then the forces' phases and the cage.
fn plan_simulated(
    spec: &DatasetValidSpec,
    group: &GroupSpec,
    configuration: Configuration,
    rng: &mut ChaCha8Rng,
) -> (SimulatedPlan, f64) {
    let nuisance = draw_nuisance(group, configuration, rng);
    let snr_db = group.snr_db.sample(rng);
    let healthy_rms_ratio = group.healthy_rms_ratio.sample(rng);
    let (location, outer_race_position_deg) = draw_location(spec, configuration, rng);
    let spall = Spall {
        location,
        span_rad: configuration.span_deg.to_radians(),
        depth: DepthSpec::Ratio(configuration.depth_ratio),
        profile: Default::default(),
    };
    let params = simulation_params(spec, group, &nuisance, spall, rng);
    let plan = SimulatedPlan {
        params,
        span_deg: configuration.span_deg,
        depth_ratio: configuration.depth_ratio,
        healthy_rms_ratio,
        outer_race_position_deg,
        nuisance,
    };
    (plan, snr_db)
}

fn draw_nuisance(group: &GroupSpec, configuration: Configuration, rng: &mut ChaCha8Rng) -> Nuisance {
    let jitter =
        if group.speed_jitter > 0.0 { rng.random_range(-group.speed_jitter..=group.speed_jitter) } else { 0.0 };
    Nuisance {
        rpm: configuration.rpm * (1.0 + jitter),
        static_load_n: configuration.static_load_n,
        unbalance_kg_m: group.unbalance_kg_m.sample(rng),
        misalignment_force_n: group.misalignment_force_n.sample(rng),
        looseness_force_n: group.looseness_force_n.sample(rng),
        radial_clearance_m: group.radial_clearance_m.sample(rng),
        rig_stiffness_scale: group.rig_stiffness_scale.sample(rng),
        rig_damping_scale: group.rig_damping_scale.sample(rng),
    }
}

/// Where the spall is, and an outer race spall's position in degrees.
fn draw_location(
    spec: &DatasetValidSpec,
    configuration: Configuration,
    rng: &mut ChaCha8Rng,
) -> (SpallLocation, Option<f64>) {
    match (configuration.outer_race_position, configuration.fault) {
        // The load zone is centred at 0 rad (see the simulation's frame).
        (Some(position), _) => {
            let position_deg = position.sample(rng);
            (SpallLocation::OuterRace { position_rad: position_deg.to_radians() }, Some(position_deg))
        }
        (None, FaultLabel::InnerRace) => (SpallLocation::InnerRace { phase_rad: rng.random_range(0.0..TAU) }, None),
        (None, _) => {
            let location = SpallLocation::Ball {
                ball_index: rng.random_range(0..spec.bearing().rolling_elements()),
                phase_rad: rng.random_range(0.0..TAU),
            };
            (location, None)
        }
    }
}

/// The simulation of one record: the spec's rig scaled by the drawn factors, the drawn forces (their phases drawn
/// here, misalignment before looseness), the spall, the cage's starting angle and the sensor's direction.
fn simulation_params(
    spec: &DatasetValidSpec,
    group: &GroupSpec,
    nuisance: &Nuisance,
    spall: Spall,
    rng: &mut ChaCha8Rng,
) -> SimulationParams {
    let mut rig = spec.rig;
    rig.housing_stiffness_n_per_m *= nuisance.rig_stiffness_scale;
    rig.shaft_stiffness_n_per_m *= nuisance.rig_stiffness_scale;
    rig.housing_damping_n_s_per_m *= nuisance.rig_damping_scale;
    rig.shaft_damping_n_s_per_m *= nuisance.rig_damping_scale;
    let mut params = SimulationParams::new(spec.bearing(), spec.contact, nuisance.rpm, nuisance.static_load_n)
        .rig(rig)
        .radial_clearance_m(nuisance.radial_clearance_m)
        .cage_slip(group.cage_slip.then(CageSlip::default))
        .unbalance((nuisance.unbalance_kg_m > 0.0).then_some(Unbalance::MassEccentricityKgM(nuisance.unbalance_kg_m)))
        .misalignment((nuisance.misalignment_force_n > 0.0).then(|| Misalignment {
            force_n: nuisance.misalignment_force_n,
            phase_rad: rng.random_range(0.0..TAU),
            plane_rad: rng.random_range(0.0..TAU),
        }))
        .looseness((nuisance.looseness_force_n > 0.0).then(|| Looseness {
            force_n: nuisance.looseness_force_n,
            clip: rng.random_range(0.0..0.6),
            phase_rad: rng.random_range(0.0..TAU),
        }))
        .spall(spall)
        .duration_s(spec.duration_s)
        .sample_rate_hz(spec.sample_rate_hz)
        .cage_phase_rad(rng.random_range(0.0..TAU));
    // Drawn last, so a group with a fixed sensor angle (no draw) keeps every other draw as it was.
    params = params.sensor_angle_deg(group.sensor_angle_deg.sample(rng));
    if let Some(settling_s) = spec.settling_s {
        params = params.settling_s(settling_s);
    }
    if let Some(condition) = spec.paderborn_condition() {
        params.torque_nm = Some(condition.torque_nm());
    }
    params
}

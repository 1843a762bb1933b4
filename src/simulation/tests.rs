//! Unit tests that need the crate-private solver: the static deflection the dynamics settle to, against an
//! independent solution of the contact law.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;

/// The shaft-to-housing offset `u >= 0` at which the balls (at `2 pi j / Z`, summed along the load axis) carry `load_n`,
/// by bisection on the summed ball forces.
fn compression_carrying(contact: &ReducedContact, z: u32, clearance_m: f64, load_n: f64) -> f64 {
    let azimuths: Vec<f64> = (0..z).map(|j| std::f64::consts::TAU * f64::from(j) / f64::from(z)).collect();
    let carried = |u: f64| -> f64 {
        azimuths.iter().map(|&phi| contact.static_force_n(u * phi.cos() - clearance_m) * phi.cos()).sum()
    };
    let (mut lo, mut hi) = (0.0, 1e-3);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if carried(mid) < load_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Independent static solution along the load axis: an outer bisection on the bearing load `F`; for each `F` an inner
/// bisection finds the compression `u` whose summed ball forces carry `F`; the rig then fixes `x_h = (F - F_s) / K_h`
/// and `x_s = -F / K_s`, and the right `F` is the one where `x_s - x_h = u`.
fn bisection_equilibrium(
    contact: &ReducedContact,
    z: u32,
    rig: &RigParams,
    load_n: f64,
    clearance_m: f64,
) -> (f64, f64) {
    let compression_for = |f: f64| compression_carrying(contact, z, clearance_m, f);
    let (mut lo, mut hi) = (0.0, load_n);
    for _ in 0..200 {
        let f = 0.5 * (lo + hi);
        let gap = -f / rig.shaft_stiffness_n_per_m - (f - load_n) / rig.housing_stiffness_n_per_m;
        // Too little load on the bearing leaves the rig's gap larger than the compression that carries it.
        if gap > compression_for(f) {
            lo = f;
        } else {
            hi = f;
        }
    }
    let f = 0.5 * (lo + hi);
    ((f - load_n) / rig.housing_stiffness_n_per_m, -f / rig.shaft_stiffness_n_per_m)
}

#[test]
fn the_rig_settles_to_the_static_equilibrium_of_the_contact_law() {
    for (condition, clearance_m) in [
        (PaderbornCondition::N15M07F10, 0.0),
        (PaderbornCondition::N15M07F04, 0.0),
        (PaderbornCondition::N09M07F10, 2e-6),
    ] {
        // 0.001 rpm: the balls stay put (1e-5 rad) for the 0.3 s it takes the rig to come to rest from zero
        // deflection, so the symmetric ball set of the bisection is the one the dynamics see.
        let params = SimulationParams::paderborn(condition).shaft_rpm(0.001).radial_clearance_m(clearance_m);
        let sim = params.check().unwrap();
        let model = solver::Model::new(sim.effective());
        let mut out = Vec::new();
        let rest = model.integrate(&mut ChaCha8Rng::seed_from_u64(0), [0.0; 8], 19_200, &mut out, 0).unwrap();
        let contact = sim.effective().contact;
        let (x_h, x_s) = bisection_equilibrium(&contact, 8, &params.rig, params.static_load_n, clearance_m);
        let load = params.static_load_n;
        println!("{condition:?}: dynamics x_h {:.6e} x_s {:.6e}; bisection {x_h:.6e} {x_s:.6e}", rest[0], rest[2]);
        assert!((rest[0] - x_h).abs() < 1e-4 * x_h.abs(), "{condition:?} load {load}: x_h {} vs {x_h}", rest[0]);
        assert!((rest[2] - x_s).abs() < 1e-4 * x_s.abs(), "{condition:?} load {load}: x_s {} vs {x_s}", rest[2]);
        // Across the load axis only a chatter remains: the balls at +-90 deg sit on the edge of the load zone, and
        // the film's offset force dF switches on whenever one is touched (model-notes: dF acts on loaded balls only).
        assert!(rest[1].abs() < 1e-3 * x_h.abs() && rest[3].abs() < 1e-3 * x_s.abs(), "y motion: {rest:?}");
        // The start the simulator uses is the same point.
        let start = model.static_equilibrium();
        assert!((start[0] - x_h).abs() < 1e-6 * x_h.abs() && (start[2] - x_s).abs() < 1e-6 * x_s.abs());
    }
}

#[test]
fn the_bearing_carries_a_share_of_the_load_at_about_the_thesis_stiffness() {
    // Thesis Fig. 35: about 94 N through the bearing for 1000 N on the housing (the rest goes through K_h), and
    // eq. 70 gives K_bl = 4.25e7 N/m.
    let params = SimulationParams::paderborn(PaderbornCondition::N15M07F10);
    let sim = params.check().unwrap();
    let (_, x_s) = bisection_equilibrium(&sim.effective().contact, 8, &params.rig, 1000.0, 0.0);
    let bearing_load = -x_s * params.rig.shaft_stiffness_n_per_m;
    assert!((bearing_load - sim.effective().bearing_load_n).abs() < 1e-3, "{bearing_load} vs {:?}", sim.effective());
    assert!((60.0..200.0).contains(&bearing_load), "bearing load {bearing_load} N");
    let k = sim.effective().bearing_stiffness_n_per_m;
    assert!((k - 4.25e7).abs() < 0.15 * 4.25e7, "bearing stiffness {k:.3e} N/m vs K_bl 4.25e7");
}

#[test]
fn with_the_load_through_the_bearing_the_rig_settles_with_the_whole_load_on_the_balls() {
    // Reference: the bearing carries F, so x_s = -F / K_s and the housing sits the compression that carries F below.
    for (condition, clearance_m) in [
        (PaderbornCondition::N15M07F10, 0.0),
        (PaderbornCondition::N15M07F04, 5e-6),
        (PaderbornCondition::N09M07F10, 20e-6),
        (PaderbornCondition::N15M07F10, -2e-6),
    ] {
        let mut params = SimulationParams::paderborn(condition).shaft_rpm(0.001).radial_clearance_m(clearance_m);
        params.rig.static_load_path = StaticLoadPath::ThroughBearing;
        let sim = params.check().unwrap();
        let model = solver::Model::new(sim.effective());
        let mut out = Vec::new();
        let rest = model.integrate(&mut ChaCha8Rng::seed_from_u64(0), [0.0; 8], 19_200, &mut out, 0).unwrap();
        let load = params.static_load_n;
        let x_s = -load / params.rig.shaft_stiffness_n_per_m;
        let x_h = x_s - compression_carrying(&sim.effective().contact, 8, clearance_m, load);
        println!(
            "{condition:?} C {clearance_m:e}: dynamics x_h {:.6e} x_s {:.6e}; reference {x_h:.6e} {x_s:.6e}",
            rest[0], rest[2]
        );
        assert!((rest[0] - x_h).abs() < 1e-4 * x_h.abs(), "{condition:?} C {clearance_m}: x_h {} vs {x_h}", rest[0]);
        assert!((rest[2] - x_s).abs() < 1e-4 * x_s.abs(), "{condition:?} C {clearance_m}: x_s {} vs {x_s}", rest[2]);
        let start = model.static_equilibrium();
        assert!((start[0] - x_h).abs() < 1e-6 * x_h.abs() && (start[2] - x_s).abs() < 1e-6 * x_s.abs());
        assert!((sim.effective().bearing_load_n - load).abs() < 1e-6 * load, "{:?}", sim.effective());
    }
    // Clearance narrows the load zone (Harris): fewer balls carry the same load.
    let balls = |clearance_m: f64| {
        let mut params = SimulationParams::paderborn(PaderbornCondition::N15M07F10).radial_clearance_m(clearance_m);
        params.rig.static_load_path = StaticLoadPath::ThroughBearing;
        params.check().unwrap().effective().loaded_balls
    };
    // 8 balls 45 deg apart: without clearance the balls at 0 and +-45 deg (those at +-90 deg touch with no load); a
    // 2 um preload adds +-90 deg; 100 um leaves the ball at 0 alone.
    assert_eq!((balls(0.0), balls(20e-6), balls(100e-6), balls(-2e-6)), (3, 3, 1, 5));
}

#[test]
fn without_load_the_shaft_is_centred_and_the_housing_spring_relaxed() {
    let mut params =
        SimulationParams::paderborn(PaderbornCondition::N15M07F10).static_load_n(0.0).radial_clearance_m(5e-6);
    for path in [StaticLoadPath::SharedWithHousing, StaticLoadPath::ThroughBearing] {
        params.rig.static_load_path = path;
        let model = solver::Model::new(params.check().unwrap().effective());
        assert_eq!(model.static_equilibrium(), [0.0; 8], "{path:?}");
    }
}

/// The sensor's direction changes only what is read, not the motion: at any angle the reading is `cos a` times the
/// reading along the load plus `sin a` times the reading across it, sample by sample (outer race spall at 90 degrees
/// with an unbalance, so both directions move); and an angle beyond a turn is refused by name.
#[test]
fn a_sensor_at_an_angle_reads_the_projection_of_the_same_motion() {
    let base = SimulationParams::paderborn(PaderbornCondition::N15M07F10)
        .duration_s(0.05)
        .unbalance(Some(Unbalance::MassEccentricityKgM(1e-4)))
        .spall(Spall {
            location: SpallLocation::OuterRace { position_rad: 90f64.to_radians() },
            ..Spall::outer_race(2f64.to_radians(), DepthSpec::Ratio(0.9))
        });
    let read = |angle_deg: f64| {
        let sim = base.clone().sensor_angle_deg(angle_deg).check().unwrap();
        sim.run(&mut ChaCha8Rng::seed_from_u64(3)).unwrap().acceleration_m_s2
    };
    let (along, across) = (read(0.0), read(90.0));
    assert_eq!(along, base.check().unwrap().run(&mut ChaCha8Rng::seed_from_u64(3)).unwrap().acceleration_m_s2);
    let scale = along.iter().chain(&across).fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(across.iter().any(|v| v.abs() > 1e-3 * scale), "the housing moves across the load too");
    for angle_deg in [-135.0, -30.0, 45.0, 170.0] {
        let (s, c) = f64::to_radians(angle_deg).sin_cos();
        for (i, ((x, y), got)) in along.iter().zip(&across).zip(read(angle_deg)).enumerate() {
            let expected = c * x + s * y;
            assert!((got - expected).abs() <= 1e-9 * scale, "{angle_deg} deg, sample {i}: {got} vs {expected}");
        }
    }
    let err = base.clone().sensor_angle_deg(400.0).check().unwrap_err();
    assert!(err.to_string().contains("sensor_angle_deg"), "{err}");
    assert!(base.sensor_angle_deg(f64::NAN).check().is_err());
}

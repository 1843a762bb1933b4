//! Unit tests that need the crate-private solver: the static deflection the dynamics settle to, against an
//! independent solution of the contact law.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;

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
    let azimuths: Vec<f64> = (0..z).map(|j| std::f64::consts::TAU * f64::from(j) / f64::from(z)).collect();
    let carried = |u: f64| -> f64 {
        azimuths.iter().map(|&phi| contact.static_force_n(u * phi.cos() - clearance_m) * phi.cos()).sum()
    };
    let compression_for = |f: f64| -> f64 {
        let (mut lo, mut hi) = (0.0, 1e-3);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if carried(mid) < f {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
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

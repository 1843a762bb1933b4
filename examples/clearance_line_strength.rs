//! Line strength of simulated spalls against radial clearance, the table of the clearance investigation.
//!
//! For each regime of the `cwru-de` preset (300 N with 1.44-2.16 deg spalls at depth ratio 0.9-0.8 on the rig with
//! stiffness scale 1.0; 600 N with 7.2-18 deg spalls at depth ratio 0.4-0.2, scale 0.65), each fault (outer race
//! spall at the load direction, inner race spall), and each clearance, three noiseless 1 s records at 12 kHz and
//! 1797 rpm (one per span/depth pair, cage slip on, unbalance 1e-5 kg m, seeded) are simulated and their whole-band
//! envelope spectrum is measured as `docs/protocols/line_strength.py` does: ln of the peak within 3 % of the fault
//! order over the median of one order either side. A healthy simulated bearing is measured the same way at BPFO and
//! BPFI for reference.
//!
//! Run: `cargo run --profile test --example clearance_line_strength -- [--load-path shared_with_housing|through_bearing]
//! [--nuisance quiet|preset] [--outer-position-deg DEG] [--substep-factor N] [--small-load-n N] [--large-load-n N]`

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use spall::bearing::BearingGeometry;
use spall::domain::ShaftSpeed;
use spall::dsp::{envelope_spectrum, BandSelection};
use spall::simulation::{
    add_white_noise, CageSlip, ContactLaw, DepthSpec, GrooveConformity, Looseness, Misalignment, RigParams,
    SimulationParams, Spall, SpallLocation, StaticLoadPath, Unbalance,
};

/// ln(peak within 3 % of `order` / median of one order either side), as `docs/protocols/line_strength.py`; NaN for
/// a record that is exactly constant (no ball ever touched a race).
#[allow(clippy::cast_possible_truncation, reason = "bins of orders below 10 at a positive order step")]
fn line_strength(x: &[f64], fs: f64, rpm: f64, order: f64) -> f64 {
    let rate = spall::domain::SampleRate::new(fs).expect("the table's rate is valid");
    let speed = ShaftSpeed::from_rpm(rpm).expect("a simulated record's speed is valid");
    let Ok(spec) = envelope_spectrum(x, rate, speed, &BandSelection::WholeBand) else {
        return f64::NAN;
    };
    let a = &spec.amplitude;
    let step = spec.order_step();
    let lo = (order * 0.97 / step).floor() as usize;
    let hi = (order * 1.03 / step).ceil() as usize;
    let nb = (1.0 / step).round() as usize;
    let mut background: Vec<f64> =
        a[lo.saturating_sub(nb).max(1)..lo].iter().chain(&a[hi + 1..hi + 1 + nb]).copied().collect();
    background.sort_by(f64::total_cmp);
    let m = background.len();
    let median = if m % 2 == 1 { background[m / 2] } else { 0.5 * (background[m / 2 - 1] + background[m / 2]) };
    let peak = a[lo..=hi].iter().copied().fold(f64::MIN, f64::max);
    (peak / median).ln()
}

struct Regime {
    name: &'static str,
    load_n: f64,
    stiffness_scale: f64,
    spans_deg: [f64; 3],
    depth_ratios: [f64; 3],
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map_or(default, |v| v.parse().unwrap_or_else(|_| panic!("{name} {v}: not a valid value")))
}

/// The command line's choices.
struct Settings {
    substep_factor: u32,
    outer_position_deg: f64,
    load_path: StaticLoadPath,
    /// `preset`: the nuisance excitations of the cwru-de preset at their largest (unbalance 1e-4 kg m, misalignment
    /// and looseness 20 N); `quiet`: unbalance 1e-5 kg m only.
    nuisance: String,
    /// Static loads of the two regimes, N (default 300 and 600, the preset's).
    small_load_n: f64,
    large_load_n: f64,
}

impl Settings {
    fn from_args(args: &[String]) -> Self {
        let load_path = match arg(args, "--load-path", "shared_with_housing".to_string()).as_str() {
            "shared_with_housing" => StaticLoadPath::SharedWithHousing,
            "through_bearing" => StaticLoadPath::ThroughBearing,
            other => panic!("--load-path {other}: expected shared_with_housing or through_bearing"),
        };
        Settings {
            substep_factor: arg(args, "--substep-factor", 1),
            outer_position_deg: arg(args, "--outer-position-deg", 0.0),
            load_path,
            nuisance: arg(args, "--nuisance", "quiet".to_string()),
            small_load_n: arg(args, "--small-load-n", 300.0),
            large_load_n: arg(args, "--large-load-n", 600.0),
        }
    }

    fn regimes(&self) -> [Regime; 2] {
        [
            Regime {
                name: "small",
                load_n: self.small_load_n,
                stiffness_scale: 1.0,
                spans_deg: [1.44, 1.80, 2.16],
                depth_ratios: [0.9, 0.85, 0.8],
            },
            Regime {
                name: "large",
                load_n: self.large_load_n,
                stiffness_scale: 0.65,
                spans_deg: [7.2, 12.6, 18.0],
                depth_ratios: [0.4, 0.3, 0.2],
            },
        ]
    }
}

const RPM: f64 = 1797.0;
const SAMPLE_RATE_HZ: f64 = 12_000.0;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let settings = Settings::from_args(&args);
    println!(
        "load path {:?}, nuisance {}, substep factor {}, outer race spall at {} deg",
        settings.load_path, settings.nuisance, settings.substep_factor, settings.outer_position_deg
    );
    println!("ln(line/background): as simulated | with white noise at 0 dB (RMS of the record)");
    println!(
        "{:<12} {:>5} {:>9} {:>5} | {:>6} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6} {:>6} | {:>9} {:>9} {:>9}",
        "regime",
        "C um",
        "bearing N",
        "balls",
        "outer",
        "inner",
        "h@BPFO",
        "h@BPFI",
        "outer",
        "inner",
        "h@BPFO",
        "h@BPFI",
        "rms outer",
        "rms inner",
        "rms heal."
    );
    for regime in &settings.regimes() {
        for c_um in [0.0, 2.5, 5.0, 10.0, 20.0] {
            print_row(&settings, regime, c_um);
        }
    }
}

/// The simulation of one regime at one clearance, without a spall.
fn base_params(settings: &Settings, regime: &Regime, c_um: f64) -> SimulationParams {
    let bearing = BearingGeometry::preset("6205-cwru-de").expect("a built-in preset");
    let contact = ContactLaw::DryHertz { damping_n_s_per_m: 20.0, groove_conformity: GrooveConformity::default() };
    let paderborn = RigParams::paderborn();
    let rig = RigParams {
        housing_stiffness_n_per_m: paderborn.housing_stiffness_n_per_m * regime.stiffness_scale,
        shaft_stiffness_n_per_m: paderborn.shaft_stiffness_n_per_m * regime.stiffness_scale,
        static_load_path: settings.load_path,
        ..paderborn
    };
    let base = SimulationParams::new(bearing, contact, RPM, regime.load_n)
        .rig(rig)
        .radial_clearance_m(c_um * 1e-6)
        .cage_slip(Some(CageSlip::default()))
        .unbalance(Some(Unbalance::MassEccentricityKgM(1e-5)))
        .duration_s(1.0)
        .sample_rate_hz(SAMPLE_RATE_HZ);
    if settings.nuisance != "preset" {
        return base;
    }
    base.unbalance(Some(Unbalance::MassEccentricityKgM(1e-4)))
        .misalignment(Some(Misalignment { force_n: 20.0, phase_rad: 0.3, plane_rad: 1.1 }))
        .looseness(Some(Looseness { force_n: 20.0, clip: 0.3, phase_rad: 2.0 }))
}

/// Measure and print one line of the table: the three span/depth pairs of a regime for each fault, and the healthy
/// bearing, at one clearance.
fn print_row(settings: &Settings, regime: &Regime, c_um: f64) {
    let orders = BearingGeometry::preset("6205-cwru-de").expect("a built-in preset").characteristic_orders();
    let base = base_params(settings, regime, c_um);
    let run = |params: &SimulationParams, seed: u64| {
        let auto = params.check().expect("the table's parameters are valid").effective().substeps_per_sample;
        let sim = params.clone().substeps_per_sample(Some(auto * settings.substep_factor)).check();
        sim.and_then(|sim| sim.run(&mut ChaCha8Rng::seed_from_u64(seed))).expect("the table's simulations run")
    };
    // [as simulated, with noise] x [outer, inner]; RMS per fault.
    let mut strength = [[0.0; 2]; 2];
    let mut rms_fault = [0.0; 2];
    let mut noise_rng = ChaCha8Rng::seed_from_u64(1);
    let mut noisy = |x: &[f64]| {
        if spall::simulation::rms(x) > 0.0 {
            add_white_noise(x, 0.0, &mut noise_rng).expect("a record with an RMS takes noise")
        } else {
            x.to_vec()
        }
    };
    for (k, (&span_deg, &ratio)) in regime.spans_deg.iter().zip(&regime.depth_ratios).enumerate() {
        let locations = [
            SpallLocation::OuterRace { position_rad: settings.outer_position_deg.to_radians() },
            SpallLocation::InnerRace { phase_rad: 0.0 },
        ];
        for (f, location) in locations.into_iter().enumerate() {
            let spall = Spall::at(location, span_deg.to_radians(), DepthSpec::Ratio(ratio));
            let rec = run(&base.clone().spall(spall).cage_phase_rad(0.7 * k as f64), 100 + k as u64);
            let order = if f == 0 { orders.bpfo } else { orders.bpfi };
            let x = &rec.acceleration_m_s2;
            strength[0][f] += line_strength(x, SAMPLE_RATE_HZ, rec.effective.shaft_rpm, order) / 3.0;
            strength[1][f] += line_strength(&noisy(x), SAMPLE_RATE_HZ, rec.effective.shaft_rpm, order) / 3.0;
            rms_fault[f] += spall::simulation::rms(x) / 3.0;
        }
    }
    let healthy = run(&base, 7);
    let healthy_noisy = noisy(&healthy.acceleration_m_s2);
    let h = |x: &[f64], order| line_strength(x, SAMPLE_RATE_HZ, healthy.effective.shaft_rpm, order);
    println!(
        "{:<12} {:>5.1} {:>9.2} {:>5} | {:>6.2} {:>6.2} {:>6.2} {:>6.2} | {:>6.2} {:>6.2} {:>6.2} {:>6.2} | \
         {:>9.3e} {:>9.3e} {:>9.3e}",
        regime.name,
        c_um,
        healthy.effective.bearing_load_n,
        healthy.effective.loaded_balls,
        strength[0][0],
        strength[0][1],
        h(&healthy.acceleration_m_s2, orders.bpfo),
        h(&healthy.acceleration_m_s2, orders.bpfi),
        strength[1][0],
        strength[1][1],
        h(&healthy_noisy, orders.bpfo),
        h(&healthy_noisy, orders.bpfi),
        rms_fault[0],
        rms_fault[1],
        spall::simulation::rms(&healthy.acceleration_m_s2),
    );
}

//! Making the planned records: simulate, mix with a real healthy segment, add noise, write the signal and its
//! manifest row; then the manifest, the spec's copy and the summary.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::healthy::{closest_pool, load_healthy, record_len, HealthyPool};
use super::plan::{plan, record_rng, Nuisance, PlannedRecord, RecordKind, SimulatedPlan};
use super::{write_file_atomically, DatasetError, DatasetSummary, DatasetValidSpec, Shard, SignalFormat};
use crate::domain::{FaultLabel, ShaftSpeed};
use crate::formats::manifest::{Manifest, ManifestEntry};
use crate::formats::npy::{write_npy, NpyDtype};
use crate::simulation::{add_white_noise, mix_with_healthy, SimulationError};

/// Extra manifest columns, in order.
pub const EXTRA_COLUMNS: [&str; 22] = [
    "record",
    "source",
    "fault_location",
    "span_deg",
    "depth_ratio",
    "depth_m",
    "max_depth_m",
    "outer_race_position_deg",
    "static_load_n",
    "unbalance_kg_m",
    "misalignment_force_n",
    "looseness_force_n",
    "radial_clearance_m",
    "cage_slip",
    "rig_stiffness_scale",
    "rig_damping_scale",
    "snr_db",
    "healthy_rms_ratio",
    "healthy_file",
    "healthy_start_s",
    "seed",
    "geometry",
];

/// Settings of one generation run besides the spec.
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    /// Folder relative paths in the spec are taken from.
    pub base_dir: PathBuf,
    pub out_dir: PathBuf,
    pub shard: Shard,
    /// Worker threads; 0 runs on the rayon pool the call is made from (the global pool: one thread per core).
    pub threads: usize,
}

/// One finished record: its index and manifest row.
struct MadeRecord {
    index: u64,
    entry: ManifestEntry,
}

/// Make the records of `spec` that fall in `opts.shard`, writing them under `opts.out_dir`.
/// `progress(done, total)` is called after each record; `cancel` stops the run between records.
pub fn generate(
    spec: &DatasetValidSpec,
    opts: &GenerateOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancel: &AtomicBool,
) -> Result<DatasetSummary, DatasetError> {
    let started = Instant::now();
    let planned: Vec<PlannedRecord> = plan(spec).into_iter().filter(|r| opts.shard.contains(r.index)).collect();
    let unloaded = check_simulations(spec, &planned)?;
    let pools = load_healthy(spec, &opts.base_dir)?;
    for group in &spec.groups {
        let dir = opts.out_dir.join("signals").join(&group.name);
        std::fs::create_dir_all(&dir).map_err(|source| DatasetError::Io { path: dir, source })?;
    }
    let threads = if opts.threads == 0 { rayon::current_num_threads() } else { opts.threads };
    let run = Run { spec, pools: &pools, out_dir: &opts.out_dir };
    let mut made = run.make_all(&planned, opts.threads, progress, cancel)?;
    made.sort_by_key(|m| m.index);
    let manifest = Manifest {
        path: opts.out_dir.join(opts.shard.manifest_name()),
        root: opts.out_dir.clone(),
        extra_columns: EXTRA_COLUMNS.iter().map(|c| c.to_string()).collect(),
        entries: made.into_iter().map(|m| m.entry).collect(),
    };
    write_file_atomically(&opts.out_dir.join("spec.toml"), spec.to_toml()?.as_bytes())?;
    write_file_atomically(&manifest.path, manifest.to_csv()?.as_bytes())?;
    let mut summary =
        DatasetSummary::of_manifest(spec, opts.shard, &manifest, threads, started.elapsed().as_secs_f64());
    summary.fault_records_without_loaded_balls = unloaded;
    write_summary(&opts.out_dir.join(opts.shard.summary_name()), &summary)?;
    Ok(summary)
}

pub(super) fn write_summary(path: &Path, summary: &DatasetSummary) -> Result<(), DatasetError> {
    let json = serde_json::to_vec_pretty(summary)
        .map_err(|e| DatasetError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })?;
    write_file_atomically(path, &json)
}

/// Check every simulation before any work, so that a bad spec fails at once and names the record; returns how many
/// fault records have no ball loaded at rest. The checked simulations are not kept (each is checked again when it
/// runs, which costs far less than the run): a million of them would hold over half a gigabyte.
fn check_simulations(spec: &DatasetValidSpec, planned: &[PlannedRecord]) -> Result<u64, DatasetError> {
    let mut unloaded = 0;
    for record in planned {
        if let RecordKind::Simulated(plan) = &record.kind {
            let simulation = plan.params.check().map_err(|e| simulation_error(spec, record, e))?;
            if record.label != FaultLabel::Healthy && simulation.effective().loaded_balls == 0 {
                unloaded += 1;
            }
        }
    }
    Ok(unloaded)
}

fn simulation_error(spec: &DatasetValidSpec, record: &PlannedRecord, source: SimulationError) -> DatasetError {
    DatasetError::Simulation {
        record: record.index,
        group: spec.groups[record.group].name.clone(),
        label: record.label,
        source: Box::new(source),
    }
}

/// What every record of a run shares.
struct Run<'a> {
    spec: &'a DatasetValidSpec,
    pools: &'a [HealthyPool],
    out_dir: &'a Path,
}

impl Run<'_> {
    /// Make the records on a pool of `threads` (0: the pool this runs on), in any order.
    fn make_all(
        &self,
        planned: &[PlannedRecord],
        threads: usize,
        progress: &(dyn Fn(u64, u64) + Sync),
        cancel: &AtomicBool,
    ) -> Result<Vec<MadeRecord>, DatasetError> {
        let total = planned.len() as u64;
        let done = AtomicU64::new(0);
        let make_all = || {
            planned
                .par_iter()
                .map(|record| {
                    if cancel.load(Ordering::Relaxed) {
                        return Err(DatasetError::Cancelled);
                    }
                    let made = self.make(record)?;
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                    Ok(made)
                })
                .collect()
        };
        // 0 threads: the pool this is called on (the service's job pool, or rayon's global one), not a new pool
        // per call.
        if threads == 0 {
            return make_all();
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| DatasetError::Io { path: self.out_dir.to_path_buf(), source: std::io::Error::other(e) })?
            .install(make_all)
    }

    fn make(&self, record: &PlannedRecord) -> Result<MadeRecord, DatasetError> {
        // A fresh stream for the record's run-time draws, separate from the planning draws.
        let mut rng = record_rng(self.spec.seed ^ 0x005e_ed0f_5a11, record.index);
        let mut columns = RecordColumns {
            record: record.index,
            seed: self.spec.seed,
            snr_db: record.snr_db,
            geometry: geometry_text(self.spec.bearing()),
            ..Default::default()
        };
        let (signal, rpm) = match &record.kind {
            RecordKind::Simulated(plan) => (self.simulated(record, plan, &mut rng, &mut columns)?, plan.nuisance.rpm),
            RecordKind::RealHealthy => self.real_healthy(record, &mut rng, &mut columns),
        };
        let noisy =
            add_white_noise(&signal, record.snr_db, &mut rng).map_err(|e| simulation_error(self.spec, record, e))?;
        let group = &self.spec.groups[record.group];
        let dtype = match self.spec.signal_format {
            SignalFormat::NpyF32 => NpyDtype::F32,
            SignalFormat::NpyF64 => NpyDtype::F64,
        };
        let relative = format!("signals/{}/{:06}-{}.npy", group.name, record.index, record.label);
        let path = self.out_dir.join(&relative);
        write_npy(&path, &noisy, dtype)
            .map_err(|source| DatasetError::Write { path: path.clone(), source: Box::new(source) })?;
        let mut entry = ManifestEntry::new(relative, record.label, group.name.clone());
        entry.shaft_speed = ShaftSpeed::from_rpm(rpm).ok();
        entry.sample_rate = Some(self.spec.sample_rate());
        entry.metadata = columns.cells().into_iter().map(|(column, value)| (column.to_string(), value)).collect();
        Ok(MadeRecord { index: record.index, entry })
    }

    /// Run the simulation and mix in a healthy segment from the source closest in speed.
    fn simulated(
        &self,
        record: &PlannedRecord,
        plan: &SimulatedPlan,
        rng: &mut ChaCha8Rng,
        columns: &mut RecordColumns,
    ) -> Result<Vec<f64>, DatasetError> {
        let simulated =
            plan.params.check().and_then(|s| s.run(rng)).map_err(|e| simulation_error(self.spec, record, e))?;
        let effective = &simulated.effective;
        columns.source = "simulated";
        columns.fault = Some(FaultColumns {
            location: record.label,
            span_deg: plan.span_deg,
            depth_ratio: plan.depth_ratio,
            depth_m: effective.spalls.first().map(|s| (s.depth_m, s.max_depth_m)),
            outer_race_position_deg: plan.outer_race_position_deg,
            nuisance: plan.nuisance,
            cage_slip: self.spec.groups[record.group].cage_slip,
        });
        let signal = simulated.acceleration_m_s2;
        let Some(pool) = closest_pool(self.pools, plan.nuisance.rpm).filter(|_| plan.healthy_rms_ratio > 0.0) else {
            return Ok(signal);
        };
        let rate = self.spec.sample_rate();
        let (start_s, segment) = pool.segment(record.group, record_len(self.spec), rng);
        let mixed = mix_with_healthy(&signal, rate, &segment, rate, plan.healthy_rms_ratio).map_err(|e| match e {
            SimulationError::Silent { .. } if effective.loaded_balls == 0 => DatasetError::UnloadedBearing {
                record: record.index,
                group: self.spec.groups[record.group].name.clone(),
                label: record.label,
                radial_clearance_m: effective.radial_clearance_m,
                bearing_load_n: effective.bearing_load_n,
            },
            other => simulation_error(self.spec, record, other),
        })?;
        columns.healthy = Some(HealthyColumns {
            rms_ratio: Some(plan.healthy_rms_ratio),
            file: pool.named.display().to_string(),
            start_s,
        });
        Ok(mixed)
    }

    /// A segment of a real healthy recording, the sources taken in turn so that each contributes; and its speed.
    fn real_healthy(
        &self,
        record: &PlannedRecord,
        rng: &mut ChaCha8Rng,
        columns: &mut RecordColumns,
    ) -> (Vec<f64>, f64) {
        let turn = record.index % self.pools.len() as u64;
        let pool = &self.pools[usize::try_from(turn).unwrap_or_default()];
        let (start_s, segment) = pool.segment(record.group, record_len(self.spec), rng);
        columns.source = "real_healthy";
        columns.healthy = Some(HealthyColumns { rms_ratio: None, file: pool.named.display().to_string(), start_s });
        (segment, pool.rpm)
    }
}

/// A record's manifest columns beyond the standard ones.
#[derive(Debug, Default)]
struct RecordColumns {
    record: u64,
    seed: u64,
    /// The bearing, so that training on the manifest needs no `--geometry`.
    geometry: String,
    snr_db: f64,
    source: &'static str,
    fault: Option<FaultColumns>,
    healthy: Option<HealthyColumns>,
}

/// What a simulated record's fault and nuisance parameters were.
#[derive(Debug)]
struct FaultColumns {
    location: FaultLabel,
    span_deg: f64,
    depth_ratio: f64,
    /// The spall's depth and the geometric maximum it is a fraction of, m.
    depth_m: Option<(f64, f64)>,
    /// Degrees from the load zone's centre, for an outer race spall.
    outer_race_position_deg: Option<f64>,
    nuisance: Nuisance,
    cage_slip: bool,
}

/// Where a record's real healthy samples came from.
#[derive(Debug)]
struct HealthyColumns {
    /// The mixing ratio, for a simulated record mixed with a healthy segment.
    rms_ratio: Option<f64>,
    file: String,
    /// Where the segment starts in the recording, s (whatever part or time range of it the spec uses).
    start_s: f64,
}

impl RecordColumns {
    /// Each column of [`EXTRA_COLUMNS`] with its value, in order; "" where a record has none.
    fn cells(&self) -> [(&'static str, String); 22] {
        let fault = |value: fn(&FaultColumns) -> String| self.fault.as_ref().map(value).unwrap_or_default();
        let nuisance = |value: fn(&Nuisance) -> f64| fault_text(&self.fault, |f| value(&f.nuisance));
        let healthy = self.healthy.as_ref();
        [
            ("record", self.record.to_string()),
            ("source", self.source.to_string()),
            ("fault_location", fault(|f| f.location.to_string())),
            ("span_deg", fault(|f| f.span_deg.to_string())),
            ("depth_ratio", fault(|f| f.depth_ratio.to_string())),
            ("depth_m", fault(|f| f.depth_m.map(|d| d.0.to_string()).unwrap_or_default())),
            ("max_depth_m", fault(|f| f.depth_m.map(|d| d.1.to_string()).unwrap_or_default())),
            (
                "outer_race_position_deg",
                fault(|f| f.outer_race_position_deg.map(|d| d.to_string()).unwrap_or_default()),
            ),
            ("static_load_n", nuisance(|n| n.static_load_n)),
            ("unbalance_kg_m", nuisance(|n| n.unbalance_kg_m)),
            ("misalignment_force_n", nuisance(|n| n.misalignment_force_n)),
            ("looseness_force_n", nuisance(|n| n.looseness_force_n)),
            ("radial_clearance_m", nuisance(|n| n.radial_clearance_m)),
            ("cage_slip", fault(|f| f.cage_slip.to_string())),
            ("rig_stiffness_scale", nuisance(|n| n.rig_stiffness_scale)),
            ("rig_damping_scale", nuisance(|n| n.rig_damping_scale)),
            ("snr_db", self.snr_db.to_string()),
            ("healthy_rms_ratio", healthy.and_then(|h| h.rms_ratio).map(|r| r.to_string()).unwrap_or_default()),
            ("healthy_file", healthy.map(|h| h.file.clone()).unwrap_or_default()),
            ("healthy_start_s", healthy.map(|h| h.start_s.to_string()).unwrap_or_default()),
            ("seed", self.seed.to_string()),
            ("geometry", self.geometry.clone()),
        ]
    }
}

/// A bearing as a manifest's `geometry` column writes it: `Z,ball_mm,pitch_mm,contact_deg` (what
/// [`crate::bearing::BearingGeometry::parse`] reads back).
fn geometry_text(bearing: crate::bearing::BearingGeometry) -> String {
    format!(
        "{},{},{},{}",
        bearing.rolling_elements(),
        bearing.ball_diameter_mm(),
        bearing.pitch_diameter_mm(),
        bearing.contact_angle_deg()
    )
}

fn fault_text(fault: &Option<FaultColumns>, value: impl Fn(&FaultColumns) -> f64) -> String {
    fault.as_ref().map(|f| value(f).to_string()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_is_written_in_the_manifest_order() {
        let names: Vec<&str> = RecordColumns::default().cells().iter().map(|(name, _)| *name).collect();
        assert_eq!(names, EXTRA_COLUMNS);
    }

    #[test]
    fn the_geometry_column_reads_back_as_the_bearing() {
        for name in crate::bearing::BearingGeometry::preset_names() {
            let bearing = crate::bearing::BearingGeometry::preset(name).unwrap();
            let back = crate::bearing::BearingGeometry::parse(&geometry_text(bearing)).unwrap();
            assert_eq!(back.rolling_elements(), bearing.rolling_elements(), "{name}");
            assert!((back.pitch_diameter_m() - bearing.pitch_diameter_m()).abs() < 1e-15, "{name}");
            assert!((back.ball_diameter_m() - bearing.ball_diameter_m()).abs() < 1e-15, "{name}");
        }
    }
}

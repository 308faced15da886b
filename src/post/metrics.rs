//! `bnp metrics RUN`: the numbers that sum up a shaken run, from its `series.csv` (definitions
//! in docs/sweeps.md). The bed height H is twice the small spheres' initial
//! centre-of-mass height above the base (the surface of a uniform bed); "height" is above the
//! base unless said otherwise; cycle k is the rows with k <= cycle < k + 1, and only whole
//! cycles count.

use crate::output::{OutputError, RunDirectory, SeriesColumn, SeriesTable};
use rapier3d_f64::math::Vector;
use serde::Serialize;

/// The fraction of the bed height the large sphere must reach (docs/sweeps.md).
pub const DEFAULT_RISE_FRACTION: f64 = 0.8;

/// The series columns the metrics read, one value per row.
#[derive(Debug, Clone, Copy)]
pub struct SeriesColumns<'a> {
    /// t0.
    pub t: &'a [f64],
    /// Cycles (not finite without vibration).
    pub cycle: &'a [f64],
    /// d0.
    pub base_z: &'a [f64],
    /// d0; None with one species (every metric of the large sphere is then None).
    pub large_z: Option<&'a [f64]>,
    /// d0.
    pub small_com_z: &'a [f64],
    /// Contacts per particle and particle-base contacts (another code's series may lack
    /// them: the metrics that need them are then None).
    pub contacts: Option<(&'a [f64], &'a [f64])>,
}

impl<'a> SeriesColumns<'a> {
    /// The columns of `series`, or the first one it lacks (another code's series may; every
    /// column must have a value in every row). Coordination and base contacts are optional.
    pub fn of(series: &'a SeriesTable) -> Result<SeriesColumns<'a>, SeriesColumn> {
        let rows = series.column(SeriesColumn::T).len();
        let column = |c: SeriesColumn| {
            let values = series.column(c);
            let known = values.len() == rows && rows > 0;
            let finite = c == SeriesColumn::Cycle || values.iter().all(|v| v.is_finite());
            if known && finite {
                Ok(values)
            } else {
                Err(c)
            }
        };
        Ok(SeriesColumns {
            t: column(SeriesColumn::T)?,
            cycle: column(SeriesColumn::Cycle)?,
            base_z: column(SeriesColumn::BaseZ)?,
            large_z: column(SeriesColumn::LargeZ).ok(),
            small_com_z: column(SeriesColumn::SmallComZ)?,
            contacts: column(SeriesColumn::Coordination)
                .ok()
                .zip(column(SeriesColumn::BaseContacts).ok()),
        })
    }

    fn rows(&self) -> usize {
        self.t.len()
    }

    /// The large sphere's height above the base at row `k`, d0 (NaN with one species).
    fn large_height(&self, k: usize) -> f64 {
        self.large_z
            .map_or(f64::NAN, |large| large[k] - self.base_z[k])
    }

    /// Whether the bed is on the base at row `k` (it has base contacts; every row when the
    /// series has no contact columns). Heights above the base are compared only then: in
    /// flight the whole bed is far above a base that has gone down (by up to 2A).
    fn on_base(&self, k: usize) -> bool {
        self.contacts
            .is_none_or(|(_, base_contacts)| base_contacts[k] > 0.0)
    }

    /// The rows of each whole cycle, in order (none without vibration).
    fn whole_cycles(&self) -> Vec<std::ops::Range<usize>> {
        let last = self.cycle.last().copied().unwrap_or(f64::NAN);
        if !last.is_finite() {
            return Vec::new();
        }
        // A row at the end of cycle k (cycle = k + 1 up to rounding) starts cycle k + 1. A run
        // asked for whole cycles ends a fraction of a step off them (its steps are whole), so a
        // cycle ends within a quarter of the rows' spacing (at most 1e-3 cycle) of its integer.
        let spacing = (self.cycle.windows(2))
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        let tolerance = (0.25 * spacing).min(1e-3);
        let cycle_of = |c: f64| (c + tolerance).floor();
        let whole = cycle_of(last) as usize;
        let mut ranges = Vec::with_capacity(whole);
        let mut start = 0;
        for k in 0..whole {
            let end = start
                + self.cycle[start..]
                    .iter()
                    .take_while(|&&c| cycle_of(c) <= k as f64)
                    .count();
            ranges.push(start..end);
            start = end;
        }
        ranges
    }
}

/// A run's metrics; `None` where the run does not have it (no rise, no vibration, no flight).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunMetrics {
    /// Whole cycles in the series.
    pub cycles: usize,
    /// H, d0.
    pub bed_height: f64,
    /// The fraction of H of the rise criteria.
    pub rise_fraction: f64,
    /// First whole cycle whose mean large-sphere height, over its rows with the bed on the
    /// base, reaches rise_fraction H.
    pub rise_cycle: Option<usize>,
    /// Slope of those cycle means over cycles 0 to the rise cycle (every whole cycle without a
    /// rise), least squares, d0 per cycle.
    pub rise_rate: Option<f64>,
    /// Mean of (large_z - small_com_z) over the last whole cycle, d0.
    pub final_height_above_com: Option<f64>,
    /// First time, with the bed on the base, the large sphere's height reaches rise_fraction
    /// H, t0, and in cycles.
    pub first_arrival_t: Option<f64>,
    /// See `first_arrival_t`: the same, cycles.
    pub first_arrival_cycle: Option<f64>,
    /// Mean coordination over the rows with the bed on the base (base contacts) and in flight
    /// (none).
    pub coordination_on_base: Option<f64>,
    /// See `coordination_on_base`: in flight.
    pub coordination_in_flight: Option<f64>,
    /// Mean phase (fraction of a cycle) at which the bed leaves the base (first row of a cycle
    /// without base contacts after one with them) and lands again (first row with them after
    /// that; above 1 when it lands in the next cycle), over the whole cycles that have them.
    pub takeoff_phase: Option<f64>,
    /// See `takeoff_phase`: the landing.
    pub landing_phase: Option<f64>,
    /// With a `[sink]`: the steady mass flow out, m0/t0 (the least-squares slope of the
    /// discharged mass over the window from 10% to 90% of it, or half the bed:
    /// [`crate::post::discharge::steady_discharge`]).
    pub discharge_rate: Option<f64>,
    /// With a `[sink]` that took every particle: when the last one left, t0.
    pub time_to_empty: Option<f64>,
    /// With a boundary rotating about a horizontal axis (a drum): the free surface's angle
    /// from horizontal, degrees, the mean of its magnitude over the snapshots taken half a
    /// turn or more after the rotation is up to speed ([`crate::post::free_surface`]).
    pub surface_angle: Option<f64>,
    /// With two species or more (the largest of ten particles or more): Lacey's mixing index
    /// of the largest species in the first snapshot (0 segregated, about 1 randomly mixed;
    /// [`crate::post::mixing`], cells two of its diameters wide).
    pub mixing_index_start: Option<f64>,
    /// See `mixing_index_start`: in the last snapshot.
    pub mixing_index_end: Option<f64>,
    /// See `mixing_index_start`: (t in t0, index) of every snapshot (JSON only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mixing_through_time: Vec<[f64; 2]>,
    /// With the bed at rest at the run's end (kinetic energy under [`AT_REST`] a particle)
    /// and a snapshot there: its packing fraction ([`crate::post::packing`]).
    pub packing_fraction_at_rest: Option<f64>,
    /// See `packing_fraction_at_rest`: the last row's coordination, contacts per particle.
    pub coordination_at_rest: Option<f64>,
    /// Why the metrics that are None are (one species, no vibration, no sink...).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Least-squares slope of y against x (None below two points).
pub(crate) fn slope(points: &[(f64, f64)]) -> Option<f64> {
    crate::post::line_fit::fit_line(points).map(|fit| fit.slope)
}

/// The bed's take-off and landing phases in cycle `k`, whose rows are `rows` (None without a
/// take-off in it, or a landing after it).
fn takeoff_and_landing(
    s: &SeriesColumns,
    rows: std::ops::Range<usize>,
    k: usize,
) -> Option<(f64, f64)> {
    let (_, base_contacts) = s.contacts?;
    let on_base = |r: usize| base_contacts[r] > 0.0;
    let takeoff = (rows.start.max(1)..rows.end).find(|&r| on_base(r - 1) && !on_base(r))?;
    let landing = (takeoff + 1..s.rows()).find(|&r| on_base(r))?;
    let phase = |r: usize| s.cycle[r] - k as f64;
    Some((phase(takeoff), phase(landing)))
}

/// The metrics of a series, with the rise criteria at `fraction` of the bed height.
///
/// ```
/// use bnp::post::metrics::{run_metrics, SeriesColumns};
/// // Three cycles of four rows; the large sphere climbs 2 d0 per cycle in a bed of H = 8.
/// let cycle: Vec<f64> = (0..13).map(|r| r as f64 / 4.0).collect();
/// let t: Vec<f64> = cycle.iter().map(|c| c * 9.3).collect();
/// let large_z: Vec<f64> = cycle.iter().map(|c| 1.0 + 2.0 * c.floor()).collect();
/// let (base_z, com) = (vec![0.0; 13], vec![4.0; 13]);
/// let columns = SeriesColumns {
///     t: &t, cycle: &cycle, base_z: &base_z, large_z: Some(&large_z), small_com_z: &com,
///     contacts: None,
/// };
/// let m = run_metrics(&columns, 0.6); // 0.6 H = 4.8: reached in cycle 2 (height 5)
/// assert_eq!(m.rise_cycle, Some(2));
/// assert!((m.rise_rate.unwrap() - 2.0).abs() < 1e-12);
/// assert_eq!(m.coordination_in_flight, None); // no contact columns given
/// ```
pub fn run_metrics(s: &SeriesColumns, fraction: f64) -> RunMetrics {
    let bed_height = 2.0 * (s.small_com_z.first().copied().unwrap_or(0.0) - s.base_z[0]);
    let target = fraction * bed_height;
    let cycles = s.whole_cycles();
    let cycle_means: Vec<f64> = cycles
        .iter()
        .map(|rows| {
            let on_base = rows.clone().filter(|&r| s.on_base(r));
            mean(on_base.map(|r| s.large_height(r))).unwrap_or(f64::NAN)
        })
        .collect();
    let rise_cycle = cycle_means.iter().position(|&h| h >= target);
    // One species: no large sphere to rise, so no rise and no rate (not a rate of NaNs).
    let fitted = match (rise_cycle, s.large_z) {
        (_, None) => 0,
        (Some(k), _) => k + 1,
        (None, _) => cycle_means.len(),
    };
    let points: Vec<(f64, f64)> = cycle_means[..fitted]
        .iter()
        .enumerate()
        .map(|(k, &h)| (k as f64, h))
        .collect();
    let arrival = (0..s.rows()).find(|&r| s.on_base(r) && s.large_height(r) >= target);
    let phases: Vec<(f64, f64)> = cycles
        .iter()
        .enumerate()
        .filter_map(|(k, rows)| takeoff_and_landing(s, rows.clone(), k))
        .collect();
    // On the base and in flight are phases of a shaken bed: none without whole cycles.
    let mean_coordination = |flying: bool| {
        if cycles.is_empty() {
            return None;
        }
        let (coordination, base_contacts) = s.contacts?;
        mean(
            (0..s.rows())
                .filter(|&r| (base_contacts[r] == 0.0) == flying)
                .map(|r| coordination[r]),
        )
    };
    RunMetrics {
        cycles: cycles.len(),
        bed_height,
        rise_fraction: fraction,
        rise_cycle,
        rise_rate: slope(&points),
        final_height_above_com: cycles
            .last()
            .zip(s.large_z)
            .and_then(|(rows, large)| mean(rows.clone().map(|r| large[r] - s.small_com_z[r]))),
        first_arrival_t: arrival.map(|r| s.t[r]),
        first_arrival_cycle: arrival.map(|r| s.cycle[r]).filter(|c| c.is_finite()),
        coordination_on_base: mean_coordination(false),
        coordination_in_flight: mean_coordination(true),
        takeoff_phase: mean(phases.iter().map(|p| p.0)),
        landing_phase: mean(phases.iter().map(|p| p.1)),
        ..RunMetrics::default()
    }
}

/// The discharge metrics of the run in `dir` (whose `series` is given), from its
/// `removed.csv` (None without one) and its scene's packing (the bed's initial mass); notes
/// say why one is missing.
fn discharge_metrics(
    dir: &RunDirectory,
    series: &SeriesTable,
    metrics: &mut RunMetrics,
) -> Result<(), OutputError> {
    let path = dir.removed_csv();
    if !path.exists() {
        metrics
            .notes
            .push("discharge_rate, time_to_empty: the scene has no [sink]".into());
        return Ok(());
    }
    let read_error = |message: String| OutputError::Read {
        path: path.clone(),
        message,
    };
    let mut reader = csv::Reader::from_path(&path).map_err(|e| read_error(e.to_string()))?;
    let mut removed = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| read_error(e.to_string()))?;
        let number = |k: usize| record.get(k).and_then(|v| v.parse::<f64>().ok());
        let (Some(t), Some(mass)) = (number(0), number(2)) else {
            return Err(read_error(format!(
                "a row that is not t,id,mass: {record:?}"
            )));
        };
        removed.push((t, mass));
    }
    let left = series.named("particles");
    // The bed's mass at the start: the run's own scene and packing, or (a run of a scene made
    // in code, whose packing is in no file) the first row's count at the removed grains' mean.
    let initial_mass = crate::scene::load_scene(&dir.scene_path(), &[])
        .ok()
        .map(|loaded| {
            crate::engine::ParticleSet::from_scene(&loaded)
                .mass
                .iter()
                .sum::<f64>()
        })
        .or_else(|| {
            let mean_mass = mean(removed.iter().map(|r| r.1))?;
            left.first().map(|&n| n * mean_mass)
        });
    match initial_mass.and_then(|m| crate::post::discharge::steady_discharge(&removed, m)) {
        Some(discharge) => {
            metrics.discharge_rate = Some(discharge.rate);
            if removed.len() < SHORT_DISCHARGE {
                metrics.notes.push(format!(
                    "discharge_rate: from {} removals only; a discharge this short includes the start's plug falling through the orifice (run longer for the steady flow)",
                    removed.len()
                ));
            }
        }
        None => metrics.notes.push(
            "discharge_rate: fewer than 20 removals in the steady window (a clogged orifice?), or no readable packing".into(),
        ),
    }
    // Emptied: every particle of the first row left (the last row may precede the last one).
    if left
        .first()
        .is_some_and(|&n| n > 0.0 && removed.len() as f64 >= n)
    {
        metrics.time_to_empty = removed.last().map(|r| r.0);
    } else {
        metrics
            .notes
            .push("time_to_empty: the scene still held particles at the run's end".into());
    }
    Ok(())
}

/// The metrics of the run in `dir`.
pub fn metrics_of_run(dir: &RunDirectory, fraction: f64) -> Result<RunMetrics, OutputError> {
    let series = dir.read_series()?;
    let mut columns = SeriesColumns::of(&series).map_err(|missing| OutputError::Read {
        path: dir.series_path(),
        message: format!(
            "column `{}` is missing or incomplete (or the run has no row yet)",
            missing.name()
        ),
    })?;
    // A still scene's series counts its time in t0 in the cycle column: it has no cycles.
    let scene = crate::scene::read_scene(&dir.scene_path(), &[]).ok();
    let still = scene.as_ref().is_some_and(|s| !s.counts_cycles());
    // With one species, the intruder whose rise is measured is the first `[[body]]`.
    let intruder = scene
        .as_ref()
        .and_then(|s| s.body.first())
        .map(|b| b.name.clone());
    let mut intruder_note = None;
    if let (None, Some(name)) = (columns.large_z, &intruder) {
        let z = series.named(&format!("body_{name}_z"));
        if z.len() == columns.t.len() && z.iter().all(|v| v.is_finite()) {
            columns.large_z = Some(z);
            intruder_note = Some(format!(
                "rise_cycle, rise_rate, final_height_above_com, first_arrival: of body `{name}` (the scene's first [[body]], column body_{name}_z)"
            ));
        }
    }
    let no_cycles = vec![f64::NAN; columns.t.len()];
    if still {
        columns.cycle = &no_cycles;
    }
    let mut metrics = run_metrics(&columns, fraction);
    if metrics.bed_height <= 0.0 {
        // The bed is not on a base (a drum turns about its axis through the bed).
        metrics.bed_height = f64::NAN;
        metrics.notes.push(
            "bed_height: the small spheres' centre of mass starts below the base (base_z): the bed does not rest on it".into(),
        );
    }
    metrics.notes.extend(intruder_note);
    if columns.large_z.is_none() {
        metrics.notes.push(
            "rise_cycle, rise_rate, final_height_above_com, first_arrival: the scene has one species (no large sphere to rise)".into(),
        );
    }
    if metrics.cycles == 0 {
        metrics
            .notes
            .push("the per-cycle metrics (rise, phases, coordination on the base and in flight): the run has no whole vibration cycle".into());
    }
    discharge_metrics(dir, &series, &mut metrics)?;
    match crate::scene::read_scene(&dir.scene_path(), &[]) {
        Ok(scene) => snapshot_metrics(dir, &scene, &series, &mut metrics)?,
        Err(e) => metrics.notes.push(format!(
            "surface_angle, mixing_index, packing_fraction_at_rest, coordination_at_rest: the run's scene.toml does not read ({e})"
        )),
    }
    Ok(metrics)
}

/// Removals below which a discharge's rate is flagged as a transient's.
const SHORT_DISCHARGE: usize = 100;

/// Kinetic energy per particle under which a bed is at rest, m0 g d0 (a hundred times
/// `bnp prepare`'s relaxation target: a bed settled, not one still flowing).
pub const AT_REST: f64 = 1e-4;

/// The run's particle snapshots by time (t0), each read the first time a metric asks for it:
/// most scenes need the last one only, and a long run holds many.
struct Snapshots<'a> {
    dir: &'a RunDirectory,
    /// (time in t0, stem) in time order.
    times: Vec<(f64, String)>,
    read: Vec<Option<Vec<crate::scene::PackedParticle>>>,
}

impl<'a> Snapshots<'a> {
    fn of(dir: &'a RunDirectory, scene: &crate::scene::Scene) -> Self {
        let times: Vec<(f64, String)> = (dir.stems().into_iter())
            .map(|stem| {
                (
                    stem.parse::<f64>().expect("stems parse") * scene.time_unit(),
                    stem,
                )
            })
            .collect();
        let read = vec![None; times.len()];
        Snapshots { dir, times, read }
    }

    /// Snapshot `k`'s particles.
    fn particles(&mut self, k: usize) -> Result<&[crate::scene::PackedParticle], OutputError> {
        if self.read[k].is_none() {
            let path = self.dir.particles_csv(&self.times[k].1);
            let particles = crate::scene::read_packing(&path).map_err(|e| OutputError::Read {
                path: path.clone(),
                message: e.to_string(),
            })?;
            self.read[k] = Some(particles);
        }
        Ok(self.read[k].as_deref().expect("read above"))
    }

    /// Snapshot `k`'s centres and radii.
    fn geometry(&mut self, k: usize) -> Result<(Vec<Vector>, Vec<f64>), OutputError> {
        Ok(self
            .particles(k)?
            .iter()
            .map(|p| (p.position, p.radius))
            .unzip())
    }
}

/// The metrics the scene's contents define from its snapshots: the drum's surface angle, the
/// mixture's mixing index, the packing fraction and coordination at rest; notes say why one
/// is missing.
fn snapshot_metrics(
    dir: &RunDirectory,
    scene: &crate::scene::Scene,
    series: &SeriesTable,
    metrics: &mut RunMetrics,
) -> Result<(), OutputError> {
    use crate::boundary::params::MotionKind;
    let mut snapshots = Snapshots::of(dir, scene);
    let count = snapshots.times.len();
    // From half a turn at full speed after the ramp: the flow set up, not the start's slump.
    let drum = scene.boundary.iter().find_map(|b| {
        let m = &b.motion;
        let axis = Vector::from(m.axis?).normalize();
        let settled = m.ramp.unwrap_or(0.0) + std::f64::consts::PI / m.omega?.abs();
        (m.kind == MotionKind::Rotate && axis.z.abs() < 1e-9).then_some((axis, settled))
    });
    match drum {
        None => metrics
            .notes
            .push("surface_angle: no boundary rotates about a horizontal axis".into()),
        Some((axis, settled)) => {
            let mut angles = Vec::new();
            let first = snapshots.times.partition_point(|s| s.0 < settled);
            for k in first..count {
                let (positions, radii) = snapshots.geometry(k)?;
                let angle =
                    crate::post::free_surface::free_surface_angle(&positions, &radii, axis, 1.0);
                angles.extend(angle.map(|a| a.degrees.abs()));
            }
            metrics.surface_angle = mean(angles.into_iter());
            if metrics.surface_angle.is_none() {
                metrics.notes.push(format!("surface_angle: no snapshot with a surface to fit half a turn after the rotation is up to speed (t >= {settled:.2} t0)"));
            }
        }
    }
    let tracked = scene.large_species().map(|k| &scene.species[k]);
    match tracked {
        None => metrics.notes.push("mixing_index: the scene has one species".into()),
        Some(s) if s.count < 10 => metrics.notes.push(format!(
            "mixing_index: the largest species ({}) has {} particles, too few for a concentration (its rise metrics say where it is)",
            s.name, s.count
        )),
        Some(s) => {
            for k in 0..count {
                let is_tracked: Vec<bool> =
                    (snapshots.particles(k)?.iter()).map(|p| *p.species == *s.name).collect();
                let (positions, radii) = snapshots.geometry(k)?;
                let cell = 2.0 * s.diameter;
                let index = crate::post::mixing::lacey_index(&positions, &radii, &is_tracked, cell);
                metrics
                    .mixing_through_time
                    .extend(index.map(|m| [snapshots.times[k].0, m]));
            }
            metrics.mixing_index_start = metrics.mixing_through_time.first().map(|m| m[1]);
            metrics.mixing_index_end = metrics.mixing_through_time.last().map(|m| m[1]);
            if metrics.mixing_through_time.is_empty() {
                metrics.notes.push("mixing_index: no snapshot (run.snapshots) with cells of both species".into());
            }
        }
    }
    let t = series.column(SeriesColumn::T);
    let energy = series.column(SeriesColumn::KineticEnergy);
    let end = count.checked_sub(1).filter(|&k| {
        t.last()
            .is_some_and(|&e| (e - snapshots.times[k].0).abs() < 1e-3 * scene.time_unit())
    });
    let Some(last) = end else {
        metrics.notes.push(
            "packing_fraction_at_rest, coordination_at_rest: no snapshot at the run's end (add its time to run.snapshots)".into(),
        );
        return Ok(());
    };
    let (positions, radii) = snapshots.geometry(last)?;
    match energy.last().map(|e| e / positions.len().max(1) as f64) {
        Some(per_particle) if per_particle < AT_REST => {
            let time = snapshots.times[last].0;
            metrics.packing_fraction_at_rest =
                crate::post::packing::packing_fraction(scene, &positions, &radii, time);
            metrics.coordination_at_rest = series.column(SeriesColumn::Coordination).last().copied();
        }
        Some(per_particle) => metrics.notes.push(format!("packing_fraction_at_rest, coordination_at_rest: the bed is not at rest at the end ({per_particle:.2e} m0 g d0 a particle, at rest under {AT_REST:e})")),
        None => {}
    }
    Ok(())
}

impl RunMetrics {
    /// The unit of the metric `name` (docs/sweeps.md); empty for a count.
    pub fn unit(name: &str) -> &'static str {
        match name {
            "bed_height" | "final_height_above_com" => "d0",
            "rise_rate" => "d0 per cycle",
            "first_arrival_t" | "time_to_empty" => "t0",
            "surface_angle" => "degrees",
            "discharge_rate" => "m0 per t0",
            "rise_cycle" | "first_arrival_cycle" | "takeoff_phase" | "landing_phase" => "cycles",
            "coordination_on_base" | "coordination_in_flight" | "coordination_at_rest" => {
                "contacts per particle"
            }
            _ => "",
        }
    }

    /// The metrics' names, in the order of [`RunMetrics::cells`].
    pub fn names() -> Vec<&'static str> {
        RunMetrics::default()
            .cells()
            .into_iter()
            .map(|(name, _)| name)
            .collect()
    }

    /// The metrics' names and values as text (empty where None), in the order of the fields:
    /// the columns of `bnp metrics` and of a sweep's `summary.csv`.
    pub fn cells(&self) -> Vec<(&'static str, String)> {
        // Empty where the JSON has null: no value, or one that is not a number.
        let opt = |v: Option<f64>| {
            v.filter(|x| x.is_finite())
                .map(|x| format!("{x}"))
                .unwrap_or_default()
        };
        vec![
            ("cycles", self.cycles.to_string()),
            ("bed_height", opt(Some(self.bed_height))),
            ("rise_fraction", format!("{}", self.rise_fraction)),
            (
                "rise_cycle",
                self.rise_cycle.map(|c| c.to_string()).unwrap_or_default(),
            ),
            ("rise_rate", opt(self.rise_rate)),
            ("final_height_above_com", opt(self.final_height_above_com)),
            ("first_arrival_t", opt(self.first_arrival_t)),
            ("first_arrival_cycle", opt(self.first_arrival_cycle)),
            ("coordination_on_base", opt(self.coordination_on_base)),
            ("coordination_in_flight", opt(self.coordination_in_flight)),
            ("takeoff_phase", opt(self.takeoff_phase)),
            ("landing_phase", opt(self.landing_phase)),
            ("discharge_rate", opt(self.discharge_rate)),
            ("time_to_empty", opt(self.time_to_empty)),
            ("surface_angle", opt(self.surface_angle)),
            ("mixing_index_start", opt(self.mixing_index_start)),
            ("mixing_index_end", opt(self.mixing_index_end)),
            (
                "packing_fraction_at_rest",
                opt(self.packing_fraction_at_rest),
            ),
            ("coordination_at_rest", opt(self.coordination_at_rest)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made run: 4 cycles of 10 rows (phase 0, 0.1, ... 0.9) and a last row at cycle
    /// 4; the base still at 0; the bed of small spheres with its centre of mass at 5 (H = 10);
    /// the large sphere at 1 + 2.5 k + phase in cycle k; the bed off the base from phase 0.2
    /// to 0.7 in every cycle, with coordination 0.5 in flight and 3 on the base.
    fn hand_made() -> Vec<Vec<f64>> {
        let rows = 41;
        let cycle: Vec<f64> = (0..rows).map(|r| r as f64 / 10.0).collect();
        let phase = |c: f64| c - (c + 1e-9).floor();
        let flying = |c: f64| (0.2 - 1e-9..0.7 - 1e-9).contains(&phase(c));
        vec![
            cycle.iter().map(|c| c * 9.0).collect(),
            cycle.clone(),
            vec![0.0; rows],
            cycle
                .iter()
                .map(|&c| 1.0 + 2.5 * c.floor() + phase(c))
                .collect(),
            vec![5.0; rows],
            cycle
                .iter()
                .map(|&c| if flying(c) { 0.5 } else { 3.0 })
                .collect(),
            cycle
                .iter()
                .map(|&c| if flying(c) { 0.0 } else { 40.0 })
                .collect(),
        ]
    }

    fn columns(c: &[Vec<f64>]) -> SeriesColumns<'_> {
        SeriesColumns {
            t: &c[0],
            cycle: &c[1],
            base_z: &c[2],
            large_z: Some(&c[3]),
            small_com_z: &c[4],
            contacts: Some((&c[5], &c[6])),
        }
    }

    #[test]
    fn a_run_ending_a_fraction_of_a_step_off_its_whole_cycles_counts_them_all() {
        // `bnp run --cycles 4` ends at round(4 T / dt) steps: a little before or after cycle 4.
        for end in [4.0 - 8.3e-6, 4.0 + 4.7e-6] {
            let mut data = hand_made();
            *data[1].last_mut().unwrap() = end;
            let m = run_metrics(&columns(&data), 0.8);
            assert_eq!(m.cycles, 4, "the last row at cycle {end}");
            assert_eq!(m.rise_cycle, Some(3));
        }
    }

    #[test]
    fn each_metric_of_a_hand_made_series_is_its_known_value() {
        let data = hand_made();
        let m = run_metrics(&columns(&data), 0.8);
        assert_eq!(m.cycles, 4);
        assert_eq!(m.bed_height, 10.0);
        // Means over the rows on the base (phases 0, 0.1, 0.7, 0.8, 0.9): 1.5, 4, 6.5, 9; the
        // first at or above 8 is cycle 3.
        assert_eq!(m.rise_cycle, Some(3));
        assert!((m.rise_rate.unwrap() - 2.5).abs() < 1e-12);
        // Last whole cycle: mean large_z 8.95, minus the centre of mass 5.
        assert!((m.final_height_above_com.unwrap() - 3.95).abs() < 1e-12);
        // First row on the base at height >= 8: cycle 3.0 has 8.5; cycle 2.9 has 6.9.
        assert!((m.first_arrival_cycle.unwrap() - 3.0).abs() < 1e-12);
        assert!((m.first_arrival_t.unwrap() - 27.0).abs() < 1e-12);
        assert!((m.coordination_in_flight.unwrap() - 0.5).abs() < 1e-12);
        assert!((m.coordination_on_base.unwrap() - 3.0).abs() < 1e-12);
        assert!((m.takeoff_phase.unwrap() - 0.2).abs() < 1e-9);
        assert!((m.landing_phase.unwrap() - 0.7).abs() < 1e-9);
    }

    #[test]
    fn a_metric_that_is_not_a_number_is_an_empty_cell_as_it_is_null_in_json() {
        let m = RunMetrics {
            bed_height: f64::NAN,
            rise_rate: Some(f64::NAN),
            ..RunMetrics::default()
        };
        let json = serde_json::to_value(&m).unwrap();
        for (name, value) in m.cells() {
            assert!(!value.contains("NaN"), "{name}: {value}");
            if json[name].is_null() {
                assert!(
                    value.is_empty(),
                    "{name} is null in JSON but `{value}` in text"
                );
            }
        }
    }

    #[test]
    fn every_metric_but_the_counts_and_fractions_has_a_unit() {
        for name in RunMetrics::names() {
            let dimensionless = [
                "cycles",
                "rise_fraction",
                "mixing_index_start",
                "mixing_index_end",
                "packing_fraction_at_rest",
            ]
            .contains(&name);
            assert_eq!(RunMetrics::unit(name).is_empty(), dimensionless, "{name}");
        }
    }

    #[test]
    fn a_bed_that_never_rises_nor_flies_has_no_rise_and_no_phases() {
        let mut data = hand_made();
        data[3] = vec![1.0; data[3].len()];
        data[6] = vec![40.0; data[6].len()];
        let m = run_metrics(&columns(&data), 0.8);
        assert_eq!((m.rise_cycle, m.first_arrival_t), (None, None));
        assert!(
            m.rise_rate.unwrap().abs() < 1e-12,
            "fitted over every cycle"
        );
        assert_eq!((m.takeoff_phase, m.coordination_in_flight), (None, None));
        let still: Vec<f64> = vec![f64::NAN; data[1].len()];
        data[1] = still;
        let m = run_metrics(&columns(&data), 0.8);
        assert_eq!(
            (m.cycles, m.rise_rate, m.first_arrival_cycle),
            (0, None, None)
        );
    }
}

//! Scene validation: parameter ranges, the time-step limit from the contact time (Eq. 10),
//! and packing checks (known species, inside the container, no large overlaps).

use super::{LoadedScene, Mode, PackedParticle, Scene, SceneError};
use crate::contact::law::contact_time;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// More threads than this is a typo, not a machine.
const MAX_THREADS: usize = 4096;

/// The shortest contact time among all pairs the scene can form, and the steps it allows.
#[derive(Debug, Clone)]
pub struct TimeStepLimits {
    /// Shortest contact time (Eq. 10 with the linear law; the Hertzian law is softer at
    /// overlaps below d, so this bounds it from below), t0.
    pub tc_min: f64,
    /// The pair that sets it, e.g. "small-small".
    pub pair: String,
    /// The step used when `run.dt` is omitted, t0.
    pub default_dt: f64,
    /// Larger steps are refused (unless `--unsafe-dt`), t0.
    pub max_dt: f64,
    /// Why `max_dt` is what it is, for the error message.
    pub reason: String,
}

/// `impulse` mode's default step, t0: with one substep its cheapest accurate setting in the
/// trade-off bench (docs/tradeoff.md); smaller steps cost more and were no closer to `dem`.
pub(crate) const IMPULSE_DEFAULT_DT: f64 = 5e-3;

impl Scene {
    /// Contact-time limits over every species pair and every species against the wall,
    /// and the limits of the scene's mode.
    pub fn time_step_limits(&self) -> TimeStepLimits {
        let mut best = (f64::INFINITY, String::new());
        let lightest = |s: &super::SpeciesParams| s.mass_of(s.diameter * (1.0 - s.polydispersity));
        for (a, sa) in self.species.iter().enumerate() {
            let ma = lightest(sa);
            for sb in &self.species[a..] {
                let mb = lightest(sb);
                let tc = contact_time(self.contact.kn, self.contact.gamma_n, ma * mb / (ma + mb));
                if tc < best.0 {
                    best = (tc, format!("{}-{}", sa.name, sb.name));
                }
            }
            for (name, law) in self.wall_laws() {
                let tc = contact_time(law.kn, law.gamma_n, ma);
                if tc < best.0 {
                    best = (tc, format!("{}-{name}", sa.name));
                }
            }
        }
        // A body's contacts with its own law: with each species (their reduced mass), and
        // with each boundary (its mass).
        let (bodies, _) = self.bodies().unwrap_or_default();
        let particle_law = self.particle_law();
        for b in &bodies {
            let mb = b.inertia.mass;
            let law = b.law.applied_to(&particle_law);
            for s in &self.species {
                let ms = lightest(s);
                let tc = contact_time(law.kn, law.gamma_n, ms * mb / (ms + mb));
                if tc < best.0 {
                    best = (tc, format!("{}-body.{}", s.name, b.name));
                }
            }
            for (name, wall) in self.wall_laws() {
                let law = b.law.applied_to(&wall);
                let tc = contact_time(law.kn, law.gamma_n, mb);
                if tc < best.0 {
                    best = (tc, format!("body.{}-{name}", b.name));
                }
            }
        }
        let (tc_min, pair) = best;
        match self.run.mode {
            Mode::Dem => self.dem_limits(tc_min, pair),
            Mode::Impulse => self.impulse_limits(tc_min, pair),
        }
    }

    /// Explicit integration must resolve the contact (dt <= t_c/5) and keep each dashpot's
    /// update stable: a velocity-Verlet step scales a damped velocity by about
    /// (1 - gamma dt / 2)^2, which overshoots past gamma dt = 2, so dt <= 1/gamma keeps a margin.
    fn dem_limits(&self, tc_min: f64, pair: String) -> TimeStepLimits {
        let c = &self.contact;
        let gamma_max = self
            .wall_laws()
            .iter()
            .flat_map(|(_, w)| [w.gamma_n, w.gamma_t])
            .chain([c.gamma_n, c.gamma_t])
            .chain(
                self.body
                    .iter()
                    .flat_map(|b| [b.gamma_n, b.gamma_t])
                    .flatten(),
            )
            .fold(0.0, f64::max);
        let contact_limit = tc_min / 5.0;
        let damping_limit = 1.0 / gamma_max;
        let (max_dt, reason) = if contact_limit <= damping_limit {
            (
                contact_limit,
                format!("the shortest contact ({pair}) lasts t_c = {tc_min:.4e}, so dt must be at most t_c/5 = {contact_limit:.4e}"),
            )
        } else {
            (
                damping_limit,
                format!("the strongest dashpot, gamma = {gamma_max}, makes the explicit update unstable near dt = 2/gamma, so dt must be at most 1/gamma = {damping_limit:.4e}"),
            )
        };
        TimeStepLimits {
            tc_min,
            pair,
            default_dt: (tc_min / 25.0).min(0.2 * damping_limit),
            max_dt,
            reason,
        }
    }

    /// rapier's solver is stable at any step, but a step must not carry a particle moving at
    /// the base's peak speed A omega (or sqrt(g d) in a still container) more than one small
    /// radius, nor cover more than a twentieth of a cycle.
    fn impulse_limits(&self, tc_min: f64, pair: String) -> TimeStepLimits {
        let a_min = self
            .species
            .iter()
            .map(|s| s.diameter * (1.0 - s.polydispersity) / 2.0)
            .fold(f64::INFINITY, f64::min);
        let g_d = (self.gravity.g * 2.0 * a_min).sqrt();
        let (speed, period) = match &self.vibration {
            Some(v) => (v.peak_speed().max(g_d), v.shortest_period()),
            None => (g_d, f64::INFINITY),
        };
        let stroke_limit = a_min / speed.max(f64::MIN_POSITIVE);
        let max_dt = stroke_limit.min(period / 20.0);
        TimeStepLimits {
            tc_min,
            pair,
            default_dt: IMPULSE_DEFAULT_DT.min(max_dt / 2.0),
            max_dt,
            reason: format!(
                "in impulse mode a step may move a particle at the peak speed {speed:.3} by at most one small radius ({a_min}) and cover at most 1/20 of a cycle, so dt must be at most {max_dt:.4e}"
            ),
        }
    }

    /// Refuses a step above the mode's limit unless `run.unsafe_dt` is set, in which case it
    /// returns the warning to print. Run on every load, so no command skips it.
    pub fn check_time_step(&self) -> Result<Option<String>, SceneError> {
        let dt = self.run.dt.expect("defaults are resolved");
        let limits = self.time_step_limits();
        if dt <= limits.max_dt {
            return Ok(None);
        }
        let message = format!(
            "dt = {dt:e} is too large: {} (default {:.4e}); lower run.dt, or pass --unsafe-dt (run.unsafe_dt = true) to run anyway",
            limits.reason, limits.default_dt
        );
        if self.run.unsafe_dt {
            Ok(Some(format!("warning: {message}")))
        } else {
            Err(SceneError::Invalid {
                key: "run.dt".into(),
                message,
            })
        }
    }
}

impl Scene {
    /// In `dem` mode, refuses a drive so violent that an impact at the base's peak speed
    /// A 2 pi f would press the lightest sphere into the base past `run.max_overlap` (the
    /// guard would stop the run at the first such impact): undamped linear spring, overlap
    /// v sqrt(m / wall.kn).
    pub fn check_drive(&self) -> Result<(), SceneError> {
        let Some(v) = &self.vibration else {
            return Ok(());
        };
        if self.run.mode != Mode::Dem {
            return Ok(());
        }
        let Some((mass, radius)) = self
            .species
            .iter()
            .map(|s| {
                let d = s.diameter * (1.0 - s.polydispersity);
                (s.mass_of(d), d / 2.0)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
        else {
            return Ok(());
        };
        let drives = std::iter::once(("vibration.amplitude".to_string(), v.amplitude, v.frequency))
            .chain(v.changes.iter().enumerate().map(|(k, c)| {
                (
                    format!("vibration.changes[{k}].amplitude"),
                    c.amplitude,
                    c.frequency,
                )
            }));
        for (key, amplitude, frequency) in drives {
            let speed = amplitude * 2.0 * std::f64::consts::PI * frequency;
            let overlap = speed * (mass / self.wall.kn).sqrt();
            let limit = self.run.max_overlap * radius;
            if overlap > limit {
                return Err(invalid(
                    key,
                    format!(
                        "A = {amplitude} d0 at f = {frequency} 1/t0 moves the base at up to {speed:.3} d0/t0, which presses a sphere of radius {radius} about {overlap:.3} d0 into it, past run.max_overlap ({limit:.3} d0); lower the amplitude (or Gamma) or the frequency, or raise wall.kn"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The laws of the particles' contacts with the walls, each with a name for messages:
    /// `[wall]` for the paper's container, each boundary's own otherwise.
    fn wall_laws(&self) -> Vec<(String, crate::contact::law::LawParams)> {
        if self.boundary.is_empty() {
            return vec![("wall".into(), self.wall_law())];
        }
        self.boundary
            .iter()
            .map(|b| (b.name.clone(), self.boundary_law(b)))
            .collect()
    }

    /// Checks every parameter's range (what a scene needs before it has a packing, e.g. in
    /// `bnp prepare`); errors name the key.
    pub fn validate(&self) -> Result<(), SceneError> {
        validate_parameters(self)
    }

    /// What the scene asks for that would silently do nothing or surprise: said before a run.
    pub fn warnings(&self) -> Vec<String> {
        let mut warnings = Vec::new();
        let unit = self.time_unit();
        let end = self.duration_t0() / unit;
        let (length_key, unit_name) = if self.counts_cycles() {
            ("run.cycles", "cycles")
        } else {
            ("run.duration", "t0")
        };
        let late: Vec<String> = self
            .run
            .snapshots
            .iter()
            .filter(|&&t| t > end * (1.0 + 1e-12))
            .map(|t| t.to_string())
            .collect();
        if !late.is_empty() {
            warnings.push(format!(
                "warning: run.snapshots {} are past the end of the run ({end} {unit_name}, {length_key}): they will not be written",
                late.join(", ")
            ));
        }
        if let Some(v) = &self.vibration {
            if v.amplitude == 0.0 {
                warnings.push(format!(
                    "warning: vibration.amplitude = 0, so the base does not move, yet the run lasts run.cycles = {} cycles ({:.1} t0); for a still scene remove [vibration] and set run.duration",
                    self.run.cycles,
                    self.duration_t0()
                ));
            }
        }
        if let Some(bytes) = self
            .frame_file_estimate()
            .filter(|&b| b > FRAME_FILE_WARNING_BYTES)
        {
            warnings.push(format!(
                "warning: run.frames_every writes about {:.1} GB of view frames over the run (frames.bin); a larger interval, e.g. 0.05 cycles, is plenty for a replay",
                bytes / 1e9
            ));
        }
        warnings
    }

    /// The view frame file's size over the whole run, bytes (about: a frame is 64 + 16 bytes a
    /// particle + 12 a force chain, and a dense bed has about 0.7 chains a particle), if the
    /// scene writes one.
    pub fn frame_file_estimate(&self) -> Option<f64> {
        let dt = self.run.dt?;
        let every = self.frames_every().ok()??;
        let frames = 1.0
            + match every {
                super::Every::Steps(n) => self.duration_t0() / dt / n as f64,
                super::Every::Time(tau) => self.duration_t0() / tau,
            };
        let particles: usize = self.species.iter().map(|s| s.count).sum();
        Some(frames * (64.0 + (16.0 + 0.7 * 12.0) * particles as f64))
    }
}

/// A packed particle against a `[[boundary]]` scene's boundaries at t = 0: its centre on each
/// one's side and no overlap deeper than `tolerance`.
fn check_in_boundaries(
    boundaries: &[crate::boundary::PlacedBoundary],
    scene: &Scene,
    p: &super::PackedParticle,
    tolerance: f64,
) -> Result<(), String> {
    for b in boundaries {
        let name = &scene.boundary[b.index].name;
        if !b.encloses(p.position) {
            let hint = b
                .outside_hint(p.position)
                .map_or(String::new(), |h| format!(" ({h})"));
            return Err(format!(
                "particle {} at {:.4?} is outside boundary `{name}`; move it inside, or fix boundary.{name}{hint}",
                p.id,
                p.position.to_array(),
            ));
        }
        let mut deepest = 0.0f64;
        b.touches_of_chunk(&[p.position], &[p.radius], |_, t| {
            deepest = deepest.max(t.overlap)
        });
        if deepest > tolerance {
            return Err(format!(
                "particle {} overlaps boundary `{name}` by {deepest:.4} d0 (more than packing.overlap_tolerance); the boundary cuts through the packing: move it (boundary.{name}) or repack",
                p.id
            ));
        }
    }
    Ok(())
}

/// `[[boundary]]`: names unique and usable in key paths, shapes and motions checked, laws in
/// range, one motion per group.
fn validate_boundaries(scene: &Scene) -> Result<(), SceneError> {
    if scene.boundary.is_empty() {
        return Ok(());
    }
    if scene.vibration.is_some() {
        return Err(invalid(
            "vibration",
            "a scene with [[boundary]] drives each boundary with its own [boundary.motion] (kind = \"sine\", frequency, gamma); remove [vibration] and give the run's length as run.duration in t0",
        ));
    }
    let checked = scene.boundaries()?;
    let mut groups: std::collections::HashMap<&str, &crate::boundary::Boundary> =
        Default::default();
    for (k, (params, boundary)) in scene.boundary.iter().zip(&checked).enumerate() {
        let name = &params.name;
        if name.is_empty() || name.contains('.') || name.contains(char::is_whitespace) {
            return Err(invalid(
                format!("boundary[{k}].name"),
                format!("`{name}` must be a non-empty word without dots or spaces (it is used in key paths, boundary.<name>.mu)"),
            ));
        }
        if scene.boundary[..k].iter().any(|b| &b.name == name) {
            return Err(invalid(
                format!("boundary.{name}.name"),
                "two boundaries have this name; give each its own",
            ));
        }
        let key = |field: &str| format!("boundary.{name}.{field}");
        for (field, value) in [
            ("kn", params.kn),
            ("kt", params.kt),
            ("gamma_n", params.gamma_n),
            ("gamma_t", params.gamma_t),
            ("mu", params.mu),
        ] {
            if let Some(v) = value {
                non_negative(&key(field), v)?;
            }
        }
        if let Some(kn) = params.kn {
            positive(&key("kn"), kn)?;
        }
        if let Some(group) = params.group.as_deref() {
            match groups.get(group) {
                Some(first) if first.motion != boundary.motion => {
                    return Err(invalid(
                        key("motion"),
                        format!("boundary `{}` of group `{group}` moves otherwise; boundaries of one group move as one body, so give them the same [boundary.motion]", first.name),
                    ))
                }
                Some(_) => {}
                None => {
                    groups.insert(group, boundary);
                }
            }
        }
    }
    Ok(())
}

/// `[sink]`: a height or a box (or both), finite, in a mode and with outputs that handle a
/// shrinking set of particles.
fn validate_sink(scene: &Scene) -> Result<(), SceneError> {
    let Some(sink) = &scene.sink else {
        return Ok(());
    };
    if scene.run.mode != Mode::Dem {
        return Err(invalid(
            "sink",
            "particles leave through a [sink] in `dem` mode only so far; set run.mode = \"dem\"",
        ));
    }
    if let Some(z) = sink.z {
        if !z.is_finite() {
            return Err(invalid("sink.z", format!("must be finite, got {z}")));
        }
    }
    match (sink.min, sink.max) {
        (None, None) if sink.z.is_none() => return Err(invalid(
            "sink",
            "give z (particles below it leave) or min and max (particles outside that box leave)",
        )),
        (None, None) => {}
        (Some(min), Some(max)) => {
            if !(0..3).all(|k| min[k].is_finite() && max[k].is_finite() && min[k] < max[k]) {
                return Err(invalid(
                    "sink.min",
                    format!("the box's corners must be finite with min < max on every axis, got min = {min:?}, max = {max:?}"),
                ));
            }
        }
        (Some(_), None) => return Err(invalid("sink.max", "a sink box needs max as well as min")),
        (None, Some(_)) => return Err(invalid("sink.min", "a sink box needs min as well as max")),
    }
    Ok(())
}

/// A frame file larger than this over a run is worth a warning, bytes.
const FRAME_FILE_WARNING_BYTES: f64 = 2e9;

fn invalid(key: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}

/// Each drive change has a valid drive and starts at a cycle start of the drive before it
/// (so the base's height stays continuous), later than that drive's own start.
fn check_drive_changes(v: &super::VibrationParams) -> Result<(), SceneError> {
    let (mut start, mut frequency) = (0.0, v.frequency);
    for (k, c) in v.changes.iter().enumerate() {
        let key = |name: &str| format!("vibration.changes[{k}].{name}");
        match c.gamma {
            Some(gamma) => non_negative(&key("gamma"), gamma)?,
            None => non_negative(&key("amplitude"), c.amplitude)?,
        }
        positive(&key("frequency"), c.frequency)?;
        positive(&key("at_cycle"), c.at_cycle)?;
        // Cycles of the drive before, from its start to this change.
        let cycles = (c.at_cycle / v.frequency - start) * frequency;
        if c.at_cycle / v.frequency <= start || (cycles - cycles.round()).abs() > 1e-6 {
            let next = start + cycles.ceil().max(1.0) / frequency;
            return Err(invalid(
                key("at_cycle"),
                format!(
                    "{} is not a cycle start of the drive before it after it began (at cycle {}); the next one is at_cycle = {}",
                    c.at_cycle,
                    start * v.frequency,
                    next * v.frequency
                ),
            ));
        }
        (start, frequency) = (c.at_cycle / v.frequency, c.frequency);
    }
    Ok(())
}

fn positive(key: &str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a positive number, got {value}"),
        ))
    }
}

fn non_negative(key: &str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be zero or positive, got {value}"),
        ))
    }
}

/// Checks every parameter range; the packing is checked separately.
pub(super) fn validate_parameters(scene: &Scene) -> Result<(), SceneError> {
    scene.bodies()?;
    let mut names = HashSet::new();
    if let Some(b) = scene.body.iter().find(|b| !names.insert(b.name.as_str())) {
        return Err(invalid(
            format!("body.{}.name", b.name),
            "two bodies have this name; each needs its own (it names series columns)",
        ));
    }
    let run = &scene.run;
    if let Some(dt) = run.dt {
        positive("run.dt", dt)?;
    }
    positive("run.cycles", run.cycles)?;
    positive("run.duration", run.duration)?;
    positive("run.series_every", run.series_every)?;
    positive("run.max_overlap", run.max_overlap)?;
    if let Some(every) = run.checkpoint_every {
        positive("run.checkpoint_every", every)?;
    }
    non_negative("run.skin", run.skin)?;
    if run.threads > MAX_THREADS {
        return Err(invalid(
            "run.threads",
            format!("must be at most {MAX_THREADS} (0 uses one thread per core)"),
        ));
    }
    if run.substeps == 0 {
        return Err(invalid(
            "run.substeps",
            "must be at least 1 (rapier's solver substeps per step)",
        ));
    }
    for (k, t) in run.snapshots.iter().enumerate() {
        non_negative(&format!("run.snapshots[{k}]"), *t)?;
    }
    if run.mode == super::Mode::Impulse && run.contact_forces == super::ContactForces::EndOfStep {
        return Err(invalid(
            "run.contact_forces",
            "\"end_of_step\" re-evaluates the dem law at the end of a step; impulse mode's contacts are rapier's solver impulses, so it records the applied forces only (use run.mode = \"dem\", or \"applied\")",
        ));
    }
    non_negative("gravity.g", scene.gravity.g)?;
    validate_boundaries(scene)?;
    validate_sink(scene)?;
    positive("container.diameter", scene.container.diameter)?;
    positive("container.height", scene.container.height)?;
    if let Some(v) = &scene.vibration {
        match v.gamma {
            Some(gamma) => {
                non_negative("vibration.gamma", gamma)?;
                positive("gravity.g (with vibration.gamma)", scene.gravity.g)?;
            }
            None => non_negative("vibration.amplitude", v.amplitude)?,
        }
        positive("vibration.frequency", v.frequency)?;
        check_drive_changes(v)?;
    }
    let c = &scene.contact;
    positive("contact.kn", c.kn)?;
    non_negative("contact.kt", c.kt.unwrap_or(0.0))?;
    non_negative("contact.gamma_n", c.gamma_n)?;
    non_negative("contact.gamma_t", c.gamma_t)?;
    non_negative("contact.mu", c.mu)?;
    let w = &scene.wall;
    positive("wall.kn", w.kn)?;
    non_negative("wall.kt", w.kt.unwrap_or(0.0))?;
    non_negative("wall.gamma_n", w.gamma_n)?;
    non_negative("wall.gamma_t", w.gamma_t)?;
    non_negative("wall.mu", w.mu)?;
    non_negative("damping.background", scene.damping.background)?;
    non_negative("damping.air", scene.damping.air)?;
    if scene.species.is_empty() {
        return Err(invalid(
            "species",
            "at least one [[species]] table is needed",
        ));
    }
    let mut names = HashMap::new();
    for (k, s) in scene.species.iter().enumerate() {
        let key = |field: &str| format!("species[{k}].{field} ({})", s.name);
        positive(&key("diameter"), s.diameter)?;
        positive(&key("density"), s.density)?;
        if !(0.0..1.0).contains(&s.polydispersity) {
            return Err(invalid(
                key("polydispersity"),
                format!("must be in [0, 1), got {}", s.polydispersity),
            ));
        }
        if names.insert(s.name.clone(), k).is_some() {
            return Err(invalid(key("name"), "species names must be unique"));
        }
        let widest = s.diameter * (1.0 + s.polydispersity);
        if widest >= scene.container.diameter {
            return Err(invalid(
                "container.diameter",
                format!(
                    "{} is too narrow for species `{}` (diameter up to {widest}); widen container.diameter or shrink the species",
                    scene.container.diameter, s.name
                ),
            ));
        }
    }
    non_negative("packing.overlap_tolerance", scene.packing.overlap_tolerance)?;
    Ok(())
}

/// Checks particles against the scene with its boundaries where they are at time `t` (0 for
/// a packing; a script's state later): known species, unique ids, positive radii within the
/// species' size range, inside the container, not in the sink, no overlap above the
/// tolerance. Returns how many particles each species has; `row` names particle k in the
/// messages (a packing's line).
pub(super) fn validate_particles_at<'a>(
    scene: &'a Scene,
    particles: &[PackedParticle],
    t: f64,
    (path, row): (&Path, &dyn Fn(usize) -> String),
) -> Result<HashMap<&'a str, usize>, SceneError> {
    let err = |message: String| SceneError::Packing {
        path: path.to_owned(),
        message,
    };
    let wall_radius = scene.container.diameter / 2.0;
    let boundaries = crate::boundary::BoundarySet::new(scene.boundaries()?).at(t);
    let base_z = scene.drive().z(t);
    let outflow = scene.outflow();
    let mut counts: HashMap<&str, usize> = HashMap::new();
    let mut ids = HashMap::new();
    // Row k of the particle list is line k + 2 of the file (after the header).
    for (k, p) in particles.iter().enumerate() {
        let line = row(k);
        let species = scene
            .species
            .iter()
            .find(|s| *s.name == *p.species)
            .ok_or_else(|| {
                let known: Vec<&str> = scene.species.iter().map(|s| s.name.as_str()).collect();
                err(format!(
                    "{line}: species `{}` is not in the scene; known species: {}",
                    p.species,
                    known.join(", ")
                ))
            })?;
        *counts.entry(species.name.as_str()).or_default() += 1;
        if ids.insert(p.id, k).is_some() {
            return Err(err(format!(
                "{line}: id {} appears twice; ids must be unique",
                p.id
            )));
        }
        if p.radius <= 0.0 {
            return Err(err(format!(
                "{line}, column `radius`: must be positive, got {}",
                p.radius
            )));
        }
        let (lo, hi) = (
            species.diameter * (1.0 - species.polydispersity),
            species.diameter * (1.0 + species.polydispersity),
        );
        let d = 2.0 * p.radius;
        if d < lo * (1.0 - 1e-9) || d > hi * (1.0 + 1e-9) {
            return Err(err(format!(
                "{line}, column `radius`: diameter {d} is outside species `{}`'s range [{lo}, {hi}]; fix the radius or species.polydispersity",
                species.name
            )));
        }
        let tolerance = scene.packing.overlap_tolerance * d;
        if boundaries.is_empty() {
            let r_xy = p.position.x.hypot(p.position.y);
            if r_xy + p.radius > wall_radius + tolerance {
                return Err(err(format!(
                    "{line}: particle {} at r = {r_xy:.4} reaches r = {:.4}, outside the wall at r = {wall_radius} (container.diameter = {})",
                    p.id,
                    r_xy + p.radius,
                    scene.container.diameter
                )));
            }
            if p.position.z - p.radius < base_z - tolerance
                || p.position.z > base_z + scene.container.height
            {
                return Err(err(format!(
                    "{line}: particle {} at z = {} is outside the container (base at z = {base_z}, top at container.height = {} above it)",
                    p.id, p.position.z, scene.container.height
                )));
            }
        } else {
            check_in_boundaries(&boundaries, scene, p, tolerance)
                .map_err(|m| err(format!("{line}: {m}")))?;
        }
        if outflow.is_some_and(|o| o.takes(p.position)) {
            return Err(err(format!(
                "{line}: particle {} at {:.4?} starts in the sink, where it would leave at once; move it, or move [sink] (sink.z, sink.min, sink.max)",
                p.id,
                p.position.to_array()
            )));
        }
    }
    check_overlaps(scene, particles, (path, row))?;
    Ok(counts)
}

impl Scene {
    /// Checks a state a script sets at time `t` as a packing is checked, with the boundaries
    /// where they are at `t` (the messages name each particle's index).
    pub fn check_state(&self, particles: &[PackedParticle], t: f64) -> Result<(), SceneError> {
        let index = |k: usize| format!("particle index {k}");
        validate_particles_at(self, particles, t, (Path::new(""), &index))
            .map(|_| ())
            .map_err(|e| match e {
                SceneError::Packing { message, .. } => SceneError::State { message },
                other => other,
            })
    }
}

/// Checks the particles against the scene: known species, positive radii within the
/// species' size range, inside the container, no overlap above the tolerance, and the
/// species' counts and tracked ids.
pub(super) fn validate_packing(loaded: &LoadedScene, path: &Path) -> Result<(), SceneError> {
    let scene = &loaded.scene;
    let line = |k: usize| format!("line {}", k + 2);
    let counts = validate_particles_at(scene, &loaded.particles, 0.0, (path, &line))?;
    let ids: std::collections::HashSet<i64> = loaded.particles.iter().map(|p| p.id).collect();
    for id in &scene.run.track {
        if !ids.contains(id) {
            return Err(invalid(
                "run.track",
                format!(
                    "particle id {id} is not in the packing {}; track ids from its `id` column",
                    path.display()
                ),
            ));
        }
    }
    for s in &scene.species {
        let found = counts.get(s.name.as_str()).copied().unwrap_or(0);
        if found != s.count {
            return Err(invalid(
                format!("species.{}.count", s.name),
                format!(
                    "is {} but the packing {} holds {found} particles of that species",
                    s.count,
                    path.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Cell-list overlap check, O(N).
fn check_overlaps(
    scene: &Scene,
    particles: &[PackedParticle],
    (path, row): (&Path, &dyn Fn(usize) -> String),
) -> Result<(), SceneError> {
    let centres: Vec<[f64; 3]> = particles
        .iter()
        .map(|p| [p.position.x, p.position.y, p.position.z])
        .collect();
    let max_radius = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    let cells = bnp_analysis::cells::CellList::new(&centres, 2.0 * max_radius);
    let tolerance = scene.packing.overlap_tolerance;
    // The overlapping pair that comes first in the file.
    let mut first_overlap: Option<(usize, usize, f64)> = None;
    let members = cells.members();
    cells.for_each_pair(2.0 * max_radius, |a, b, r2| {
        let (a, b) = (members[a].min(members[b]), members[a].max(members[b]));
        let (p, q) = (&particles[a], &particles[b]);
        let overlap = p.radius + q.radius - r2.sqrt();
        if overlap > tolerance * 2.0 * p.radius.min(q.radius)
            && first_overlap.is_none_or(|(c, d, _)| (a, b) < (c, d))
        {
            first_overlap = Some((a, b, overlap));
        }
    });
    if let Some((a, b, overlap)) = first_overlap {
        let (p, q) = (&particles[a], &particles[b]);
        let allowed = tolerance * 2.0 * p.radius.min(q.radius);
        return Err(SceneError::Packing {
            path: path.to_owned(),
            message: format!(
                "particles {} ({}) and {} ({}) overlap by {overlap:.4} d0, more than packing.overlap_tolerance allows ({allowed:.4}); move them apart or raise the tolerance",
                p.id, row(a), q.id, row(b)
            ),
        });
    }
    Ok(())
}

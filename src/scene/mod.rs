//! Scenes: the TOML format of docs/scene-format.md with Table I defaults, `--set` overrides,
//! resolution of derived defaults (kt, dt) and validation that names the key path.

mod body_checks;
mod intervals;
mod packing;
mod parts;
mod script;
mod validate;

pub use packing::{read_packing, write_packing, PackedParticle};
pub use validate::TimeStepLimits;

pub use crate::boundary::SinkParams;
use crate::contact::law::LawParams;
pub use intervals::{analysis_plan, Every, Interval};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Everything that can be wrong with a scene or its packing. Each message names the key path
/// or the file and line, and says what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    /// The scene file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("scene file {path}: {message}")]
    /// The file is not valid TOML or not a scene.
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, with its line.
        message: String,
    },
    #[error("--set {assignment}: {message}")]
    /// A `--set` could not be applied.
    Override {
        /// The `key.path=value` given.
        assignment: String,
        /// What is wrong.
        message: String,
    },
    #[error("scene key `{key}`: {message}")]
    /// A value is out of range or inconsistent.
    Invalid {
        /// Its key path.
        key: String,
        /// What is allowed, and the fix.
        message: String,
    },
    #[error("the state set: {message}")]
    /// A state a script sets is wrong (the particle's index, what is wrong).
    State {
        /// What is wrong, naming the particle.
        message: String,
    },
    #[error("packing file {path}: {message}")]
    /// The packing file is wrong.
    Packing {
        /// The file.
        path: PathBuf,
        /// What is wrong, with its line and column.
        message: String,
    },
}

impl From<crate::boundary::ParamError> for SceneError {
    fn from(e: crate::boundary::ParamError) -> SceneError {
        SceneError::Invalid {
            key: e.key,
            message: e.message,
        }
    }
}

/// Default largest overlap allowed (`run.max_overlap`), as a fraction of the smaller radius of
/// the pair. A healthy Table I bed peaks near 0.2 (0.1 d0 on a small sphere); beyond one half
/// the contact law is outside the small-overlap regime it models and the particle is about to
/// pass through (the engines' guard stops the run there).
pub const OVERLAP_LIMIT: f64 = 0.5;

/// How contacts are resolved (docs/modes.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Accurate: the spring-dashpot law of `contact::law` integrated by velocity Verlet.
    Dem,
    /// Fast: rapier's own soft-constraint impulse solver, with the law's friction,
    /// restitution and stiffness mapped onto it per pair.
    Impulse,
}

/// Normal-force law, Eq. 5: f = 1 (linear) or f = sqrt(delta/d) (Hertzian).
/// What a runtime guard does when it fires (`run.on_guard`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GuardAction {
    /// Stop the run with the cause (the default).
    Stop,
    /// Record the event in `events.csv`, count it, and go on.
    Warn,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
/// Normal-force law, Eq. 5: f = 1 (linear) or f = sqrt(delta/d) (Hertzian).
pub enum ForceModel {
    /// f = 1: F_n = kn delta.
    Linear,
    /// f = sqrt(delta / d): the Hertzian law.
    Hertz,
}

/// A complete scene. Every field has the Table I default, so a file states only what differs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Outputs go to `runs/<name>/` unless `--out` is given.
    pub name: String,
    /// `[run]`: mode, time step, length, outputs.
    pub run: RunParams,
    /// `[gravity]`.
    pub gravity: GravityParams,
    /// `[container]`: the paper's cylinder.
    pub container: ContainerParams,
    /// Absent for a still container.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vibration: Option<VibrationParams>,
    /// `[contact]`: the particle-particle law.
    pub contact: ContactParams,
    /// `[wall]`: the particle-wall and particle-base law.
    pub wall: WallParams,
    /// `[damping]`: background and air damping.
    pub damping: DampingParams,
    /// `[[species]]`: the particle kinds.
    pub species: Vec<SpeciesParams>,
    /// `[packing]`: the initial bed.
    pub packing: PackingParams,
    /// `[[boundary]]` (design §10): the scene's walls. Absent: the paper's container
    /// (`[container]`, moving with `[vibration]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<crate::boundary::BoundaryParams>,
    /// `[[place]]`: single bodies `bnp prepare` puts where the scene says (an intruder at a
    /// depth, an impactor above the bed), held there while the bed settles.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub place: Vec<PlaceParams>,
    /// `[[body]]` (design §15): rigid bodies of any shape among the spheres.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub body: Vec<crate::body::BodyParams>,
    /// `[sink]` (design §10, outflow): where particles leave the scene (a silo's discharge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sink: Option<SinkParams>,
    /// The directory relative paths of the scene (its packing) are read from: the scene
    /// file's, or the working directory for a scene built in code.
    #[serde(skip)]
    pub dir: PathBuf,
}

/// One `[[place]]`: a body of a species at a position, with a velocity (d0, d0/t0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceParams {
    /// Its species (its diameter and density).
    pub species: String,
    /// Centre, d0.
    pub position: [f64; 3],
    /// Velocity in the packing, d0/t0 (at rest while the bed settles).
    #[serde(default)]
    pub velocity: [f64; 3],
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Run control. Times are in vibration cycles when the container vibrates, in t0 otherwise.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunParams {
    /// How contacts are resolved.
    pub mode: Mode,
    /// Time step in t0; omitted means t_c,min / 25 (`dem`) or 5e-3 (`impulse`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Run length in cycles (vibrating container).
    pub cycles: f64,
    /// Run length in t0 (still container).
    pub duration: f64,
    /// Interval between rows of series.csv (cycles, or t0 without vibration).
    pub series_every: f64,
    /// Write `checkpoint.bin` this often (cycles, or t0 without vibration), and at the end;
    /// kept in the run's `scene.toml`, so a resumed run goes on checkpointing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
    /// Snapshot times (cycles, or t0 without vibration).
    pub snapshots: Vec<f64>,
    /// Seed of bed preparation (lattice jitter, polydisperse sizes).
    pub seed: u64,
    /// Neighbour skin in d0 (rapier's prediction distance). The pair list is rebuilt when a
    /// particle has moved more than half of it; 0 rebuilds every step. In `impulse` mode it
    /// caps rapier's speculative-contact distance.
    pub skin: f64,
    /// Threads of `dem` mode's force and integration passes, or of rapier's parallel solver
    /// in `impulse` mode (0: one per core). The result is bitwise the same for any count.
    pub threads: usize,
    /// `impulse` mode: rapier's solver substeps per step (`num_solver_iterations`). One is
    /// cheaper and closer to `dem` than rapier's default 4 at 5e-3 and below (docs/tradeoff.md).
    pub substeps: usize,
    /// Largest overlap the guard allows, as a fraction of the smaller radius of the pair.
    pub max_overlap: f64,
    /// What a runtime guard does: stop the run (default), or record the event in `events.csv`
    /// and go on (a non-finite state always stops).
    pub on_guard: GuardAction,
    /// In-run analysis: how often (cycles, t0 without vibration, or "N steps") the parts in
    /// `analyses` are computed from the engine's contacts into `analysis.csv`; none when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub analyze_every: Option<Interval>,
    /// Parts of the in-run analysis: `networks`, `strong`, `pdf`, `mst`, `correlation`,
    /// `length` (docs/analysis.md).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub analyses: Vec<String>,
    /// Own interval of the PDF fit (default `analyze_every`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pdf_every: Option<Interval>,
    /// Own interval of the multipass MST (default `analyze_every`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mst_every: Option<Interval>,
    /// Own interval of the force correlation (default `analyze_every`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correlation_every: Option<Interval>,
    /// Own interval of the length scale (default `analyze_every`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length_every: Option<Interval>,
    /// Write every contact and particle to the contact stream `contacts.bin` every this many
    /// steps (0: never).
    #[serde(skip_serializing_if = "is_zero")]
    pub contacts_every: u64,
    /// Write a view frame (f32 positions, speeds, strong force chains) to `frames.bin` this
    /// often (cycles, t0 without vibration, or "N steps"), for `bnp view` and `bnp render`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames_every: Option<Interval>,
    /// Particle ids whose height `series.csv` gets as `z_<id>` columns (d0).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub track: Vec<i64>,
    /// Run even when dt is above the mode's limit (a warning instead of a refusal); the
    /// resolved scene records it, so a run with a badly resolved contact says so.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub unsafe_dt: bool,
    /// Which forces the contact records hold (snapshots, the contact stream, the analysis).
    pub contact_forces: ContactForces,
}

/// Which forces a contact record holds: velocity Verlet applies a contact's force with the
/// half-step velocity, while LAMMPS' `compute pair/local` (and a code that reports the state at
/// the end of a step) evaluates it afresh with the end-of-step one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactForces {
    /// The forces the step applied (the default).
    #[default]
    Applied,
    /// The forces at the end-of-step positions and velocities, histories not advanced: one
    /// more force pass on each step that records (dem mode).
    EndOfStep,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// `[gravity]`.
pub struct GravityParams {
    /// Acceleration along -z in g (1 in reduced units).
    pub g: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// `[container]`: the paper's cylinder on its base.
pub struct ContainerParams {
    /// Inner diameter of the cylinder, d0.
    pub diameter: f64,
    /// Height of the (open-topped) cylinder, d0; particles above it leave the wall's reach.
    pub height: f64,
    /// Whether the cylinder wall moves with the base (one rigid container).
    pub wall_moves: bool,
}

/// Base motion z(t) = A sin(2 pi f t), given by its amplitude or by Gamma = A (2 pi f)^2 / g.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "VibrationInput", into = "VibrationInput")]
pub struct VibrationParams {
    /// A, d0 (from `gamma` once the scene's defaults are resolved, when that is given).
    pub amplitude: f64,
    /// f, cycles per t0.
    pub frequency: f64,
    /// Gamma, the peak base acceleration over g, when the scene gives it instead of A; the
    /// resolved scene states A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Later drives, in order: each takes over at a cycle start of the one before (a live
    /// view's controls append here, so the run's `scene.toml` replays them).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<DriveChange>,
}

/// `vibration.changes[k]`: from `at_cycle` on, the base moves with this amplitude (or Gamma)
/// and frequency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DriveChangeInput", into = "DriveChangeInput")]
pub struct DriveChange {
    /// When it takes effect, in cycles of `vibration.frequency` (the scene's time unit); a
    /// cycle start of the drive before it.
    pub at_cycle: f64,
    /// A, d0.
    pub amplitude: f64,
    /// f, cycles per t0 (the drive before's when not given).
    pub frequency: f64,
    /// Gamma instead of A, until the scene's defaults are resolved.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
}

/// `[vibration]` as written: the amplitude or Gamma, not both (so a scene written out reads
/// back as the same scene).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct VibrationInput {
    #[serde(skip_serializing_if = "Option::is_none")]
    amplitude: Option<f64>,
    frequency: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    changes: Vec<DriveChangeInput>,
}

impl From<VibrationParams> for VibrationInput {
    fn from(v: VibrationParams) -> VibrationInput {
        VibrationInput {
            amplitude: v.gamma.is_none().then_some(v.amplitude),
            frequency: Some(v.frequency),
            gamma: v.gamma,
            changes: v.changes.into_iter().map(DriveChangeInput::from).collect(),
        }
    }
}

/// A drive change as written: the amplitude or Gamma (one of them), the frequency if it
/// changes.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveChangeInput {
    at_cycle: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    amplitude: Option<f64>,
    frequency: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
}

impl From<DriveChange> for DriveChangeInput {
    fn from(c: DriveChange) -> DriveChangeInput {
        DriveChangeInput {
            at_cycle: c.at_cycle,
            amplitude: c.gamma.is_none().then_some(c.amplitude),
            frequency: Some(c.frequency),
            gamma: c.gamma,
        }
    }
}

impl TryFrom<DriveChangeInput> for DriveChange {
    type Error = String;

    fn try_from(input: DriveChangeInput) -> Result<Self, String> {
        let at = input.at_cycle;
        match (input.amplitude, input.gamma) {
            (Some(_), Some(_)) => Err(format!(
                "vibration.changes (at_cycle = {at}): amplitude and gamma are both given; give one"
            )),
            (None, None) => Err(format!(
                "vibration.changes (at_cycle = {at}): give the new amplitude or gamma"
            )),
            (amplitude, gamma) => Ok(DriveChange {
                at_cycle: at,
                amplitude: amplitude.unwrap_or(0.0),
                // NaN until the change before it is known; `VibrationParams` fills it.
                frequency: input.frequency.unwrap_or(f64::NAN),
                gamma,
            }),
        }
    }
}

impl TryFrom<VibrationInput> for VibrationParams {
    type Error = String;

    fn try_from(input: VibrationInput) -> Result<Self, String> {
        let default = VibrationParams::default();
        if input.amplitude.is_some() && input.gamma.is_some() {
            return Err("vibration.amplitude and vibration.gamma are both given; give one (Gamma = A (2 pi f)^2 / g)".into());
        }
        let frequency = input.frequency.unwrap_or(default.frequency);
        let mut changes = Vec::with_capacity(input.changes.len());
        let mut previous = frequency;
        for change in input.changes {
            let mut change = DriveChange::try_from(change)?;
            if change.frequency.is_nan() {
                change.frequency = previous;
            }
            previous = change.frequency;
            changes.push(change);
        }
        Ok(VibrationParams {
            amplitude: input.amplitude.unwrap_or(default.amplitude),
            frequency,
            gamma: input.gamma,
            changes,
        })
    }
}

impl VibrationParams {
    /// (2 pi f)^2: the base's peak acceleration per unit amplitude, 1/t0^2.
    fn peak_acceleration_per_amplitude(&self) -> f64 {
        (2.0 * std::f64::consts::PI * self.frequency).powi(2)
    }

    /// Gamma = A (2 pi f)^2 / g: the base's peak acceleration in units of `g`.
    pub fn gamma_of(&self, g: f64) -> f64 {
        self.amplitude * self.peak_acceleration_per_amplitude() / g
    }

    /// The drive in force from each change on, as (amplitude, frequency) after the first.
    fn drives(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        std::iter::once((self.amplitude, self.frequency))
            .chain(self.changes.iter().map(|c| (c.amplitude, c.frequency)))
    }

    /// The largest peak base speed A 2 pi f of the scene's drives, d0/t0.
    pub fn peak_speed(&self) -> f64 {
        self.drives()
            .map(|(a, f)| a * 2.0 * std::f64::consts::PI * f)
            .fold(0.0, f64::max)
    }

    /// The shortest period 1/f of the scene's drives, t0.
    pub fn shortest_period(&self) -> f64 {
        self.drives()
            .map(|(_, f)| 1.0 / f)
            .fold(f64::INFINITY, f64::min)
    }
}

impl DriveChange {
    /// The change to amplitude `amplitude` (d0) and frequency `frequency` (1/t0) at the scene's
    /// time `at_cycle`.
    pub fn new(at_cycle: f64, amplitude: f64, frequency: f64) -> DriveChange {
        DriveChange {
            at_cycle,
            amplitude,
            frequency,
            gamma: None,
        }
    }

    /// Gamma = A (2 pi f)^2 / g of this drive.
    pub fn gamma_of(&self, g: f64) -> f64 {
        self.amplitude * (2.0 * std::f64::consts::PI * self.frequency).powi(2) / g
    }
}

/// Particle-particle contact parameters (Table I).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// Linear or Hertzian normal force.
    pub model: ForceModel,
    /// Normal stiffness, m0 g / d0.
    pub kn: f64,
    /// Tangential stiffness, m0 g / d0; default (2/7) kn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kt: Option<f64>,
    /// Normal damping, 1/t0 (multiplied by m_eff).
    pub gamma_n: f64,
    /// Tangential damping, 1/t0 (multiplied by m_eff).
    pub gamma_t: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Clip the normal force at zero (no attraction at the end of a contact). Off by default so
    /// that Eq. 9 holds exactly.
    pub clip_attractive: bool,
    /// LAMMPS' rule for a contact that slides with no tangential history (no tangential force
    /// rather than mu |F_n|), for comparisons with LAMMPS: it changes the t = 0 evaluation only
    /// (docs/comparing.md). Walls follow it too.
    pub lammps_zero_history: bool,
}

/// Particle-wall and particle-base parameters: the same law, its own values.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallParams {
    /// Normal stiffness, m0 g / d0.
    pub kn: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// Tangential stiffness, m0 g / d0; default (2/7) kn.
    pub kt: Option<f64>,
    /// Normal damping, 1/t0 (multiplied by m_i).
    pub gamma_n: f64,
    /// Tangential damping, 1/t0 (multiplied by m_i).
    pub gamma_t: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// `[damping]`: forces against the motion besides the contacts.
pub struct DampingParams {
    /// b of Eq. 7, m0 sqrt(g/d0): force -b v.
    pub background: f64,
    /// Air (slip-velocity) damping, m0 sqrt(g/d0): force -b_air (v - v_base).
    pub air: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// One kind of particle (`[[species]]`).
pub struct SpeciesParams {
    /// Its name in packings, key paths and outputs.
    pub name: String,
    /// Mean diameter, d0.
    pub diameter: f64,
    /// Density, m0 / d0^3 (mass = density * pi d^3 / 6).
    pub density: f64,
    /// Number of particles of this kind.
    pub count: usize,
    /// Half-width p: diameters uniform in [d(1-p), d(1+p)].
    #[serde(default)]
    pub polydispersity: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// `[packing]`: where the initial bed comes from.
pub struct PackingParams {
    /// CSV file, relative to the scene file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// Largest allowed initial overlap, as a fraction of the smaller diameter of the pair.
    pub overlap_tolerance: f64,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            name: "bnp".into(),
            run: RunParams::default(),
            gravity: GravityParams { g: 1.0 },
            container: ContainerParams::default(),
            vibration: None,
            contact: ContactParams::default(),
            wall: WallParams::default(),
            damping: DampingParams {
                background: 0.0,
                air: 0.0,
            },
            species: vec![
                SpeciesParams {
                    name: "small".into(),
                    diameter: 1.0,
                    density: 1.91,
                    count: 7600,
                    polydispersity: 0.0,
                },
                SpeciesParams {
                    name: "large".into(),
                    diameter: 3.16,
                    density: 13.54,
                    count: 1,
                    polydispersity: 0.0,
                },
            ],
            packing: PackingParams::default(),
            boundary: Vec::new(),
            place: Vec::new(),
            body: Vec::new(),
            sink: None,
            dir: PathBuf::new(),
        }
    }
}

impl Default for RunParams {
    fn default() -> Self {
        RunParams {
            mode: Mode::Dem,
            dt: None,
            cycles: 40.0,
            duration: 10.0,
            series_every: 0.02,
            checkpoint_every: None,
            snapshots: vec![10.0],
            seed: 1,
            skin: 0.3,
            threads: 0,
            substeps: 1,
            unsafe_dt: false,
            contact_forces: ContactForces::Applied,
            max_overlap: OVERLAP_LIMIT,
            on_guard: GuardAction::Stop,
            analyze_every: None,
            analyses: Vec::new(),
            pdf_every: None,
            mst_every: None,
            correlation_every: None,
            length_every: None,
            contacts_every: 0,
            frames_every: None,
            track: Vec::new(),
        }
    }
}

impl Default for GravityParams {
    fn default() -> Self {
        GravityParams { g: 1.0 }
    }
}

impl Default for ContainerParams {
    fn default() -> Self {
        ContainerParams {
            diameter: 12.25,
            height: 300.0,
            wall_moves: true,
        }
    }
}

impl Default for VibrationParams {
    fn default() -> Self {
        VibrationParams {
            amplitude: 7.5,
            frequency: 0.107,
            gamma: None,
            changes: Vec::new(),
        }
    }
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            model: ForceModel::Linear,
            kn: 2e5,
            kt: None,
            gamma_n: 40.0,
            gamma_t: 0.0,
            mu: 0.5,
            clip_attractive: false,
            lammps_zero_history: false,
        }
    }
}

impl Default for WallParams {
    fn default() -> Self {
        WallParams {
            kn: 2e5,
            kt: None,
            gamma_n: 40.0,
            gamma_t: 20.0,
            mu: 0.5,
        }
    }
}

impl Default for PackingParams {
    fn default() -> Self {
        PackingParams {
            file: None,
            overlap_tolerance: 0.02,
        }
    }
}

impl Default for DampingParams {
    fn default() -> Self {
        DampingParams {
            background: 0.0,
            air: 0.0,
        }
    }
}

impl Default for SpeciesParams {
    fn default() -> Self {
        SpeciesParams {
            name: "small".into(),
            diameter: 1.0,
            density: 1.91,
            count: 1,
            polydispersity: 0.0,
        }
    }
}

impl SpeciesParams {
    /// Mass of a sphere of this species with diameter `d`.
    pub fn mass_of(&self, d: f64) -> f64 {
        self.density * std::f64::consts::PI * d.powi(3) / 6.0
    }
}

/// A scene ready to run: validated, defaults resolved, packing loaded.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    /// The scene, defaults resolved.
    pub scene: Scene,
    /// Directory the scene file lives in (packing paths are relative to it).
    pub base_dir: PathBuf,
    /// The packing's particles.
    pub particles: Vec<PackedParticle>,
}

impl Scene {
    /// Parses TOML text; unknown keys and wrong types are errors with the line.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_owned(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Ok(scene.with_files_from(path))
    }

    /// The scene with its directory and mesh files named from the directory of the scene file at `path`
    /// (they are relative to it), so the run's recorded scene finds them from anywhere.
    fn with_files_from(mut self, path: &Path) -> Scene {
        let dir = path.parent().unwrap_or(Path::new(""));
        self.dir = dir.to_path_buf();
        let files = (self.boundary.iter_mut().map(|b| &mut b.file))
            .chain(self.body.iter_mut().map(|b| &mut b.file));
        for file in files {
            if let Some(file) = file.as_mut() {
                let resolved = dir.join(&*file);
                *file = std::path::absolute(&resolved)
                    .unwrap_or(resolved)
                    .display()
                    .to_string();
            }
        }
        self
    }

    /// The name of [`Scene::time_unit`] in messages: "cycles", or "t0" without vibration.
    pub fn time_unit_name(&self) -> &'static str {
        if self.counts_cycles() {
            "cycles"
        } else {
            "t0"
        }
    }

    /// Time unit of run lengths, series and snapshots: one cycle (1/f) when vibrating, else t0.
    pub fn time_unit(&self) -> f64 {
        self.cycle_frequency().map_or(1.0, |f| 1.0 / f)
    }

    /// The frequency the scene's cycles count, 1/t0: `[vibration]`'s, or in a `[[boundary]]`
    /// scene the first sine's (or taps') among its boundaries' motions; None otherwise (a
    /// still or only rotating scene counts t0).
    pub fn cycle_frequency(&self) -> Option<f64> {
        use crate::boundary::params::MotionKind;
        if let Some(v) = &self.vibration {
            return Some(v.frequency);
        }
        self.boundary.iter().find_map(|b| match b.motion.kind {
            MotionKind::Sine => b.motion.frequency,
            MotionKind::Taps => b.motion.period.map(|p| 1.0 / p),
            _ => None,
        })
    }

    /// Whether run lengths, series and snapshots count cycles (`run.cycles`), not t0
    /// (`run.duration`).
    pub fn counts_cycles(&self) -> bool {
        self.cycle_frequency().is_some()
    }

    /// The species the series and comparisons call "large": the one with the largest
    /// diameter, when there is more than one species.
    pub fn large_species(&self) -> Option<usize> {
        if self.species.len() < 2 {
            return None;
        }
        (0..self.species.len()).max_by(|&a, &b| {
            self.species[a]
                .diameter
                .total_cmp(&self.species[b].diameter)
        })
    }

    /// Simulated length of the run in t0.
    pub fn duration_t0(&self) -> f64 {
        if self.counts_cycles() {
            self.run.cycles * self.time_unit()
        } else {
            self.run.duration
        }
    }

    /// Resolved tangential stiffness of particle contacts: (2/7) kn unless given.
    pub fn contact_kt(&self) -> f64 {
        self.contact.kt.unwrap_or(2.0 / 7.0 * self.contact.kn)
    }

    /// Resolved tangential stiffness of wall contacts: (2/7) kn unless given.
    pub fn wall_kt(&self) -> f64 {
        self.wall.kt.unwrap_or(2.0 / 7.0 * self.wall.kn)
    }

    /// The law of particle-particle contacts (`[contact]`).
    pub fn particle_law(&self) -> LawParams {
        LawParams {
            kn: self.contact.kn,
            kt: self.contact_kt(),
            gamma_n: self.contact.gamma_n,
            gamma_t: self.contact.gamma_t,
            mu: self.contact.mu,
            hertz: self.contact.model == ForceModel::Hertz,
            clip_attractive: self.contact.clip_attractive,
            lammps_zero_history: self.contact.lammps_zero_history,
        }
    }

    /// The law of particle-wall and particle-base contacts (`[wall]`; the force model and the
    /// clipping are the particles').
    pub fn wall_law(&self) -> LawParams {
        LawParams {
            kn: self.wall.kn,
            kt: self.wall_kt(),
            gamma_n: self.wall.gamma_n,
            gamma_t: self.wall.gamma_t,
            mu: self.wall.mu,
            ..self.particle_law()
        }
    }

    /// The law of contacts with boundary `b`: `[wall]` with the boundary's own overrides.
    pub fn boundary_law(&self, b: &crate::boundary::BoundaryParams) -> LawParams {
        let overrides = crate::body::LawOverrides {
            kn: b.kn,
            kt: b.kt,
            gamma_n: b.gamma_n,
            gamma_t: b.gamma_t,
            mu: b.mu,
        };
        overrides.applied_to(&self.wall_law())
    }

    /// Where the paper's vibrating container is at time `t` (t0), d0, how fast it moves, d0/t0,
    /// and its acceleration, d0/t0^2; zeros in a `[[boundary]]` scene. An exported LAMMPS deck
    /// runs in this frame, so its dumps' z and vz are the first two short of the lab's, and
    /// its forces hold the fictitious -m a.
    pub fn container_frame(&self, t: f64) -> [f64; 3] {
        match &self.vibration {
            Some(v) if self.boundary.is_empty() => {
                let omega = 2.0 * std::f64::consts::PI * v.frequency;
                let (a, phase) = (v.amplitude, omega * t);
                [
                    a * phase.sin(),
                    a * omega * phase.cos(),
                    -a * omega * omega * phase.sin(),
                ]
            }
            _ => [0.0; 3],
        }
    }

    /// The names of the scene's `[[boundary]]` list, in order (contact records name them).
    pub fn boundary_names(&self) -> Vec<String> {
        self.boundary.iter().map(|b| b.name.clone()).collect()
    }

    /// The radii a mesh's candidate grids are built for, d0: each species' largest (a grid
    /// fine enough for the small spheres would make a large one look in hundreds of cells).
    pub fn mesh_grid_radii(&self) -> Vec<f64> {
        (self.species.iter())
            .map(|s| 0.5 * s.diameter * (1.0 + s.polydispersity))
            .collect()
    }

    /// The scene's `[[boundary]]` list, checked (errors name `boundary.<name>.<key>`).
    pub fn boundaries(&self) -> Result<Vec<crate::boundary::Boundary>, SceneError> {
        self.boundary
            .iter()
            .map(|b| Ok(b.checked(self.gravity.g, &self.mesh_grid_radii())?))
            .collect()
    }

    /// The scene's `[[body]]` list, checked (errors name `body.<name>.<key>`), with the
    /// warnings of orientations normalised.
    pub fn bodies(&self) -> Result<(Vec<crate::body::Body>, Vec<String>), SceneError> {
        let mut bodies = Vec::with_capacity(self.body.len());
        let mut warnings = Vec::new();
        for b in &self.body {
            let (body, warning) = b.checked(&self.dir, self.gravity.g)?;
            bodies.push(body);
            warnings.extend(warning);
        }
        Ok((bodies, warnings))
    }

    /// Fills every derived default (kt, dt) so the written scene is the one that ran.
    pub fn resolve_defaults(&mut self) {
        let g = self.gravity.g;
        if let Some(v) = self.vibration.as_mut() {
            if let Some(gamma) = v.gamma.take() {
                v.amplitude = gamma * g / v.peak_acceleration_per_amplitude();
            }
            for c in &mut v.changes {
                if let Some(gamma) = c.gamma.take() {
                    c.amplitude = gamma * g / (2.0 * std::f64::consts::PI * c.frequency).powi(2);
                }
            }
        }
        self.contact.kt = Some(self.contact_kt());
        self.wall.kt = Some(self.wall_kt());
        if self.run.dt.is_none() {
            self.run.dt = Some(self.time_step_limits().default_dt);
        }
    }

    /// The resolved scene as TOML, headed by the bnp version.
    pub fn to_resolved_toml(&self) -> String {
        let body = toml::to_string(self).expect("a Scene always serialises");
        format!(
            "# resolved scene written by bnp {}\n{}",
            env!("CARGO_PKG_VERSION"),
            body
        )
    }
}

/// Applies `key.path=value` overrides to parsed TOML. The value is read as TOML (number,
/// boolean, array, quoted string); a bare word is taken as a string.
pub fn apply_overrides(table: &mut toml::Table, assignments: &[String]) -> Result<(), SceneError> {
    for assignment in assignments {
        let (path, raw) = assignment
            .split_once('=')
            .ok_or_else(|| SceneError::Override {
                assignment: assignment.clone(),
                message: "expected key.path=value, e.g. --set contact.mu=0.1".into(),
            })?;
        let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            Ok(mut t) => t.remove("v").expect("key v was just parsed"),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        set_key_path(table, path.trim(), value).map_err(|message| SceneError::Override {
            assignment: assignment.clone(),
            message,
        })?;
    }
    Ok(())
}

/// Sets the key at `path` (keys joined by dots) of `table` to `value`. In a list of named
/// tables (`[[species]]`) the next key is a name and picks that table:
/// `species.large.diameter`. Tables on the way are created (the scene's own check then refuses
/// an unknown key, naming it).
///
/// ```
/// let mut table: toml::Table = toml::from_str(
///     "[[species]]\nname = \"small\"\ncount = 10\n[[species]]\nname = \"large\"\ncount = 1",
/// )
/// .unwrap();
/// bnp::scene::set_key_path(&mut table, "species.large.diameter", 4.0.into()).unwrap();
/// bnp::scene::set_key_path(&mut table, "contact.mu", 0.2.into()).unwrap();
/// assert_eq!(table["species"][1]["diameter"].as_float(), Some(4.0));
/// assert_eq!(table["contact"]["mu"].as_float(), Some(0.2));
/// let err = bnp::scene::set_key_path(&mut table, "species.huge.count", 3.into()).unwrap_err();
/// assert!(err.contains("no entry named `huge`") && err.contains("small, large"));
/// ```
pub fn set_key_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let keys: Vec<&str> = path.split('.').collect();
    let mut current = table;
    let mut k = 0;
    while k + 1 < keys.len() {
        let key = keys[k];
        let walked = keys[..=k].join(".");
        current = match current
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
        {
            toml::Value::Table(t) => t,
            toml::Value::Array(items) if k + 2 < keys.len() => {
                k += 1;
                named_table(items, &walked, keys[k], path)?
            }
            toml::Value::Array(_) => {
                return Err(format!(
                    "`{walked}` is a list of named entries: give a name and a key, e.g. `{walked}.<name>.<key>`"
                ))
            }
            _ => return Err(format!("`{walked}` is not a table, so `{path}` cannot be set")),
        };
        k += 1;
    }
    current.insert(keys[k].to_string(), value);
    Ok(())
}

/// The table whose `name` is `name` among `items`, the list at key path `list`.
fn named_table<'a>(
    items: &'a mut [toml::Value],
    list: &str,
    name: &str,
    path: &str,
) -> Result<&'a mut toml::Table, String> {
    let name_of = |t: &toml::Value| {
        t.get("name")
            .and_then(toml::Value::as_str)
            .map(String::from)
    };
    let names: Vec<String> = items.iter().filter_map(name_of).collect();
    items
        .iter_mut()
        .find(|t| name_of(t).as_deref() == Some(name))
        .and_then(toml::Value::as_table_mut)
        .ok_or_else(|| {
            format!(
                "`{list}` has no entry named `{name}`, so `{path}` cannot be set; its names are {}",
                names.join(", ")
            )
        })
}

/// Reads a scene file and applies overrides, without validating it or loading its packing
/// (what `bnp prepare` needs before the packing exists). Errors in the file carry its line.
pub fn read_scene(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_owned(),
        source,
    })?;
    let scene = Scene::from_toml_str(&text, path)?;
    if overrides.is_empty() {
        return Ok(scene);
    }
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| SceneError::Parse {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_string(),
    })?;
    apply_overrides(&mut table, overrides)?;
    let scene: Scene = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| SceneError::Override {
            assignment: overrides.join(" "),
            message: e.to_string().trim_end().to_string(),
        })?;
    Ok(scene.with_files_from(path))
}

/// Reads a scene file, applies overrides, fills defaults, validates, and loads its packing.
pub fn load_scene(path: &Path, overrides: &[String]) -> Result<LoadedScene, SceneError> {
    let scene = read_scene(path, overrides)?;
    let base_dir = scene.dir.clone();
    prepare_scene(scene, base_dir)
}

impl Scene {
    /// The scene with its defaults resolved, once its parameters, time step and in-run
    /// analysis are checked (everything but the packing).
    pub fn checked(mut self) -> Result<Scene, SceneError> {
        validate::validate_parameters(&self)?;
        self.resolve_defaults();
        self.check_time_step()?;
        self.check_drive()?;
        analysis_plan(&self, self.run.dt.expect("defaults are resolved"))?;
        self.frames_every()?;
        Ok(self)
    }

    /// When the view's frame file is written (`run.frames_every`), if at all; defaults must be
    /// resolved.
    pub fn frames_every(&self) -> Result<Option<Every>, SceneError> {
        let unit_name = self.time_unit_name();
        let dt = self.run.dt.expect("defaults are resolved");
        self.run
            .frames_every
            .map(|i| i.resolve("run.frames_every", self.time_unit(), unit_name, dt))
            .transpose()
    }
}

/// Validates a scene built in code and loads its packing from `base_dir`.
pub fn prepare_scene(scene: Scene, base_dir: PathBuf) -> Result<LoadedScene, SceneError> {
    let scene = scene.checked()?;
    // A scene of bodies alone (every species' count 0) needs no packing.
    if scene.packing.file.is_none() && scene.species.iter().all(|s| s.count == 0) {
        return LoadedScene::from_parts(scene, Vec::new());
    }
    let file = scene.packing.file.clone().ok_or_else(|| SceneError::Invalid {
        key: "packing.file".into(),
        message: "no packing given; set it to a CSV of id,species,x,y,z,radius (relative to the scene file)".into(),
    })?;
    let packing_path = base_dir.join(&file);
    let particles = read_packing(&packing_path)?;
    let loaded = LoadedScene {
        scene,
        base_dir,
        particles,
    };
    validate::validate_packing(&loaded, &packing_path)?;
    body_checks::validate_bodies(&loaded)?;
    Ok(loaded)
}

impl LoadedScene {
    /// A scene with its particles given directly (tests, generated beds), validated.
    pub fn from_parts(
        scene: Scene,
        particles: Vec<PackedParticle>,
    ) -> Result<LoadedScene, SceneError> {
        let scene = scene.checked()?;
        let loaded = LoadedScene {
            scene,
            base_dir: PathBuf::new(),
            particles,
        };
        validate::validate_packing(&loaded, Path::new("<in memory>"))?;
        body_checks::validate_bodies(&loaded)?;
        Ok(loaded)
    }

    /// Resolved time step, t0, checked against the mode's limit on load: the one source of
    /// dt for the engines, the run loop and the LAMMPS deck.
    pub fn dt(&self) -> f64 {
        self.scene.run.dt.expect("defaults are resolved on load")
    }

    /// Steps of the whole run (its duration over dt, rounded).
    pub fn total_steps(&self) -> u64 {
        (self.scene.duration_t0() / self.dt()).round() as u64
    }
}

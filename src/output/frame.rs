//! The view's frames: what the page draws of one step, in one compact binary layout for the
//! live stream and the frame file alike (docs/teaching.md), and the run's fixed facts
//! (radii, species, container) that the page needs once.
//!
//! A frame, little-endian: `BNPV` (4 bytes), particle count n u32, chain count m u32, flags
//! u32 (bit 0: paused), step u64, t f64 (t0), scene time f64 (cycles, t0 without vibration),
//! base height f64 (d0), amplitude f32 (d0) and frequency f32 (1/t0) of the drive in force,
//! steps per wall second f32, real-time factor f32 (simulated t0 per wall second; both 0 in
//! the frame file), then n positions (x, y, z f32, d0), n speeds (f32, d0/t0), and m force
//! chains (i u32, j u32, F_n f32 in m0 g, i and j indices into this frame's arrays): the
//! particle pairs pushing with more than the mean F_n of the step; then, when flag bit 1 is
//! set (a `[sink]` took some of the run's particles), n particle indices u32 into the
//! meta's arrays (the run's particles at t = 0), in the frame's order; then, with
//! `[[body]]`s (their count in the flags' upper 16 bits), each body's shape pose: x, y, z (d0)
//! and the unit quaternion w, x, y, z, f32, placing the meta's body mesh. 64 bytes of header,
//! so the arrays start 4-byte aligned.

use crate::engine::Engine;
use crate::engine::ParticleSet;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};

/// First bytes of every frame.
pub const FRAME_MAGIC: [u8; 4] = *b"BNPV";
/// Bytes of a frame's header.
pub const FRAME_HEADER_BYTES: usize = 64;
/// Flag bit: the run was paused when the frame was sent.
pub const FLAG_PAUSED: u32 = 1;
/// Flag bit: the frame holds some of the run's particles, their meta indices at its end.
pub const FLAG_SUBSET: u32 = 2;
/// The flags' bits that hold the bodies' count.
const BODY_COUNT_SHIFT: u32 = 16;

/// What a view needs of a run besides its frames, sent once (the live stream's first message,
/// `frames.json` of the frame file).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ViewMeta {
    /// The scene's name.
    pub scene: String,
    /// Each particle's id (the packing's), at t = 0: the frames' particles are these, or,
    /// once a `[sink]` has taken some, those their indices name.
    #[serde(default)]
    pub ids: Vec<i64>,
    /// Each particle's radius, d0.
    pub radius: Vec<f32>,
    /// Each particle's species, an index into `species_names`.
    pub species: Vec<u16>,
    /// The species' names.
    pub species_names: Vec<String>,
    /// The species index of the large sphere(s) (the rise curve's), if the scene has one.
    pub large_species: Option<u16>,
    /// Cylinder radius, d0.
    pub container_radius: f64,
    /// Cylinder height, d0.
    pub container_height: f64,
    /// The height the views frame, d0: the bed at the start with room to fly (four
    /// amplitudes), within the container.
    pub view_height: f64,
    /// Whether the cylinder moves with the base.
    pub wall_moves: bool,
    /// The scene's time unit in t0 (a cycle, or 1 without vibration).
    pub time_unit: f64,
    /// That unit's name: "cycle" or "t0".
    pub unit_name: String,
    /// The run's end, in the scene's unit.
    pub end: f64,
    /// g, for the page's Gamma = A (2 pi f)^2 / g.
    pub g: f64,
    /// Whether the scene has a `[vibration]` the page's drive controls change (a
    /// `[[boundary]]` scene's sine shows in the clock, but is its boundaries' own).
    pub vibrating: bool,
    /// A `[[boundary]]` scene's boundaries as triangles at t = 0 (empty: the paper's
    /// container, drawn from its radius and height).
    #[serde(default)]
    pub boundaries: Vec<BoundaryMesh>,
    /// The lowest height the views frame, d0 (below the base's lowest point, or the
    /// boundaries' bottom).
    #[serde(default)]
    pub view_bottom: f64,
    /// Each `[[body]]`'s surface in its shape's frame (the frames give its pose).
    #[serde(default)]
    pub bodies: Vec<BoundaryMesh>,
}

/// One boundary's surface for the views.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BoundaryMesh {
    /// Its name.
    pub name: String,
    /// Vertices x, y, z, d0.
    pub positions: Vec<f32>,
    /// Three vertex indices per triangle.
    pub triangles: Vec<u32>,
    /// Whether it moves with the base (`base_z` of the frames); drawn where it starts otherwise.
    pub moves_with_base: bool,
}

/// The boundaries of a `[[boundary]]` scene at t = 0, infinite shapes drawn over the bed.
fn boundary_meshes(scene: &Scene, particles: &ParticleSet) -> Vec<BoundaryMesh> {
    if scene.boundary.is_empty() {
        return Vec::new();
    }
    let set = scene.boundary_set(&scene.container());
    let surfaces = set.surfaces_at(0.0, &set.extents_for(&particles.position));
    surfaces
        .iter()
        .zip(&set.boundaries)
        .map(|(surface, b)| BoundaryMesh {
            name: b.name.clone(),
            positions: surface
                .vertices
                .iter()
                .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
                .collect(),
            triangles: surface.triangles.iter().flatten().copied().collect(),
            moves_with_base: b.motion.is_vertical_sine(),
        })
        .collect()
}

impl ViewMeta {
    /// The view facts of a run of `scene` over `particles`.
    pub fn of_run(scene: &Scene, particles: &ParticleSet) -> ViewMeta {
        let boundaries = boundary_meshes(scene, particles);
        let vertices = || boundaries.iter().flat_map(|b| b.positions.chunks(3));
        let amplitude = scene.container().drive.largest_amplitude();
        let bed_top = (0..particles.len())
            .map(|k| particles.position[k].z + particles.radius[k])
            .fold(0.0, f64::max);
        // The boundaries' reach across and up (their container's when the paper's).
        let (across, top, bottom) = if boundaries.is_empty() {
            let r = scene.container.diameter / 2.0;
            (r, scene.container.height, -(0.1 * r).max(2.0))
        } else {
            vertices().fold(
                (0.0f64, f64::NEG_INFINITY, f64::INFINITY),
                |(a, t, b), v| {
                    let (x, y, z) = (v[0] as f64, v[1] as f64, v[2] as f64);
                    (a.max(x.hypot(y)), t.max(z), b.min(z))
                },
            )
        };
        // A discharge falls to its sink: the views frame it too (a box sink's floor, at most a
        // few diameters of fall below the boundaries).
        let sink_floor = scene
            .sink
            .as_ref()
            .and_then(|sink| sink.z.or(sink.min.map(|m| m[2])))
            .map_or(bottom, |z| z.max(bottom - 10.0));
        ViewMeta {
            scene: scene.name.clone(),
            ids: particles.ids.clone(),
            radius: particles.radius.iter().map(|&r| r as f32).collect(),
            species: particles.species.iter().map(|&s| s as u16).collect(),
            species_names: scene.species.iter().map(|s| s.name.clone()).collect(),
            large_species: scene.large_species().map(|s| s as u16),
            container_radius: across,
            container_height: scene.container.height,
            view_height: top.min(bed_top + 4.0 * amplitude + 5.0).max(bed_top + 1.0),
            view_bottom: bottom.min(sink_floor) - amplitude,
            wall_moves: scene.container.wall_moves,
            time_unit: scene.time_unit(),
            unit_name: if scene.counts_cycles() { "cycle" } else { "t0" }.into(),
            end: scene.duration_t0() / scene.time_unit(),
            g: scene.gravity.g,
            vibrating: scene.vibration.is_some(),
            boundaries,
            bodies: body_meshes(scene),
        }
    }
}

/// The scene's bodies' surfaces in their shapes' frames.
fn body_meshes(scene: &Scene) -> Vec<BoundaryMesh> {
    let (bodies, _) = scene.bodies().unwrap_or_default();
    (bodies.iter())
        .map(|b| {
            let surface = b.local_surface();
            BoundaryMesh {
                name: b.name.clone(),
                positions: (surface.vertices.iter())
                    .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
                    .collect(),
                triangles: surface.triangles.iter().flatten().copied().collect(),
                moves_with_base: false,
            }
        })
        .collect()
}

/// Live figures a frame carries besides the state (zero in the frame file).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameClock {
    /// Steps per wall-clock second.
    pub steps_per_second: f32,
    /// Simulated t0 per wall-clock second.
    pub real_time_factor: f32,
    /// Whether the run is paused.
    pub paused: bool,
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFrame {
    /// Step count.
    pub step: u64,
    /// Time, t0.
    pub t: f64,
    /// Time in the scene's unit.
    pub scene_time: f64,
    /// Base height, d0.
    pub base_z: f64,
    /// The drive in force: amplitude (d0) and frequency (1/t0).
    pub drive: (f32, f32),
    /// The live clock.
    pub clock: FrameClock,
    /// Particle centres, d0.
    pub positions: Vec<[f32; 3]>,
    /// Particle speeds, d0/t0.
    pub speeds: Vec<f32>,
    /// Force chains: (i, j, F_n in m0 g), indices into this frame's particles.
    pub chains: Vec<(u32, u32, f32)>,
    /// Each particle's index into the meta's arrays, when a sink has taken some (None: the
    /// frame holds every particle of the run, in the meta's order).
    pub indices: Option<Vec<u32>>,
    /// Each body's shape pose: x, y, z (d0), then the quaternion w, x, y, z.
    pub bodies: Vec<[f32; 7]>,
}

impl ViewFrame {
    /// The meta index (radius, species) of the frame's particle `k`.
    pub fn meta_index(&self, k: usize) -> usize {
        self.indices.as_ref().map_or(k, |ix| ix[k] as usize)
    }
}

/// The meta indices of the engine's particles among `run_ids` (the run's at t = 0), or None
/// when it still has them all. The engine keeps a sink's survivors in their order, so one walk
/// along the run's ids finds each.
fn subset_indices(current: &[i64], run_ids: &[i64]) -> Option<Vec<u32>> {
    if current.len() == run_ids.len() {
        return None;
    }
    let mut at = 0;
    let indices = current
        .iter()
        .map(|id| {
            while run_ids.get(at).expect("a sink only takes particles away") != id {
                at += 1;
            }
            at as u32
        })
        .collect();
    Some(indices)
}

/// Appends the frame of the engine's state to `out`: its pushing pairs above the mean force
/// become the chains (none when the step recorded none); `run_ids` are the run's particle ids
/// at t = 0 ([`ViewMeta::ids`]), which the frame's particles are indexed into once a sink has
/// taken some.
pub fn encode_frame(engine: &dyn Engine, clock: FrameClock, run_ids: &[i64], out: &mut Vec<u8>) {
    let particles = engine.particles();
    let n = particles.len();
    let subset = subset_indices(&particles.ids, run_ids);
    let pairs = engine.pushing_pairs().unwrap_or(&[]);
    let mean = pairs.iter().map(|p| p.normal_force).sum::<f64>() / pairs.len().max(1) as f64;
    let strong = || pairs.iter().filter(move |p| p.normal_force > mean);
    let t = engine.time();
    let drive = engine.container().drive.at(t);
    let scene_time = t * drive_unit(engine);
    out.reserve(FRAME_HEADER_BYTES + n * 20 + pairs.len() * 12);
    out.extend_from_slice(&FRAME_MAGIC);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(&(strong().count() as u32).to_le_bytes());
    let poses: Vec<[f32; 7]> = engine.bodies().map_or_else(Vec::new, |view| {
        (0..view.bodies.len())
            .map(|k| {
                let pose = view.bodies[k].shape_pose(&view.states[k]);
                let (x, q) = (pose.translation, pose.rotation);
                [x.x, x.y, x.z, q.w, q.x, q.y, q.z].map(|v| v as f32)
            })
            .collect()
    });
    let flags = if clock.paused { FLAG_PAUSED } else { 0 }
        | if subset.is_some() { FLAG_SUBSET } else { 0 }
        | (poses.len() as u32) << BODY_COUNT_SHIFT;
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&engine.steps().to_le_bytes());
    for v in [t, scene_time, engine.container().base_z(t)] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let frequency = drive.omega / (2.0 * std::f64::consts::PI);
    for v in [
        drive.amplitude as f32,
        frequency as f32,
        clock.steps_per_second,
        clock.real_time_factor,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for x in &particles.position {
        for c in [x.x, x.y, x.z] {
            out.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    for v in &particles.velocity {
        out.extend_from_slice(&(v.length() as f32).to_le_bytes());
    }
    for p in strong() {
        out.extend_from_slice(&p.i.to_le_bytes());
        out.extend_from_slice(&p.j.to_le_bytes());
        out.extend_from_slice(&(p.normal_force as f32).to_le_bytes());
    }
    for k in subset.iter().flatten() {
        out.extend_from_slice(&k.to_le_bytes());
    }
    for v in poses.iter().flatten() {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// 1 / the scene's time unit, from the first drive's frequency (1 without vibration).
fn drive_unit(engine: &dyn Engine) -> f64 {
    let first = engine.container().drive.segments()[0];
    if first.omega > 0.0 {
        first.omega / (2.0 * std::f64::consts::PI)
    } else {
        1.0
    }
}

/// The byte length of the frame that starts `bytes`, once its header is there.
pub fn frame_length(bytes: &[u8]) -> Option<usize> {
    if bytes.len() < FRAME_HEADER_BYTES || bytes[..4] != FRAME_MAGIC {
        return None;
    }
    let u32_at = |k: usize| u32::from_le_bytes(bytes[k..k + 4].try_into().expect("4 bytes"));
    let (n, m) = (u32_at(4) as usize, u32_at(8) as usize);
    let indices = if u32_at(12) & FLAG_SUBSET != 0 {
        4 * n
    } else {
        0
    };
    let bodies = (u32_at(12) >> BODY_COUNT_SHIFT) as usize;
    Some(FRAME_HEADER_BYTES + n * 16 + m * 12 + indices + 28 * bodies)
}

/// Decodes one frame, refusing a wrong magic or a short buffer.
pub fn decode_frame(bytes: &[u8]) -> Result<ViewFrame, String> {
    let length = frame_length(bytes).ok_or("not a view frame (bad magic or header)")?;
    if bytes.len() < length {
        return Err(format!(
            "the frame is cut off: {} of {length} bytes",
            bytes.len()
        ));
    }
    let u32_at = |k: usize| u32::from_le_bytes(bytes[k..k + 4].try_into().expect("4 bytes"));
    let f32_at = |k: usize| f32::from_le_bytes(bytes[k..k + 4].try_into().expect("4 bytes"));
    let f64_at = |k: usize| f64::from_le_bytes(bytes[k..k + 8].try_into().expect("8 bytes"));
    let (n, m) = (u32_at(4) as usize, u32_at(8) as usize);
    let positions_at = FRAME_HEADER_BYTES;
    let speeds_at = positions_at + 12 * n;
    let chains_at = speeds_at + 4 * n;
    let indices_at = chains_at + 12 * m;
    let subset = u32_at(12) & FLAG_SUBSET != 0;
    let bodies_at = indices_at + if subset { 4 * n } else { 0 };
    let bodies = (u32_at(12) >> BODY_COUNT_SHIFT) as usize;
    Ok(ViewFrame {
        step: u64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes")),
        t: f64_at(24),
        scene_time: f64_at(32),
        base_z: f64_at(40),
        drive: (f32_at(48), f32_at(52)),
        clock: FrameClock {
            steps_per_second: f32_at(56),
            real_time_factor: f32_at(60),
            paused: u32_at(12) & FLAG_PAUSED != 0,
        },
        positions: (0..n)
            .map(|k| {
                let at = positions_at + 12 * k;
                [f32_at(at), f32_at(at + 4), f32_at(at + 8)]
            })
            .collect(),
        speeds: (0..n).map(|k| f32_at(speeds_at + 4 * k)).collect(),
        chains: (0..m)
            .map(|k| {
                let at = chains_at + 12 * k;
                (u32_at(at), u32_at(at + 4), f32_at(at + 8))
            })
            .collect(),
        indices: subset.then(|| (0..n).map(|k| u32_at(indices_at + 4 * k)).collect()),
        bodies: (0..bodies)
            .map(|k| std::array::from_fn(|c| f32_at(bodies_at + 28 * k + 4 * c)))
            .collect(),
    })
}

//! Checkpoints: the engine state plus the run's output position, in a little-endian binary
//! file with a magic header, the particle count, and an FNV-1a checksum at the end, written
//! atomically (temporary file, then rename). A truncated or corrupted file is refused.

use super::sink::{OutputPosition, Sink};
use super::{write_atomically, OutputError, RunDirectory};
use crate::engine::{BodyPairState, BodyState, Engine, EngineState};
use rapier3d_f64::math::Vector;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"BNPCKPT1";

/// The tag that opens the bodies' section (a scene with `[[body]]`s), told apart from the
/// sink's list, which opens with a particle count.
const BODIES_TAG: u64 = u64::from_le_bytes(*b"BNPBODY1");

/// A checkpoint's content.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The engine's state.
    pub state: EngineState,
    /// Where each output stood.
    pub output: OutputPosition,
}

#[derive(Debug, thiserror::Error)]
/// What can be wrong with a checkpoint.
pub enum CheckpointError {
    #[error("cannot read checkpoint {path}: {source}")]
    /// It could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("checkpoint {path} is unusable: {reason}; resume from an intact checkpoint or start the run again")]
    /// It is damaged or of another bed.
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What does not match.
        reason: String,
    },
}

/// Writes `checkpoint.bin` every `every` steps: the engine's state and where each sink stands.
pub(crate) struct Checkpointer {
    path: PathBuf,
    every: u64,
    /// Where the outputs stood at the checkpoint a resume started from: an output this part of
    /// the run does not write keeps its length, so a later resume that writes it again appends
    /// to the earlier part's file instead of starting it anew.
    base: OutputPosition,
}

impl Checkpointer {
    /// A checkpoint every `every` steps (at least one) into `dir`, the outputs of a resume
    /// standing at `base` to start with.
    pub fn new(dir: &RunDirectory, every: u64, base: OutputPosition) -> Checkpointer {
        Checkpointer {
            path: dir.checkpoint_path(),
            every: every.max(1),
            base,
        }
    }

    /// Writes the checkpoint if the engine's step count is a multiple of the interval.
    pub fn write_if_due(
        &self,
        engine: &dyn Engine,
        sinks: &[Box<dyn Sink + '_>],
    ) -> Result<(), OutputError> {
        if !engine.steps().is_multiple_of(self.every) {
            return Ok(());
        }
        self.write(engine, sinks)
    }

    /// Writes the checkpoint at the end of a run, unless its last step already wrote one.
    pub fn write_final(
        &self,
        engine: &dyn Engine,
        sinks: &[Box<dyn Sink + '_>],
    ) -> Result<(), OutputError> {
        if engine.steps().is_multiple_of(self.every) {
            return Ok(());
        }
        self.write(engine, sinks)
    }

    /// Writes the checkpoint of the engine's state now.
    fn write(&self, engine: &dyn Engine, sinks: &[Box<dyn Sink + '_>]) -> Result<(), OutputError> {
        let mut output = self.base;
        for sink in sinks {
            sink.save_position(&mut output)?;
        }
        write_checkpoint(
            &self.path,
            &Checkpoint {
                state: engine.state(),
                output,
            },
        )
    }
}

/// The FNV-1a hash of `bytes`: the checkpoint's checksum, and a short name of a long one.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

struct Encoder(Vec<u8>);

impl Encoder {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn vector(&mut self, v: Vector) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn vectors(&mut self, vs: &[Vector]) {
        vs.iter().for_each(|&v| self.vector(v));
    }
    /// A list of (point, history) pairs, its length first.
    fn points(&mut self, points: &[(Vector, Vector)]) {
        self.u64(points.len() as u64);
        for &(x, u) in points {
            self.vector(x);
            self.vector(u);
        }
    }
    fn bodies(&mut self, bodies: &[BodyState], pairs: &[BodyPairState]) {
        self.u64(BODIES_TAG);
        self.u64(bodies.len() as u64);
        for b in bodies {
            let r = &b.rigid;
            self.vectors(&[r.position, r.velocity]);
            r.orientation.iter().for_each(|&q| self.f64(q));
            self.vectors(&[r.angular_momentum, b.force, b.torque]);
            self.u64(b.near.len() as u64);
            for &(i, u) in &b.near {
                self.u64(i as u64);
                self.vector(u);
            }
            self.u64(b.boundary_points.len() as u64);
            b.boundary_points.iter().for_each(|p| self.points(p));
        }
        self.u64(pairs.len() as u64);
        for (a, b, points) in pairs {
            self.u64(*a as u64);
            self.u64(*b as u64);
            self.points(points);
        }
    }
}

struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Decoder<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or("the file ends early (truncated)")?;
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn vector(&mut self) -> Result<Vector, String> {
        Ok(Vector::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn vectors(&mut self, n: usize) -> Result<Vec<Vector>, String> {
        (0..n).map(|_| self.vector()).collect()
    }
    /// A count that must fit in what is left of the file (each item at least `item` bytes).
    fn count(&mut self, item: usize) -> Result<usize, String> {
        let n = self.u64()? as usize;
        if n.saturating_mul(item) > self.bytes.len() - self.at {
            return Err("a count runs past the end of the file".into());
        }
        Ok(n)
    }
    fn points(&mut self) -> Result<Vec<(Vector, Vector)>, String> {
        let n = self.count(48)?;
        (0..n)
            .map(|_| Ok((self.vector()?, self.vector()?)))
            .collect()
    }
    /// The bodies' section, after its tag.
    fn bodies(&mut self) -> Result<(Vec<BodyState>, Vec<BodyPairState>), String> {
        let n = self.count(8)?;
        let mut bodies = Vec::with_capacity(n);
        for _ in 0..n {
            let (position, velocity) = (self.vector()?, self.vector()?);
            let orientation = [self.f64()?, self.f64()?, self.f64()?, self.f64()?];
            let (angular_momentum, force, torque) =
                (self.vector()?, self.vector()?, self.vector()?);
            let near_count = self.count(32)?;
            let near = (0..near_count)
                .map(|_| Ok((self.u64()? as u32, self.vector()?)))
                .collect::<Result<_, String>>()?;
            let boundaries = self.count(8)?;
            let boundary_points = (0..boundaries)
                .map(|_| self.points())
                .collect::<Result<_, String>>()?;
            bodies.push(BodyState {
                rigid: crate::body::RigidState {
                    position,
                    velocity,
                    orientation,
                    angular_momentum,
                },
                force,
                torque,
                near,
                boundary_points,
            });
        }
        let pair_count = self.count(24)?;
        let pairs = (0..pair_count)
            .map(|_| Ok((self.u64()? as u32, self.u64()? as u32, self.points()?)))
            .collect::<Result<_, String>>()?;
        Ok((bodies, pairs))
    }
}

/// Writes the checkpoint atomically.
pub fn write_checkpoint(path: &Path, checkpoint: &Checkpoint) -> Result<(), OutputError> {
    let s = &checkpoint.state;
    let mut e = Encoder(MAGIC.to_vec());
    e.u64(s.position.len() as u64);
    e.f64(s.time);
    e.u64(s.steps);
    // The base's and the wall's history columns of the first format (zeros without them);
    // every facet's history follows at the end.
    let n = s.position.len();
    let column = |slot: usize| -> Vec<Vector> {
        match s.boundary_slots {
            0 => vec![Vector::ZERO; n],
            slots => s
                .boundary_shear
                .chunks(slots)
                .map(|h| h.get(slot).copied().unwrap_or_default())
                .collect(),
        }
    };
    for vs in [
        &s.position,
        &s.velocity,
        &s.spin,
        &s.force,
        &s.torque,
        &column(0),
        &column(1),
    ] {
        e.vectors(vs);
    }
    e.u64(s.pairs.len() as u64);
    for &(i, j, shear) in &s.pairs {
        e.u64(i as u64);
        e.u64(j as u64);
        e.vector(shear);
    }
    let o = &checkpoint.output;
    e.u64(o.next_row);
    e.u64(o.snapshots_written);
    e.u64(o.series_bytes);
    for bytes in [
        o.analysis_bytes,
        o.correlation_bytes,
        o.stream_bytes,
        o.stream_index_bytes,
        o.frames_bytes,
        o.frames_index_bytes,
    ] {
        e.u64(bytes);
    }
    e.u64(s.boundary_slots as u64);
    e.vectors(&s.boundary_shear);
    // A scene with a sink: the packing index of each particle still in it.
    if let Some(present) = &s.present {
        e.u64(present.len() as u64);
        present.iter().for_each(|&k| e.u64(k as u64));
    }
    if !s.bodies.is_empty() {
        e.bodies(&s.bodies, &s.body_pairs);
    }
    let sum = fnv1a(&e.0);
    e.u64(sum);
    write_atomically(path, &e.0)
}

/// Reads a checkpoint for a bed of `particles` particles, refusing any damage.
pub fn read_checkpoint(path: &Path, particles: usize) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    })?;
    let corrupt = |reason: String| CheckpointError::Corrupt {
        path: path.to_owned(),
        reason,
    };
    if bytes.len() < MAGIC.len() + 8 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(corrupt("not a bnp checkpoint (bad header)".into()));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
        return Err(corrupt("checksum mismatch (truncated or corrupted)".into()));
    }
    let mut d = Decoder {
        bytes: body,
        at: MAGIC.len(),
    };
    let decode = |d: &mut Decoder| -> Result<Checkpoint, String> {
        let n = d.u64()? as usize;
        if n > particles {
            return Err(format!("it holds {n} particles, the scene {particles}"));
        }
        let time = d.f64()?;
        let steps = d.u64()?;
        let mut arrays = Vec::with_capacity(7);
        for _ in 0..7 {
            arrays.push(d.vectors(n)?);
        }
        let pair_count = d.u64()? as usize;
        let mut pairs = Vec::with_capacity(pair_count.min(body.len() / 40));
        for _ in 0..pair_count {
            pairs.push((d.u64()? as u32, d.u64()? as u32, d.vector()?));
        }
        let mut output = OutputPosition {
            next_row: d.u64()?,
            snapshots_written: d.u64()?,
            series_bytes: d.u64()?,
            ..OutputPosition::default()
        };
        // Checkpoints written before the in-run analysis and the stream end here.
        if d.at < body.len() {
            output.analysis_bytes = d.u64()?;
            output.correlation_bytes = d.u64()?;
            output.stream_bytes = d.u64()?;
            output.stream_index_bytes = d.u64()?;
        }
        // And those written before the view's frame file here.
        if d.at < body.len() {
            output.frames_bytes = d.u64()?;
            output.frames_index_bytes = d.u64()?;
        }
        // And those written before every boundary facet's history here.
        let mut boundary_slots = 0;
        let mut boundary_shear = Vec::new();
        if d.at < body.len() {
            boundary_slots = d.u64()? as usize;
            if boundary_slots > 64 {
                return Err(format!(
                    "{boundary_slots} boundary facets a particle (at most 64)"
                ));
            }
            boundary_shear = d.vectors(n * boundary_slots)?;
        }
        // A scene with a sink: which of the packing's particles are still in it.
        let mut present = None;
        let opens_bodies =
            |d: &Decoder| d.bytes.get(d.at..d.at + 8) == Some(&BODIES_TAG.to_le_bytes()[..]);
        if d.at < body.len() && !opens_bodies(d) {
            let count = d.u64()? as usize;
            if count != n {
                return Err(format!("it lists {count} particles left of its {n}"));
            }
            let list = (0..n)
                .map(|_| d.u64().map(|k| k as u32))
                .collect::<Result<Vec<u32>, String>>()?;
            if list.windows(2).any(|w| w[0] >= w[1])
                || list.last().is_some_and(|&k| k as usize >= particles)
            {
                return Err(format!(
                    "its particles left are not increasing packing indices below {particles}"
                ));
            }
            present = Some(list);
        }
        let (mut bodies, mut body_pairs) = (Vec::new(), Vec::new());
        if opens_bodies(d) {
            d.u64()?;
            (bodies, body_pairs) = d.bodies()?;
        }
        if present.is_none() && n != particles {
            return Err(format!("it holds {n} particles, the scene {particles}"));
        }
        if d.at != body.len() {
            return Err("trailing bytes".into());
        }
        if boundary_slots == 0 {
            // The first format: the base's and the wall's histories.
            let (base, wall) = (&arrays[5], &arrays[6]);
            boundary_shear = base.iter().zip(wall).flat_map(|(&b, &w)| [b, w]).collect();
            boundary_slots = 2;
        }
        let mut a = arrays.into_iter();
        let mut next = || a.next().expect("seven arrays");
        Ok(Checkpoint {
            state: EngineState {
                time,
                steps,
                position: next(),
                velocity: next(),
                spin: next(),
                force: next(),
                torque: next(),
                pairs,
                boundary_shear,
                boundary_slots,
                present,
                bodies,
                body_pairs,
            },
            output,
        })
    };
    decode(&mut d).map_err(corrupt)
}

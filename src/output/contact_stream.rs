//! `contacts.bin` + `contacts.index`: every contact and particle every `run.contacts_every`
//! steps, in the layout of `bnp_analysis::stream` (one definition for writer and reader).

use super::checkpoint::OutputPosition;
use super::{file_length, reopen_at, OutputError, RunDirectory, Sink};
use crate::engine::{ContactKind, ContactRecord, Engine, Recording};
use crate::scene::LoadedScene;
use crate::world::ParticleSet;
use bnp_analysis::stream::{
    encode_frame, encode_index_entry, header, Frame, IndexEntry, StreamContact, StreamKind,
    INDEX_MAGIC, STREAM_MAGIC,
};
use bnp_analysis::Particle;
use std::io::Write;
use std::path::PathBuf;

/// Writes the contact stream.
pub struct ContactStreamSink {
    every: u64,
    stream: (PathBuf, std::fs::File),
    index: (PathBuf, std::fs::File),
    /// Bytes of the stream so far: the next frame's offset.
    length: u64,
    period: Option<f64>,
    /// The frame's bytes, reused.
    buffer: Vec<u8>,
}

/// The engine's state and contact records as a stream frame.
pub fn frame_of(
    step: u64,
    t: f64,
    cycle: Option<f64>,
    particles: &ParticleSet,
    records: &[ContactRecord],
) -> Frame {
    let v = |x: rapier3d_f64::math::Vector| [x.x, x.y, x.z];
    Frame {
        step,
        t,
        cycle,
        particles: (0..particles.len())
            .map(|k| Particle {
                id: particles.ids[k],
                radius: particles.radius[k],
                position: v(particles.position[k]),
            })
            .collect(),
        contacts: records
            .iter()
            .map(|r| StreamContact {
                i: r.i,
                j: r.j,
                kind: match r.kind {
                    ContactKind::Particle => StreamKind::Particle,
                    ContactKind::Base => StreamKind::Base,
                    ContactKind::Wall => StreamKind::Wall,
                },
                normal: v(r.normal),
                overlap: r.overlap,
                normal_force: r.normal_force,
                tangential_force: r.tangential_force,
                force: v(r.force),
                point: v(r.point),
            })
            .collect(),
    }
}

impl ContactStreamSink {
    /// The stream of `loaded` into `dir`, or None when `run.contacts_every` is 0; `position`
    /// is a checkpoint's, for a resume.
    pub fn new(
        dir: &RunDirectory,
        loaded: &LoadedScene,
        position: Option<&OutputPosition>,
    ) -> Result<Option<ContactStreamSink>, OutputError> {
        let scene = &loaded.scene;
        let every = scene.run.contacts_every;
        if every == 0 {
            return Ok(None);
        }
        let at = position.copied().unwrap_or_default();
        let open = |path: PathBuf, length: u64, magic| -> Result<_, OutputError> {
            let file = reopen_at(&path, length, &header(magic))?;
            Ok((path, file))
        };
        let stream = open(dir.contact_stream(), at.stream_bytes, STREAM_MAGIC)?;
        let index = open(
            dir.contact_stream_index(),
            at.stream_index_bytes,
            INDEX_MAGIC,
        )?;
        let length = file_length(&stream.0)?;
        Ok(Some(ContactStreamSink {
            every,
            stream,
            index,
            length,
            period: scene.vibration.is_some().then(|| scene.time_unit()),
            buffer: Vec::new(),
        }))
    }
}

impl Sink for ContactStreamSink {
    fn recording_needed(&self, engine: &dyn Engine) -> Recording {
        Recording::Full.when((engine.steps() + 1).is_multiple_of(self.every))
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let step = engine.steps();
        if step == 0 || !step.is_multiple_of(self.every) {
            return Ok(());
        }
        let t = engine.time();
        let frame = frame_of(
            step,
            t,
            self.period.map(|p| t / p),
            engine.particles(),
            engine.contact_records().unwrap_or(&[]),
        );
        self.buffer.clear();
        encode_frame(&frame, &mut self.buffer);
        let io = |path: &PathBuf| {
            let path = path.clone();
            move |source| OutputError::Io { path, source }
        };
        self.stream
            .1
            .write_all(&self.buffer)
            .map_err(io(&self.stream.0))?;
        // The index names a frame only once the frame is whole in the stream.
        let entry = IndexEntry {
            step,
            t,
            offset: self.length,
        };
        self.index
            .1
            .write_all(&encode_index_entry(&entry))
            .map_err(io(&self.index.0))?;
        self.length += self.buffer.len() as u64;
        Ok(())
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        position.stream_bytes = self.length;
        position.stream_index_bytes = file_length(&self.index.0)?;
        Ok(())
    }
}

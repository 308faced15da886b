//! `contacts.bin` + `contacts.index`: every contact and particle every `run.contacts_every`
//! steps, in the layout of `bnp_analysis::stream` (one definition for writer and reader).

use super::appended::AppendedFrames;
use super::sink::OutputPosition;
use super::{OutputError, RunDirectory, Sink};
use crate::engine::ParticleSet;
use crate::engine::{ContactKind, ContactRecord, Engine, Recording};
use crate::scene::LoadedScene;
use bnp_analysis::stream::{
    encode_frame, Frame, StreamContact, StreamKind, INDEX_MAGIC, STREAM_MAGIC,
};
use bnp_analysis::Particle;

/// Writes the contact stream.
pub struct ContactStreamSink {
    every: u64,
    files: AppendedFrames,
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
                    ContactKind::Boundary => StreamKind::Boundary,
                    ContactKind::Body => StreamKind::Body,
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
        let files = AppendedFrames::open(
            (dir.contact_stream(), STREAM_MAGIC),
            (dir.contact_stream_index(), INDEX_MAGIC),
            (at.stream_bytes, at.stream_index_bytes),
        )?;
        Ok(Some(ContactStreamSink {
            every,
            files,
            period: scene.counts_cycles().then(|| scene.time_unit()),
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
        self.files.append(step, t, &self.buffer)
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        (position.stream_bytes, position.stream_index_bytes) = self.files.lengths()?;
        Ok(())
    }
}

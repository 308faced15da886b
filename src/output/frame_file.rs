//! The frame file a replay seeks in: `frames.bin` (header, then view frames), `frames.index`
//! (step, t, offset of each whole frame) and `frames.json` (the run's [`ViewMeta`]), written
//! every `run.frames_every` by [`FrameFileSink`] and read by [`FrameFile`].

use super::frame::{decode_frame, encode_frame, frame_length, FrameClock, ViewFrame, ViewMeta};
use super::sink::OutputPosition;
use super::{AppendedFrames, OutputError, RunDirectory, Sink};
use crate::engine::{Engine, Recording};
use crate::scene::{Every, LoadedScene};
use bnp_analysis::stream::{HEADER_BYTES, INDEX_ENTRY_BYTES};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// First bytes of `frames.bin`.
pub const FRAMES_MAGIC: [u8; 8] = *b"BNPVIEWF";
/// First bytes of `frames.index`.
pub const FRAMES_INDEX_MAGIC: [u8; 8] = *b"BNPVINDX";

/// Writes the frame file.
pub struct FrameFileSink {
    every: Every,
    files: AppendedFrames,
    meta_path: PathBuf,
    /// The run's view facts, of its particles at t = 0 (a resume's too, whatever a sink has
    /// taken since).
    meta: ViewMeta,
    buffer: Vec<u8>,
}

impl FrameFileSink {
    /// The frame file of `loaded` in `dir`, or None without `run.frames_every`; `position` is
    /// a checkpoint's, for a resume.
    pub fn new(
        dir: &RunDirectory,
        loaded: &LoadedScene,
        position: Option<&OutputPosition>,
    ) -> Result<Option<FrameFileSink>, OutputError> {
        let scene = &loaded.scene;
        let every = scene.frames_every().map_err(|e| OutputError::Read {
            path: dir.scene_path(),
            message: e.to_string(),
        })?;
        let Some(every) = every else {
            return Ok(None);
        };
        let at = position.copied().unwrap_or_default();
        let files = AppendedFrames::open(
            (dir.frames(), FRAMES_MAGIC),
            (dir.frames_index(), FRAMES_INDEX_MAGIC),
            (at.frames_bytes, at.frames_index_bytes),
        )?;
        Ok(Some(FrameFileSink {
            every,
            files,
            meta_path: dir.frames_meta(),
            meta: ViewMeta::of_run(scene, &crate::engine::ParticleSet::from_scene(loaded)),
            buffer: Vec::new(),
        }))
    }
}

impl Sink for FrameFileSink {
    fn start(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let text = serde_json::to_string(&self.meta).expect("the meta always serialises");
        super::write_atomically(&self.meta_path, text.as_bytes())?;
        if engine.steps() == 0 {
            // The start too (with no force chains: no step has recorded contacts yet).
            self.append(engine)?;
        }
        Ok(())
    }

    fn recording_needed(&self, engine: &dyn Engine) -> Recording {
        let (step, dt) = (engine.steps() + 1, engine.dt());
        Recording::PushingPairs.when(self.every.due(step, engine.time() + dt, dt))
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        if !self.every.due(engine.steps(), engine.time(), engine.dt()) {
            return Ok(());
        }
        self.append(engine)
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        (position.frames_bytes, position.frames_index_bytes) = self.files.lengths()?;
        Ok(())
    }
}

impl FrameFileSink {
    fn append(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        self.buffer.clear();
        encode_frame(
            engine,
            FrameClock::default(),
            &self.meta.ids,
            &mut self.buffer,
        );
        self.files
            .append(engine.steps(), engine.time(), &self.buffer)
    }
}

/// A run's frame file, open for seeking.
pub struct FrameFile {
    /// The run's view facts.
    pub meta: ViewMeta,
    /// (step, t, offset) of each whole frame, in order.
    entries: Vec<(u64, f64, u64)>,
    file: std::fs::File,
    path: PathBuf,
}

impl FrameFile {
    /// Opens the frame file of the run in `dir`; a run without one gets a message that names
    /// `run.frames_every`.
    pub fn open(dir: &Path) -> Result<FrameFile, String> {
        let run = RunDirectory::open(dir);
        let path = run.frames();
        if !path.exists() {
            return Err(format!(
                "{} holds no view frames ({} is missing): run the scene with run.frames_every set, e.g. --set run.frames_every=0.05 (cycles)",
                dir.display(),
                path.display()
            ));
        }
        let read =
            |p: &Path| std::fs::read(p).map_err(|e| format!("cannot read {}: {e}", p.display()));
        let meta: ViewMeta = serde_json::from_slice(&read(&run.frames_meta())?)
            .map_err(|e| format!("{}: {e}", run.frames_meta().display()))?;
        let index = read(&run.frames_index())?;
        let mut file = std::fs::File::open(&path)
            .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        let length = file.metadata().map_err(|e| e.to_string())?.len();
        let mut head = [0u8; HEADER_BYTES as usize];
        file.read_exact(&mut head)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if head[..8] != FRAMES_MAGIC || index.get(..8) != Some(&FRAMES_INDEX_MAGIC[..]) {
            return Err(format!(
                "{} is not a bnp frame file (bad header)",
                path.display()
            ));
        }
        let mut entries = Vec::new();
        for chunk in index[HEADER_BYTES as usize..].chunks_exact(INDEX_ENTRY_BYTES as usize) {
            let word = |k: usize| u64::from_le_bytes(chunk[k..k + 8].try_into().expect("8 bytes"));
            let entry = (word(0), f64::from_bits(word(8)), word(16));
            // A checkpointed run may have stopped past its last checkpoint: keep whole frames.
            if entry.2 >= length {
                break;
            }
            entries.push(entry);
        }
        Ok(FrameFile {
            meta,
            entries,
            file,
            path,
        })
    }

    /// How many frames there are.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The time (t0) of each frame.
    pub fn times(&self) -> Vec<f64> {
        self.entries.iter().map(|e| e.1).collect()
    }

    /// The bytes of frame `k` (as the live stream sends them).
    /// A frame whose header counts more than the file holds up to the next frame is damaged,
    /// refused before anything is allocated.
    pub fn bytes(&mut self, k: usize) -> Result<Vec<u8>, String> {
        let offset = self.entries[k].2;
        let err = |e: std::io::Error| format!("{}: frame {k}: {e}", self.path.display());
        let end = match self.entries.get(k + 1) {
            Some(next) => next.2,
            None => self.file.metadata().map_err(err)?.len(),
        };
        self.file.seek(SeekFrom::Start(offset)).map_err(err)?;
        let mut head = vec![0u8; super::frame::FRAME_HEADER_BYTES];
        self.file.read_exact(&mut head).map_err(err)?;
        let length = frame_length(&head)
            .ok_or_else(|| format!("{}: no frame at byte {offset}", self.path.display()))?;
        let available = end.saturating_sub(offset);
        if length as u64 > available {
            return Err(format!(
                "{}: frame {k} is damaged: its header asks for {length} bytes (its particle and chain counts) but {available} follow it; the file cannot be read past frame {k} (run the scene again to rewrite it)",
                self.path.display()
            ));
        }
        head.resize(length, 0);
        self.file
            .read_exact(&mut head[super::frame::FRAME_HEADER_BYTES..])
            .map_err(err)?;
        Ok(head)
    }

    /// Frame `k`, decoded.
    pub fn frame(&mut self, k: usize) -> Result<ViewFrame, String> {
        decode_frame(&self.bytes(k)?)
    }
}

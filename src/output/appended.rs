//! A file of frames appended one after another, with an index beside it naming each whole
//! frame (step, t, offset): the contact stream's layout, and the view's frame file's. The index
//! entry is written after its frame, so a killed run's index never names a cut-off frame, and
//! a resume truncates both files to a checkpoint's lengths.

use super::{file_length, reopen_at, OutputError};
use bnp_analysis::stream::{encode_index_entry, header, IndexEntry};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The two files, open for appending.
pub(crate) struct AppendedFrames {
    data: (PathBuf, std::fs::File),
    index: (PathBuf, std::fs::File),
    /// Bytes of the data file so far: the next frame's offset.
    length: u64,
}

impl AppendedFrames {
    /// Opens `data` and `index` (headed by their magics) at the lengths a checkpoint gave,
    /// or fresh when those are 0.
    pub fn open(
        data: (PathBuf, [u8; 8]),
        index: (PathBuf, [u8; 8]),
        lengths: (u64, u64),
    ) -> Result<AppendedFrames, OutputError> {
        let open = |path: PathBuf, length: u64, magic| -> Result<_, OutputError> {
            let file = reopen_at(&path, length, &header(magic))?;
            Ok((path, file))
        };
        let data = open(data.0, lengths.0, data.1)?;
        let index = open(index.0, lengths.1, index.1)?;
        let length = file_length(&data.0)?;
        Ok(AppendedFrames {
            data,
            index,
            length,
        })
    }

    /// Appends one frame's bytes, then its index entry.
    pub fn append(&mut self, step: u64, t: f64, frame: &[u8]) -> Result<(), OutputError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| OutputError::Io { path, source }
        };
        self.data.1.write_all(frame).map_err(io(&self.data.0))?;
        let entry = IndexEntry {
            step,
            t,
            offset: self.length,
        };
        self.index
            .1
            .write_all(&encode_index_entry(&entry))
            .map_err(io(&self.index.0))?;
        self.length += frame.len() as u64;
        Ok(())
    }

    /// (data bytes, index bytes) now, for a checkpoint.
    pub fn lengths(&self) -> Result<(u64, u64), OutputError> {
        Ok((self.length, file_length(&self.index.0)?))
    }
}

//! The contact-force stream: every contact (ids, normal, overlap, F_n, F_t, force vector,
//! point) and every particle (id, radius, position) of chosen steps, in one binary file with
//! an index by time beside it, for other tools and for `bnp analyze RUN`. The layout (docs/analysis.md,
//! "The contact stream") is defined here once, for the writer and the reader.
//!
//! `contacts.bin`: the header (`STREAM_MAGIC`, version u64), then frames. A frame: its header
//! (`FRAME_MAGIC`, step u64, t f64, cycle f64 (NaN without vibration), particles u64,
//! contacts u64), the particles (id i64, radius, x, y, z: 40 bytes each), the contacts (i i64,
//! j i64, kind u64 (0 particle-particle, 1 base, 2 wall; j is then -2 (base) or -1 (wall)), normal x y z,
//! overlap, F_n, |F_t|, force x y z, point x y z: 120 bytes each). All little-endian; units
//! d0, m0 g, t0.
//!
//! `contacts.index`: the header (`INDEX_MAGIC`, version u64), then one entry per complete
//! frame (step u64, t f64, byte offset u64), written after the frame, so a killed run's index
//! never names a frame that is not whole.

use crate::snapshot::{AnalysisError, Snapshot};
use crate::{Contact, Particle};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// First bytes of `contacts.bin`.
pub const STREAM_MAGIC: [u8; 8] = *b"BNPCSTRM";
/// First bytes of `contacts.index`.
pub const INDEX_MAGIC: [u8; 8] = *b"BNPCINDX";
/// First bytes of every frame.
pub const FRAME_MAGIC: [u8; 8] = *b"BNPFRAME";
/// Layout version; a reader refuses any other.
pub const VERSION: u64 = 1;
/// Magic and version.
pub const HEADER_BYTES: u64 = 16;
/// Bytes of a frame's header: magic, step, t, cycle, particle and contact counts.
pub const FRAME_HEADER_BYTES: u64 = 48;
/// Bytes per particle: id, radius, position.
pub const PARTICLE_BYTES: u64 = 40;
/// Bytes per contact: ids, kind, normal, overlap, F_n, F_t, force vector.
pub const CONTACT_BYTES: u64 = 120;
/// Bytes per index entry: step, t, offset.
pub const INDEX_ENTRY_BYTES: u64 = 24;

/// What a contact is between.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamKind {
    /// Two particles.
    Particle = 0,
    /// A particle and the base.
    Base = 1,
    /// A particle and the cylinder wall.
    Wall = 2,
    /// A particle and a boundary of the scene's `[[boundary]]` list (j = -(index + 1)).
    Boundary = 3,
    /// A rigid body (`[[body]]`, id -1,000,000 - its index) and a particle (i) or another
    /// body (both ids a body's); a body's boundary contacts have its id as i and their
    /// boundary's kind.
    Body = 4,
}

/// One contact of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamContact {
    /// Id of particle i.
    pub i: i64,
    /// The other particle's id, or -2 (base), -1 (wall).
    pub j: i64,
    /// What the contact is between.
    pub kind: StreamKind,
    /// Unit normal, from j to i.
    pub normal: [f64; 3],
    /// d0.
    pub overlap: f64,
    /// Signed normal force (positive pushes apart), m0 g.
    pub normal_force: f64,
    /// |F_t|, m0 g.
    pub tangential_force: f64,
    /// F_n + F_t on i, m0 g.
    pub force: [f64; 3],
    /// Contact point, d0.
    pub point: [f64; 3],
}

/// One step's particles and contacts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Step of the frame.
    pub step: u64,
    /// t0.
    pub t: f64,
    /// Cycles since the start, None without vibration.
    pub cycle: Option<f64>,
    /// Every particle, in the run's order.
    pub particles: Vec<Particle>,
    /// Every contact of the step: particle pairs that touch, then base and wall contacts.
    pub contacts: Vec<StreamContact>,
}

/// Where a frame is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndexEntry {
    /// Step of the frame.
    pub step: u64,
    /// Its time, t0.
    pub t: f64,
    /// Byte offset of the frame in `contacts.bin`.
    pub offset: u64,
}

/// The stream's file header (also the index's, with `INDEX_MAGIC`).
pub fn header(magic: [u8; 8]) -> Vec<u8> {
    let mut bytes = magic.to_vec();
    bytes.extend(VERSION.to_le_bytes());
    bytes
}

/// Appends `frame` in the stream's layout.
pub fn encode_frame(frame: &Frame, out: &mut Vec<u8>) {
    out.reserve(
        (FRAME_HEADER_BYTES
            + PARTICLE_BYTES * frame.particles.len() as u64
            + CONTACT_BYTES * frame.contacts.len() as u64) as usize,
    );
    out.extend(FRAME_MAGIC);
    out.extend(frame.step.to_le_bytes());
    out.extend(frame.t.to_le_bytes());
    out.extend(frame.cycle.unwrap_or(f64::NAN).to_le_bytes());
    out.extend((frame.particles.len() as u64).to_le_bytes());
    out.extend((frame.contacts.len() as u64).to_le_bytes());
    for p in &frame.particles {
        out.extend(p.id.to_le_bytes());
        for x in [p.radius, p.position[0], p.position[1], p.position[2]] {
            out.extend(x.to_le_bytes());
        }
    }
    for c in &frame.contacts {
        out.extend(c.i.to_le_bytes());
        out.extend(c.j.to_le_bytes());
        out.extend((c.kind as u64).to_le_bytes());
        let values = [
            c.normal[0],
            c.normal[1],
            c.normal[2],
            c.overlap,
            c.normal_force,
            c.tangential_force,
            c.force[0],
            c.force[1],
            c.force[2],
            c.point[0],
            c.point[1],
            c.point[2],
        ];
        for x in values {
            out.extend(x.to_le_bytes());
        }
    }
}

/// An index entry's bytes.
pub fn encode_index_entry(entry: &IndexEntry) -> [u8; INDEX_ENTRY_BYTES as usize] {
    let mut bytes = [0u8; INDEX_ENTRY_BYTES as usize];
    bytes[..8].copy_from_slice(&entry.step.to_le_bytes());
    bytes[8..16].copy_from_slice(&entry.t.to_le_bytes());
    bytes[16..].copy_from_slice(&entry.offset.to_le_bytes());
    bytes
}

/// Little-endian fields read in order from a byte slice.
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn u64(&mut self) -> u64 {
        let (head, rest) = self.0.split_at(8);
        self.0 = rest;
        u64::from_le_bytes(head.try_into().expect("8 bytes"))
    }
    fn i64(&mut self) -> i64 {
        self.u64() as i64
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    fn vector(&mut self) -> [f64; 3] {
        [self.f64(), self.f64(), self.f64()]
    }
}

/// An open stream: its complete frames, and what a killed run left incomplete at its end.
pub struct StreamReader {
    path: PathBuf,
    file: std::fs::File,
    entries: Vec<IndexEntry>,
    /// Bytes after the last complete frame (a frame cut off by a killed run).
    pub lost_bytes: u64,
}

fn stream_error(path: &Path, message: impl Into<String>) -> AnalysisError {
    AnalysisError::Usage(format!("{}: {}", path.display(), message.into()))
}

/// Checks a file header: the magic, then the version.
fn check_header(
    path: &Path,
    bytes: &[u8],
    magic: [u8; 8],
    what: &str,
) -> Result<(), AnalysisError> {
    if bytes.len() < HEADER_BYTES as usize || bytes[..8] != magic {
        return Err(stream_error(path, format!("not a bnp {what} (bad header)")));
    }
    let version = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    if version != VERSION {
        return Err(stream_error(
            path,
            format!(
                "{what} layout version {version}; this bnp reads version {VERSION} (use the bnp that wrote it)"
            ),
        ));
    }
    Ok(())
}

/// The error of a frame the index names whose counts do not end it where the next one starts.
fn damaged_frame(path: &Path, entry: &IndexEntry, next: u64) -> AnalysisError {
    stream_error(
        path,
        format!(
            "the frame at byte {} (step {}) is damaged: its particle and contact counts do not end it at byte {next}, where the index puts the next frame (run the scene again with run.contacts_every to rewrite the stream)",
            entry.offset, entry.step
        ),
    )
}

impl StreamReader {
    /// Opens `contacts.bin` (its `contacts.index` beside it, when there is one). Frames the
    /// index does not name are found by walking the frame headers after the last one it does.
    pub fn open(path: &Path) -> Result<StreamReader, AnalysisError> {
        let io = |e: std::io::Error| AnalysisError::Io {
            path: path.to_owned(),
            source: e,
        };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let length = file.metadata().map_err(io)?.len();
        let mut head = vec![0u8; HEADER_BYTES.min(length) as usize];
        file.read_exact(&mut head).map_err(io)?;
        check_header(path, &head, STREAM_MAGIC, "contact stream")?;
        let mut reader = StreamReader {
            path: path.to_owned(),
            file,
            entries: Vec::new(),
            lost_bytes: 0,
        };
        let index_path = path.with_extension("index");
        if let Ok(bytes) = std::fs::read(&index_path) {
            check_header(&index_path, &bytes, INDEX_MAGIC, "contact stream index")?;
            let indexed: Vec<IndexEntry> = bytes[HEADER_BYTES as usize..]
                .chunks_exact(INDEX_ENTRY_BYTES as usize)
                .map(|chunk| {
                    let mut fields = Fields(chunk);
                    IndexEntry {
                        step: fields.u64(),
                        t: fields.f64(),
                        offset: fields.u64(),
                    }
                })
                .collect();
            for (k, entry) in indexed.iter().enumerate() {
                let end = reader.frame_end(entry.offset, length)?;
                match (end, indexed.get(k + 1)) {
                    (Some(end), Some(next)) if end != next.offset => {
                        return Err(damaged_frame(path, entry, next.offset))
                    }
                    // The last frame the index names may be cut off (a killed run).
                    (None, Some(next)) if next.offset < length => {
                        return Err(damaged_frame(path, entry, next.offset))
                    }
                    (Some(_), _) => reader.entries.push(*entry),
                    (None, _) => break,
                }
            }
        }
        let mut at = match reader.entries.last() {
            Some(last) => reader
                .frame_end(last.offset, length)?
                .expect("checked above"),
            None => HEADER_BYTES,
        };
        while let Some(end) = reader.frame_end(at, length)? {
            let mut head = [0u8; 24];
            reader.read_at(at, &mut head)?;
            let mut fields = Fields(&head[8..]);
            reader.entries.push(IndexEntry {
                step: fields.u64(),
                t: fields.f64(),
                offset: at,
            });
            at = end;
        }
        reader.lost_bytes = length - at;
        Ok(reader)
    }

    fn read_at(&mut self, offset: u64, buffer: &mut [u8]) -> Result<(), AnalysisError> {
        let io = |e: std::io::Error| AnalysisError::Io {
            path: self.path.clone(),
            source: e,
        };
        let result = self.file.seek(SeekFrom::Start(offset));
        result.map_err(io)?;
        let result = self.file.read_exact(buffer);
        result.map_err(|e| AnalysisError::Io {
            path: self.path.clone(),
            source: e,
        })
    }

    /// The end of the frame at `offset` if it is whole within `length` bytes; an error if
    /// no frame starts there.
    fn frame_end(&mut self, offset: u64, length: u64) -> Result<Option<u64>, AnalysisError> {
        if offset + FRAME_HEADER_BYTES > length {
            return Ok(None);
        }
        let mut head = [0u8; FRAME_HEADER_BYTES as usize];
        self.read_at(offset, &mut head)?;
        if head[..8] != FRAME_MAGIC {
            return Err(stream_error(
                &self.path,
                format!("no frame starts at byte {offset} (damaged stream or index)"),
            ));
        }
        let mut fields = Fields(&head[32..]);
        let (particles, contacts) = (fields.u64(), fields.u64());
        // Counts read from the file are checked against its length before anything is
        // allocated: a damaged count (2^62) overflows rather than naming a small frame.
        let end = particles
            .checked_mul(PARTICLE_BYTES)
            .zip(contacts.checked_mul(CONTACT_BYTES))
            .and_then(|(p, c)| p.checked_add(c))
            .and_then(|body| (offset + FRAME_HEADER_BYTES).checked_add(body));
        Ok(end.filter(|&end| end <= length))
    }

    /// Every complete frame, in the order written.
    pub fn entries(&self) -> &[IndexEntry] {
        &self.entries
    }

    /// Reads frame `k` of [`Self::entries`].
    pub fn read(&mut self, k: usize) -> Result<Frame, AnalysisError> {
        let offset = self.entries[k].offset;
        let mut head = [0u8; FRAME_HEADER_BYTES as usize];
        self.read_at(offset, &mut head)?;
        let mut fields = Fields(&head[8..]);
        let (step, t, cycle) = (fields.u64(), fields.f64(), fields.f64());
        let (particles, contacts) = (fields.u64() as usize, fields.u64() as usize);
        let mut body =
            vec![0u8; particles * PARTICLE_BYTES as usize + contacts * CONTACT_BYTES as usize];
        self.read_at(offset + FRAME_HEADER_BYTES, &mut body)?;
        let mut fields = Fields(&body);
        let particles = (0..particles)
            .map(|_| Particle {
                id: fields.i64(),
                radius: fields.f64(),
                position: fields.vector(),
            })
            .collect();
        let mut contact_list = Vec::with_capacity(contacts);
        for _ in 0..contacts {
            let (i, j, kind) = (fields.i64(), fields.i64(), fields.u64());
            let kind = match kind {
                0 => StreamKind::Particle,
                1 => StreamKind::Base,
                2 => StreamKind::Wall,
                3 => StreamKind::Boundary,
                4 => StreamKind::Body,
                other => {
                    return Err(stream_error(
                        &self.path,
                        format!("frame at byte {offset}: contact kind {other} (0 to 4 expected)"),
                    ))
                }
            };
            contact_list.push(StreamContact {
                i,
                j,
                kind,
                normal: fields.vector(),
                overlap: fields.f64(),
                normal_force: fields.f64(),
                tangential_force: fields.f64(),
                force: fields.vector(),
                point: fields.vector(),
            });
        }
        Ok(Frame {
            step,
            t,
            cycle: (!cycle.is_nan()).then_some(cycle),
            particles,
            contacts: contact_list,
        })
    }
}

impl Frame {
    /// The snapshot the analysis reads: every particle, and the particle-particle contacts
    /// that overlap and push (F_n > 0), as the CSV and LAMMPS readers keep them.
    pub fn snapshot(&self) -> Result<Snapshot, AnalysisError> {
        let index: HashMap<i64, usize> = self
            .particles
            .iter()
            .enumerate()
            .map(|(k, p)| (p.id, k))
            .collect();
        let lookup = |id: i64| {
            index.get(&id).copied().ok_or_else(|| {
                AnalysisError::Usage(format!(
                    "frame at step {}: contact names particle {id}, which the frame does not hold",
                    self.step
                ))
            })
        };
        let mut snapshot = Snapshot {
            particles: self.particles.clone(),
            ..Snapshot::default()
        };
        for c in &self.contacts {
            if c.normal_force <= 0.0 || c.overlap <= 0.0 {
                continue;
            }
            match c.kind {
                StreamKind::Particle => snapshot.contacts.push(Contact {
                    i: lookup(c.i)?,
                    j: lookup(c.j)?,
                    normal_force: c.normal_force,
                    point: c.point,
                }),
                // j is the body; i a particle or another body.
                StreamKind::Body => {
                    let other = index.get(&c.i).copied();
                    snapshot.add_body_contact(c.j, (other, c.i), c.normal_force);
                }
                _ => {}
            }
        }
        Ok(snapshot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(step: u64, particles: usize) -> Frame {
        let particles: Vec<Particle> = (0..particles)
            .map(|k| Particle {
                id: k as i64 + 1,
                radius: 0.5,
                position: [k as f64 * 0.999, 0.0, 0.5],
            })
            .collect();
        let contacts = (1..particles.len())
            .map(|k| StreamContact {
                i: k as i64 + 1,
                j: k as i64,
                kind: StreamKind::Particle,
                normal: [1.0, 0.0, 0.0],
                overlap: 1e-3,
                normal_force: step as f64 + k as f64,
                tangential_force: 0.1,
                force: [step as f64 + k as f64, 0.1, 0.0],
                point: [k as f64 - 0.5, 0.0, 0.5],
            })
            .chain([StreamContact {
                i: 1,
                j: -1,
                kind: StreamKind::Base,
                normal: [0.0, 0.0, 1.0],
                overlap: 1e-4,
                normal_force: 1.0,
                tangential_force: 0.0,
                force: [0.0, 0.0, 1.0],
                point: [0.0, 0.0, 0.0],
            }])
            .collect();
        Frame {
            step,
            t: step as f64 * 1e-3,
            cycle: Some(step as f64 * 1e-4),
            particles,
            contacts,
        }
    }

    /// Writes `frames` as a stream and its index into a fresh directory.
    fn write(name: &str, frames: &[Frame]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("bnp-stream-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let (mut stream, mut index) = (header(STREAM_MAGIC), header(INDEX_MAGIC));
        for f in frames {
            let entry = IndexEntry {
                step: f.step,
                t: f.t,
                offset: stream.len() as u64,
            };
            encode_frame(f, &mut stream);
            index.extend(encode_index_entry(&entry));
        }
        let path = dir.join("contacts.bin");
        std::fs::write(&path, stream).unwrap();
        std::fs::write(dir.join("contacts.index"), index).unwrap();
        path
    }

    #[test]
    fn frames_read_back_as_written_with_or_without_the_index() {
        let frames = [frame(10, 5), frame(20, 7), frame(30, 3)];
        let path = write("roundtrip", &frames);
        for with_index in [true, false] {
            if !with_index {
                std::fs::remove_file(path.with_extension("index")).unwrap();
            }
            let mut reader = StreamReader::open(&path).unwrap();
            assert_eq!(reader.entries().len(), 3);
            assert_eq!(reader.lost_bytes, 0);
            for (k, f) in frames.iter().enumerate() {
                assert_eq!(&reader.read(k).unwrap(), f);
            }
        }
        let snapshot = frames[1].snapshot().unwrap();
        assert_eq!(snapshot.contacts.len(), 6, "the base contact is left out");
        assert_eq!(snapshot.contacts[0].normal_force, 21.0);
    }

    #[test]
    fn a_cut_off_frame_is_dropped_and_its_bytes_reported() {
        let frames = [frame(10, 5), frame(20, 7)];
        let path = write("truncated", &frames);
        let full = std::fs::metadata(&path).unwrap().len();
        let file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        file.set_len(full - 100).unwrap();
        let mut reader = StreamReader::open(&path).unwrap();
        assert_eq!(reader.entries().len(), 1);
        let second = FRAME_HEADER_BYTES + 7 * PARTICLE_BYTES + 7 * CONTACT_BYTES;
        assert_eq!(reader.lost_bytes, second - 100);
        assert_eq!(reader.read(0).unwrap(), frames[0]);
    }

    /// Writes a contact count of 2^62 into frame `k` of the stream at `path`.
    fn damage_contact_count(path: &Path, k: usize) {
        let offset = StreamReader::open(path).unwrap().entries()[k].offset as usize;
        let mut bytes = std::fs::read(path).unwrap();
        bytes[offset + 40..offset + 48].copy_from_slice(&(1u64 << 62).to_le_bytes());
        std::fs::write(path, &bytes).unwrap();
    }

    #[test]
    fn a_damaged_count_is_refused_or_dropped_before_anything_is_allocated() {
        // A frame the index names another after is damaged, not cut off: refused, naming it.
        let frames = [frame(10, 5), frame(20, 7), frame(30, 3)];
        let path = write("damaged", &frames);
        damage_contact_count(&path, 1);
        let err = StreamReader::open(&path).err().unwrap().to_string();
        assert!(err.contains("step 20") && err.contains("damaged"), "{err}");
        // Without the index the walk cannot tell damage from a cut: it stops at the frame and
        // reports every byte from there as lost (it allocated nothing for its count).
        std::fs::remove_file(path.with_extension("index")).unwrap();
        let mut reader = StreamReader::open(&path).unwrap();
        assert_eq!(reader.entries().len(), 1);
        let length = std::fs::metadata(&path).unwrap().len();
        assert_eq!(
            reader.lost_bytes,
            length - reader.entries()[0].offset - {
                FRAME_HEADER_BYTES + 5 * PARTICLE_BYTES + 5 * CONTACT_BYTES
            }
        );
        assert_eq!(reader.read(0).unwrap(), frames[0]);
        // The last frame damaged: read as cut off, the frames before it whole.
        let path = write("damaged-last", &frames);
        damage_contact_count(&path, 2);
        let reader = StreamReader::open(&path).unwrap();
        assert_eq!(reader.entries().len(), 2);
        assert!(reader.lost_bytes > 0);
    }

    #[test]
    fn another_version_or_a_foreign_file_is_refused() {
        let path = write("version", &[frame(10, 3)]);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[8..16].copy_from_slice(&7u64.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = StreamReader::open(&path).err().unwrap().to_string();
        assert!(
            err.contains("version 7") && err.contains("version 1"),
            "{err}"
        );
        std::fs::write(&path, b"id,x,y\n1,2,3\n").unwrap();
        let err = StreamReader::open(&path).err().unwrap().to_string();
        assert!(err.contains("not a bnp contact stream"), "{err}");
    }
}

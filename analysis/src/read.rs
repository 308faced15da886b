//! Snapshot readers: bnp's `particles_*.csv` + `contacts_*.csv`, and LAMMPS `dump custom`
//! (particles, columns found by header name) + `dump local` (contacts, columns given by a
//! column map because a local dump names them only `c_ID[k]`).

use crate::snapshot::{AnalysisError, Snapshot};
use crate::Particle;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Default column map of a LAMMPS local dump, matching
/// `dump local ... c_pl[1] c_pl[2] c_pf[1..8]` of `compute property/local patom1 patom2` and
/// `compute pair/local dist force fx fy fz p1 p2 p3` (the sample and bnp's exported decks).
pub const DEFAULT_LAMMPS_COLUMNS: &str = "id1,id2,dist,fn,fx,fy,fz,ftx,fty,ftz";

/// Names a column of a local dump may be mapped to; `_` skips a column.
const LAMMPS_COLUMN_NAMES: [&str; 10] = [
    "id1", "id2", "dist", "fn", "fx", "fy", "fz", "ftx", "fty", "ftz",
];

pub(crate) fn format_error(path: &Path, line: usize, message: impl Into<String>) -> AnalysisError {
    AnalysisError::Format {
        path: path.to_owned(),
        line,
        message: message.into(),
    }
}

pub(crate) fn parse_number(
    path: &Path,
    line: usize,
    column: &str,
    text: &str,
) -> Result<f64, AnalysisError> {
    let value: f64 = text.trim().parse().map_err(|_| {
        format_error(
            path,
            line,
            format!("column `{column}`: `{text}` is not a number"),
        )
    })?;
    if !value.is_finite() {
        return Err(format_error(
            path,
            line,
            format!("column `{column}`: value must be finite, got `{text}`"),
        ));
    }
    Ok(value)
}

pub(crate) fn parse_id(
    path: &Path,
    line: usize,
    column: &str,
    text: &str,
) -> Result<i64, AnalysisError> {
    let value = parse_number(path, line, column, text)?;
    if value.fract() != 0.0 {
        return Err(format_error(
            path,
            line,
            format!("column `{column}`: `{text}` is not an integer id"),
        ));
    }
    Ok(value as i64)
}

/// Index of particles by id.
fn id_index(particles: &[Particle], path: &Path) -> Result<HashMap<i64, usize>, AnalysisError> {
    let mut index = HashMap::with_capacity(particles.len());
    for (k, p) in particles.iter().enumerate() {
        if index.insert(p.id, k).is_some() {
            return Err(format_error(
                path,
                0,
                format!("particle id {} appears twice", p.id),
            ));
        }
    }
    Ok(index)
}

/// The `contacts_<time>.csv` beside a bnp `particles_<time>.csv`.
pub fn bnp_contacts_path(particles: &Path) -> Option<PathBuf> {
    let name = particles.file_name()?.to_str()?;
    let time = name.strip_prefix("particles_")?;
    Some(particles.with_file_name(format!("contacts_{time}")))
}

/// Reads a bnp snapshot: particle-particle contacts with fn > 0 and, where the file has the
/// `overlap` column, overlap > 0 are kept (the LAMMPS reader's definition of a contact: two
/// touching particles pushing each other apart). The pair is checked to be one state: file
/// stems that name different times, or contacts between particles that are not touching at
/// the particles' positions (files of different runs or times), are refused.
pub fn read_bnp(particles_path: &Path, contacts_path: &Path) -> Result<Snapshot, AnalysisError> {
    check_stems(particles_path, contacts_path)?;
    let mut snapshot = Snapshot::default();
    let rows = read_csv(particles_path, &["id", "x", "y", "z", "radius"], &[])?;
    for (line, row) in rows {
        let number = |k: usize, name: &str| parse_number(particles_path, line, name, &row[k]);
        snapshot.particles.push(Particle {
            id: parse_id(particles_path, line, "id", &row[0])?,
            radius: number(4, "radius")?,
            position: [number(1, "x")?, number(2, "y")?, number(3, "z")?],
        });
    }
    let index = id_index(&snapshot.particles, particles_path)?;
    let rows = read_csv(
        contacts_path,
        &["i", "j", "kind", "px", "py", "pz", "fn"],
        &["overlap"],
    )?;
    for (line, row) in rows {
        if row[2] == "body" {
            // j is a rigid body's id; i a particle's, or another body's.
            let (i, j) = (
                parse_id(contacts_path, line, "i", &row[0])?,
                parse_id(contacts_path, line, "j", &row[1])?,
            );
            let normal_force = parse_number(contacts_path, line, "fn", &row[6])?;
            if normal_force > 0.0 {
                snapshot.add_body_contact(j, (index.get(&i).copied(), i), normal_force);
            }
            continue;
        }
        if row[2] != "particle" {
            continue;
        }
        let lookup = |k: usize, name: &str| -> Result<usize, AnalysisError> {
            let id = parse_id(contacts_path, line, name, &row[k])?;
            index.get(&id).copied().ok_or_else(|| {
                format_error(
                    contacts_path,
                    line,
                    format!(
                        "column `{name}`: particle id {id} is not in {}",
                        particles_path.display()
                    ),
                )
            })
        };
        let (i, j) = (lookup(0, "i")?, lookup(1, "j")?);
        let normal_force = parse_number(contacts_path, line, "fn", &row[6])?;
        let point = [
            parse_number(contacts_path, line, "px", &row[3])?,
            parse_number(contacts_path, line, "py", &row[4])?,
            parse_number(contacts_path, line, "pz", &row[5])?,
        ];
        let touching =
            row[7].is_empty() || parse_number(contacts_path, line, "overlap", &row[7])? > 0.0;
        if normal_force > 0.0 && touching {
            snapshot.contacts.push(crate::Contact {
                i,
                j,
                normal_force,
                point,
            });
        }
    }
    check_contacts_touch(&snapshot, particles_path, contacts_path)?;
    Ok(snapshot)
}

/// The time in a snapshot file's name (`particles_<time>.csv`, `contacts_<time>.csv`).
fn snapshot_time(path: &Path) -> Option<&str> {
    let name = path.file_name()?.to_str()?;
    let rest = name
        .strip_prefix("particles_")
        .or_else(|| name.strip_prefix("contacts_"))?;
    rest.strip_suffix(".csv")
}

fn check_stems(particles: &Path, contacts: &Path) -> Result<(), AnalysisError> {
    match (snapshot_time(particles), snapshot_time(contacts)) {
        (Some(a), Some(b)) if a != b => Err(AnalysisError::Usage(format!(
            "{} is at time {a} but {} at {b}: give the particles and contacts of one snapshot",
            particles.display(),
            contacts.display()
        ))),
        _ => Ok(()),
    }
}

/// Contacts whose particles are apart by more than a tenth of the smaller radius cannot be of
/// this state. An engine records a contact from the state of its own step, so a few may lag;
/// more than 1% means the files come from different times or runs.
fn check_contacts_touch(
    snapshot: &Snapshot,
    particles: &Path,
    contacts: &Path,
) -> Result<(), AnalysisError> {
    let apart: Vec<&crate::Contact> = snapshot
        .contacts
        .iter()
        .filter(|c| {
            let (a, b) = (&snapshot.particles[c.i], &snapshot.particles[c.j]);
            let d = (0..3)
                .map(|k| (a.position[k] - b.position[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            d > a.radius + b.radius + 0.1 * a.radius.min(b.radius)
        })
        .collect();
    if apart.len() as f64 > 0.01 * snapshot.contacts.len() as f64 {
        let c = apart[0];
        return Err(AnalysisError::Usage(format!(
            "{} of the {} contacts in {} join particles that are not touching in {} (e.g. ids {} and {}): the files are from different runs or times; give the particles and contacts of one snapshot",
            apart.len(),
            snapshot.contacts.len(),
            contacts.display(),
            particles.display(),
            snapshot.particles[c.i].id,
            snapshot.particles[c.j].id
        )));
    }
    Ok(())
}

/// A trimming CSV reader of `path` and its header.
fn csv_reader(
    path: &Path,
) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord), AnalysisError> {
    let file = std::fs::File::open(path).map_err(|source| AnalysisError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file);
    let headers = reader
        .headers()
        .map_err(|e| format_error(path, 1, format!("unreadable header: {e}")))?
        .clone();
    Ok((reader, headers))
}

/// Whether a CSV file is a bnp particle snapshot (an `id` column) rather than a contact one
/// (`i` and `j`), from its header.
fn is_particle_file(path: &Path) -> Result<bool, AnalysisError> {
    let (_, headers) = csv_reader(path)?;
    let has = |name: &str| headers.iter().any(|h| h == name);
    match (has("id"), has("i") && has("j")) {
        (true, false) => Ok(true),
        (false, true) => Ok(false),
        _ => Err(format_error(
            path,
            1,
            "neither a particle snapshot (an `id` column) nor a contact one (`i`, `j` columns)",
        )),
    }
}

/// Reads the named columns of a CSV file, and the `optional` ones (empty where absent);
/// returns (line number, fields) per row.
pub(crate) fn read_csv(
    path: &Path,
    columns: &[&str],
    optional: &[&str],
) -> Result<Vec<(usize, Vec<String>)>, AnalysisError> {
    let (mut reader, headers) = csv_reader(path)?;
    let positions: Vec<Option<usize>> = columns
        .iter()
        .map(|name| {
            headers
                .iter()
                .position(|h| h == *name)
                .ok_or_else(|| format_error(path, 1, format!("missing column `{name}`")))
        })
        .collect::<Result<Vec<usize>, _>>()?
        .into_iter()
        .map(Some)
        .chain(
            optional
                .iter()
                .map(|name| headers.iter().position(|h| h == *name)),
        )
        .collect();
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            format_error(path, line, format!("malformed row (truncated file?): {e}"))
        })?;
        let line = record.position().map_or(0, |p| p.line() as usize);
        rows.push((
            line,
            positions
                .iter()
                .map(|k| k.and_then(|k| record.get(k)).unwrap_or("").to_string())
                .collect(),
        ));
    }
    Ok(rows)
}

/// One timestep of a LAMMPS dump file.
#[derive(Debug, Clone)]
pub struct DumpFrame {
    /// The step of the frame (`ITEM: TIMESTEP`).
    pub timestep: i64,
    /// `ITEM: ATOMS` (per-atom) or `ITEM: ENTRIES` (local).
    pub local: bool,
    /// Column names from the ATOMS/ENTRIES line.
    pub columns: Vec<String>,
    /// Rows with the line number of each.
    pub rows: Vec<(usize, Vec<f64>)>,
}

/// Parses every timestep of a LAMMPS text dump (`dump custom` or `dump local`).
pub fn read_lammps_dump(path: &Path) -> Result<Vec<DumpFrame>, AnalysisError> {
    let text = std::fs::read_to_string(path).map_err(|source| AnalysisError::Io {
        path: path.to_owned(),
        source,
    })?;
    let lines: Vec<&str> = text.lines().collect();
    let mut frames = Vec::new();
    let mut k = 0;
    let expect_item = |k: usize, item: &str| -> Result<(), AnalysisError> {
        match lines.get(k) {
            Some(l) if l.trim_start().starts_with(item) => Ok(()),
            Some(l) => Err(format_error(
                path,
                k + 1,
                format!("expected `{item}`, found `{l}`; not a LAMMPS text dump?"),
            )),
            None => Err(format_error(
                path,
                k + 1,
                format!("file ends where `{item}` was expected (truncated?)"),
            )),
        }
    };
    let value_line = |k: usize, what: &str| -> Result<&str, AnalysisError> {
        lines.get(k).copied().ok_or_else(|| {
            format_error(
                path,
                k + 1,
                format!("file ends before the {what} (truncated?)"),
            )
        })
    };
    while k < lines.len() {
        if lines[k].trim().is_empty() {
            k += 1;
            continue;
        }
        expect_item(k, "ITEM: TIMESTEP")?;
        let timestep = parse_id(path, k + 2, "TIMESTEP", value_line(k + 1, "timestep")?)?;
        let local = lines
            .get(k + 2)
            .is_some_and(|l| l.contains("NUMBER OF ENTRIES"));
        expect_item(
            k + 2,
            if local {
                "ITEM: NUMBER OF ENTRIES"
            } else {
                "ITEM: NUMBER OF ATOMS"
            },
        )?;
        let count = parse_id(path, k + 4, "count", value_line(k + 3, "row count")?)? as usize;
        expect_item(k + 4, "ITEM: BOX BOUNDS")?;
        let header_line = k + 8;
        let header_item = if local {
            "ITEM: ENTRIES"
        } else {
            "ITEM: ATOMS"
        };
        expect_item(header_line, header_item)?;
        let columns: Vec<String> = lines[header_line].trim_start()[header_item.len()..]
            .split_whitespace()
            .map(String::from)
            .collect();
        let mut rows = Vec::with_capacity(count);
        for r in 0..count {
            let n = header_line + 1 + r;
            let Some(line) = lines.get(n) else {
                return Err(format_error(
                    path,
                    n + 1,
                    format!(
                        "truncated: timestep {timestep} promises {count} rows, the file holds {r}"
                    ),
                ));
            };
            let fields: Vec<&str> = line.split_whitespace().collect();
            if fields.len() != columns.len() {
                return Err(format_error(
                    path,
                    n + 1,
                    format!(
                        "{} fields, the header names {} columns",
                        fields.len(),
                        columns.len()
                    ),
                ));
            }
            let values = fields
                .iter()
                .zip(&columns)
                .map(|(f, c)| parse_number(path, n + 1, c, f))
                .collect::<Result<_, _>>()?;
            rows.push((n + 1, values));
        }
        frames.push(DumpFrame {
            timestep,
            local,
            columns,
            rows,
        });
        k = header_line + 1 + count;
    }
    if frames.is_empty() {
        return Err(format_error(path, 1, "no timestep found"));
    }
    Ok(frames)
}

/// Parses a column map such as `id1,id2,dist,fn,fx,fy,fz,ftx,fty,ftz` (`_` skips a column).
pub fn parse_column_map(map: &str) -> Result<Vec<String>, AnalysisError> {
    let names: Vec<String> = map.split(',').map(|s| s.trim().to_string()).collect();
    for name in &names {
        if name != "_" && !LAMMPS_COLUMN_NAMES.contains(&name.as_str()) {
            return Err(AnalysisError::Usage(format!(
                "--lammps-columns: unknown name `{name}`; allowed: {} and _ to skip",
                LAMMPS_COLUMN_NAMES.join(",")
            )));
        }
    }
    for required in ["id1", "id2"] {
        if !names.iter().any(|n| n == required) {
            return Err(AnalysisError::Usage(format!(
                "--lammps-columns must name `{required}`"
            )));
        }
    }
    let has_vector = ["fx", "fy", "fz"]
        .iter()
        .all(|c| names.iter().any(|n| n == c));
    if !has_vector && !names.iter().any(|n| n == "fn") {
        return Err(AnalysisError::Usage(
            "--lammps-columns must name `fn` or all of `fx,fy,fz`".into(),
        ));
    }
    Ok(names)
}

/// Picks the frame at `step`, or the last one.
pub(crate) fn pick_frame<'a>(
    frames: &'a [DumpFrame],
    step: Option<i64>,
    path: &Path,
) -> Result<&'a DumpFrame, AnalysisError> {
    match step {
        None => Ok(frames.last().expect("at least one frame")),
        Some(s) => frames.iter().find(|f| f.timestep == s).ok_or_else(|| {
            let have: Vec<String> = frames.iter().map(|f| f.timestep.to_string()).collect();
            AnalysisError::Usage(format!(
                "{}: no timestep {s}; it holds {}",
                path.display(),
                have.join(", ")
            ))
        }),
    }
}

/// Reads a LAMMPS pair: the two files in either order (recognised by their `ITEM:` headers),
/// timestep `step` (default: the last), local-dump columns named by `column_map`. Contacts
/// are pairs that overlap with a positive normal force; the normal force is the force vector
/// projected on the branch vector when `fx,fy,fz` are mapped, else the `fn` column.
pub fn read_lammps(
    first: &Path,
    second: &Path,
    column_map: &str,
    step: Option<i64>,
) -> Result<Snapshot, AnalysisError> {
    let names = parse_column_map(column_map)?;
    let (a, b) = (read_lammps_dump(first)?, read_lammps_dump(second)?);
    let ((atoms, atoms_path), (local, local_path)) = match (a[0].local, b[0].local) {
        (false, true) => ((a, first), (b, second)),
        (true, false) => ((b, second), (a, first)),
        _ => {
            return Err(AnalysisError::Usage(format!(
                "need one `dump custom` (ITEM: ATOMS) and one `dump local` (ITEM: ENTRIES); got {} and {}",
                first.display(),
                second.display()
            )))
        }
    };
    let atoms_frame = pick_frame(&atoms, step, atoms_path)?;
    let local_frame = pick_frame(
        &local,
        Some(step.unwrap_or(atoms_frame.timestep)),
        local_path,
    )?;

    let column = |name: &str| -> Result<usize, AnalysisError> {
        atoms_frame
            .columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| {
                format_error(
                    atoms_path,
                    0,
                    format!("the ATOMS header has no `{name}` column (needs id, radius, x, y, z)"),
                )
            })
    };
    let (id, radius, x, y, z) = (
        column("id")?,
        column("radius")?,
        column("x")?,
        column("y")?,
        column("z")?,
    );
    let mut snapshot = Snapshot::default();
    for (_, row) in &atoms_frame.rows {
        snapshot.particles.push(Particle {
            id: row[id] as i64,
            radius: row[radius],
            position: [row[x], row[y], row[z]],
        });
    }
    let index = id_index(&snapshot.particles, atoms_path)?;

    if names.len() != local_frame.columns.len() {
        return Err(AnalysisError::Usage(format!(
            "--lammps-columns names {} columns but {} has {} ({})",
            names.len(),
            local_path.display(),
            local_frame.columns.len(),
            local_frame.columns.join(" ")
        )));
    }
    let mapped = |name: &str| names.iter().position(|n| n == name);
    let (id1, id2) = (
        mapped("id1").expect("checked"),
        mapped("id2").expect("checked"),
    );
    let vector = match (mapped("fx"), mapped("fy"), mapped("fz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let fn_column = mapped("fn");
    for (line, row) in &local_frame.rows {
        let lookup = |k: usize| -> Result<usize, AnalysisError> {
            let id = row[k] as i64;
            index.get(&id).copied().ok_or_else(|| {
                format_error(
                    local_path,
                    *line,
                    format!(
                        "column {} (`{}`): atom id {id} is not in {}",
                        k + 1,
                        names[k],
                        atoms_path.display()
                    ),
                )
            })
        };
        let (i, j) = (lookup(id1)?, lookup(id2)?);
        let normal_force = match (vector, fn_column) {
            (Some([fx, fy, fz]), _) => {
                let (p, q) = (
                    snapshot.particles[i].position,
                    snapshot.particles[j].position,
                );
                let branch = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                let length = crate::snapshot::distance(p, q);
                (row[fx] * branch[0] + row[fy] * branch[1] + row[fz] * branch[2]) / length
            }
            (None, Some(k)) => row[k],
            (None, None) => unreachable!("the column map is checked"),
        };
        if let Some(contact) = snapshot.contact_from_geometry(i, j, normal_force) {
            snapshot.contacts.push(contact);
        }
    }
    Ok(snapshot)
}

/// Reads whatever the command line names: a bnp `particles_*.csv` (its contacts file found
/// beside it) or both bnp files, or the two LAMMPS dumps.
pub fn read_snapshot(
    paths: &[PathBuf],
    format: Format,
    column_map: &str,
    step: Option<i64>,
) -> Result<Snapshot, AnalysisError> {
    match (format, paths) {
        (Format::Lammps, [a, b]) => read_lammps(a, b, column_map, step),
        (Format::Lammps, _) => Err(AnalysisError::Usage(
            "LAMMPS input is two files: the `dump custom` and the `dump local`".into(),
        )),
        (Format::Bnp, [particles]) => {
            let contacts = bnp_contacts_path(particles).ok_or_else(|| {
                AnalysisError::Usage(format!(
                    "{}: expected a particles_<time>.csv (or give both files)",
                    particles.display()
                ))
            })?;
            read_bnp(particles, &contacts)
        }
        (Format::Bnp, [a, b]) => match (is_particle_file(a)?, is_particle_file(b)?) {
            (true, false) => read_bnp(a, b),
            (false, true) => read_bnp(b, a),
            (both, _) => Err(AnalysisError::Usage(format!(
                "{} and {} are both {} snapshots: give one particle file and one contact file",
                a.display(),
                b.display(),
                if both { "particle" } else { "contact" }
            ))),
        },
        (Format::Bnp, _) => Err(AnalysisError::Usage(
            "a bnp snapshot is its particles_<time>.csv, or that and contacts_<time>.csv".into(),
        )),
    }
}

/// Input format of `bnp analyze`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A bnp snapshot: `particles_T.csv` and `contacts_T.csv`.
    Bnp,
    /// A LAMMPS dump pair: `dump custom` of the atoms and `dump local` of the pairs.
    Lammps,
}

impl Format {
    /// Guesses the format from the first file: LAMMPS dumps begin with `ITEM:`.
    pub fn detect(path: &Path) -> Result<Format, AnalysisError> {
        use std::io::Read;
        let mut start = [0u8; 64];
        let read = std::fs::File::open(path)
            .and_then(|mut f| f.read(&mut start))
            .map_err(|source| AnalysisError::Io {
                path: path.to_owned(),
                source,
            })?;
        let text = String::from_utf8_lossy(&start[..read]);
        Ok(if text.trim_start().starts_with("ITEM:") {
            Format::Lammps
        } else {
            Format::Bnp
        })
    }
}

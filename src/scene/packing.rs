//! Packing CSV: `id,species,x,y,z,radius` and optionally `vx,vy,vz,wx,wy,wz`
//! (d0, t0 units; z from the base's rest position).

use super::SceneError;
use rapier3d_f64::math::Vector;
use std::path::Path;
use std::sync::Arc;

/// One particle of an initial configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedParticle {
    /// The particle's id (kept in every output).
    pub id: i64,
    /// Its species' name (one allocation per species, shared by its particles: a name per
    /// particle was a sixth of a loaded million-sphere scene).
    pub species: Arc<str>,
    /// Centre, d0.
    pub position: Vector,
    /// Radius, d0.
    pub radius: f64,
    /// Velocity, d0/t0.
    pub velocity: Vector,
    /// Angular velocity, 1/t0.
    pub spin: Vector,
}

const REQUIRED: [&str; 6] = ["id", "species", "x", "y", "z", "radius"];
const OPTIONAL: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

/// Reads a packing file; every error names the file, line and column.
pub fn read_packing(path: &Path) -> Result<Vec<PackedParticle>, SceneError> {
    let err = |message: String| SceneError::Packing {
        path: path.to_owned(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| {
        err(format!(
            "{e}; check `packing.file` (paths are relative to the scene file)"
        ))
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file);
    let headers = reader
        .headers()
        .map_err(|e| err(format!("unreadable header: {e}")))?
        .clone();
    let column = |name: &str| headers.iter().position(|h| h == name);
    for h in headers.iter() {
        if !REQUIRED.contains(&h) && !OPTIONAL.contains(&h) {
            return Err(err(format!(
                "unknown column `{h}`; allowed: {} and optionally {}",
                REQUIRED.join(","),
                OPTIONAL.join(",")
            )));
        }
    }
    let required: Vec<usize> = REQUIRED
        .iter()
        .map(|name| {
            column(name).ok_or_else(|| {
                err(format!(
                    "missing column `{name}`; the header must hold {}",
                    REQUIRED.join(",")
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    let optional: Vec<Option<usize>> = OPTIONAL.iter().map(|name| column(name)).collect();

    let mut particles = Vec::new();
    // Each species name once: its particles share it.
    let mut names: Vec<Arc<str>> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| err(format!("malformed row: {e}")))?;
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        let number = |index: usize, name: &str| -> Result<f64, SceneError> {
            let text = record.get(index).unwrap_or("");
            let value: f64 = text.parse().map_err(|_| {
                err(format!(
                    "line {line}, column `{name}`: `{text}` is not a number"
                ))
            })?;
            if !value.is_finite() {
                return Err(err(format!(
                    "line {line}, column `{name}`: value must be finite, got {text}"
                )));
            }
            Ok(value)
        };
        let id_text = record.get(required[0]).unwrap_or("");
        let id: i64 = id_text.parse().map_err(|_| {
            err(format!(
                "line {line}, column `id`: `{id_text}` is not an integer"
            ))
        })?;
        let optional_vector = |k: usize| -> Result<Vector, SceneError> {
            let mut v = [0.0; 3];
            for (c, slot) in v.iter_mut().enumerate() {
                if let Some(index) = optional[k + c] {
                    *slot = number(index, OPTIONAL[k + c])?;
                }
            }
            Ok(Vector::new(v[0], v[1], v[2]))
        };
        let name = record.get(required[1]).unwrap_or("");
        let known = names.iter().position(|known| &**known == name);
        let k = known.unwrap_or_else(|| {
            names.push(name.into());
            names.len() - 1
        });
        particles.push(PackedParticle {
            id,
            species: names[k].clone(),
            position: Vector::new(
                number(required[2], "x")?,
                number(required[3], "y")?,
                number(required[4], "z")?,
            ),
            radius: number(required[5], "radius")?,
            velocity: optional_vector(0)?,
            spin: optional_vector(3)?,
        });
    }
    if particles.is_empty() {
        return Err(err("holds no particles".into()));
    }
    Ok(particles)
}

/// Writes a packing file with velocities and spins, readable by [`read_packing`].
pub fn write_packing(path: &Path, particles: &[PackedParticle]) -> std::io::Result<()> {
    let mut writer = csv::Writer::from_path(path)?;
    writer.write_record(REQUIRED.iter().chain(OPTIONAL.iter()))?;
    for p in particles {
        let v = [p.velocity, p.spin];
        let mut row = vec![p.id.to_string(), p.species.to_string()];
        row.extend(
            [p.position.x, p.position.y, p.position.z, p.radius]
                .iter()
                .map(|x| format!("{x:.17e}")),
        );
        row.extend(
            v.iter()
                .flat_map(|w| [w.x, w.y, w.z])
                .map(|x| format!("{x:.17e}")),
        );
        writer.write_record(&row)?;
    }
    writer.flush()
}

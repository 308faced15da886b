//! The analysed data: particle centres and radii, and particle-particle contacts.

use std::path::PathBuf;

/// A sphere of the snapshot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Id in the source file.
    pub id: i64,
    /// Radius, d0.
    pub radius: f64,
    /// Centre, d0.
    pub position: [f64; 3],
}

/// A particle-particle contact (walls are not nodes of the network).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Index of the first particle in [`Snapshot::particles`].
    pub i: usize,
    /// Index of the second particle.
    pub j: usize,
    /// Normal force, m0 g (positive = compressive).
    pub normal_force: f64,
    /// Contact point, d0.
    pub point: [f64; 3],
}

/// A pushing contact of a rigid body (a DEM code's clump or shaped grain) with a particle
/// or another body: the body is a node of the force networks, counted apart from the
/// particles (it is in none of the particle-based statistics: PDF, correlation, MST).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyContact {
    /// Index of the body in [`Snapshot::bodies`].
    pub body: usize,
    /// The particle it touches (index in [`Snapshot::particles`]), or None for another body.
    pub particle: Option<usize>,
    /// The other body, for a body-body contact.
    pub other_body: Option<usize>,
    /// Normal force, m0 g (positive = compressive).
    pub normal_force: f64,
}

/// Particles and their contacts at one instant.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Every particle; contacts refer to them by index.
    pub particles: Vec<Particle>,
    /// Particle-particle contacts with overlap > 0 and normal force > 0.
    pub contacts: Vec<Contact>,
    /// The ids of the rigid bodies among the particles (empty: none).
    pub bodies: Vec<i64>,
    /// Their pushing contacts.
    pub body_contacts: Vec<BodyContact>,
}

/// Errors reading or analysing a snapshot; each names the file, line and column.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("cannot read {path}: {source}")]
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("{path}, line {line}: {message}")]
    /// A file's content is not what it should be.
    Format {
        /// The file.
        path: PathBuf,
        /// Line of the problem, from 1.
        line: usize,
        /// What is wrong and what is expected.
        message: String,
    },
    #[error("{0}")]
    /// The request itself cannot be met (an option, a pairing of files).
    Usage(String),
    #[error("cannot write {path}: {message}")]
    /// An output could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

pub(crate) fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    distance_sq(a, b).sqrt()
}

pub(crate) fn distance_sq(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

impl Snapshot {
    /// Adds a pushing contact of body `body_id` with `other`: a particle's index, or (None)
    /// the body `other_id`. A body is numbered the first time a contact names it.
    pub fn add_body_contact(
        &mut self,
        body_id: i64,
        (other, other_id): (Option<usize>, i64),
        normal_force: f64,
    ) {
        let mut index_of = |id: i64| match self.bodies.iter().position(|&b| b == id) {
            Some(k) => k,
            None => {
                self.bodies.push(id);
                self.bodies.len() - 1
            }
        };
        let body = index_of(body_id);
        let other_body = other.is_none().then(|| index_of(other_id));
        self.body_contacts.push(BodyContact {
            body,
            particle: other,
            other_body,
            normal_force,
        });
    }

    /// Builds the contact list from candidate pairs with a force: keeps pairs whose spheres
    /// overlap (recovered from geometry) and whose normal force is positive. The contact point
    /// is the middle of the overlap on the line of centres.
    pub fn contact_from_geometry(&self, i: usize, j: usize, normal_force: f64) -> Option<Contact> {
        let (p, q) = (&self.particles[i], &self.particles[j]);
        let d = distance(p.position, q.position);
        let overlap = p.radius + q.radius - d;
        if !(overlap > 0.0 && normal_force > 0.0) {
            return None;
        }
        let along = q.radius - overlap / 2.0;
        let point =
            std::array::from_fn(|k| q.position[k] + (p.position[k] - q.position[k]) / d * along);
        Some(Contact {
            i,
            j,
            normal_force,
            point,
        })
    }

    /// Mean number of particle-particle contacts per particle.
    pub fn coordination(&self) -> f64 {
        2.0 * self.contacts.len() as f64 / self.particles.len().max(1) as f64
    }

    /// Mean normal force over the contacts, m0 g.
    pub fn mean_normal_force(&self) -> f64 {
        self.contacts.iter().map(|c| c.normal_force).sum::<f64>()
            / self.contacts.len().max(1) as f64
    }
}

//! What a step reports: a cheap summary every step, and per-contact records on request.

use super::guards::DeepestContact;
use rapier3d_f64::math::Vector;

/// What a contact touches besides particle i.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactKind {
    /// Another particle.
    Particle,
    /// The cylinder wall.
    Wall,
    /// The base.
    Base,
    /// A boundary of the scene's `[[boundary]]` list: the record's `j` is -(index + 1).
    Boundary,
    /// A `[[body]]`: the record's `j` is the body's id, -1,000,000 - its index
    /// ([`crate::engine::body_id`]); a body's own contacts have its id as `i` (with the kind
    /// of what it touches: a boundary's, or `Body` for another body).
    Body,
}

impl ContactKind {
    /// The kind's name in contact records (`particle`, `wall`, `base`, or the boundary's
    /// name from `boundary_names`, the scene's `[[boundary]]` names in order, for a record
    /// with `j` = -(index + 1)).
    pub fn name(self, j: i64, boundary_names: &[String]) -> &str {
        match self {
            ContactKind::Particle => "particle",
            ContactKind::Wall => "wall",
            ContactKind::Base => "base",
            ContactKind::Body => "body",
            ContactKind::Boundary => usize::try_from(-j - 1)
                .ok()
                .and_then(|k| boundary_names.get(k))
                .map_or("boundary", String::as_str),
        }
    }
}

/// One contact's force at the current step (built only when asked for).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// Id of particle i.
    pub i: i64,
    /// Id of particle j, or [`crate::engine::WALL_ID`] / [`crate::engine::BASE_ID`].
    pub j: i64,
    /// What particle i touches.
    pub kind: ContactKind,
    /// Contact point (middle of the overlap), d0.
    pub point: Vector,
    /// Unit normal from j to i.
    pub normal: Vector,
    /// Overlap delta, d0.
    pub overlap: f64,
    /// Signed normal force along `normal`, m0 g (positive = repulsive).
    pub normal_force: f64,
    /// Magnitude of the tangential force, m0 g.
    pub tangential_force: f64,
    /// Total contact force on i, m0 g.
    pub force: Vector,
}

/// Counts and extremes of the last force evaluation, kept every step at no extra cost.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepSummary {
    /// Particle-particle contacts: touching pairs (overlap > 0) in `dem`; every particle pair
    /// rapier's solver holds (speculative ones included) in `impulse`.
    pub particle_contacts: usize,
    /// Particle-particle contacts that touch and push (overlap > 0 and F_n > 0): the contacts
    /// of the force-network analysis.
    pub repulsive_contacts: usize,
    /// Particle-wall contacts.
    pub wall_contacts: usize,
    /// Particle-base contacts.
    pub base_contacts: usize,
    /// Largest overlap of any contact, d0.
    pub max_overlap: f64,
    /// Vertical force of the base on the particles (sum of base contact forces), m0 g; equals
    /// the bed's weight when the bed rests on a still base and does not touch the wall.
    pub base_force_z: f64,
    /// The contact with the largest overlap relative to its smaller radius (the overlap guard).
    pub deepest: DeepestContact,
}

/// A particle pair that touches and pushes (overlap > 0 and F_n > 0) at the current step: an
/// edge of the force networks, without the rest of its record (built when only the networks,
/// the strong subnetwork or the PDF are due, so an every-step analysis stays cheap).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushingPair {
    /// Indices into the engine's particles (the order of [`crate::engine::ParticleSet`]).
    pub i: u32,
    /// The other particle's index.
    pub j: u32,
    /// Normal force, m0 g.
    pub normal_force: f64,
}

/// How much the next steps report of each contact; each level includes the ones below.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum Recording {
    /// The step summary only.
    #[default]
    Off,
    /// The pushing particle pairs.
    PushingPairs,
    /// Full records of every contact, particle and boundary.
    Full,
}

impl Recording {
    /// This level if `due`, else `Off`.
    pub fn when(self, due: bool) -> Recording {
        if due {
            self
        } else {
            Recording::Off
        }
    }
}

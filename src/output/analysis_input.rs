//! Hands the engine's state to the analysis crate in memory (the same data the snapshot CSV
//! files carry).

use crate::engine::ParticleSet;
use crate::engine::{ContactKind, ContactRecord};
use bnp_analysis::{Contact, Particle, Snapshot};

/// Particles and the particle-particle contacts with F_n > 0 of `records`.
pub fn analysis_snapshot(particles: &ParticleSet, records: &[ContactRecord]) -> Snapshot {
    let index = particles.index_by_id();
    // Sized for every record up front: grown push by push, it was copied a dozen times.
    let mut contacts = Vec::with_capacity(records.len());
    contacts.extend(
        records
            .iter()
            .filter(|r| r.kind == ContactKind::Particle && r.normal_force > 0.0)
            .map(|r| Contact {
                i: index.of(r.i),
                j: index.of(r.j),
                normal_force: r.normal_force,
                point: [r.point.x, r.point.y, r.point.z],
            }),
    );
    let mut snapshot = Snapshot {
        particles: (0..particles.len())
            .map(|i| {
                let x = particles.position[i];
                Particle {
                    id: particles.ids[i],
                    radius: particles.radius[i],
                    position: [x.x, x.y, x.z],
                }
            })
            .collect(),
        contacts,
        ..Snapshot::default()
    };
    // A body's pushing contacts (j the body; i a particle, or another body): the body is a
    // node of the networks.
    for r in records {
        if r.kind == ContactKind::Body && r.normal_force > 0.0 {
            let other = index.get(r.i);
            snapshot.add_body_contact(r.j, (other, r.i), r.normal_force);
        }
    }
    snapshot
}

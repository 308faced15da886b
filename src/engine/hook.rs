//! Where the contact law meets rapier's solver (`impulse` mode): the [`PhysicsHooks`] that
//! gives each contact manifold the law's material. (`dem` mode applies the law itself and
//! needs rapier only for its broad-phase tree: `engine/pairs.rs`.)

use super::world::BOUNDARY_TAG;
use crate::contact::law::{elastic_normal_force, restitution, LawParams};
use rapier3d_f64::prelude::*;

/// One kind of contact (particle-particle, or particle-container) as rapier's solver sees it.
#[derive(Debug, Clone, Copy)]
pub struct SolverMaterial {
    pub law: LawParams,
    /// (2 pi f)^2 of rapier's softness for this kind of contact: the solver's implied
    /// stiffness for a pair of projected mass m is m times this.
    pub omega_sq: f64,
}

/// `impulse` mode: rapier's solver resolves every contact, and this hook gives each manifold
/// the law's material. Friction is mu (or mu_wall), restitution the pair's e_n from Eq. 9
/// with its own m_eff, and the stiffness is mapped per pair by rescaling the penetration the
/// solver sees: rapier's soft contact rests where m_eff omega^2 |dist| balances the load, so
/// handing it |dist'| = F_elastic(delta) / (m_eff omega^2) makes it rest where the law's spring
/// would, for any kn, mass pair, and for the Hertzian law too.
pub struct ContactLawHook {
    pub mass: Vec<f64>,
    pub radius: Vec<f64>,
    pub particle: SolverMaterial,
    /// The paper container's walls and base.
    pub wall: SolverMaterial,
    /// A `[[boundary]]` scene's boundaries, in its order.
    pub boundaries: Vec<SolverMaterial>,
}

impl PhysicsHooks for ContactLawHook {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let tag1 = context.colliders[context.collider1].user_data;
        let tag2 = context.colliders[context.collider2].user_data;
        let particle = |tag: u128| (tag < BOUNDARY_TAG).then_some(tag as usize);
        // A boundary's own law, or the container's.
        let wall = |tag: u128| {
            (tag.checked_sub(BOUNDARY_TAG))
                .and_then(|k| self.boundaries.get(k as usize))
                .unwrap_or(&self.wall)
        };
        let (material, effective_mass, hertz_length) = match (particle(tag1), particle(tag2)) {
            (Some(i), Some(j)) => (
                &self.particle,
                self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j]),
                self.radius[i] + self.radius[j],
            ),
            (Some(i), None) => (wall(tag2), self.mass[i], 2.0 * self.radius[i]),
            (None, Some(i)) => (wall(tag1), self.mass[i], 2.0 * self.radius[i]),
            (None, None) => return,
        };
        let Some(manifold) = context.rigid_mut() else {
            return;
        };
        let law = &material.law;
        *manifold.friction = law.mu;
        *manifold.restitution = restitution(law.kn, law.gamma_n, effective_mass);
        let solver_stiffness = effective_mass * material.omega_sq;
        for contact in manifold.solver_contacts.iter_mut() {
            if contact.dist < 0.0 {
                contact.dist =
                    -elastic_normal_force(law, -contact.dist, hertz_length) / solver_stiffness;
            }
        }
    }
}

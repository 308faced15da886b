//! Where the contact law meets rapier's solver (`impulse` mode): the [`PhysicsHooks`] that
//! gives each contact manifold the law's material. (`dem` mode applies the law itself and
//! needs rapier only for its broad-phase tree: `engine/pairs.rs`.)

use super::world::Tagged;
use crate::body::LawOverrides;
use crate::contact::law::{elastic_normal_force, restitution, LawParams};
use rapier3d_f64::prelude::*;

/// What the hook needs of a rigid body (design §15) to give its contacts the law.
#[derive(Debug, Clone)]
pub struct BodyMaterial {
    /// m0.
    pub mass: f64,
    /// Whether contacts move it (a fixed or driven body counts as infinitely heavy).
    pub free: bool,
    /// The diameter of the sphere of its volume, d0 (its Hertzian length).
    pub diameter: f64,
    /// Its law overrides.
    pub overrides: LawOverrides,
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
    /// (2 pi f)^2 of rapier's softness (one for every contact): the solver's implied
    /// stiffness for a pair of projected mass m is m times this.
    pub omega_sq: f64,
    /// `[contact]`'s law.
    pub particle: LawParams,
    /// The paper container's walls and base.
    pub wall: LawParams,
    /// A `[[boundary]]` scene's boundaries, in its order.
    pub boundaries: Vec<LawParams>,
    /// The scene's `[[body]]`s, in its order.
    pub bodies: Vec<BodyMaterial>,
}

impl ContactLawHook {
    /// A boundary's own law, or the container's.
    fn wall_law(&self, wall: Tagged) -> &LawParams {
        match wall {
            Tagged::Boundary(k) => &self.boundaries[k],
            _ => &self.wall,
        }
    }

    /// The law, m_eff and Hertzian length of a contact between two tagged colliders (None:
    /// between two walls).
    pub fn pair_law(&self, a: Tagged, b: Tagged) -> Option<(LawParams, f64, f64)> {
        use Tagged::{Body, Particle};
        let reduced = |m1: f64, m2: f64| m1 * m2 / (m1 + m2);
        Some(match (a, b) {
            (Particle(i), Particle(j)) => (
                self.particle,
                reduced(self.mass[i], self.mass[j]),
                self.radius[i] + self.radius[j],
            ),
            (Particle(i), Body(k)) | (Body(k), Particle(i)) => {
                let body = &self.bodies[k];
                let m = self.mass[i];
                (
                    body.overrides.applied_to(&self.particle),
                    if body.free { reduced(m, body.mass) } else { m },
                    self.radius[i] + 0.5 * body.diameter,
                )
            }
            (Body(k1), Body(k2)) => {
                let (b1, b2) = (&self.bodies[k1], &self.bodies[k2]);
                let effective_mass = match (b1.free, b2.free) {
                    (true, true) => reduced(b1.mass, b2.mass),
                    (true, false) => b1.mass,
                    (false, true) => b2.mass,
                    (false, false) => return None,
                };
                (
                    b1.overrides.or(&b2.overrides).applied_to(&self.particle),
                    effective_mass,
                    0.5 * (b1.diameter + b2.diameter),
                )
            }
            (Particle(i), wall) | (wall, Particle(i)) => {
                (*self.wall_law(wall), self.mass[i], 2.0 * self.radius[i])
            }
            (Body(k), wall) | (wall, Body(k)) => {
                let body = &self.bodies[k];
                (
                    body.overrides.applied_to(self.wall_law(wall)),
                    body.mass,
                    body.diameter,
                )
            }
            _ => return None,
        })
    }
}

impl PhysicsHooks for ContactLawHook {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let tag1 = Tagged::of(context.colliders[context.collider1].user_data);
        let tag2 = Tagged::of(context.colliders[context.collider2].user_data);
        let Some((law, effective_mass, hertz_length)) = self.pair_law(tag1, tag2) else {
            return;
        };
        let Some(manifold) = context.rigid_mut() else {
            return;
        };
        *manifold.friction = law.mu;
        *manifold.restitution = restitution(law.kn, law.gamma_n, effective_mass);
        let solver_stiffness = effective_mass * self.omega_sq;
        for contact in manifold.solver_contacts.iter_mut() {
            if contact.dist < 0.0 {
                contact.dist =
                    -elastic_normal_force(&law, -contact.dist, hertz_length) / solver_stiffness;
            }
        }
    }
}

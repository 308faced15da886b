//! The spring-dashpot law of Section II (Eqs. 1-8, Silbert et al. 2001), as pure functions.
//! One implementation serves particle-particle and particle-wall contacts: a wall is a body of
//! infinite mass and radius, so the caller passes m_eff = m_i and the wall's own velocity.
//! The update order follows LAMMPS `pair gran/hooke/history`: the shear history is advanced by
//! v_t dt, projected onto the current tangent plane, then truncated at the Coulomb limit.
//!
//! A leaf module: it knows nothing of scenes, rapier's world or the engines, so each equation
//! here can be read, tested and reused (by both modes, the time-step check and the benches) on
//! its own. Where each equation lives: Eq. 3 [`tangential_velocity`], Eq. 4 [`advance_history`],
//! Eq. 5 [`normal_force`], Eq. 6 with the Coulomb limit [`tangential_force`], Eq. 7's damping
//! [`damping_force`], Eq. 8 [`contact_torque`], Eq. 9 [`restitution`], Eq. 10 [`contact_time`].

use rapier3d_f64::math::Vector;

/// Parameters of one kind of contact (particle-particle, or particle-wall).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawParams {
    /// Normal stiffness kn, m0 g / d0.
    pub kn: f64,
    /// Tangential stiffness kt, m0 g / d0.
    pub kt: f64,
    /// Normal damping gamma_n, 1/t0.
    pub gamma_n: f64,
    /// Tangential damping gamma_t, 1/t0.
    pub gamma_t: f64,
    /// Coulomb coefficient mu.
    pub mu: f64,
    /// f(delta/d) = sqrt(delta/d) (Hertzian) instead of 1 (linear).
    pub hertz: bool,
    /// Clip the normal force at zero instead of letting the dashpot pull at the end of a contact.
    pub clip_attractive: bool,
}

impl LawParams {
    /// Whether tangential forces exist at all; when not, no history is kept and no torque arises.
    pub fn has_friction(&self) -> bool {
        self.mu > 0.0 && (self.kt > 0.0 || self.gamma_t > 0.0)
    }
}

/// Kinematics of one contact at the current state.
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics {
    /// Unit normal from j to i.
    pub normal: Vector,
    /// Overlap delta = a_i + a_j - |r_ij| (> 0 in contact), d0.
    pub overlap: f64,
    /// Length that scales the Hertzian factor: d = a_i + a_j, or 2 a_i for a wall.
    pub hertz_length: f64,
    /// m_eff = m_i m_j / (m_i + m_j), or m_i for a wall.
    pub effective_mass: f64,
    /// v_i - v_j (for a wall, v_i minus the wall's velocity).
    pub relative_velocity: Vector,
    /// a_i w_i + a_j w_j (for a wall, a_i w_i).
    pub rolling: Vector,
}

/// Force of one contact on particle i (the force on j is its opposite).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Signed normal force magnitude along the normal (positive pushes i away from j).
    pub normal_magnitude: f64,
    /// Normal force vector F_n, Eq. 5.
    pub normal: Vector,
    /// Tangential force vector F_t, Eq. 6 after Coulomb truncation.
    pub tangential: Vector,
}

impl ContactForce {
    /// F_n + F_t on particle i.
    pub fn total(&self) -> Vector {
        self.normal + self.tangential
    }
}

/// Relative tangential velocity at the contact point, Eq. 3:
/// v_t = v_ij - (v_ij . n) n - (a_i w_i + a_j w_j) x n.
#[inline]
pub fn tangential_velocity(k: &ContactKinematics) -> Vector {
    let v_n = k.relative_velocity.dot(k.normal) * k.normal;
    k.relative_velocity - v_n - k.rolling.cross(k.normal)
}

/// The Hertzian factor f(delta/d) of Eqs. 5-6.
#[inline]
fn hertz_factor(params: &LawParams, k: &ContactKinematics) -> f64 {
    if params.hertz {
        (k.overlap / k.hertz_length).sqrt()
    } else {
        1.0
    }
}

/// Eq. 4: advances the tangential history u_t by v_t dt and keeps it in the current tangent
/// plane (the rigid-rotation term), as LAMMPS does before the Coulomb check.
#[inline]
pub fn advance_history(shear: &mut Vector, v_t: Vector, normal: Vector, dt: f64) {
    *shear += v_t * dt;
    *shear -= shear.dot(normal) * normal;
}

/// Eq. 5: signed magnitude of the normal force along the normal (positive pushes i away from
/// j), f(delta/d) (kn delta - gamma_n m_eff v_n); clipped at zero when the law says so.
#[inline]
pub fn normal_force(params: &LawParams, k: &ContactKinematics) -> f64 {
    let v_normal = k.relative_velocity.dot(k.normal);
    let magnitude = hertz_factor(params, k)
        * (params.kn * k.overlap - params.gamma_n * k.effective_mass * v_normal);
    if params.clip_attractive && magnitude < 0.0 {
        0.0
    } else {
        magnitude
    }
}

/// Eq. 6 with the Coulomb limit: F_t = -f(delta/d) (kt u_t + gamma_t m_eff v_t), truncated at
/// mu |F_n|. When truncated, the history `shear` is rescaled so that the spring alone gives
/// |F_t| = mu |F_n| (sliding), as LAMMPS does.
#[inline]
pub fn tangential_force(
    params: &LawParams,
    k: &ContactKinematics,
    normal_magnitude: f64,
    v_t: Vector,
    shear: &mut Vector,
) -> Vector {
    let damping = params.gamma_t * k.effective_mass * v_t;
    let mut tangential = -hertz_factor(params, k) * (params.kt * *shear + damping);
    let limit = params.mu * normal_magnitude.abs();
    let magnitude = tangential.length();
    if magnitude > limit {
        let ratio = limit / magnitude;
        if params.kt > 0.0 {
            *shear = ratio * (*shear + damping / params.kt) - damping / params.kt;
        }
        tangential *= ratio;
    }
    tangential
}

/// Contact force of one step: Eq. 5, then Eqs. 3, 4 and 6, advancing the tangential history
/// `shear` by `dt`. `shear` must be zero at the first step of a contact; the caller forgets it
/// when the contact ends.
/// Always inlined: both the pair pass and the boundary pass call it per contact, and an outlined
/// copy costs the pair loop its call overhead.
#[inline(always)]
pub fn contact_force(
    params: &LawParams,
    k: &ContactKinematics,
    dt: f64,
    shear: &mut Vector,
) -> ContactForce {
    let normal_magnitude = normal_force(params, k);
    let normal = normal_magnitude * k.normal;
    if !params.has_friction() {
        return ContactForce {
            normal_magnitude,
            normal,
            tangential: Vector::ZERO,
        };
    }
    let v_t = tangential_velocity(k);
    advance_history(shear, v_t, k.normal, dt);
    ContactForce {
        normal_magnitude,
        normal,
        tangential: tangential_force(params, k, normal_magnitude, v_t, shear),
    }
}

/// Eq. 7's damping on a particle of velocity `velocity`: the background term -b v and, for
/// interstitial air (Section III A), -b_air (v - v_air) on the slip velocity against air moving
/// at `air_velocity`. Both coefficients in m0 sqrt(g/d0).
#[inline]
pub fn damping_force(background: f64, air: f64, velocity: Vector, air_velocity: Vector) -> Vector {
    -(background * velocity + air * (velocity - air_velocity))
}

/// Contact time of the linear spring-dashpot, Eq. 10: t_c = pi (kn/m_eff - gamma_n^2/4)^(-1/2).
/// For an overdamped pair (no bounce) the undamped half period pi sqrt(m_eff/kn) is returned,
/// which is still the time scale the step must resolve.
pub fn contact_time(kn: f64, gamma_n: f64, m_eff: f64) -> f64 {
    let omega_sq = kn / m_eff - gamma_n * gamma_n / 4.0;
    if omega_sq > 0.0 {
        std::f64::consts::PI / omega_sq.sqrt()
    } else {
        std::f64::consts::PI * (m_eff / kn).sqrt()
    }
}

/// Normal restitution of the linear spring-dashpot, Eq. 9: e_n = exp(-gamma_n t_c / 2).
pub fn restitution(kn: f64, gamma_n: f64, m_eff: f64) -> f64 {
    (-gamma_n * contact_time(kn, gamma_n, m_eff) / 2.0).exp()
}

/// Torque of a contact's tangential force on a particle of radius `a`, Eq. 8: -a n x F_t.
/// The same expression (with its own radius) holds for both particles of a pair.
#[inline]
pub fn contact_torque(radius: f64, normal: Vector, tangential: Vector) -> Vector {
    -radius * normal.cross(tangential)
}

/// Elastic part of the normal force, kn delta f(delta/d), m0 g: what the spring alone pushes
/// with at this overlap (the `impulse` mode maps it onto rapier's contact compliance).
pub fn elastic_normal_force(params: &LawParams, overlap: f64, hertz_length: f64) -> f64 {
    if params.hertz {
        params.kn * overlap * (overlap / hertz_length).sqrt()
    } else {
        params.kn * overlap
    }
}

/// Elastic energy stored in the normal spring: kn delta^2 / 2 (linear), or
/// (2/5) kn delta^(5/2) / sqrt(d) (Hertzian), whose derivative is Eq. 5's spring term.
pub fn normal_spring_energy(params: &LawParams, overlap: f64, hertz_length: f64) -> f64 {
    if overlap <= 0.0 {
        return 0.0;
    }
    if params.hertz {
        0.4 * params.kn * overlap.powf(2.5) / hertz_length.sqrt()
    } else {
        0.5 * params.kn * overlap * overlap
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The paper's particle-particle law (Table I), linear.
    pub(crate) fn params() -> LawParams {
        LawParams {
            kn: 2e5,
            kt: 2e5 * 2.0 / 7.0,
            gamma_n: 40.0,
            gamma_t: 20.0,
            mu: 0.5,
            hertz: false,
            clip_attractive: false,
        }
    }

    fn kinematics(v: Vector) -> ContactKinematics {
        ContactKinematics {
            normal: Vector::Z,
            overlap: 1e-3,
            hertz_length: 1.0,
            effective_mass: 0.5,
            relative_velocity: v,
            rolling: Vector::ZERO,
        }
    }

    #[test]
    fn sliding_force_sits_exactly_on_the_coulomb_cone() {
        let mut shear = Vector::ZERO;
        let f = contact_force(
            &params(),
            &kinematics(Vector::new(5.0, 0.0, 0.0)),
            2e-4,
            &mut shear,
        );
        let expected = 0.5 * 2e5 * 1e-3;
        assert!((f.tangential.length() - expected).abs() < 1e-12 * expected);
        assert!(f.tangential.x < 0.0, "friction opposes the slip");
        // The rescaled history reproduces the truncated force on its own.
        let damping = 20.0 * 0.5 * Vector::new(5.0, 0.0, 0.0);
        let rebuilt = -(params().kt * shear + damping);
        assert!((rebuilt - f.tangential).length() < 1e-9);
    }

    #[test]
    fn history_stays_in_the_tangent_plane_when_the_normal_turns() {
        let mut shear = Vector::new(1e-4, 0.0, 0.0);
        let mut k = kinematics(Vector::ZERO);
        k.normal = Vector::new(0.6, 0.0, 0.8);
        contact_force(&params(), &k, 2e-4, &mut shear);
        assert!(shear.dot(k.normal).abs() < 1e-18);
    }

    #[test]
    fn air_damping_acts_on_the_slip_velocity_only() {
        let v = Vector::new(0.0, 0.0, 2.0);
        // A particle moving with the air feels only the background term -b v.
        assert_eq!(damping_force(0.1, 0.01, v, v), -0.1 * v);
        // At rest in still air nothing damps it.
        assert_eq!(
            damping_force(0.1, 0.01, Vector::ZERO, Vector::ZERO),
            Vector::ZERO
        );
        // Against still air both terms oppose the motion: -(b + b_air) v.
        assert!((damping_force(0.1, 0.01, v, Vector::ZERO) + 0.11 * v).length() < 1e-15);
    }

    #[test]
    fn rolling_without_slip_has_no_tangential_velocity() {
        // Sphere of radius 0.5 on a plane (normal +z) moving +x with w = v/a about -y... i.e.
        // contact point at rest: v + w x (-a n) = 0.
        let a = 0.5;
        let v = Vector::new(1.0, 0.0, 0.0);
        let w = Vector::new(0.0, v.x / a, 0.0);
        let k = ContactKinematics {
            rolling: a * w,
            ..kinematics(v)
        };
        assert!(tangential_velocity(&k).length() < 1e-15);
    }
}

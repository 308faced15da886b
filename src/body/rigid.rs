//! A rigid body's motion: its translation by the spheres' velocity Verlet, its rotation by the
//! NO_SQUISH splitting of Miller et al. (J. Chem. Phys. 116, 8649, 2002), the scheme LAMMPS'
//! `fix rigid/nve` uses. The free rotation is split into the exact rotations about each
//! principal axis (3, 2, 1, 2, 3 for dt/2, dt/2, dt, dt/2, dt/2), each a rotation of the
//! quaternion and its conjugate momentum in 4-space: the map is symplectic and time-reversible,
//! the quaternion stays a unit one, a torque-free body's lab angular momentum is conserved to
//! round-off and its energy oscillates by O(dt^2) without drift. rapier's own integrator
//! advances the angular velocity with a gyroscopic correction and renormalises, which drifts.

use rapier3d_f64::math::Vector;

/// A unit quaternion [w, x, y, z]: the rotation from a body's principal frame to the lab.
pub type Quaternion = [f64; 4];

/// Where a body is and how it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidState {
    /// Centre of mass, lab frame, d0.
    pub position: Vector,
    /// Velocity of the centre of mass, d0/t0.
    pub velocity: Vector,
    /// Principal frame to lab.
    pub orientation: Quaternion,
    /// Angular momentum about the centre of mass, lab frame, m0 d0^2/t0.
    pub angular_momentum: Vector,
}

/// A body's mass and principal moments of inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// m0.
    pub mass: f64,
    /// Principal moments, m0 d0^2.
    pub principal: Vector,
}

impl Inertia {
    /// The angular velocity (lab frame, 1/t0) of angular momentum `l` (lab) at `q`.
    pub fn omega(&self, q: &Quaternion, l: Vector) -> Vector {
        let body = rotate_inverse(q, l);
        rotate(q, body / self.principal)
    }

    /// The angular momentum (lab) of angular velocity `omega` (lab) at `q`.
    pub fn angular_momentum(&self, q: &Quaternion, omega: Vector) -> Vector {
        rotate(q, self.principal * rotate_inverse(q, omega))
    }

    /// Kinetic energy of translation and rotation, m0 g d0.
    pub fn kinetic_energy(&self, s: &RigidState) -> f64 {
        let body = rotate_inverse(&s.orientation, s.angular_momentum);
        0.5 * self.mass * s.velocity.length_squared()
            + 0.5 * (body * body / self.principal).element_sum()
    }
}

impl RigidState {
    /// Half kick: the force (m0 g) and torque (m0 g d0, lab) over `half` t0.
    pub fn kick(&mut self, inertia: &Inertia, half: f64, force: Vector, torque: Vector) {
        self.velocity += half / inertia.mass * force;
        self.angular_momentum += half * torque;
    }

    /// Drift over `dt`: the centre moves with its velocity, the orientation by the free
    /// rotation of the current angular momentum (NO_SQUISH).
    pub fn drift(&mut self, inertia: &Inertia, dt: f64) {
        self.position += dt * self.velocity;
        let q = self.orientation;
        let body = rotate_inverse(&q, self.angular_momentum);
        let mut p = quat_vec(&q, body).map(|x| 2.0 * x);
        let mut q = q;
        let half = 0.5 * dt;
        let moments = inertia.principal.to_array();
        for (axis, step) in [(3, half), (2, half), (1, dt), (2, half), (3, half)] {
            no_squish_rotate(axis, &mut p, &mut q, moments[axis - 1], step);
        }
        // The rotations keep |q| = 1 but for round-off; left alone, the round-off in |q|^2
        // would scale the angular momentum read back from p a little every step.
        let norm_sq: f64 = q.iter().map(|x| x * x).sum();
        let body = 0.5 / norm_sq * inverse_quat_vec(&q, &p);
        let q = q.map(|x| x / norm_sq.sqrt());
        self.orientation = q;
        self.angular_momentum = rotate(&q, body);
    }
}

/// One exact free rotation about principal axis `k` (1, 2, 3) over `dt`: the permutation
/// P_k of the quaternion and its conjugate momentum, turned by the angle their product gives.
fn no_squish_rotate(k: usize, p: &mut [f64; 4], q: &mut Quaternion, moment: f64, dt: f64) {
    let permute = |a: &[f64; 4]| match k {
        1 => [-a[1], a[0], a[3], -a[2]],
        2 => [-a[2], -a[3], a[0], a[1]],
        _ => [-a[3], a[2], -a[1], a[0]],
    };
    let (kq, kp) = (permute(q), permute(p));
    let phi = if moment == 0.0 {
        0.0
    } else {
        (0..4).map(|m| p[m] * kq[m]).sum::<f64>() / (4.0 * moment)
    };
    let (s, c) = (dt * phi).sin_cos();
    for m in 0..4 {
        p[m] = c * p[m] + s * kp[m];
        q[m] = c * q[m] + s * kq[m];
    }
}

/// The quaternion product q (0, v).
fn quat_vec(q: &Quaternion, v: Vector) -> [f64; 4] {
    [
        -q[1] * v.x - q[2] * v.y - q[3] * v.z,
        q[0] * v.x + q[2] * v.z - q[3] * v.y,
        q[0] * v.y + q[3] * v.x - q[1] * v.z,
        q[0] * v.z + q[1] * v.y - q[2] * v.x,
    ]
}

/// The vector part of conj(q) c.
fn inverse_quat_vec(q: &Quaternion, c: &[f64; 4]) -> Vector {
    Vector::new(
        -c[0] * q[1] + c[1] * q[0] + c[2] * q[3] - c[3] * q[2],
        -c[0] * q[2] - c[1] * q[3] + c[2] * q[0] + c[3] * q[1],
        -c[0] * q[3] + c[1] * q[2] - c[2] * q[1] + c[3] * q[0],
    )
}

/// The product of two quaternions, a b.
pub fn multiply(a: &Quaternion, b: &Quaternion) -> Quaternion {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The inverse of a unit quaternion.
pub fn conjugate(q: &Quaternion) -> Quaternion {
    [q[0], -q[1], -q[2], -q[3]]
}

/// `v` rotated by the unit quaternion `q`.
pub fn rotate(q: &Quaternion, v: Vector) -> Vector {
    let u = Vector::new(q[1], q[2], q[3]);
    let t = 2.0 * u.cross(v);
    v + q[0] * t + u.cross(t)
}

/// `v` rotated by the inverse of `q`.
pub fn rotate_inverse(q: &Quaternion, v: Vector) -> Vector {
    rotate(&conjugate(q), v)
}

/// The angle of the rotation from `a` to `b`, rad.
pub fn angle_between(a: &Quaternion, b: &Quaternion) -> f64 {
    let dot: f64 = (0..4).map(|k| a[k] * b[k]).sum();
    2.0 * dot.abs().min(1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inertia() -> Inertia {
        Inertia {
            mass: 2.0,
            principal: Vector::new(1.0, 2.0, 3.0),
        }
    }

    /// A torque-free asymmetric top: the lab angular momentum is conserved to round-off,
    /// the energy to O(dt^2) with no drift, the quaternion stays a unit one.
    #[test]
    fn a_free_top_keeps_its_angular_momentum_and_energy() {
        let inertia = inertia();
        let q = [0.9, 0.1, -0.3, 0.2];
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let q = q.map(|x| x / norm);
        let mut s = RigidState {
            position: Vector::ZERO,
            velocity: Vector::ZERO,
            orientation: q,
            angular_momentum: inertia.angular_momentum(&q, Vector::new(0.3, 2.0, 0.4)),
        };
        let (l0, e0) = (s.angular_momentum, inertia.kinetic_energy(&s));
        let mut worst_e: f64 = 0.0;
        for _ in 0..200_000 {
            s.drift(&inertia, 1e-3);
            worst_e = worst_e.max((inertia.kinetic_energy(&s) / e0 - 1.0).abs());
        }
        let drift = (s.angular_momentum - l0).length() / l0.length();
        println!("L drift {drift:.1e}, energy within {worst_e:.1e}");
        assert!(drift < 1e-9, "L drift {drift}");
        assert!(worst_e < 1e-6, "energy {worst_e}");
        let norm: f64 = s.orientation.iter().map(|x| x * x).sum();
        assert!((norm - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rotations_compose_and_invert() {
        let half = std::f64::consts::FRAC_PI_4;
        // 90 degrees about z takes x to y.
        let q = [half.cos(), 0.0, 0.0, half.sin()];
        let v = rotate(&q, Vector::X);
        assert!((v - Vector::Y).length() < 1e-15);
        assert!((rotate_inverse(&q, v) - Vector::X).length() < 1e-15);
        let twice = multiply(&q, &q);
        assert!((rotate(&twice, Vector::X) + Vector::X).length() < 1e-15);
        assert!((angle_between(&[1.0, 0.0, 0.0, 0.0], &twice) - std::f64::consts::PI).abs() < 1e-7);
    }
}

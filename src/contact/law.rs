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
    /// LAMMPS' rule for a contact with no history: one whose tangential history is zero and
    /// whose trial force exceeds mu |F_n| gets no tangential force (the `shrmag == 0` branch of
    /// its gran pair styles and `fix wall/gran`) instead of mu |F_n|. Only an evaluation that
    /// does not advance the histories (t = 0, as LAMMPS' setup) meets such a contact.
    pub lammps_zero_history: bool,
}

impl LawParams {
    /// Whether tangential forces exist at all; when not, no history is kept and no torque arises.
    pub fn has_friction(&self) -> bool {
        self.mu > 0.0 && (self.kt > 0.0 || self.gamma_t > 0.0)
    }
}

/// The arithmetic the law is written in, once: one contact in `f64` and rapier's vector
/// ([`OneContact`]), or several contacts side by side (the dem pair pass's SIMD lanes). Every
/// operation of an implementation must be the same correctly rounded IEEE operation as
/// [`OneContact`]'s (no fusing, no reordering), so that every implementation gives the scalar
/// law's bits lane by lane.
pub trait LawNumbers {
    /// A number (or one per lane).
    type Real: Copy
        + std::ops::Add<Output = Self::Real>
        + std::ops::Sub<Output = Self::Real>
        + std::ops::Mul<Output = Self::Real>
        + std::ops::Div<Output = Self::Real>
        + std::ops::Neg<Output = Self::Real>;
    /// A vector (or one per lane).
    type Vec3: Copy + std::ops::Add<Output = Self::Vec3> + std::ops::Sub<Output = Self::Vec3>;
    /// A comparison's outcome (per lane).
    type Mask: Copy;
    /// `x` (in every lane).
    fn splat(x: f64) -> Self::Real;
    /// The zero vector.
    fn zero() -> Self::Vec3;
    /// a . b, summed x, y, z in that order.
    fn dot(a: Self::Vec3, b: Self::Vec3) -> Self::Real;
    /// a x b, each component as glam computes it.
    fn cross(a: Self::Vec3, b: Self::Vec3) -> Self::Vec3;
    /// Each component times `s`.
    fn scale(v: Self::Vec3, s: Self::Real) -> Self::Vec3;
    /// Each component over `s`.
    fn div(v: Self::Vec3, s: Self::Real) -> Self::Vec3;
    /// The square root.
    fn sqrt(x: Self::Real) -> Self::Real;
    /// |x|.
    fn abs(x: Self::Real) -> Self::Real;
    /// a > b.
    fn greater(a: Self::Real, b: Self::Real) -> Self::Mask;
    /// Whether any lane is set.
    fn any(mask: Self::Mask) -> bool;
    /// `t` where `mask` is set, else `f`.
    fn select(mask: Self::Mask, t: Self::Real, f: Self::Real) -> Self::Real;
    /// The same for vectors.
    fn select3(mask: Self::Mask, t: Self::Vec3, f: Self::Vec3) -> Self::Vec3;
}

/// One contact: `f64` and rapier's (glam's) vector.
#[derive(Debug, Clone, Copy)]
pub struct OneContact;

impl LawNumbers for OneContact {
    type Real = f64;
    type Vec3 = Vector;
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn zero() -> Vector {
        Vector::ZERO
    }
    #[inline(always)]
    fn dot(a: Vector, b: Vector) -> f64 {
        a.dot(b)
    }
    #[inline(always)]
    fn cross(a: Vector, b: Vector) -> Vector {
        a.cross(b)
    }
    #[inline(always)]
    fn scale(v: Vector, s: f64) -> Vector {
        v * s
    }
    #[inline(always)]
    fn div(v: Vector, s: f64) -> Vector {
        v / s
    }
    #[inline(always)]
    fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    #[inline(always)]
    fn abs(x: f64) -> f64 {
        x.abs()
    }
    #[inline(always)]
    fn greater(a: f64, b: f64) -> bool {
        a > b
    }
    #[inline(always)]
    fn any(mask: bool) -> bool {
        mask
    }
    #[inline(always)]
    fn select(mask: bool, t: f64, f: f64) -> f64 {
        if mask {
            t
        } else {
            f
        }
    }
    #[inline(always)]
    fn select3(mask: bool, t: Vector, f: Vector) -> Vector {
        if mask {
            t
        } else {
            f
        }
    }
}

/// Kinematics of a contact (or of one per lane) at the current state.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics<N: LawNumbers> {
    /// Unit normal from j to i.
    pub normal: N::Vec3,
    /// Overlap delta = a_i + a_j - |r_ij| (> 0 in contact), d0.
    pub overlap: N::Real,
    /// Length that scales the Hertzian factor: d = a_i + a_j, or 2 a_i for a wall.
    pub hertz_length: N::Real,
    /// m_eff = m_i m_j / (m_i + m_j), or m_i for a wall.
    pub effective_mass: N::Real,
    /// v_i - v_j (for a wall, v_i minus the wall's velocity).
    pub relative_velocity: N::Vec3,
    /// a_i w_i + a_j w_j (for a wall, a_i w_i).
    pub rolling: N::Vec3,
}

/// Kinematics of one contact.
pub type ContactKinematics = Kinematics<OneContact>;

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

/// The force of a contact (or of one per lane), in the law's numbers.
#[derive(Debug, Clone, Copy)]
pub struct ForceOf<N: LawNumbers> {
    /// Signed normal force magnitude along the normal.
    pub normal_magnitude: N::Real,
    /// F_n, Eq. 5.
    pub normal: N::Vec3,
    /// F_t, Eq. 6 after Coulomb truncation.
    pub tangential: N::Vec3,
}

/// Relative tangential velocity at the contact point, Eq. 3:
/// v_t = v_ij - (v_ij . n) n - (a_i w_i + a_j w_j) x n.
#[inline(always)]
pub fn tangential_velocity<N: LawNumbers>(k: &Kinematics<N>) -> N::Vec3 {
    let v_n = N::scale(k.normal, N::dot(k.relative_velocity, k.normal));
    k.relative_velocity - v_n - N::cross(k.rolling, k.normal)
}

/// The Hertzian factor f(delta/d) of Eqs. 5-6.
#[inline(always)]
fn hertz_factor<N: LawNumbers>(params: &LawParams, k: &Kinematics<N>) -> N::Real {
    if params.hertz {
        N::sqrt(k.overlap / k.hertz_length)
    } else {
        N::splat(1.0)
    }
}

/// Eq. 4: advances the tangential history u_t by v_t dt and keeps it in the current tangent
/// plane (the rigid-rotation term), as LAMMPS does before the Coulomb check.
#[inline(always)]
pub fn advance_history<N: LawNumbers>(shear: &mut N::Vec3, v_t: N::Vec3, normal: N::Vec3, dt: f64) {
    *shear = *shear + N::scale(v_t, N::splat(dt));
    *shear = *shear - N::scale(normal, N::dot(*shear, normal));
}

/// Eq. 5: signed magnitude of the normal force along the normal (positive pushes i away from
/// j), f(delta/d) (kn delta - gamma_n m_eff v_n); clipped at zero when the law says so.
#[inline(always)]
fn normal_magnitude<N: LawNumbers>(
    params: &LawParams,
    k: &Kinematics<N>,
    hertz: N::Real,
) -> N::Real {
    let v_normal = N::dot(k.relative_velocity, k.normal);
    let magnitude = hertz
        * (N::splat(params.kn) * k.overlap
            - N::splat(params.gamma_n) * k.effective_mass * v_normal);
    if params.clip_attractive {
        let zero = N::splat(0.0);
        N::select(N::greater(zero, magnitude), zero, magnitude)
    } else {
        magnitude
    }
}

/// Eq. 5 of one contact: the signed magnitude of the normal force along the normal (positive
/// pushes i away from j), f(delta/d) (kn delta - gamma_n m_eff v_n), clipped at zero when the
/// law says so.
pub fn normal_force(params: &LawParams, k: &ContactKinematics) -> f64 {
    normal_magnitude(params, k, hertz_factor(params, k))
}

/// Eq. 6 with the Coulomb limit: F_t = -f(delta/d) (kt u_t + gamma_t m_eff v_t), truncated at
/// mu |F_n|. When truncated, the history `shear` is rescaled so that the spring alone gives
/// |F_t| = mu |F_n| (sliding), as LAMMPS does.
#[inline(always)]
fn coulomb_tangential<N: LawNumbers>(
    params: &LawParams,
    k: &Kinematics<N>,
    (hertz, normal_magnitude): (N::Real, N::Real),
    v_t: N::Vec3,
    shear: &mut N::Vec3,
) -> N::Vec3 {
    let damping = N::scale(v_t, N::splat(params.gamma_t) * k.effective_mass);
    let tangential = N::scale(N::scale(*shear, N::splat(params.kt)) + damping, -hertz);
    let limit = N::splat(params.mu) * N::abs(normal_magnitude);
    let magnitude = N::sqrt(N::dot(tangential, tangential));
    let sliding = N::greater(magnitude, limit);
    if !N::any(sliding) {
        return tangential;
    }
    let mut ratio = limit / magnitude;
    // Under LAMMPS' rule a sliding contact with no history keeps it at zero and has no force.
    let has_history = params.lammps_zero_history.then(|| {
        let zero = N::splat(0.0);
        let has_history = N::greater(N::dot(*shear, *shear), zero);
        ratio = N::select(has_history, ratio, zero);
        has_history
    });
    // Only a sliding contact rescales its history.
    if params.kt > 0.0 {
        let per_kt = N::div(damping, N::splat(params.kt));
        let mut slid = N::scale(*shear + per_kt, ratio) - per_kt;
        if let Some(has_history) = has_history {
            slid = N::select3(has_history, slid, *shear);
        }
        *shear = N::select3(sliding, slid, *shear);
    }
    N::select3(sliding, N::scale(tangential, ratio), tangential)
}

/// Eq. 6 with the Coulomb limit for one contact: F_t = -f(delta/d) (kt u_t + gamma_t m_eff v_t),
/// truncated at mu |F_n|, the history rescaled when it is.
pub fn tangential_force(
    params: &LawParams,
    k: &ContactKinematics,
    normal_magnitude: f64,
    v_t: Vector,
    shear: &mut Vector,
) -> Vector {
    coulomb_tangential(
        params,
        k,
        (hertz_factor(params, k), normal_magnitude),
        v_t,
        shear,
    )
}

/// The law of a step, Eq. 5, then Eqs. 3, 4 and 6, advancing the tangential history `shear` by
/// `dt`, on one contact or on several side by side: the one statement of Eqs. 3-6, which
/// [`contact_force`] runs on one contact and the dem pair pass on four at once. `shear` must
/// be zero at the first step of a contact; the caller forgets it when the contact ends.
#[inline(always)]
pub fn spring_dashpot<N: LawNumbers>(
    params: &LawParams,
    k: &Kinematics<N>,
    dt: f64,
    shear: &mut N::Vec3,
) -> ForceOf<N> {
    let hertz = hertz_factor(params, k);
    let normal_magnitude = normal_magnitude(params, k, hertz);
    let normal = N::scale(k.normal, normal_magnitude);
    if !params.has_friction() {
        return ForceOf {
            normal_magnitude,
            normal,
            tangential: N::zero(),
        };
    }
    let v_t = tangential_velocity(k);
    advance_history::<N>(shear, v_t, k.normal, dt);
    ForceOf {
        normal_magnitude,
        normal,
        tangential: coulomb_tangential(params, k, (hertz, normal_magnitude), v_t, shear),
    }
}

/// Contact force of one step on one contact ([`spring_dashpot`]).
/// Always inlined: both the pair pass and the boundary pass call it per contact, and an outlined
/// copy costs the pair loop its call overhead.
#[inline(always)]
pub fn contact_force(
    params: &LawParams,
    k: &ContactKinematics,
    dt: f64,
    shear: &mut Vector,
) -> ContactForce {
    let f = spring_dashpot(params, k, dt, shear);
    ContactForce {
        normal_magnitude: f.normal_magnitude,
        normal: f.normal,
        tangential: f.tangential,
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
            lammps_zero_history: false,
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

    /// LAMMPS' `shrmag == 0` branch: at an evaluation that does not advance the history (dt 0),
    /// a contact sliding with no history gets no tangential force and keeps its history at
    /// zero; bnp's own rule gives it mu |F_n|. With a history the two rules agree bit for bit.
    #[test]
    fn lammps_rule_frees_only_a_sliding_contact_with_no_history() {
        let lammps = LawParams {
            lammps_zero_history: true,
            ..params()
        };
        let sliding = kinematics(Vector::new(15.0, 0.0, 0.0));
        let coulomb = 0.5 * 2e5 * 1e-3;
        let (mut ours, mut theirs) = (Vector::ZERO, Vector::ZERO);
        let f = contact_force(&params(), &sliding, 0.0, &mut ours);
        let g = contact_force(&lammps, &sliding, 0.0, &mut theirs);
        assert!((f.tangential.length() - coulomb).abs() < 1e-12 * coulomb);
        assert_eq!((g.tangential, theirs), (Vector::ZERO, Vector::ZERO));
        assert_ne!(ours, Vector::ZERO, "bnp's rule rescales the history");
        // Sticking with no history: the damping alone, under either rule.
        let sticking = kinematics(Vector::new(1.0, 0.0, 0.0));
        let (mut a, mut b) = (Vector::ZERO, Vector::ZERO);
        let (f, g) = (
            contact_force(&params(), &sticking, 0.0, &mut a),
            contact_force(&lammps, &sticking, 0.0, &mut b),
        );
        assert_eq!(f.tangential, g.tangential);
        assert_eq!(f.tangential, Vector::new(-10.0, 0.0, 0.0));
        // Sliding with a history: the same truncation and rescaled history.
        for dt in [0.0, 2e-4] {
            let (mut a, mut b) = (Vector::new(1e-2, 0.0, 0.0), Vector::new(1e-2, 0.0, 0.0));
            let (f, g) = (
                contact_force(&params(), &sliding, dt, &mut a),
                contact_force(&lammps, &sliding, dt, &mut b),
            );
            assert_eq!((f.tangential, a), (g.tangential, b));
            assert!((f.tangential.length() - coulomb).abs() < 1e-12 * coulomb);
        }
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

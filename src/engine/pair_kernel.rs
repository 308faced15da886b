//! The pair pass's contact law (Eqs. 3-8) over four touching pairs at once.
//!
//! Evaluated one pair at a time, the law is a chain of dependent square roots and divisions
//! (distance, normal, tangential magnitude, Coulomb ratio): the pair loop spent most of its
//! time waiting on it. Here the law's one statement (`contact::law::spring_dashpot`, generic
//! over its numbers) runs on four independent pairs in SIMD lanes (`wide`): [`FourPairs`]
//! gives it the lane-wise IEEE operations of the scalar law's, correctly rounded and never
//! fused or reassociated, so every force, torque and history is bitwise the scalar law's (the
//! tests below compare them on random pairs, both laws and every switch).

use super::lanes::{Lanes, Mask};

/// The law's numbers, one per pair.
type Real = Lanes<LANES>;
type RealMask = Mask<LANES>;
use crate::contact::law::{
    spring_dashpot, ContactForce, ForceOf, Kinematics, LawNumbers, LawParams,
};
use crate::engine::ParticleSet;
use rapier3d_f64::math::Vector;

/// Pairs evaluated together.
pub(super) const LANES: usize = 4;

/// Candidates whose distance test runs before their touching ones are evaluated.
pub(super) const SCAN: usize = 128;

/// A candidate pair of the list with the distance test's result; a touching one waits in a
/// [`Batch`] for its force.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Candidate {
    /// Its place in the pass's slice of the histories.
    pub k: u32,
    pub i: u32,
    pub j: u32,
    /// x_i - x_j, d0.
    pub r: Vector,
    /// |x_i - x_j|^2, d0^2.
    pub distance_sq: f64,
    /// Whether the spheres overlap.
    pub touches: bool,
}

/// The particles' fixed properties and positions, as the force passes read them: every
/// particle's, while each pass task updates the velocities and spins of its own ([`Motion`]).
#[derive(Clone, Copy)]
pub(super) struct Bodies<'a> {
    pub ids: &'a [i64],
    pub position: &'a [Vector],
    pub radius: &'a [f64],
    pub mass: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
}

impl<'a> Bodies<'a> {
    pub fn of(p: &'a ParticleSet) -> Bodies<'a> {
        Bodies {
            ids: &p.ids,
            position: &p.position,
            radius: &p.radius,
            mass: &p.mass,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
        }
    }
}

/// The velocities and spins of the particles `first..first + velocity.len()`: all of them,
/// or one domain's (which its task kicks as they complete).
#[derive(Clone, Copy)]
pub(super) struct Motion<'a> {
    pub velocity: &'a [Vector],
    pub spin: &'a [Vector],
    pub first: usize,
}

impl<'a> Motion<'a> {
    pub fn of(p: &'a ParticleSet) -> Motion<'a> {
        Motion {
            velocity: &p.velocity,
            spin: &p.spin,
            first: 0,
        }
    }
}

/// The distance test of pair `k` of the pass, (i, j).
#[inline(always)]
pub(super) fn candidate(p: &Bodies, k: usize, i: usize, j: usize) -> Candidate {
    let r = p.position[i] - p.position[j];
    let contact_distance = p.radius[i] + p.radius[j];
    let distance_sq = r.length_squared();
    Candidate {
        k: k as u32,
        i: i as u32,
        j: j as u32,
        r,
        distance_sq,
        touches: distance_sq < contact_distance * contact_distance,
    }
}

/// What the law gives a touching pair.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct PairOutcome {
    /// Overlap delta, d0.
    pub overlap: f64,
    /// Unit normal from j to i.
    pub normal: Vector,
    /// Force on i (the force on j is its opposite), m0 g.
    pub force: ContactForce,
    /// Torque per unit radius on either particle, -n x F_t, m0 g.
    pub torque: Vector,
}

/// How the pass evaluates the law: its parameters, whether tangential forces turn the
/// spheres, and the step the histories advance by.
#[derive(Debug, Clone, Copy)]
pub(super) struct PairLaw<'a> {
    pub law: &'a LawParams,
    pub rotations: bool,
    pub history_dt: f64,
}

/// Up to [`LANES`] touching pairs, filled by the distance test and evaluated together.
#[derive(Debug, Default)]
pub(super) struct Batch {
    pairs: [Candidate; LANES],
    len: usize,
}

impl Batch {
    /// Adds a pair; true when the batch is full.
    #[inline(always)]
    pub fn push(&mut self, pair: Candidate) -> bool {
        self.pairs[self.len] = pair;
        self.len += 1;
        self.len == LANES
    }

    /// Eqs. 5-8 for the batch's pairs, advancing their histories in `shear` (indexed by each
    /// pair's `k`); empties the batch. Both particles of every pair are in `motion`.
    ///
    /// Compiled twice: for any x86-64 (SSE2, two instructions per four-lane operation) and
    /// for a processor with AVX2 (one, with three-operand forms that spare the copies), chosen
    /// at run time. Both are the same IEEE operations in the same order (nothing is fused:
    /// Rust never contracts a product and a sum), so the results are bitwise the same.
    #[inline]
    pub fn evaluate(
        &mut self,
        bodies: (&Bodies, Motion),
        law: PairLaw,
        shear: &mut [Vector],
    ) -> Evaluated {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, just checked.
            return unsafe { self.evaluate_avx2(bodies, law, shear) };
        }
        self.evaluate_here(bodies, law, shear)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2(
        &mut self,
        bodies: (&Bodies, Motion),
        law: PairLaw,
        shear: &mut [Vector],
    ) -> Evaluated {
        self.evaluate_here(bodies, law, shear)
    }

    #[inline(always)]
    fn evaluate_here(
        &mut self,
        (p, motion): (&Bodies, Motion),
        law: PairLaw,
        shear: &mut [Vector],
    ) -> Evaluated {
        let len = std::mem::take(&mut self.len);
        if len == 0 {
            return Evaluated {
                pairs: self.pairs,
                outcomes: [PairOutcome::default(); LANES],
                len,
            };
        }
        // Unused lanes repeat the first pair; their results are dropped.
        for l in len..LANES {
            self.pairs[l] = self.pairs[0];
        }
        let pairs = &self.pairs;
        // The gathers index the lanes one by one: as `array::map` closures they were left
        // out of line once the pass grew (a call per lane).
        let (i, j) = (
            pairs.map(|pair| pair.i as usize),
            pairs.map(|pair| pair.j as usize),
        );
        let of = |v: &[f64], at: [usize; LANES]| Real::new(std::array::from_fn(|l| v[at[l]]));
        let of_i = |v: &[f64]| of(v, i);
        let of_j = |v: &[f64]| of(v, j);
        let moving = |at: [usize; LANES]| at.map(|k| k - motion.first);
        let (i_moving, j_moving) = (moving(i), moving(j));
        let of3 = |v: &[Vector], at: [usize; LANES]| Lanes3::new(std::array::from_fn(|l| v[at[l]]));
        let of_i3 = |v: &[Vector]| of3(v, i_moving);
        let of_j3 = |v: &[Vector]| of3(v, j_moving);
        let lanes = PairLanes {
            r: Lanes3::new(pairs.map(|pair| pair.r)),
            distance_sq: Real::new(pairs.map(|pair| pair.distance_sq)),
            radius: (of_i(p.radius), of_j(p.radius)),
            mass: (of_i(p.mass), of_j(p.mass)),
            velocity: (of_i3(motion.velocity), of_j3(motion.velocity)),
            spin: (of_i3(motion.spin), of_j3(motion.spin)),
        };
        let mut history = Lanes3::new(pairs.map(|pair| shear[pair.k as usize]));
        let outcomes = lanes.forces(law, &mut history);
        for (pair, u) in pairs.iter().zip(history.to_vectors()).take(len) {
            shear[pair.k as usize] = u;
        }
        Evaluated {
            pairs: self.pairs,
            outcomes,
            len,
        }
    }
}

/// An evaluated batch: its pairs with their outcomes.
pub(super) struct Evaluated {
    pairs: [Candidate; LANES],
    outcomes: [PairOutcome; LANES],
    len: usize,
}

impl Evaluated {
    pub fn iter(&self) -> impl Iterator<Item = (&Candidate, &PairOutcome)> {
        self.pairs.iter().zip(&self.outcomes).take(self.len)
    }
}

/// The inputs of four pairs' law, lane l being pair l.
struct PairLanes {
    r: Lanes3,
    distance_sq: Real,
    /// (a_i, a_j), and so for the others.
    radius: (Real, Real),
    mass: (Real, Real),
    velocity: (Lanes3, Lanes3),
    spin: (Lanes3, Lanes3),
}

impl PairLanes {
    /// The kinematics of the pair pass, then the law's one statement
    /// (`contact::law::spring_dashpot`) in four lanes, and Eq. 8 per unit radius.
    #[inline(always)]
    fn forces(&self, how: PairLaw, shear: &mut Lanes3) -> [PairOutcome; LANES] {
        let contact_distance = self.radius.0 + self.radius.1;
        let distance = self.distance_sq.sqrt();
        let normal = self.r.div(distance);
        let overlap = contact_distance - distance;
        let kinematics = Kinematics::<FourPairs> {
            normal,
            overlap,
            hertz_length: contact_distance,
            effective_mass: self.mass.0 * self.mass.1 / (self.mass.0 + self.mass.1),
            relative_velocity: self.velocity.0 - self.velocity.1,
            rolling: self.spin.0.scale(self.radius.0) + self.spin.1.scale(self.radius.1),
        };
        let ForceOf {
            normal_magnitude,
            normal: normal_force,
            tangential,
        } = spring_dashpot(how.law, &kinematics, how.history_dt, shear);
        // Eq. 8 per unit radius: -(1.0 n x F_t).
        let torque = if how.rotations {
            normal.cross(tangential).scale(Real::splat(-1.0))
        } else {
            Lanes3::splat(0.0)
        };
        let (overlap, magnitude) = (overlap.to_array(), normal_magnitude.to_array());
        let (normal, normal_force) = (normal.to_vectors(), normal_force.to_vectors());
        let (tangential, torque) = (tangential.to_vectors(), torque.to_vectors());
        std::array::from_fn(|l| PairOutcome {
            overlap: overlap[l],
            normal: normal[l],
            force: ContactForce {
                normal_magnitude: magnitude[l],
                normal: normal_force[l],
                tangential: tangential[l],
            },
            torque: torque[l],
        })
    }
}

/// Four pairs side by side, for the law's one statement: each operation is the IEEE operation
/// of `OneContact`'s, lane by lane.
struct FourPairs;

impl LawNumbers for FourPairs {
    type Real = Real;
    type Vec3 = Lanes3;
    type Mask = RealMask;
    #[inline(always)]
    fn splat(x: f64) -> Real {
        Real::splat(x)
    }
    #[inline(always)]
    fn zero() -> Lanes3 {
        Lanes3::splat(0.0)
    }
    #[inline(always)]
    fn dot(a: Lanes3, b: Lanes3) -> Real {
        a.dot(b)
    }
    #[inline(always)]
    fn cross(a: Lanes3, b: Lanes3) -> Lanes3 {
        a.cross(b)
    }
    #[inline(always)]
    fn scale(v: Lanes3, s: Real) -> Lanes3 {
        v.scale(s)
    }
    #[inline(always)]
    fn div(v: Lanes3, s: Real) -> Lanes3 {
        v.div(s)
    }
    #[inline(always)]
    fn sqrt(x: Real) -> Real {
        x.sqrt()
    }
    #[inline(always)]
    fn abs(x: Real) -> Real {
        x.abs()
    }
    #[inline(always)]
    fn greater(a: Real, b: Real) -> RealMask {
        a.cmp_gt(b)
    }
    #[inline(always)]
    fn any(mask: RealMask) -> bool {
        mask.any()
    }
    #[inline(always)]
    fn select(mask: RealMask, t: Real, f: Real) -> Real {
        mask.blend(t, f)
    }
    #[inline(always)]
    fn select3(mask: RealMask, t: Lanes3, f: Lanes3) -> Lanes3 {
        Lanes3::blend(mask, t, f)
    }
}

/// Four vectors, component by component; the operations are glam's, in its order.
#[derive(Debug, Clone, Copy)]
struct Lanes3 {
    x: Real,
    y: Real,
    z: Real,
}

impl Lanes3 {
    fn new(v: [Vector; LANES]) -> Lanes3 {
        Lanes3 {
            x: Real::new(v.map(|v| v.x)),
            y: Real::new(v.map(|v| v.y)),
            z: Real::new(v.map(|v| v.z)),
        }
    }

    fn splat(value: f64) -> Lanes3 {
        let v = Real::splat(value);
        Lanes3 { x: v, y: v, z: v }
    }

    fn to_vectors(self) -> [Vector; LANES] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        std::array::from_fn(|l| Vector::new(x[l], y[l], z[l]))
    }

    #[inline(always)]
    fn dot(self, o: Lanes3) -> Real {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn cross(self, o: Lanes3) -> Lanes3 {
        Lanes3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }

    #[inline(always)]
    fn scale(self, s: Real) -> Lanes3 {
        Lanes3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    fn div(self, s: Real) -> Lanes3 {
        Lanes3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }

    /// `t` in the lanes where `mask` is set, `f` elsewhere.
    #[inline(always)]
    fn blend(mask: RealMask, t: Lanes3, f: Lanes3) -> Lanes3 {
        Lanes3 {
            x: mask.blend(t.x, f.x),
            y: mask.blend(t.y, f.y),
            z: mask.blend(t.z, f.z),
        }
    }
}

impl std::ops::Add for Lanes3 {
    type Output = Lanes3;
    #[inline(always)]
    fn add(self, o: Lanes3) -> Lanes3 {
        Lanes3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl std::ops::Sub for Lanes3 {
    type Output = Lanes3;
    #[inline(always)]
    fn sub(self, o: Lanes3) -> Lanes3 {
        Lanes3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::law::tests::params as paper_law;
    use crate::contact::law::{contact_force, contact_torque, ContactKinematics};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The scalar law on pair (i, j), with the kinematics the pair pass built before the
    /// lanes: the reference the kernel must reproduce bit for bit.
    fn scalar(
        p: &ParticleSet,
        (i, j): (usize, usize),
        how: PairLaw,
        shear: &mut Vector,
    ) -> PairOutcome {
        let r = p.position[i] - p.position[j];
        let contact_distance = p.radius[i] + p.radius[j];
        let distance = r.length_squared().sqrt();
        let k = ContactKinematics {
            normal: r / distance,
            overlap: contact_distance - distance,
            hertz_length: contact_distance,
            effective_mass: p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]),
            relative_velocity: p.velocity[i] - p.velocity[j],
            rolling: p.radius[i] * p.spin[i] + p.radius[j] * p.spin[j],
        };
        let force = contact_force(how.law, &k, how.history_dt, shear);
        let torque = if how.rotations {
            contact_torque(1.0, k.normal, force.tangential)
        } else {
            Vector::ZERO
        };
        PairOutcome {
            overlap: k.overlap,
            normal: k.normal,
            force,
            torque,
        }
    }

    /// `n` spheres of random sizes (0.25 to 1.75 d0), each touching the next, moving and
    /// spinning at random.
    fn chain(rng: &mut ChaCha8Rng, n: usize) -> ParticleSet {
        let mut unit =
            || Vector::new(rng.random(), rng.random(), rng.random()) - Vector::splat(0.5);
        let vectors: Vec<[Vector; 3]> = (0..n).map(|_| [unit(), unit(), unit()]).collect();
        let radius: Vec<f64> = vectors.iter().map(|v| 1.0 + 1.5 * v[2].y).collect();
        let mut position = vec![Vector::ZERO; n];
        for k in 1..n {
            let gap = radius[k - 1] + radius[k] - 0.02 * (1.0 + vectors[k][0].x);
            position[k] = position[k - 1] + gap * vectors[k][1].normalize();
        }
        let mass: Vec<f64> = radius.iter().map(|a| 8.0 * a * a * a).collect();
        ParticleSet {
            ids: (0..n as i64).collect(),
            species: vec![0; n],
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: vec![1.0; n],
            mass,
            radius,
            position,
            velocity: vectors.iter().map(|v| 3.0 * v[2]).collect(),
            spin: vectors.iter().map(|v| 5.0 * v[0]).collect(),
        }
    }

    #[test]
    fn lanes_are_bitwise_the_scalar_law() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 41;
        let p = chain(&mut rng, n);
        let base = paper_law();
        let laws = [
            base,
            LawParams {
                hertz: true,
                ..base
            },
            LawParams {
                clip_attractive: true,
                ..base
            },
            LawParams { mu: 0.0, ..base },
            LawParams { kt: 0.0, ..base },
            LawParams {
                mu: 0.05,
                hertz: true,
                clip_attractive: true,
                ..base
            },
            LawParams {
                mu: 0.05,
                lammps_zero_history: true,
                ..base
            },
        ];
        let mut compared = [0usize; 2];
        for law in &laws {
            // A step's evaluation, and t = 0's (histories not advanced, some of them zero).
            for (rotations, history_dt) in [(true, 2e-4), (false, 2e-4), (true, 0.0)] {
                let how = PairLaw {
                    law,
                    rotations,
                    history_dt,
                };
                // Histories from none to far past the Coulomb limit (sliding).
                let histories: Vec<Vector> = (0..n)
                    .map(|k| 1e-3 * (k % 5) as f64 * Vector::new(rng.random(), rng.random(), 0.3))
                    .collect();
                for batch_len in 1..=LANES {
                    let mut reference = histories.clone();
                    let mut lanes = histories.clone();
                    for start in (0..n - 1).step_by(batch_len) {
                        let mut batch = Batch::default();
                        let pairs: Vec<usize> = (start..(start + batch_len).min(n - 1)).collect();
                        for &k in &pairs {
                            let pair = candidate(&Bodies::of(&p), k, k, k + 1);
                            assert!(pair.touches);
                            batch.push(pair);
                        }
                        let bodies = (&Bodies::of(&p), Motion::of(&p));
                        let evaluated = batch.evaluate(bodies, how, &mut lanes);
                        assert_eq!(evaluated.iter().count(), pairs.len());
                        for (&k, (pair, outcome)) in pairs.iter().zip(evaluated.iter()) {
                            assert_eq!((pair.i, pair.j), (k as u32, k as u32 + 1));
                            let expected = scalar(&p, (k, k + 1), how, &mut reference[k]);
                            let bits = |o: &PairOutcome| {
                                let f = &o.force;
                                [o.normal, f.normal, f.tangential, o.torque]
                                    .map(|v| v.to_array().map(f64::to_bits))
                            };
                            assert_eq!(bits(outcome), bits(&expected), "pair {k}, {law:?}");
                            assert_eq!(outcome.overlap.to_bits(), expected.overlap.to_bits());
                            let magnitude = |o: &PairOutcome| o.force.normal_magnitude.to_bits();
                            assert_eq!(magnitude(outcome), magnitude(&expected));
                            let sticking = expected.force.tangential.length()
                                < 0.999 * law.mu * expected.force.normal_magnitude.abs();
                            compared[usize::from(sticking)] += 1;
                        }
                    }
                    let bits = |u: &[Vector]| -> Vec<_> {
                        u.iter().map(|v| v.to_array().map(f64::to_bits)).collect()
                    };
                    assert_eq!(bits(&lanes), bits(&reference), "histories, {law:?}");
                }
            }
        }
        // Both branches of the Coulomb limit were met.
        assert!(compared.iter().all(|&c| c > 100), "{compared:?}");
    }
}

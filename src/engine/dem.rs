//! `dem` mode: the spring-dashpot law of design.md §2 integrated by velocity Verlet, exactly
//! as LAMMPS `fix nve/sphere` does (half kick, drift, forces, half kick; the forces see the
//! half-step velocities). Forces always come from the current state; the candidate pairs
//! (`pairs.rs`) are refreshed when some particle has moved more than half the skin.
//!
//! Every pass runs on the engine's own thread pool (`run.threads`), and whatever is summed is
//! summed in a fixed order: each particle's force adds its pairs' forces in pair-list order,
//! as a serial loop over the list would. The force pass cuts the particles into one domain of
//! consecutive chunks per thread, each adding its pairs' forces to its own particles as it
//! finds them (the few pairs into a later domain are found first, so their later end gets
//! them in the serial order too), then each completed chunk's boundary contacts and second
//! half kick; the first kick and drift run over chunks of a fixed size. One thread is the
//! serial loop itself. A run is therefore bitwise the same on any number of threads.

use super::bodies::{BodySystem, SphereShare};
use super::guards::{check_after_step, Bounds, EngineError};
use super::pair_kernel::{
    candidate, Batch, Bodies, Candidate, Motion, PairLaw, PairOutcome, LANES, SCAN,
};
use super::pairs::{PairFinder, PairList};
use super::records::{ContactKind, ContactRecord, PushingPair, Recording, StepSummary};
use super::world::{keep_where, ParticleSet, BASE_ID, WALL_ID};
use super::{thread_pool, Engine, EngineCore, EngineState};
use crate::boundary::mesh::NearTriangles;
use crate::boundary::{BoundaryRole, BoundarySet, BoundaryTouch, Each, PlacedBoundary};
use crate::boundary::{Outflow, Removal};
use crate::contact::law::{
    contact_force, contact_torque, damping_force, normal_spring_energy, ContactKinematics,
    LawParams,
};
use crate::scene::{ContactForces, LoadedScene};
use rapier3d_f64::math::Vector;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Prediction distance used when the skin is 0 (refresh every step): a pair must be found the
/// step its overlap starts, so pairs closer than this are candidates.
const MIN_PREDICTION: f64 = 1e-9;

/// Particles per task of the kick and drift, and per boundary sweep of the force pass (whose
/// domains are whole numbers of these). Fixed, so the partial results (counts, extremes,
/// records) are merged in the same order on any pool.
const PARTICLE_CHUNK: usize = 256;

/// Wall-clock time spent in each phase of the step since the engine was built.
#[derive(Debug, Clone, Copy, Default)]
pub struct PhaseTimes {
    /// Pair finding and pair-list merging at refreshes.
    pub pair_finding: Duration,
    /// The contact law over all pairs and walls, gravity and damping, and the second half
    /// kick that goes with them.
    pub force_law: Duration,
    /// The first half kick, the drift, the displacement check and the guards.
    pub integration: Duration,
}

/// The explicit DEM integrator over one scene.
pub struct DemEngine {
    core: EngineCore,
    particle_law: LawParams,
    /// The law of each boundary's contacts, in the boundaries' order.
    boundary_laws: Vec<LawParams>,
    /// Per boundary: whether it moves with the scene's base (a `[[boundary]]` on the vertical
    /// sine), so its upward-facing contacts are the bed's base contacts.
    floors: Vec<bool>,
    /// Sorted by (i, j); forces are summed in this order.
    pairs: PairList,
    /// Each domain's touching pairs into a later domain, at the last evaluation (see
    /// [`DemEngine::pair_forces`]).
    crossing: Vec<Vec<CrossPair>>,
    /// The pair pass's outputs, kept from step to step while recording: a chunk's records fill
    /// a few hundred kB, which the allocator maps fresh each time, and the page faults of
    /// touching them cost more than an every-step network analysis itself.
    spare_outputs: Vec<ChunkOutput>,
    /// The scene's boundaries (the paper's container: base, then wall).
    boundaries: BoundarySet,
    /// Each particle's tangential history with each boundary facet, `boundaries.slots` per
    /// particle (the base's face first, then the wall's).
    boundary_shear: Vec<Vector>,
    /// Each particle's facets that touched it at the last evaluation, one bit per slot: only
    /// they can hold a history to forget (no other slot is read).
    boundary_live: Vec<u64>,
    /// Each particle's nearby triangles on each mesh boundary.
    mesh_near: MeshNearLists,
    /// Each particle's base force along z at the last evaluation (summed in particle order).
    base_force_z: Vec<f64>,
    /// Positions at the last pair refresh.
    reference_positions: Vec<Vector>,
    /// The bed's mean displacement since the last refresh, at the last step, d0.
    common_displacement: Vector,
    force: Vec<Vector>,
    torque: Vec<Vector>,
    gravity: Vector,
    background_damping: f64,
    air_damping: f64,
    /// Whether any contact has tangential forces (else spins are never integrated).
    rotations: bool,
    skin: f64,
    refreshes: u64,
    times: PhaseTimes,
    /// Particles that ride with the base (index, position relative to the base), as the large
    /// sphere during bed preparation.
    held: Vec<(usize, Vector)>,
    /// The candidate-pair search, with its tree kept between refreshes.
    pair_finder: PairFinder,
    /// The scene's `[sink]`, if it has one.
    outflow: Option<Outflow>,
    /// Each particle's index in the packing (particles leave through the sink; the others
    /// keep their order).
    packing_index: Vec<u32>,
    /// None with one thread: every pass then runs inline on the stepping thread (handing
    /// each pass to a one-thread pool would cost a thread wake-up each time).
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Records hold the end-of-step forces (`run.contact_forces`), not the applied ones.
    records_at_end_of_step: bool,
    /// The scene's `[[body]]`s (None without any: nothing of them is computed).
    bodies: Option<Box<BodySystem>>,
}

/// What acts on a particle besides its contacts.
struct Drag {
    gravity: Vector,
    /// Background and air damping coefficients (design §2), and the air's velocity.
    background: f64,
    air: f64,
    air_velocity: Vector,
}

impl Drag {
    /// Weight plus damping of a particle of `mass` moving at `velocity`, m0 g.
    #[inline(always)]
    fn own_force(&self, mass: f64, velocity: Vector) -> Vector {
        let weight = mass * self.gravity;
        if self.background > 0.0 || self.air > 0.0 {
            weight + damping_force(self.background, self.air, velocity, self.air_velocity)
        } else {
            weight
        }
    }
}

/// A touching pair of a domain's list range whose j is owned by a later domain: evaluated
/// before the domains sum their forces, so that j's domain can add it first, where a serial
/// loop over the list does (it comes before every pair whose i is one of that domain's
/// particles).
#[derive(Debug, Clone, Copy)]
struct CrossPair {
    j: u32,
    outcome: PairOutcome,
}

/// The particles `first..end` one task of the force pass owns, with their slices of the
/// state. The task sums their pair forces in list order; as each chunk of them completes
/// (every pair into it added, which the list's order tells), it adds the chunk's boundary
/// contacts and gives it the second half kick while its state is still in cache, rather
/// than in a pass of its own over the whole bed. `first` is a chunk's first particle, so the
/// chunks, and with them the boundary contacts' counts and records, are those of a pass over
/// fixed chunks.
struct Domain<'a> {
    first: usize,
    end: usize,
    force: &'a mut [Vector],
    torque: &'a mut [Vector],
    velocity: &'a mut [Vector],
    spin: &'a mut [Vector],
    /// The boundary histories (`slots` per particle), touched facets, base forces and mesh
    /// near lists (a block per chunk) of these particles.
    wall_shear: &'a mut [Vector],
    wall_live: &'a mut [u64],
    base_force_z: &'a mut [f64],
    near: &'a mut [NearTriangles],
    /// The particles before this one are complete.
    completed: usize,
    /// Each completed chunk's boundary contacts, in chunk order.
    wall_outputs: Vec<ChunkOutput>,
}

/// What every domain's boundary contacts and kick need beside its own state.
struct ParticlePass<'a> {
    walls: BoundariesAt<'a>,
    mesh_of: &'a [Option<usize>],
    /// Near lists per chunk.
    near_block: usize,
    slots: usize,
    history_dt: f64,
    /// dt/2 for the second half kick (None: forces only).
    kick: Option<f64>,
}

impl Domain<'_> {
    /// Each particle's weight and drag, then the j side of the pairs into it from earlier
    /// domains (`earlier`, in list order): what a serial loop has added before its first pair
    /// in this domain.
    fn start<'c>(
        &mut self,
        (p, drag): (&Bodies, &Drag),
        shares: &[SphereShare],
        earlier: impl Iterator<Item = &'c CrossPair>,
    ) {
        let own = self
            .force
            .iter_mut()
            .zip(&mut *self.torque)
            .zip(&*self.velocity);
        for (k, ((f, tau), &velocity)) in own.enumerate() {
            *f = drag.own_force(p.mass[self.first + k], velocity);
            *tau = Vector::ZERO;
        }
        let from = shares.partition_point(|s| (s.sphere as usize) < self.first);
        for share in shares[from..]
            .iter()
            .take_while(|s| (s.sphere as usize) < self.end)
        {
            let k = share.sphere as usize - self.first;
            self.force[k] += share.force;
            self.torque[k] += share.torque;
        }
        for pair in earlier {
            let j = pair.j as usize;
            if (self.first..self.end).contains(&j) {
                self.force[j - self.first] -= pair.outcome.force.total();
                self.torque[j - self.first] += p.radius[j] * pair.outcome.torque;
            }
        }
    }

    /// The velocities and spins the pair law reads (both particles of a domain's own pairs
    /// are the domain's).
    fn motion(&self) -> Motion<'_> {
        Motion {
            velocity: self.velocity,
            spin: self.spin,
            first: self.first,
        }
    }

    /// Pair (i, j) pushes i with `force` and turns both with `torque` per unit radius; a j
    /// of a later domain gets its share from that domain.
    #[inline(always)]
    fn add(&mut self, (i, j): (usize, usize), radius: &[f64], force: Vector, torque: Vector) {
        self.force[i - self.first] += force;
        self.torque[i - self.first] += radius[i] * torque;
        if j < self.end {
            self.force[j - self.first] -= force;
            self.torque[j - self.first] += radius[j] * torque;
        }
    }

    /// The boundary contacts and the kick of every chunk whose particles are all below
    /// `before` (every pair with a lower i than theirs has been added). Not inlined: the pair
    /// loop it is called from is faster for not holding the boundary code.
    #[inline(never)]
    fn complete_before(&mut self, before: usize, p: &Bodies, pass: &ParticlePass) {
        while self.completed < self.end {
            let start = self.completed;
            let stop = (start + PARTICLE_CHUNK).min(self.end);
            if stop > before {
                return;
            }
            let own = start - self.first..stop - self.first;
            let slots = pass.slots;
            let near = own.start / PARTICLE_CHUNK * pass.near_block;
            let mut out = ChunkOutput::default();
            pass.walls.act_on_chunk(
                p,
                start,
                (&self.velocity[own.clone()], &self.spin[own.clone()]),
                pass.history_dt,
                (
                    &mut self.wall_shear[own.start * slots..own.end * slots],
                    &mut self.wall_live[own.clone()],
                ),
                (&mut self.near[near..near + pass.near_block], pass.mesh_of),
                (
                    &mut self.force[own.clone()],
                    &mut self.torque[own.clone()],
                    &mut self.base_force_z[own.clone()],
                ),
                &mut out,
            );
            if let Some(half) = pass.kick {
                for k in own {
                    let i = self.first + k;
                    self.velocity[k] += half * p.inv_mass[i] * self.force[k];
                    if pass.walls.rotations {
                        self.spin[k] += half * p.inv_inertia[i] * self.torque[k];
                    }
                }
            }
            self.wall_outputs.push(out);
            self.completed = stop;
        }
    }
}

/// The touching pairs among `first..first + shear.len()` of the list whose j is `end` or
/// above (a later domain's particle), with their forces, into `out` in list order.
fn cross_pair_forces(
    p: &ParticleSet,
    (pair_i, pair_j, first): (&[u32], &[u32], usize),
    end: usize,
    law: PairLaw,
    shear: &mut [Vector],
    out: &mut Vec<CrossPair>,
) {
    out.clear();
    let bodies = (&Bodies::of(p), Motion::of(p));
    let mut batch = Batch::default();
    let evaluate = |batch: &mut Batch, shear: &mut [Vector], out: &mut Vec<CrossPair>| {
        let evaluated = batch.evaluate(bodies, law, shear);
        out.extend(
            evaluated
                .iter()
                .map(|(pair, &outcome)| CrossPair { j: pair.j, outcome }),
        );
    };
    for k in 0..shear.len() {
        let j = pair_j[first + k] as usize;
        if j < end {
            continue;
        }
        let pair = candidate(bodies.0, k, pair_i[first + k] as usize, j);
        if pair.touches && batch.push(pair) {
            evaluate(&mut batch, shear, out);
        }
    }
    evaluate(&mut batch, shear, out);
}

/// What a domain's pair pass adds up: forces and torques into the domain, counts and
/// extremes, and the records or pushing pairs when recording.
struct PairSums<'a, 'd> {
    p: Bodies<'a>,
    recording: Recording,
    domain: Domain<'d>,
    output: ChunkOutput,
}

impl PairSums<'_, '_> {
    /// Evaluates the batch and adds the touching pairs met since the last evaluation
    /// (`waiting`, in list order): the batch's, and those into a later domain between them,
    /// whose outcomes come next in `crossing`.
    fn flush<'c>(
        &mut self,
        (batch, waiting): (&mut Batch, &mut Vec<(usize, usize)>),
        crossing: &mut impl Iterator<Item = &'c CrossPair>,
        law: PairLaw,
        shear: &mut [Vector],
    ) {
        let evaluated = batch.evaluate((&self.p, self.domain.motion()), law, shear);
        let mut own = evaluated.iter().map(|(_, outcome)| outcome);
        for &(i, j) in waiting.iter() {
            let outcome = if j < self.domain.end {
                own.next()
            } else {
                crossing.next().map(|pair| &pair.outcome)
            };
            self.add((i, j), outcome.expect("every touching pair was evaluated"));
        }
        waiting.clear();
    }

    /// Adds touching pair (i, j)'s outcome.
    #[inline(always)]
    fn add(&mut self, (i, j): (usize, usize), outcome: &PairOutcome) {
        let p = &self.p;
        let f = &outcome.force;
        let total = f.total();
        self.domain.add((i, j), p.radius, total, outcome.torque);
        let ChunkOutput {
            summary,
            records,
            pushing_pairs,
        } = &mut self.output;
        summary.particle_contacts += 1;
        let pushing = f.normal_magnitude > 0.0;
        summary.repulsive_contacts += usize::from(pushing);
        summary.max_overlap = summary.max_overlap.max(outcome.overlap);
        summary.deepest.consider(
            p.ids[i],
            p.ids[j],
            outcome.overlap,
            p.radius[i].min(p.radius[j]),
        );
        if self.recording > Recording::Off && pushing {
            pushing_pairs.push(PushingPair {
                i: i as u32,
                j: j as u32,
                normal_force: f.normal_magnitude,
            });
        }
        if self.recording == Recording::Full {
            records.push(ContactRecord {
                i: p.ids[i],
                j: p.ids[j],
                kind: ContactKind::Particle,
                point: p.position[j] + (p.radius[j] - 0.5 * outcome.overlap) * outcome.normal,
                normal: outcome.normal,
                overlap: outcome.overlap,
                normal_force: f.normal_magnitude,
                tangential_force: f.tangential.length(),
                force: total,
            });
        }
    }
}

/// Eqs. 5-8 over the pairs `first..first + shear.len()` of the list (`pair_i`, `pair_j`), the
/// pairs of `domain`'s particles as i, in list order: the touching ones are evaluated
/// [`LANES`] at a time, and each force is added to its particles in the domain in list
/// order, a pair whose j is a later domain's taking its outcome from `crossing` (that pair's
/// entry of [`cross_pair_forces`]). A pair that stopped touching forgets its history. Each
/// chunk of the domain's particles gets its boundary contacts and kick (`pass`) once
/// complete. Returns the pairs' counts and extremes, and their records or pushing pairs (in
/// list order) when recording, in `output`'s emptied buffers; and each chunk's boundary
/// contacts.
fn pair_chunk(
    p: Bodies,
    (pair_i, pair_j, first): (&[u32], &[u32], usize),
    (law, recording, pass): (PairLaw, Recording, &ParticlePass),
    (shear, live): (&mut [Vector], &mut [bool]),
    (domain, crossing): (Domain, &[CrossPair]),
    mut output: ChunkOutput,
) -> (ChunkOutput, Vec<ChunkOutput>) {
    output.summary = StepSummary::default();
    // At most one record or pair per candidate (the buffers come back emptied): no
    // regrowth, and no copying, as they fill.
    match recording {
        Recording::Off => {}
        Recording::PushingPairs => output.pushing_pairs.reserve_exact(shear.len()),
        Recording::Full => {
            output.records.reserve_exact(shear.len());
            output.pushing_pairs.reserve_exact(shear.len());
        }
    }
    let end = domain.end;
    let mut sums = PairSums {
        p,
        recording,
        domain,
        output,
    };
    let mut crossing = crossing.iter();
    let mut batch = Batch::default();
    // The touching pairs met since the last evaluation, in list order: the batch's, and
    // those into a later domain between them.
    let mut waiting: Vec<(usize, usize)> = Vec::with_capacity(2 * LANES);
    // The distance test runs over a stretch of candidates without a branch on its outcome
    // (a third touch, in no pattern a predictor could learn), collecting the touching ones.
    // The pairs that stopped touching (their histories are forgotten) are collected the same
    // way: a branch on "stopped" would be a branch on the test's outcome.
    let mut found = [Candidate::default(); SCAN];
    let mut stopped = [0u32; SCAN];
    for stretch in (0..shear.len()).step_by(SCAN) {
        let (mut touching, mut stopping) = (0, 0);
        let stretch_end = (stretch + SCAN).min(shear.len());
        for k in stretch..stretch_end {
            let (i, j) = (pair_i[first + k] as usize, pair_j[first + k] as usize);
            let pair = candidate(&p, k, i, j);
            let touches = pair.touches;
            found[touching] = pair;
            touching += usize::from(touches);
            let was_live = std::mem::replace(&mut live[k], touches);
            stopped[stopping] = k as u32;
            stopping += usize::from(was_live & !touches);
        }
        for &k in &stopped[..stopping] {
            shear[k as usize] = Vector::ZERO;
        }
        for pair in &found[..touching] {
            let (i, j) = (pair.i as usize, pair.j as usize);
            waiting.push((i, j));
            if j < end && batch.push(*pair) {
                sums.flush((&mut batch, &mut waiting), &mut crossing, law, shear);
            }
        }
        // Every pair before the first one waiting, or before the next stretch, is added: the
        // particles below its i have all their pair forces.
        let before = match waiting.first() {
            Some(&(i, _)) => i,
            None if stretch_end < shear.len() => pair_i[first + stretch_end] as usize,
            None => end,
        };
        sums.domain.complete_before(before, &p, pass);
    }
    sums.flush((&mut batch, &mut waiting), &mut crossing, law, shear);
    sums.domain.complete_before(end, &p, pass);
    (sums.output, sums.domain.wall_outputs)
}

/// Appends `part` to `whole`, or, `whole` being empty, swaps the two (`part` is left empty
/// either way, with the capacity of one of them).
fn take_or_append<T>(whole: &mut Vec<T>, part: &mut Vec<T>) {
    if whole.is_empty() {
        std::mem::swap(whole, part);
    } else {
        whole.append(part);
    }
}

/// Merges the counts and extremes of a later chunk into `total` (its base force is summed
/// apart, in particle order).
fn absorb(total: &mut StepSummary, part: &StepSummary) {
    total.particle_contacts += part.particle_contacts;
    total.repulsive_contacts += part.repulsive_contacts;
    total.wall_contacts += part.wall_contacts;
    total.base_contacts += part.base_contacts;
    total.max_overlap = total.max_overlap.max(part.max_overlap);
    total.deepest.absorb(&part.deepest);
}

/// `items` cut into consecutive mutable slices, one per range of `ranges` (which tile it).
fn split_at_lengths<'a, T>(
    mut items: &'a mut [T],
    ranges: &[std::ops::Range<usize>],
) -> Vec<&'a mut [T]> {
    ranges
        .iter()
        .map(|range| {
            let (head, rest) = std::mem::take(&mut items).split_at_mut(range.len());
            items = rest;
            head
        })
        .collect()
}

/// Runs `work` on every task, in order: inline on this thread, or on the current pool's
/// threads. Either way the results come back in task order.
fn run_chunks<T: Send, R: Send>(
    inline: bool,
    tasks: Vec<T>,
    work: impl Fn(T) -> R + Sync + Send,
) -> Vec<R> {
    if inline {
        tasks.into_iter().map(work).collect()
    } else {
        tasks.into_par_iter().map(work).collect()
    }
}

impl DemEngine {
    /// Builds the particle state, finds the first pairs and evaluates the forces at t = 0.
    pub fn new(loaded: &LoadedScene) -> DemEngine {
        let mut engine = DemEngine::build(loaded);
        engine.on_pool(|engine| {
            engine.refresh_pairs();
            // The forces at t = 0 see every shear history at zero, as a contact starts with
            // u_t = 0; the first step advances it (LAMMPS likewise skips the history update in
            // its setup).
            engine.compute_forces(0.0, None);
        });
        engine
    }

    /// The particle state of the scene, with no pairs and no forces yet.
    fn build(loaded: &LoadedScene) -> DemEngine {
        let scene = &loaded.scene;
        let particles = ParticleSet::from_scene(loaded);
        let container = scene.container();
        let boundaries = scene.boundary_set(&container);
        let boundary_laws = scene.boundary_laws();
        assert!(
            boundaries.slots <= 64,
            "a particle's touched facets are a 64-bit mask"
        );
        let particle_law = scene.particle_law();
        let (bodies, _) = scene
            .bodies()
            .expect("the bodies were checked when the scene was loaded");
        let bodies = BodySystem::new(bodies, &particle_law, &boundary_laws, &boundaries);
        let n = particles.len();
        DemEngine {
            reference_positions: particles.position.clone(),
            common_displacement: Vector::ZERO,
            rotations: particle_law.has_friction()
                || boundary_laws.iter().any(LawParams::has_friction)
                || bodies.as_ref().is_some_and(|b| b.spheres_have_friction()),
            bodies: bodies.map(Box::new),
            particle_law,
            boundary_laws,
            floors: (boundaries.boundaries.iter())
                .map(|b| b.role == BoundaryRole::Listed && b.motion.is_vertical_sine())
                .collect(),
            pairs: PairList::default(),
            crossing: Vec::new(),
            spare_outputs: Vec::new(),
            boundary_shear: vec![Vector::ZERO; n * boundaries.slots],
            boundary_live: vec![0; n],
            mesh_near: MeshNearLists::new(&boundaries, n),
            boundaries,
            base_force_z: vec![0.0; n],
            force: vec![Vector::ZERO; n],
            torque: vec![Vector::ZERO; n],
            gravity: Vector::new(0.0, 0.0, -scene.gravity.g),
            background_damping: scene.damping.background,
            air_damping: scene.damping.air,
            skin: scene.run.skin,
            refreshes: 0,
            core: EngineCore::new(loaded, particles, container),
            times: PhaseTimes::default(),
            held: Vec::new(),
            pair_finder: PairFinder::default(),
            outflow: scene.outflow(),
            packing_index: (0..n as u32).collect(),
            pool: (scene.run.threads != 1).then(|| thread_pool(scene.run.threads, "bnp-dem")),
            records_at_end_of_step: scene.run.contact_forces == ContactForces::EndOfStep,
        }
    }

    /// Builds the engine at a checkpointed state: the pair list is found anew (histories
    /// carried over) and the saved forces are kept, so the run continues as if never stopped.
    pub fn from_state(loaded: &LoadedScene, state: &EngineState) -> DemEngine {
        let mut engine = DemEngine::build(loaded);
        if let Some(present) = &state.present {
            let mut keep = vec![false; engine.core.particles.len()];
            for &k in present {
                keep[k as usize] = true;
            }
            engine.keep_only(&keep);
        }
        let p = &mut engine.core.particles;
        p.position.clone_from(&state.position);
        p.velocity.clone_from(&state.velocity);
        p.spin.clone_from(&state.spin);
        engine.force.clone_from(&state.force);
        engine.torque.clone_from(&state.torque);
        let slots = engine.boundaries.slots;
        let saved = state.boundary_slots;
        // The saved slots, or a checkpoint from before per-facet histories: the paper's
        // container's base and wall, a slot each (its rims never touch a particle).
        let before_facets = saved == 2 && engine.boundaries.with_role(BoundaryRole::Wall).is_some();
        assert!(saved == slots || before_facets || saved == 0);
        let first_slots: Vec<usize> = (0..engine.boundaries.boundaries.len())
            .map(|k| engine.boundaries.first_slot(k))
            .collect();
        let into = |k: usize| if saved == slots { k } else { first_slots[k] };
        for (i, saved_shears) in state.boundary_shear.chunks(saved.max(1)).enumerate() {
            for (k, &shear) in saved_shears.iter().enumerate() {
                let slot = into(k);
                engine.boundary_shear[i * slots + slot] = shear;
                engine.boundary_live[i] |= u64::from(shear != Vector::ZERO) << slot;
            }
        }
        engine.pairs = PairList::from_histories(&state.pairs, p.len());
        engine.core.time = state.time;
        engine.core.steps = state.steps;
        // Before the refresh, which finds each body's spheres anew and keeps their histories.
        if let Some(bodies) = engine.bodies.as_mut() {
            bodies.restore(&state.bodies, &state.body_pairs);
        }
        engine.on_pool(DemEngine::refresh_pairs);
        engine
    }

    /// Pair-list rebuilds so far (including the initial one).
    pub fn refreshes(&self) -> u64 {
        self.refreshes
    }

    /// Candidate pairs currently held (touching or within the skin).
    pub fn candidate_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// Wall time spent in each phase of the steps so far.
    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }

    /// Threads the engine steps on.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Runs `work` on the engine's pool (or here, with one thread).
    fn on_pool<R: Send>(&mut self, work: impl FnOnce(&mut Self) -> R + Send) -> R {
        match self.pool.clone() {
            Some(pool) => pool.install(|| work(self)),
            None => work(self),
        }
    }

    /// Fixes particle `i` to the base from now on: it moves with the container, feels no
    /// force and does not spin (the paper holds the large sphere so while preparing the bed).
    pub fn hold(&mut self, i: usize) {
        let base = Vector::new(0.0, 0.0, self.core.container.base_z(self.core.time));
        self.held.push((i, self.core.particles.position[i] - base));
        self.apply_holds(self.core.time);
    }

    /// Stops the base (and wall) where they are: the vibration ends, the container stays.
    pub fn stop_vibration(&mut self) {
        self.core.container.drive = crate::boundary::Drive::still();
        // The boundaries' motions stop too (their histories stay).
        self.boundaries = self.boundaries.stopped(self.core.time);
    }

    /// Puts the scene's shutters in place (`bnp prepare` settles a silo's bed on its closed
    /// orifice).
    pub fn close_shutters(&mut self) {
        self.boundaries = std::mem::replace(&mut self.boundaries, BoundarySet::new(Vec::new()))
            .with_shutters_closed();
    }

    /// Frees every held particle (at rest relative to the base).
    pub fn release_all(&mut self) {
        self.held.clear();
        if let Some(watch) = self.core.energy_watch.as_mut() {
            watch.reset();
        }
    }

    /// Puts held particles where the base carries them at time `t`.
    fn apply_holds(&mut self, t: f64) {
        let base = Vector::new(0.0, 0.0, self.core.container.base_z(t));
        let velocity = Vector::new(0.0, 0.0, self.core.container.base_vz(t));
        for &(i, offset) in &self.held {
            self.core.particles.position[i] = base + offset;
            self.core.particles.velocity[i] = velocity;
            self.core.particles.spin[i] = Vector::ZERO;
        }
    }

    /// First half kick and drift to the (already advanced) time, with the runtime guards (a
    /// non-finite position, or a particle through the wall or the base, in particle order);
    /// returns the largest squared displacement since the last pair refresh, measured from
    /// the bed's mean displacement at the previous step. A gap between two particles changes
    /// by at most |(dx_i - u) - (dx_j - u)| for any common u, so motion shared by the whole
    /// bed (its flight with the base) does not force a refresh, and u may lag by one step.
    fn kick_and_drift(&mut self) -> Result<f64, EngineError> {
        let (dt, half) = (self.core.dt, 0.5 * self.core.dt);
        let (force, torque, reference) = (&self.force, &self.torque, &self.reference_positions);
        let common = self.common_displacement;
        let bounds = Bounds::of_boundaries(&self.boundaries, self.core.time);
        let holding = !self.held.is_empty();
        let outflow = self.outflow;
        let inline = self.pool.is_none();
        let p = &mut self.core.particles;
        let (inv_mass, inv_inertia, ids) = (&p.inv_mass, &p.inv_inertia, &p.ids);
        let rotations = self.rotations;
        let tasks: Vec<_> = p
            .position
            .chunks_mut(PARTICLE_CHUNK)
            .zip(p.velocity.chunks_mut(PARTICLE_CHUNK))
            .zip(p.spin.chunks_mut(PARTICLE_CHUNK))
            .enumerate()
            .collect();
        let parts: Vec<(Vector, f64, Vec<EngineError>)> =
            run_chunks(inline, tasks, |(chunk, ((position, velocity), spin))| {
                let first = chunk * PARTICLE_CHUNK;
                let mut total = Vector::ZERO;
                let mut max_sq: f64 = 0.0;
                let mut errors = Vec::new();
                for k in 0..position.len() {
                    let i = first + k;
                    velocity[k] += half * inv_mass[i] * force[i];
                    if rotations {
                        spin[k] += half * inv_inertia[i] * torque[i];
                    }
                    position[k] += dt * velocity[k];
                    let moved = position[k] - reference[i];
                    total += moved;
                    max_sq = max_sq.max((moved - common).length_squared());
                    // With held particles the guards wait until the base has placed them; a
                    // particle that leaves through the sink is gone, not an escape.
                    if !holding && !outflow.is_some_and(|o| o.takes(position[k])) {
                        if let Err(e) = bounds.check(ids[i], position[k]) {
                            errors.push(e);
                        }
                    }
                }
                (total, max_sq, errors)
            });
        let mut total = Vector::ZERO;
        let mut max_sq: f64 = 0.0;
        let mut errors = Vec::new();
        for (part_total, part_max, part_errors) in parts {
            total += part_total;
            max_sq = max_sq.max(part_max);
            errors.extend(part_errors);
        }
        if holding {
            self.apply_holds(self.core.time);
            let bounds = Bounds::of_boundaries(&self.boundaries, self.core.time);
            let p = &self.core.particles;
            errors.extend(
                (0..p.len())
                    .filter(|&i| !outflow.is_some_and(|o| o.takes(p.position[i])))
                    .filter_map(|i| bounds.check(p.ids[i], p.position[i]).err()),
            );
        }
        self.common_displacement = total / self.core.particles.len().max(1) as f64;
        for e in errors {
            self.core.guards.handle(e)?;
        }
        if let Some(bodies) = self.bodies.as_mut() {
            let bounds = Bounds::of_boundaries(&self.boundaries, self.core.time);
            if let Err(e) = bodies.kick_and_drift(dt, self.core.time, &bounds) {
                self.core.guards.handle(e)?;
            }
            max_sq = max_sq.max(bodies.max_shift(common).powi(2));
        }
        Ok(max_sq)
    }

    /// Removes the particles the sink takes, recording each; whether any left.
    fn remove_outflow(&mut self) -> bool {
        let Some(outflow) = self.outflow else {
            return false;
        };
        let p = &self.core.particles;
        // Most steps nobody leaves: find that out without building the mask.
        if !p.position.iter().any(|&x| outflow.takes(x)) {
            return false;
        }
        let keep: Vec<bool> = p.position.iter().map(|&x| !outflow.takes(x)).collect();
        let time = self.core.time;
        let left = (0..p.len()).filter(|&i| !keep[i]).map(|i| Removal {
            time,
            id: p.ids[i],
            mass: p.mass[i],
        });
        self.core.removed.extend(left);
        self.keep_only(&keep);
        true
    }

    /// Keeps the particles whose `keep` is true with everything the engine holds of them (the
    /// pairs between them keep their histories; the pair list must be refreshed after).
    fn keep_only(&mut self, keep: &[bool]) {
        let mut new_index = Vec::with_capacity(keep.len());
        let mut next = 0u32;
        for &k in keep {
            new_index.push(k.then_some(next));
            next += u32::from(k);
        }
        let pairs: Vec<(u32, u32, Vector)> = (self.pairs.histories().into_iter())
            .filter_map(|(i, j, u)| Some((new_index[i as usize]?, new_index[j as usize]?, u)))
            .collect();
        self.pairs = PairList::from_histories(&pairs, next as usize);
        let slots = self.boundaries.slots;
        if slots > 0 {
            let mut k = 0;
            self.boundary_shear = std::mem::take(&mut self.boundary_shear)
                .chunks(slots)
                .filter(|_| {
                    k += 1;
                    keep[k - 1]
                })
                .flatten()
                .copied()
                .collect();
        }
        keep_where(&mut self.boundary_live, keep);
        if let Some(bodies) = self.bodies.as_mut() {
            bodies.renumber(&new_index);
        }
        self.mesh_near = MeshNearLists::new(&self.boundaries, next as usize);
        self.pair_finder.forget();
        keep_where(&mut self.base_force_z, keep);
        keep_where(&mut self.force, keep);
        keep_where(&mut self.torque, keep);
        keep_where(&mut self.reference_positions, keep);
        keep_where(&mut self.packing_index, keep);
        self.held = (self.held.iter())
            .filter_map(|&(i, offset)| Some((new_index[i]? as usize, offset)))
            .collect();
        self.core.particles.keep_only(keep);
    }

    /// Rebuilds the candidate pair list, keeping the tangential history of pairs that stay
    /// candidates.
    fn refresh_pairs(&mut self) {
        let p = &self.core.particles;
        let found = self.pair_finder.find(
            &p.position,
            &p.radius,
            self.skin.max(MIN_PREDICTION),
            self.pairs.i.len(),
        );
        self.pairs.replace(found, p.len());
        if let Some(bodies) = self.bodies.as_mut() {
            let finder = &self.pair_finder;
            bodies.refresh(self.skin.max(MIN_PREDICTION), |aabb| {
                finder.spheres_meeting(aabb)
            });
        }
        self.reference_positions.clone_from(&p.position);
        self.common_displacement = Vector::ZERO;
        self.refreshes += 1;
    }

    /// Gravity, damping, and every contact force and torque at the current state (Eqs. 5-8),
    /// advancing the shear histories by `history_dt`; with `kick` = dt/2, then the second
    /// half kick.
    fn compute_forces(&mut self, history_dt: f64, kick: Option<f64>) {
        // The boundaries where they are now: their drag and their contacts.
        let placed = self.boundaries.at(self.core.time);
        let drag = self.drag(&placed);
        let mut summary = StepSummary::default();
        if let Some(bodies) = self.bodies.as_mut() {
            let own_force = |mass, velocity| drag.own_force(mass, velocity);
            let p = &self.core.particles;
            let recording = self.core.recording == Recording::Full;
            bodies.evaluate(p, &placed, own_force, history_dt, (&mut summary, recording));
        }
        let (pairs, walls) = self.force_pass(history_dt, kick, &drag, placed);
        if let (Some(bodies), Some(half)) = (self.bodies.as_mut(), kick) {
            bodies.kick(half);
        }
        let core = &mut self.core;
        core.records.clear();
        core.pushing_pairs.clear();
        // Pairs' records first (in list order), then the container's (in particle order); the
        // pair pass's emptied outputs are kept for the next step.
        let pair_chunks = pairs.len();
        for (k, mut part) in pairs.into_iter().chain(walls).enumerate() {
            absorb(&mut summary, &part.summary);
            // The first chunk's buffers are taken whole (the emptied ones go back in their
            // place), not copied: a recorded step of a million-sphere bed then holds its
            // records once.
            take_or_append(&mut core.records, &mut part.records);
            take_or_append(&mut core.pushing_pairs, &mut part.pushing_pairs);
            if k < pair_chunks && core.recording > Recording::Off {
                self.spare_outputs.push(part);
            }
        }
        if let Some(bodies) = self.bodies.as_mut() {
            // After the spheres' (pairs', then boundaries').
            core.records.append(&mut bodies.records);
        }
        if core.recording == Recording::Off && !self.spare_outputs.is_empty() {
            self.spare_outputs = Vec::new();
        }
        summary.base_force_z = self.base_force_z.iter().fold(0.0, |sum, &f| sum + f);
        self.core.summary = summary;
    }

    /// Gravity and damping as they act now (the paper's air moves with its base, and is
    /// still in a `[[boundary]]` scene, which has none).
    fn drag(&self, placed: &[PlacedBoundary]) -> Drag {
        Drag {
            gravity: self.gravity,
            background: self.background_damping,
            air: self.air_damping,
            air_velocity: (placed.iter().find(|b| b.role == BoundaryRole::Base))
                .map_or(Vector::ZERO, |base| base.motion.velocity_at(Vector::ZERO)),
        }
    }

    /// Each particle's weight, drag and pair forces and torques (Eqs. 5-8), in pair-list order,
    /// advancing the pairs' histories (a pair that stopped touching forgets its history);
    /// then, to these sums, its contacts with the boundaries as `placed` now (Eqs. 5-8 with
    /// m_eff = m_i and the boundary's velocity), and given `kick` = dt/2 the step's second
    /// half kick (a particle's kick needs only its own force). Returns the pairs' counts and
    /// extremes, and their records or pushing pairs (in list order) when recording, per
    /// domain; and the boundary contacts' counts, extremes and records (in particle order,
    /// base before wall), per chunk.
    ///
    /// The particles are cut into one domain per thread (consecutive chunks of indices, about
    /// as much work each: `PairList::split`). The pairs that join a domain to a later one are found first, all
    /// domains at once; then each domain adds to its own particles, in this order, what a
    /// serial loop over the list adds to them: weight and drag, the pairs from earlier
    /// domains, then its own pairs as it finds them; and what a pass over the particles would
    /// add to them next, chunk by chunk as they complete. The sums are therefore bitwise the
    /// serial loop's on any number of threads (one thread is that loop). Particles numbered
    /// in space, as a packing stacked layer by layer is, keep the joining pairs few.
    fn force_pass(
        &mut self,
        history_dt: f64,
        kick: Option<f64>,
        drag: &Drag,
        placed: Vec<PlacedBoundary>,
    ) -> (Vec<ChunkOutput>, Vec<ChunkOutput>) {
        let law = PairLaw {
            law: &self.particle_law,
            rotations: self.rotations,
            history_dt,
        };
        let recording = self.core.recording;
        let inline = self.pool.is_none();
        let n = self.core.particles.len();
        let domains = self.pairs.split(n, self.threads(), PARTICLE_CHUNK);
        let (pair_i, pair_j) = (&self.pairs.i, &self.pairs.j);
        let pair_ranges: Vec<_> = (domains.iter())
            .map(|d| self.pairs.blocks_of(d.start, d.end))
            .collect();
        self.crossing.resize_with(domains.len(), Vec::new);
        if domains.len() > 1 {
            let p = &self.core.particles;
            let shears = split_at_lengths(&mut self.pairs.shear, &pair_ranges);
            let tasks: Vec<_> = (domains.iter().zip(&pair_ranges))
                .zip(shears.into_iter().zip(self.crossing.iter_mut()))
                .collect();
            run_chunks(inline, tasks, |((particles, pairs), (shear, out))| {
                let list = (&pair_i[..], &pair_j[..], pairs.start);
                cross_pair_forces(p, list, particles.end, law, shear, out);
            });
        }
        let pass = ParticlePass {
            walls: BoundariesAt {
                laws: &self.boundary_laws,
                floors: &self.floors,
                placed,
                rotations: self.rotations,
                recording: recording == Recording::Full,
            },
            mesh_of: &self.mesh_near.mesh_of,
            near_block: self.mesh_near.block(),
            slots: self.boundaries.slots,
            history_dt,
            kick,
        };
        let slots = pass.slots;
        let near_ranges: Vec<_> = (domains.iter())
            .map(|d| {
                let chunks = d.start / PARTICLE_CHUNK..d.end.div_ceil(PARTICLE_CHUNK);
                chunks.start * pass.near_block..chunks.end * pass.near_block
            })
            .collect();
        let slot_ranges: Vec<_> = (domains.iter())
            .map(|d| d.start * slots..d.end * slots)
            .collect();
        let crossing = &self.crossing;
        let shares = self.bodies.as_ref().map_or(&[][..], |b| &b.shares[..]);
        // The velocities and spins are the domains' to update: out of the particle set
        // while the pass reads the rest of it.
        let mut velocity = std::mem::take(&mut self.core.particles.velocity);
        let mut spin = std::mem::take(&mut self.core.particles.spin);
        let bodies = Bodies::of(&self.core.particles);
        let mut velocities = split_at_lengths(&mut velocity, &domains).into_iter();
        let mut spins = split_at_lengths(&mut spin, &domains).into_iter();
        let mut forces = split_at_lengths(&mut self.force, &domains).into_iter();
        let mut torques = split_at_lengths(&mut self.torque, &domains).into_iter();
        let mut wall_shears = split_at_lengths(&mut self.boundary_shear, &slot_ranges).into_iter();
        let mut wall_lives = split_at_lengths(&mut self.boundary_live, &domains).into_iter();
        let mut base_forces = split_at_lengths(&mut self.base_force_z, &domains).into_iter();
        let mut nears = split_at_lengths(&mut self.mesh_near.lists, &near_ranges).into_iter();
        let shears = split_at_lengths(&mut self.pairs.shear, &pair_ranges);
        let lives = split_at_lengths(&mut self.pairs.live, &pair_ranges);
        let tasks: Vec<_> = (domains.iter().zip(&pair_ranges).enumerate())
            .zip(shears.into_iter().zip(lives))
            .map(|((d, (particles, pairs)), histories)| {
                let domain = Domain {
                    first: particles.start,
                    end: particles.end,
                    force: forces.next().expect("a slice per domain"),
                    torque: torques.next().expect("a slice per domain"),
                    velocity: velocities.next().expect("a slice per domain"),
                    spin: spins.next().expect("a slice per domain"),
                    wall_shear: wall_shears.next().expect("a slice per domain"),
                    wall_live: wall_lives.next().expect("a slice per domain"),
                    base_force_z: base_forces.next().expect("a slice per domain"),
                    near: nears.next().expect("a slice per domain"),
                    completed: particles.start,
                    wall_outputs: Vec::new(),
                };
                let output = if recording > Recording::Off {
                    self.spare_outputs.pop().unwrap_or_default()
                } else {
                    ChunkOutput::default()
                };
                (d, pairs.start, domain, histories, output)
            })
            .collect();
        let done = run_chunks(
            inline,
            tasks,
            |(d, pairs_start, mut domain, histories, output)| {
                domain.start((&bodies, drag), shares, crossing[..d].iter().flatten());
                pair_chunk(
                    bodies,
                    (pair_i, pair_j, pairs_start),
                    (law, recording, &pass),
                    histories,
                    (domain, &crossing[d]),
                    output,
                )
            },
        );
        let (pairs, walls): (Vec<_>, Vec<_>) = done.into_iter().unzip();
        self.core.particles.velocity = velocity;
        self.core.particles.spin = spin;
        (pairs, walls.into_iter().flatten().collect())
    }

    /// The candidate pairs (i, j) as particle indices, for tests of the pair finder.
    pub fn candidate_pair_indices(&self) -> Vec<(u32, u32)> {
        self.pairs
            .i
            .iter()
            .copied()
            .zip(self.pairs.j.iter().copied())
            .collect()
    }
}

/// What one task of the pair or the particle pass reports.
#[derive(Default)]
struct ChunkOutput {
    summary: StepSummary,
    records: Vec<ContactRecord>,
    /// The pair pass's only.
    pushing_pairs: Vec<PushingPair>,
}

/// Each particle's list of nearby triangles on each mesh boundary, laid out so that the
/// particle pass's chunks own consecutive blocks: chunk c's lists for mesh m are
/// `lists[(c * meshes + m) * PARTICLE_CHUNK..][..PARTICLE_CHUNK]`.
struct MeshNearLists {
    /// Each boundary's place among the meshes (None: an analytic shape).
    mesh_of: Vec<Option<usize>>,
    meshes: usize,
    lists: Vec<NearTriangles>,
}

impl MeshNearLists {
    /// Empty lists for `n` particles (a scene without meshes keeps one unused entry per
    /// chunk, so that every chunk has its block).
    fn new(set: &BoundarySet, n: usize) -> MeshNearLists {
        let mut meshes = 0;
        let mesh_of = (set.boundaries.iter())
            .map(|b| {
                matches!(b.shape, crate::boundary::Shape::Mesh { .. }).then(|| {
                    meshes += 1;
                    meshes - 1
                })
            })
            .collect();
        let chunks = n.div_ceil(PARTICLE_CHUNK);
        MeshNearLists {
            mesh_of,
            meshes,
            lists: vec![NearTriangles::default(); chunks * (meshes * PARTICLE_CHUNK).max(1)],
        }
    }

    /// Near lists per chunk.
    fn block(&self) -> usize {
        (self.meshes * PARTICLE_CHUNK).max(1)
    }
}

/// The boundaries at the current time, as the particle pass sees them.
struct BoundariesAt<'a> {
    /// Each boundary's law.
    laws: &'a [LawParams],
    /// Per boundary: whether it moves with the base (its upward contacts are base contacts).
    floors: &'a [bool],
    /// The boundaries where they are at this time.
    placed: Vec<PlacedBoundary>,
    rotations: bool,
    recording: bool,
}

impl BoundariesAt<'_> {
    /// Eqs. 5-8 of the particles `first..` of one chunk against every boundary they touch
    /// (m_eff = m_i, the boundary's velocity at the contact), added to their forces and
    /// torques in boundary order; `shears` are their histories, one per facet, and a facet
    /// not touched forgets its own. Each boundary sweeps the whole chunk (its shape's kind
    /// is decided once per chunk); the records are then put back in particle order. Sets
    /// each particle's base force along z (0 without a base contact).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn act_on_chunk(
        &self,
        p: &Bodies,
        first: usize,
        (velocity, spin): (&[Vector], &[Vector]),
        history_dt: f64,
        (shears, live): (&mut [Vector], &mut [u64]),
        (near, mesh_of): (&mut [NearTriangles], &[Option<usize>]),
        (force, torque, base_force_z): (&mut [Vector], &mut [Vector], &mut [f64]),
        out: &mut ChunkOutput,
    ) {
        let n = force.len();
        let slots = shears.len() / n;
        let chunk = first..first + n;
        let mut touched = [0u64; PARTICLE_CHUNK];
        let first_record = out.records.len();
        let mut record_owners = Vec::new();
        base_force_z.fill(0.0);
        for boundary in &self.placed {
            let kind = match boundary.role {
                BoundaryRole::Base => ContactKind::Base,
                BoundaryRole::Wall => ContactKind::Wall,
                BoundaryRole::Listed => ContactKind::Boundary,
            };
            let (x, a) = (&p.position[chunk.clone()], &p.radius[chunk.clone()]);
            let near = match mesh_of[boundary.index] {
                Some(m) => &mut near[m * PARTICLE_CHUNK..m * PARTICLE_CHUNK + n],
                None => &mut [],
            };
            boundary.touches_of_chunk_near(x, a, near, |k, touch| {
                touched[k] |= 1 << touch.slot;
                let total = self.add_contact(
                    p,
                    first + k,
                    kind,
                    &touch,
                    (velocity[k], spin[k]),
                    history_dt,
                    &mut shears[k * slots + touch.slot],
                    (&mut force[k], &mut torque[k]),
                    out,
                );
                if kind == ContactKind::Base {
                    base_force_z[k] = total.z;
                } else if self.is_floor(&touch) {
                    base_force_z[k] += total.z;
                }
                if self.recording {
                    record_owners.push(k);
                }
            });
        }
        for (k, (&touched, live)) in touched.iter().zip(live.iter_mut()).enumerate() {
            if *live != touched {
                let mut stale = *live & !touched;
                while stale != 0 {
                    let slot = stale.trailing_zeros() as usize;
                    shears[k * slots + slot] = Vector::ZERO;
                    stale &= stale - 1;
                }
                *live = touched;
            }
        }
        if self.placed.len() > 1 && !record_owners.is_empty() {
            let mut records: Vec<(usize, ContactRecord)> = record_owners
                .into_iter()
                .zip(out.records.drain(first_record..))
                .collect();
            // Stable: a particle's contacts stay in boundary order.
            records.sort_by_key(|&(k, _)| k);
            out.records.extend(records.into_iter().map(|(_, r)| r));
        }
    }

    /// Whether a `[[boundary]]` contact is with the bed's floor: a boundary moving with the
    /// base, touched from above (normal within 60 degrees of up).
    #[inline]
    fn is_floor(&self, touch: &BoundaryTouch) -> bool {
        self.floors[touch.boundary] && touch.normal.z > 0.5
    }

    /// One boundary contact's force and torque added to particle i's, counted and recorded.
    /// Returns the force.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn add_contact(
        &self,
        p: &Bodies,
        i: usize,
        kind: ContactKind,
        touch: &BoundaryTouch,
        (velocity, spin): (Vector, Vector),
        history_dt: f64,
        shear: &mut Vector,
        (force, torque): (&mut Vector, &mut Vector),
        out: &mut ChunkOutput,
    ) -> Vector {
        let &BoundaryTouch {
            overlap,
            normal,
            velocity: boundary_velocity,
            ..
        } = touch;
        let a = p.radius[i];
        let kinematics = ContactKinematics {
            normal,
            overlap,
            hertz_length: 2.0 * a,
            effective_mass: p.mass[i],
            relative_velocity: velocity - boundary_velocity,
            rolling: a * spin,
        };
        let f = contact_force(&self.laws[touch.boundary], &kinematics, history_dt, shear);
        let total = f.total();
        *force += total;
        if self.rotations {
            *torque += contact_torque(a, normal, f.tangential);
        }
        let summary = &mut out.summary;
        summary.max_overlap = summary.max_overlap.max(overlap);
        let wall_id = match kind {
            ContactKind::Base => {
                summary.base_contacts += 1;
                BASE_ID
            }
            ContactKind::Wall => {
                summary.wall_contacts += 1;
                WALL_ID
            }
            _ => {
                if self.is_floor(touch) {
                    summary.base_contacts += 1;
                } else {
                    summary.wall_contacts += 1;
                }
                -(touch.boundary as i64 + 1)
            }
        };
        summary.deepest.consider(p.ids[i], wall_id, overlap, a);
        if self.recording {
            out.records.push(ContactRecord {
                i: p.ids[i],
                j: wall_id,
                kind,
                point: p.position[i] - (a - 0.5 * overlap) * normal,
                normal,
                overlap,
                normal_force: f.normal_magnitude,
                tangential_force: f.tangential.length(),
                force: total,
            });
        }
        total
    }
}

impl DemEngine {
    /// Each particle's force (weight, drag and contacts, m0 g) and torque (m0 g d0) as the last
    /// evaluation applied them.
    pub fn applied_forces(&self) -> (&[Vector], &[Vector]) {
        (&self.force, &self.torque)
    }

    /// Replaces the step's records with the forces at the end-of-step state, histories not
    /// advanced (what LAMMPS' `compute pair/local` reports), and leaves every force, torque
    /// and history the step computed as it was.
    fn record_at_end_of_step(&mut self) {
        let applied = (
            self.force.clone(),
            self.torque.clone(),
            self.pairs.clone(),
            self.boundary_shear.clone(),
            self.boundary_live.clone(),
            self.base_force_z.clone(),
            self.core.summary,
        );
        // The bodies' histories too: the end-of-step evaluation re-projects them.
        let bodies = self.bodies.clone();
        self.compute_forces(0.0, None);
        self.bodies = bodies;
        (
            self.force,
            self.torque,
            self.pairs,
            self.boundary_shear,
            self.boundary_live,
            self.base_force_z,
            self.core.summary,
        ) = applied;
    }

    /// One velocity-Verlet step, on the engine's pool.
    fn step_on_pool(&mut self) -> Result<(), EngineError> {
        let start = Instant::now();
        self.core.time += self.core.dt;
        self.core.steps += 1;
        let max_displacement_sq = self.kick_and_drift()?;
        let drifted = Instant::now();
        self.times.integration += drifted - start;

        let half_skin = 0.5 * self.skin;
        let left = self.remove_outflow();
        if left || self.skin == 0.0 || max_displacement_sq > half_skin * half_skin {
            self.refresh_pairs();
        }
        let refreshed = Instant::now();
        self.times.pair_finding += refreshed - drifted;

        // The forces, and with them the second half kick.
        self.compute_forces(self.core.dt, Some(0.5 * self.core.dt));
        if !self.held.is_empty() {
            self.apply_holds(self.core.time);
        }
        if self.records_at_end_of_step && self.core.recording > Recording::Off {
            self.record_at_end_of_step();
        }
        self.times.force_law += refreshed.elapsed();
        check_after_step(self)
    }
}

impl Engine for DemEngine {
    fn step(&mut self) -> Result<(), EngineError> {
        self.on_pool(DemEngine::step_on_pool)
    }

    fn reevaluate(&mut self) {
        self.on_pool(|engine| {
            engine.refresh_pairs();
            engine.compute_forces(0.0, None);
        });
    }

    fn change_drive(&mut self, segment: crate::boundary::DriveSegment) {
        self.core.container.drive.push(segment);
        // The paper's base and wall move with the container's drive (a `[[boundary]]` scene
        // has no [vibration], so no drive to change).
        self.boundaries = self.boundaries.with_drive(&self.core.container.drive);
    }

    /// The state to checkpoint.
    fn state(&self) -> EngineState {
        let (bodies, body_pairs) = self.bodies.as_ref().map(|b| b.saved()).unwrap_or_default();
        EngineState {
            force: self.force.clone(),
            torque: self.torque.clone(),
            pairs: self.pairs.histories(),
            boundary_shear: self.boundary_shear.clone(),
            boundary_slots: self.boundaries.slots,
            present: self.outflow.map(|_| self.packing_index.clone()),
            bodies,
            body_pairs,
            ..EngineState::of_core(&self.core)
        }
    }

    fn bodies(&self) -> Option<super::BodiesView<'_>> {
        self.bodies.as_ref().map(|b| b.view())
    }

    /// Kinetic + gravitational + normal-spring energy (conserved with no damping, no
    /// friction and a still container).
    fn mechanical_energy(&self) -> f64 {
        let p = &self.core.particles;
        let g = -self.gravity.z;
        let mut energy = p.kinetic_energy();
        for i in 0..p.len() {
            energy += p.mass[i] * g * p.position[i].z;
        }
        for (&i, &j) in self.pairs.i.iter().zip(&self.pairs.j) {
            let (i, j) = (i as usize, j as usize);
            let d = p.radius[i] + p.radius[j];
            energy += normal_spring_energy(
                &self.particle_law,
                d - (p.position[i] - p.position[j]).length(),
                d,
            );
        }
        let placed = self.boundaries.at(self.core.time);
        for i in 0..p.len() {
            let a = p.radius[i];
            BoundarySet::touches(
                &placed,
                p.position[i],
                a,
                &mut Each(|touch: BoundaryTouch| {
                    let law = &self.boundary_laws[touch.boundary];
                    energy += normal_spring_energy(law, touch.overlap, 2.0 * a);
                }),
            );
        }
        if let Some(bodies) = &self.bodies {
            energy += bodies.energy(g);
        }
        energy
    }

    fn core(&self) -> &EngineCore {
        &self.core
    }

    fn core_mut(&mut self) -> &mut EngineCore {
        &mut self.core
    }
}

//! Scene → rapier world: every sphere a dynamic rapier body (sleeping off), the container one
//! kinematic body (base + cylinder wall) moving with z(t) = A sin(2 pi f t), and the particle
//! state the DEM integrator advances.

use crate::boundary::Container;
use crate::scene::LoadedScene;
use rapier3d_f64::prelude::*;

/// Collision group of the spheres (`impulse` mode: they see each other and the container).
const PARTICLE_GROUP: Group = Group::GROUP_1;
/// Collision group of the container's colliders.
const CONTAINER_GROUP: Group = Group::GROUP_2;
/// Collision group of the `[[body]]`s (they see the spheres, the container and each other).
const BODY_GROUP: Group = Group::GROUP_3;
/// Number of thin cuboids approximating the cylinder wall in rapier (the DEM wall is exact).
const WALL_SEGMENTS: usize = 48;

/// Id written for the cylinder wall in contact records.
pub const WALL_ID: i64 = -1;
/// Id written for the base in contact records.
pub const BASE_ID: i64 = -2;

/// Collider user data of the cylinder wall's cuboids (particles carry their index).
pub(crate) const WALL_TAG: u128 = u128::MAX;
/// Collider user data of `[[boundary]]` k: this plus k (particles' indices are below it).
pub(crate) const BOUNDARY_TAG: u128 = 1 << 64;
/// Collider user data of the base slab.
pub(crate) const BASE_TAG: u128 = u128::MAX - 1;
/// Collider user data of `[[body]]` k: this plus k (the boundaries' are below it).
pub(crate) const BODY_TAG: u128 = 1 << 96;

/// How a contact manifold's impulses read in the world: rapier's impulse on collider 1 acts
/// along -normal, and its tangent impulses are in the orthonormal basis of -normal.
pub(crate) struct ImpulseFrame {
    /// The direction of the normal impulse on collider 1.
    pub force_dir: Vector,
    tangents: [Vector; 2],
}

impl ImpulseFrame {
    /// The frame of `manifold`.
    pub(crate) fn of(manifold: &ContactManifold) -> ImpulseFrame {
        use rapier3d_f64::utils::OrthonormalBasis;
        let force_dir = -manifold.data.normal;
        let t1 = force_dir.orthonormal_vector();
        ImpulseFrame {
            force_dir,
            tangents: [t1, force_dir.cross(t1)],
        }
    }

    /// A contact point's tangent impulse on collider 1, world frame.
    pub(crate) fn tangent(&self, data: &ContactData) -> Vector {
        data.tangent_impulse.x * self.tangents[0] + data.tangent_impulse.y * self.tangents[1]
    }
}

/// What a collider is, from its user data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Tagged {
    /// The particle of this index.
    Particle(usize),
    /// `[[boundary]]` k.
    Boundary(usize),
    /// `[[body]]` k.
    Body(usize),
    /// The paper container's base.
    Base,
    /// The paper container's wall.
    Wall,
}

impl Tagged {
    /// The collider of user data `tag`.
    pub(crate) fn of(tag: u128) -> Tagged {
        match tag {
            WALL_TAG => Tagged::Wall,
            BASE_TAG => Tagged::Base,
            t if t >= BODY_TAG => Tagged::Body((t - BODY_TAG) as usize),
            t if t >= BOUNDARY_TAG => Tagged::Boundary((t - BOUNDARY_TAG) as usize),
            t => Tagged::Particle(t as usize),
        }
    }
}

/// Particle ids to indices. The ids of a packing are nearly always 1..=n, so a table
/// indexed by id is the common case (built and read in a few µs for a 7601 bed, where hashing
/// every contact's two ids each step of an in-run analysis cost a millisecond); scattered ids
/// fall back to a hash map.
pub enum IdIndex {
    /// Ids within a span of at most four times their number: a table indexed by id - first.
    Dense {
        /// The smallest id.
        first: i64,
        /// The index of each id (usize::MAX for none).
        index: Vec<usize>,
    },
    /// Scattered ids: a hash map.
    Sparse(std::collections::HashMap<i64, usize>),
}

impl IdIndex {
    /// The index of `ids`.
    pub fn new(ids: &[i64]) -> IdIndex {
        let (low, high) = ids
            .iter()
            .fold((i64::MAX, i64::MIN), |(a, b), &id| (a.min(id), b.max(id)));
        let span = high.saturating_sub(low) as u128 + 1;
        if ids.is_empty() || span > 4 * ids.len() as u128 {
            return IdIndex::Sparse(ids.iter().enumerate().map(|(k, &id)| (id, k)).collect());
        }
        let mut index = vec![usize::MAX; span as usize];
        for (k, &id) in ids.iter().enumerate() {
            index[(id - low) as usize] = k;
        }
        IdIndex::Dense { first: low, index }
    }

    /// The index of particle `id`, if there is one.
    pub fn get(&self, id: i64) -> Option<usize> {
        match self {
            IdIndex::Dense { first, index } => id
                .checked_sub(*first)
                .and_then(|k| usize::try_from(k).ok())
                .and_then(|k| index.get(k))
                .copied()
                .filter(|&k| k != usize::MAX),
            IdIndex::Sparse(map) => map.get(&id).copied(),
        }
    }

    /// The index of particle `id`, which must exist (it came from the same particle set).
    pub fn of(&self, id: i64) -> usize {
        self.get(id)
            .unwrap_or_else(|| panic!("particle id {id} is not in the set"))
    }
}

/// Particle state, structure of arrays, indexed 0..N in packing order.
#[derive(Debug, Clone)]
pub struct ParticleSet {
    /// Ids from the packing file.
    pub ids: Vec<i64>,
    /// Index into the scene's species list.
    pub species: Vec<usize>,
    /// Radius a_i, d0.
    pub radius: Vec<f64>,
    /// Mass m_i, m0.
    pub mass: Vec<f64>,
    /// 1 / m_i.
    pub inv_mass: Vec<f64>,
    /// 1 / I_i with I = (2/5) m a^2 (solid sphere).
    pub inv_inertia: Vec<f64>,
    /// Centre, d0.
    pub position: Vec<Vector>,
    /// Velocity, d0/t0.
    pub velocity: Vec<Vector>,
    /// Angular velocity, 1/t0.
    pub spin: Vec<Vector>,
}

impl ParticleSet {
    /// The particles of `loaded`'s packing, with their species' masses and inertias.
    pub fn from_scene(loaded: &LoadedScene) -> ParticleSet {
        let scene = &loaded.scene;
        let n = loaded.particles.len();
        let mut set = ParticleSet {
            ids: Vec::with_capacity(n),
            species: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            inv_mass: Vec::with_capacity(n),
            inv_inertia: Vec::with_capacity(n),
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            spin: Vec::with_capacity(n),
        };
        for p in &loaded.particles {
            let species = scene
                .species
                .iter()
                .position(|s| *s.name == *p.species)
                .expect("species validated on load");
            let mass = scene.species[species].mass_of(2.0 * p.radius);
            set.ids.push(p.id);
            set.species.push(species);
            set.radius.push(p.radius);
            set.mass.push(mass);
            set.inv_mass.push(1.0 / mass);
            set.inv_inertia
                .push(1.0 / (0.4 * mass * p.radius * p.radius));
            set.position.push(p.position);
            set.velocity.push(p.velocity);
            set.spin.push(p.spin);
        }
        set
    }

    /// Keeps the particles whose `keep` is true, in their order (the others left the scene).
    pub fn keep_only(&mut self, keep: &[bool]) {
        keep_where(&mut self.ids, keep);
        keep_where(&mut self.species, keep);
        keep_where(&mut self.radius, keep);
        keep_where(&mut self.mass, keep);
        keep_where(&mut self.inv_mass, keep);
        keep_where(&mut self.inv_inertia, keep);
        keep_where(&mut self.position, keep);
        keep_where(&mut self.velocity, keep);
        keep_where(&mut self.spin, keep);
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Index of each particle id (contact records name particles by id).
    pub fn index_by_id(&self) -> IdIndex {
        IdIndex::new(&self.ids)
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Translational plus rotational kinetic energy, m0 g d0.
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * self.velocity[i].length_squared()
                    + 0.5 / self.inv_inertia[i] * self.spin[i].length_squared()
            })
            .sum()
    }

    /// Total linear momentum, m0 d0/t0.
    pub fn momentum(&self) -> Vector {
        (0..self.len())
            .map(|i| self.mass[i] * self.velocity[i])
            .sum()
    }
}

/// Keeps the items of `v` whose `keep` is true, in order.
pub fn keep_where<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// rapier's bodies and colliders of a scene: one dynamic body per sphere (collider user data =
/// particle index), and the kinematic container.
pub(crate) struct RapierBodies {
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    /// Body of particle i.
    pub particle_bodies: Vec<RigidBodyHandle>,
    /// The kinematic base (and the wall, when it moves with the base; a still wall gets a
    /// body of its own that nothing moves).
    pub container_body: RigidBodyHandle,
    /// A `[[boundary]]` scene's kinematic body of each boundary, in the scene's order (then
    /// the container's bodies hold no collider).
    pub boundary_bodies: Vec<RigidBodyHandle>,
    /// The `[[body]]`s', in the scene's order.
    pub body_handles: Vec<RigidBodyHandle>,
}

impl RapierBodies {
    /// Every sphere a dynamic body whose contacts all go through the contact-modification
    /// hook. (Pairs of two common spheres were once left to their colliders' own material and
    /// rapier's contact recycling: 23% faster, but the resting bed's overlaps doubled, +115%
    /// against the law's instead of +3%: docs/performance.md.)
    pub fn build(
        particles: &ParticleSet,
        container: &Container,
        boundaries: Option<&crate::boundary::BoundarySet>,
        rigid_bodies: &[crate::body::Body],
    ) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut particle_bodies = Vec::with_capacity(particles.len());
        let filter = PARTICLE_GROUP | CONTAINER_GROUP | BODY_GROUP;
        for i in 0..particles.len() {
            let body = RigidBodyBuilder::dynamic()
                .translation(particles.position[i])
                .linvel(particles.velocity[i])
                .angvel(particles.spin[i])
                .can_sleep(false)
                .build();
            let handle = bodies.insert(body);
            let collider = ColliderBuilder::ball(particles.radius[i])
                .mass(particles.mass[i])
                .user_data(i as u128)
                .collision_groups(InteractionGroups::new(
                    PARTICLE_GROUP,
                    filter,
                    InteractionTestMode::And,
                ))
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
                .build();
            colliders.insert_with_parent(collider, handle, &mut bodies);
            particle_bodies.push(handle);
        }
        let container_body = bodies.insert(
            RigidBodyBuilder::kinematic_position_based()
                .translation(Vector::new(0.0, 0.0, container.base_z(0.0)))
                .build(),
        );
        let wall_body = if container.wall_moves {
            container_body
        } else {
            bodies.insert(RigidBodyBuilder::kinematic_position_based().build())
        };
        let mut boundary_bodies = Vec::new();
        match boundaries {
            None => {
                let (base, walls) = container_colliders(container);
                colliders.insert_with_parent(base, container_body, &mut bodies);
                for wall in walls {
                    colliders.insert_with_parent(wall, wall_body, &mut bodies);
                }
            }
            Some(set) => {
                let extents = set.extents_for(&particles.position);
                for (k, b) in set.boundaries.iter().enumerate() {
                    let body = bodies.insert(
                        RigidBodyBuilder::kinematic_position_based()
                            .pose(rapier_pose(&b.motion.pose(0.0)))
                            .build(),
                    );
                    if !b.shutter {
                        let collider = boundary_collider(&b.shape, extents[k])
                            .user_data(BOUNDARY_TAG + k as u128)
                            .collision_groups(InteractionGroups::new(
                                CONTAINER_GROUP,
                                PARTICLE_GROUP | BODY_GROUP,
                                InteractionTestMode::And,
                            ))
                            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
                            .build();
                        colliders.insert_with_parent(collider, body, &mut bodies);
                    }
                    boundary_bodies.push(body);
                }
            }
        }
        let body_handles = (rigid_bodies.iter().enumerate())
            .map(|(k, b)| insert_body(k, b, &mut bodies, &mut colliders))
            .collect();
        RapierBodies {
            bodies,
            colliders,
            particle_bodies,
            container_body,
            boundary_bodies,
            body_handles,
        }
    }
}

/// A boundary frame's pose as rapier's: x_world = R x + (point - R point + translation). The
/// rotation is built from the axis and angle, continuous in time (a quaternion taken from the
/// matrix flips sign along the way, and rapier would read the flip as a whole turn in a step).
pub(crate) fn rapier_pose(pose: &crate::boundary::Pose) -> Pose {
    let rotation = Rotation::from_axis_angle(pose.axis, pose.angle);
    Pose::from_parts(
        pose.point - pose.rotation * pose.point + pose.translation,
        rotation,
    )
}

/// A boundary's collider in its own frame: a half-space for a plane, a ball or a cuboid for a
/// sphere or box obstacle, and its tessellated surface (`extent` d0 wide where infinite) as a
/// triangle mesh for the others (containers, tubes, cones, disks, meshes).
/// `[[body]]` k as a rapier body whose frame is its shape's: dynamic when free (its mass
/// spread evenly, so rapier's inertia is the body's), kinematic when fixed or driven.
fn insert_body(
    k: usize,
    body: &crate::body::Body,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> RigidBodyHandle {
    let state = body.start();
    let builder = if body.is_free() {
        RigidBodyBuilder::dynamic()
    } else {
        RigidBodyBuilder::kinematic_position_based()
    };
    let handle = bodies.insert(
        builder
            .pose(body.shape_pose(&state))
            .linvel(state.velocity)
            .angvel(
                body.inertia
                    .omega(&state.orientation, state.angular_momentum),
            )
            .can_sleep(false)
            .build(),
    );
    let collider = ColliderBuilder::new(body.shape.clone())
        .mass(body.inertia.mass)
        .user_data(BODY_TAG + k as u128)
        .collision_groups(InteractionGroups::new(
            BODY_GROUP,
            PARTICLE_GROUP | CONTAINER_GROUP | BODY_GROUP,
            InteractionTestMode::And,
        ))
        .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
        .build();
    colliders.insert_with_parent(collider, handle, bodies);
    handle
}

fn boundary_collider(shape: &crate::boundary::Shape, extent: f64) -> ColliderBuilder {
    let collider = crate::body::BoundaryCollider::of(shape, extent)
        .expect("a boundary's surface is a valid triangle mesh");
    ColliderBuilder::new(collider.shape).position(collider.local)
}

/// Base slab and a ring of thin cuboids for the wall, in their bodies' frames. The cuboids'
/// inner faces touch the cylinder at their centres; their corners stand 0.2% of the radius
/// outside it (48 segments).
fn container_colliders(container: &Container) -> (Collider, Vec<Collider>) {
    let groups = InteractionGroups::new(
        CONTAINER_GROUP,
        PARTICLE_GROUP | BODY_GROUP,
        InteractionTestMode::And,
    );
    let thickness = 0.5;
    // In the wall body's frame: the base's at rest when the wall moves with it, the world's
    // (the span is fixed) when it is still.
    let (bottom, top) = container.wall_span(0.0);
    let (bottom, top) = if container.wall_moves {
        (0.0, top - bottom)
    } else {
        (bottom, top)
    };
    let half_height = (top - bottom) / 2.0;
    let outer = container.radius + thickness;
    let base = ColliderBuilder::cuboid(outer, outer, thickness / 2.0)
        .translation(Vector::new(0.0, 0.0, -thickness / 2.0))
        .collision_groups(groups)
        .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
        .user_data(BASE_TAG)
        .build();
    let half_width =
        (container.radius + thickness) * (std::f64::consts::PI / WALL_SEGMENTS as f64).tan();
    let walls = (0..WALL_SEGMENTS)
        .map(|k| {
            let angle = 2.0 * std::f64::consts::PI * k as f64 / WALL_SEGMENTS as f64;
            let centre =
                (container.radius + thickness / 2.0) * Vector::new(angle.cos(), angle.sin(), 0.0);
            ColliderBuilder::cuboid(thickness / 2.0, half_width, half_height)
                .translation(centre + Vector::new(0.0, 0.0, bottom + half_height))
                .rotation(Vector::new(0.0, 0.0, angle))
                .collision_groups(groups)
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
                .user_data(WALL_TAG)
                .build()
        })
        .collect();
    (base, walls)
}

#[cfg(test)]
mod tests {
    use super::IdIndex;

    #[test]
    fn ids_find_their_index_dense_or_scattered() {
        for ids in [vec![3, 1, 2, 5], vec![10, -4, 1 << 40, 7]] {
            let index = IdIndex::new(&ids);
            assert_eq!(
                matches!(index, IdIndex::Dense { .. }),
                ids[0] == 3,
                "a compact range is a table"
            );
            for (k, &id) in ids.iter().enumerate() {
                assert_eq!(index.get(id), Some(k));
            }
            for missing in [4, 0, -5, i64::MAX, i64::MIN] {
                assert_eq!(index.get(missing), None, "{missing}");
            }
        }
    }
}

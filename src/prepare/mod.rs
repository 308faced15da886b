//! Initial beds as the paper makes them (Section II): the large sphere on the axis at the
//! bottom, held fixed to the base, small spheres on a loose staggered lattice around and above
//! it; the container vibrated at high frequency until the bed height is steady; then the
//! vibration stopped and the bed relaxed until the kinetic energy per particle is below a
//! threshold.

use crate::boundary::PlacedBoundary;
use crate::engine::{DemEngine, Engine, EngineError};
use crate::scene::{LoadedScene, PackedParticle, Scene, SceneError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d_f64::math::Vector;

/// Clearance kept between lattice sites and from the wall, d0.
const GAP: f64 = 0.02;

/// How the species are arranged on the lattice (`bnp prepare --layout`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Layout {
    /// The lone large sphere (the largest species, when it has one particle) at the bottom on
    /// the container's axis, the other species stacked above in the scene's order (the
    /// paper's start); without a lone large sphere, every species stacked from the largest
    /// up.
    #[default]
    LargeBottom,
    /// Every species stacked in the scene's order, the first at the bottom.
    Layered,
    /// The species shuffled over the lattice (seeded).
    Mixed,
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> Result<Layout, String> {
        match s {
            "large-bottom" => Ok(Layout::LargeBottom),
            "layered" => Ok(Layout::Layered),
            "mixed" => Ok(Layout::Mixed),
            other => Err(format!(
                "`{other}` is not a layout: large-bottom, layered or mixed"
            )),
        }
    }
}

/// The paper's start ([`Layout::LargeBottom`]) of `scene`; see [`lattice_bed_with`].
pub fn lattice_bed(scene: &Scene, seed: u64) -> Result<Vec<PackedParticle>, SceneError> {
    lattice_bed_with(scene, seed, Layout::LargeBottom)
}

/// Places `scene.species` counts inside the scene's boundaries (the paper's container, or its
/// `[[boundary]]` list, at t = 0): first the `[[place]]` bodies where the scene puts them,
/// then (large-bottom) the lone large sphere on the axis at the bottom, then the rest on a
/// lattice of the smallest species' size (the paper's loose one, or a compact one when the
/// loose one cannot hold them), each taking the first site from the bottom where it fits,
/// with small random velocities (|v| < 0.1) to break symmetry.
pub fn lattice_bed_with(
    scene: &Scene,
    seed: u64,
    layout: Layout,
) -> Result<Vec<PackedParticle>, SceneError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let container = scene.container();
    // The shutters are closed while the bed is made.
    let boundaries = scene
        .boundary_set(&container)
        .with_shutters_closed()
        .at(0.0);
    let region = Region::of(&boundaries, scene.boundary.is_empty())?;
    let mut particles = Vec::new();
    let mut id = 1;
    let mut placed_count: std::collections::HashMap<&str, usize> = Default::default();
    for (k, place) in scene.place.iter().enumerate() {
        let species = scene
            .species
            .iter()
            .find(|s| s.name == place.species)
            .ok_or_else(|| SceneError::Invalid {
                key: format!("place[{k}].species"),
                message: format!("`{}` is not a species of the scene", place.species),
            })?;
        *placed_count.entry(species.name.as_str()).or_default() += 1;
        particles.push(PackedParticle {
            id,
            species: species.name.as_str().into(),
            position: Vector::from(place.position),
            radius: species.diameter / 2.0,
            velocity: Vector::from(place.velocity),
            spin: Vector::ZERO,
        });
        id += 1;
    }
    let big_name = (layout == Layout::LargeBottom)
        .then(|| lone_large_species(scene))
        .flatten()
        .filter(|name| !placed_count.contains_key(name.as_str()));
    let big = scene
        .species
        .iter()
        .find(|s| Some(&s.name) == big_name.as_ref());
    if let Some(s) = big {
        let a = s.diameter / 2.0;
        // As low on the axis as it fits (touching a flat bottom, so it carries the bed once
        // released; higher up a hopper's narrowing cone).
        let fits = |z: f64| {
            let centre = Vector::new(region.centre.x, region.centre.y, z);
            clear_of_boundaries(&boundaries, centre, a * (1.0 - 1e-9))
        };
        let z = (0..)
            .map(|k| region.bottom + a + k as f64 * GAP)
            .take_while(|&z| z <= region.top)
            .find(|&z| fits(z))
            .ok_or_else(|| region.full_error(particles.len(), scene))?;
        particles.push(PackedParticle {
            id,
            species: s.name.as_str().into(),
            position: Vector::new(region.centre.x, region.centre.y, z),
            radius: a,
            velocity: Vector::ZERO,
            spin: Vector::ZERO,
        });
        id += 1;
    }
    let mut rest: Vec<(String, f64)> = Vec::new();
    let mut stacked: Vec<&crate::scene::SpeciesParams> = scene
        .species
        .iter()
        .filter(|s| Some(s.name.as_str()) != big.map(|b| b.name.as_str()))
        .collect();
    if layout == Layout::LargeBottom && big.is_none() {
        // No lone large sphere: the large ones at the bottom all the same, the species
        // stacked from the largest up.
        stacked.sort_by(|a, b| b.diameter.total_cmp(&a.diameter));
    }
    for s in stacked {
        let placed = placed_count.get(s.name.as_str()).copied().unwrap_or(0);
        for _ in 0..s.count.saturating_sub(placed) {
            let d = s.diameter * (1.0 + s.polydispersity * rng.random_range(-1.0..=1.0));
            rest.push((s.name.clone(), d / 2.0));
        }
    }
    if layout == Layout::Mixed {
        use rand::seq::SliceRandom;
        rest.shuffle(&mut rng);
    }
    let bodies: Vec<(Vector, f64)> = particles.iter().map(|p| (p.position, p.radius)).collect();
    // The scene's `[[body]]`s where they start (held there while the bed settles).
    let (rigid, _) = scene.bodies()?;
    let rigid: Vec<_> = (rigid.into_iter())
        .map(|b| {
            let pose = b.shape_pose(&b.initial);
            (b, pose)
        })
        .collect();
    let sites = Sites {
        region: &region,
        boundaries: &boundaries,
        bodies: &bodies,
        rigid: &rigid,
    };
    // The paper's loose lattice first; the compact one only when the loose one cannot hold
    // the counts (the same jitter, so a bed that fits loose is as it always was).
    let placed = sites
        .fill(&rest, Stacking::Loose, rng.clone())
        .or_else(|_| sites.fill(&rest, Stacking::Compact, rng))
        .map_err(|placed| region.full_error(particles.len() + placed, scene))?;
    for (species, position, radius, velocity) in placed {
        particles.push(PackedParticle {
            id,
            species: species.into(),
            position,
            radius,
            velocity,
            spin: Vector::ZERO,
        });
        id += 1;
    }
    Ok(particles)
}

/// How far apart [`Sites`] stacks its square layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stacking {
    /// One spacing apart: the paper's loose staggered lattice (about 0.45 of the free volume).
    Loose,
    /// Spacing / sqrt 2 apart: the half-spacing offset then makes a face-centred cubic
    /// lattice whose nearest sites are one spacing apart (about 0.64 of the free volume at
    /// 1.05 d, a random close packing's worth).
    Compact,
}

/// The sites the particles not placed by the scene take, bottom up: staggered square layers
/// (each offset by half a spacing both ways) of spacing 1.05 times the smallest species'
/// largest diameter. Each particle, in the layout's order, takes the first site where it
/// fits: clear of every boundary and placed body by its species' largest radius plus
/// [`GAP`], and of the particles already placed. So the small spheres fill a lattice of their
/// own size and a larger sphere takes a site with room around it, whatever the mixture.
struct Sites<'a> {
    region: &'a Region,
    boundaries: &'a [PlacedBoundary],
    /// The `[[place]]` bodies and the lone large sphere: centre and radius, d0.
    bodies: &'a [(Vector, f64)],
    /// The scene's `[[body]]`s and their shapes' poses.
    rigid: &'a [(crate::body::Body, parry3d_f64::math::Pose)],
}

/// A particle placed on a site: species, centre, radius, velocity.
type SitePlacement = (String, Vector, f64, Vector);

impl Sites<'_> {
    /// Places `rest` (species and radius, in order) with the jitter of `rng`; Err with the
    /// number placed when the region is full.
    fn fill(
        &self,
        rest: &[(String, f64)],
        stacking: Stacking,
        mut rng: ChaCha8Rng,
    ) -> Result<Vec<SitePlacement>, usize> {
        // Per species, its largest realised diameter: its clearance from walls and bodies.
        let mut species_diameter: std::collections::HashMap<&str, f64> = Default::default();
        for (name, a) in rest {
            let d = species_diameter.entry(name.as_str()).or_insert(0.0);
            *d = d.max(2.0 * a);
        }
        let lattice_diameter = species_diameter
            .values()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let spacing = 1.05 * lattice_diameter;
        let pitch = match stacking {
            Stacking::Loose => spacing,
            Stacking::Compact => spacing / std::f64::consts::SQRT_2,
        };
        let lattice_clearance = lattice_diameter / 2.0 + GAP;
        let smallest_radius = rest.iter().map(|(_, a)| *a).fold(f64::INFINITY, f64::min);
        let largest_radius = rest.iter().map(|(_, a)| *a).fold(0.0, f64::max);
        let clear = |site: Vector, clearance: f64| {
            self.region.holds_across(site, clearance)
                && clear_of_boundaries(self.boundaries, site, clearance)
                && self
                    .bodies
                    .iter()
                    .all(|&(c, r)| (site - c).length() >= r + clearance)
                && (self.rigid.iter())
                    .all(|(body, pose)| body.touch_sphere(pose, site, clearance).is_none())
        };
        let n = (self.region.half_width / spacing).ceil() as i64 + 1;
        // Sites clear for the lattice species, with whether one is taken (or blocked for good
        // by a placed neighbour), in the order they are filled.
        let mut open: Vec<(Vector, bool)> = Vec::new();
        let mut layers = 0usize;
        let mut first_open = 0usize;
        let mut placed: Vec<SitePlacement> = Vec::with_capacity(rest.len());
        let mut grid = NeighbourGrid::new(2.0 * largest_radius.max(f64::MIN_POSITIVE));
        for (species, a) in rest {
            let clearance = species_diameter[species.as_str()] / 2.0 + GAP;
            let mut k = first_open;
            let site = loop {
                if k == open.len() {
                    let z = self.region.bottom + lattice_clearance + layers as f64 * pitch;
                    if z > self.region.top {
                        return Err(placed.len());
                    }
                    let offset = if layers.is_multiple_of(2) {
                        0.0
                    } else {
                        spacing / 2.0
                    };
                    for ix in -n..=n {
                        for iy in -n..=n {
                            let site = Vector::new(
                                self.region.centre.x + ix as f64 * spacing + offset,
                                self.region.centre.y + iy as f64 * spacing + offset,
                                z,
                            );
                            if clear(site, lattice_clearance) {
                                open.push((site, false));
                            }
                        }
                    }
                    layers += 1;
                    continue;
                }
                let (site, taken) = open[k];
                if !taken {
                    let nearest = grid.nearest_gap(site, *a, &placed);
                    if nearest < -1e-12 * a {
                        // Too close to a placed particle even for the smallest one: no one
                        // will take it.
                        if nearest + (a - smallest_radius) < 0.0 {
                            open[k].1 = true;
                        }
                    } else if clearance == lattice_clearance || clear(site, clearance) {
                        open[k].1 = true;
                        break site;
                    }
                }
                k += 1;
            };
            while first_open < open.len() && open[first_open].1 {
                first_open += 1;
            }
            let velocity = Vector::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            grid.insert(site, placed.len());
            placed.push((species.clone(), site, *a, velocity));
        }
        Ok(placed)
    }
}

/// The particles placed so far, binned in cubes of a side no smaller than any two radii, so a
/// site's neighbours are in the 27 cubes around it.
struct NeighbourGrid {
    cell: f64,
    cells: std::collections::HashMap<[i64; 3], Vec<usize>>,
}

impl NeighbourGrid {
    fn new(cell: f64) -> Self {
        NeighbourGrid {
            cell,
            cells: Default::default(),
        }
    }

    fn key(&self, x: Vector) -> [i64; 3] {
        [x.x, x.y, x.z].map(|c| (c / self.cell).floor() as i64)
    }

    fn insert(&mut self, x: Vector, index: usize) {
        self.cells.entry(self.key(x)).or_default().push(index);
    }

    /// The smallest surface gap (negative: overlap) between a sphere of radius `a` at `x` and
    /// the placed particles, d0 (infinite with none near).
    fn nearest_gap(&self, x: Vector, a: f64, placed: &[SitePlacement]) -> f64 {
        let [i, j, k] = self.key(x);
        let mut gap = f64::INFINITY;
        for di in -1..=1 {
            for dj in -1..=1 {
                for dk in -1..=1 {
                    for &p in self
                        .cells
                        .get(&[i + di, j + dj, k + dk])
                        .into_iter()
                        .flatten()
                    {
                        let (_, c, r, _) = &placed[p];
                        gap = gap.min((x - *c).length() - r - a);
                    }
                }
            }
        }
        gap
    }
}

/// Whether a sphere of radius `a` centred at `x` lies in the space every boundary leaves to
/// the particles (decided for the whole boundary, so a site far from a mesh's surface is
/// placed by its side, not taken for inside) and touches none of them.
fn clear_of_boundaries(boundaries: &[PlacedBoundary], x: Vector, a: f64) -> bool {
    boundaries.iter().all(|b| {
        let mut touched = false;
        b.touches_of_chunk(&[x], &[a], |_, _| touched = true);
        b.encloses(x) && !touched
    })
}

/// Where the lattice goes: the bounding box of the space every boundary leaves to the
/// particles, as far as the shapes bound it (`Shape::inside_bounds`). Open tubes join end to
/// end (a hopper's cone under its cylinder), so their boxes are united before the others cut
/// them; each site is then checked against every boundary itself.
struct Region {
    /// The box's corners, d0.
    lo: Vector,
    hi: Vector,
    /// The box's middle across gravity (x, y), d0.
    centre: Vector,
    /// Half its larger side across gravity, d0.
    half_width: f64,
    /// Its floor and top, d0 (the top may be infinite: an open container).
    bottom: f64,
    top: f64,
    /// The paper's container (its height is `container.height`).
    paper_container: bool,
}

impl Region {
    fn of(
        boundaries: &[crate::boundary::PlacedBoundary],
        paper_container: bool,
    ) -> Result<Region, SceneError> {
        let (mut lo, mut hi) = (
            Vector::splat(f64::NEG_INFINITY),
            Vector::splat(f64::INFINITY),
        );
        let mut tubes: Option<(Vector, Vector)> = None;
        // A rotating boundary's bounds are its own frame's: only those about its axis hold.
        for b in boundaries.iter().filter(|b| !b.rotates) {
            let (l, h) = b.shape.inside_bounds();
            if b.shape.is_open_tube() {
                tubes = Some(tubes.map_or((l, h), |(tl, th)| (tl.min(l), th.max(h))));
            } else {
                lo = lo.max(l);
                hi = hi.min(h);
            }
        }
        if let Some((l, h)) = tubes {
            lo = lo.max(l);
            hi = hi.min(h);
        }
        let sideways = [lo.x, lo.y, hi.x, hi.y].iter().all(|v| v.is_finite());
        if !sideways || !lo.z.is_finite() {
            return Err(SceneError::Invalid {
                key: "boundary".into(),
                message: "the boundaries do not enclose a floor and sides for `bnp prepare` to fill (a box, a closed tube or a floor inside a container); add walls, or write the packing yourself".into(),
            });
        }
        Ok(Region {
            lo,
            hi,
            centre: 0.5 * (lo + hi),
            half_width: (0.5 * (hi.x - lo.x)).max(0.5 * (hi.y - lo.y)),
            bottom: lo.z,
            top: hi.z,
            paper_container,
        })
    }

    /// Whether a sphere of radius `a` at `x` is within the box across gravity (the lattice
    /// spans the larger side both ways; a tube's open ends bound nothing else).
    fn holds_across(&self, x: Vector, a: f64) -> bool {
        (self.lo.x + a..=self.hi.x - a).contains(&x.x)
            && (self.lo.y + a..=self.hi.y - a).contains(&x.y)
    }

    fn full_error(&self, placed: usize, scene: &Scene) -> SceneError {
        let total: usize = scene.species.iter().map(|s| s.count).sum();
        if self.paper_container {
            SceneError::Invalid {
                key: "container.height".into(),
                message: format!(
                    "the lattice needs more than {} d0 of height; raise it or lower the counts",
                    scene.container.height
                ),
            }
        } else {
            SceneError::Invalid {
                key: "boundary".into(),
                message: format!(
                    "the boundaries hold {placed} of the {total} particles even on the compact lattice (face-centred cubic, nearest sites 1.05 times the smallest species' diameter apart: 0.64 of the volume away from walls, 0.46 in a closed 10 d0 cube; a mixture's larger spheres take sites with room around them); make the container larger or lower the counts"
                ),
            }
        }
    }
}

/// Relaxation settings.
#[derive(Debug, Clone, Copy)]
pub struct SettleParams {
    /// Stop once the kinetic energy per particle is below this, m0 g d0.
    pub kinetic_energy_per_particle: f64,
    /// Give up after this much simulated time, t0.
    pub max_time: f64,
}

impl Default for SettleParams {
    fn default() -> Self {
        SettleParams {
            kinetic_energy_per_particle: 1e-6,
            max_time: 200.0,
        }
    }
}

/// High-frequency compaction settings. The bed height is the small spheres' centre-of-mass
/// height averaged over a window of `window_periods` vibration periods; it is steady when two
/// consecutive windows differ by less than `steady_tolerance` (relative).
#[derive(Debug, Clone, Copy)]
pub struct CompactParams {
    /// Amplitude, d0.
    pub amplitude: f64,
    /// Frequency, 1/t0.
    pub frequency: f64,
    /// Periods per averaging window of the bed height.
    pub window_periods: usize,
    /// Relative change of the bed height between windows that counts as steady.
    pub steady_tolerance: f64,
    /// Longest vibration, t0.
    pub max_time: f64,
}

impl Default for CompactParams {
    /// A = 0.02 d0 at f = 2/t0 (Gamma = 3.2, 19 times the shaking frequency), windows of 10
    /// periods (5 t0), steady at 0.2%.
    fn default() -> Self {
        CompactParams {
            amplitude: 0.02,
            frequency: 2.0,
            window_periods: 10,
            steady_tolerance: 2e-3,
            max_time: 100.0,
        }
    }
}

/// What preparation reached.
#[derive(Debug, Clone)]
pub struct SettledBed {
    /// The bed.
    pub particles: Vec<PackedParticle>,
    /// Time vibrated at high frequency, t0 (0 when relaxed only).
    pub vibration_time: f64,
    /// Time relaxed, t0.
    pub time: f64,
    /// Kinetic energy per particle at the end, m0 g d0.
    pub kinetic_energy_per_particle: f64,
    /// Height of the highest particle top, d0.
    pub bed_height: f64,
    /// Particle volume over the container's volume up to the bed height: the paper's
    /// cylinder, or the space a `[[boundary]]` scene's boundaries leave within the bed's
    /// bounding box (counted on a grid).
    pub packing_fraction: Option<f64>,
    /// Mean particle-particle contacts per particle.
    pub coordination: f64,
}

impl SettledBed {
    /// Whether relaxation reached the kinetic-energy target (not just the time limit).
    pub fn is_relaxed(&self, params: &SettleParams) -> bool {
        self.kinetic_energy_per_particle <= params.kinetic_energy_per_particle
    }
}

/// Relaxes `particles` under gravity in the scene's container held still, with the scene's
/// contact law, until the kinetic energy per particle is below the threshold.
pub fn settle(
    scene: &Scene,
    particles: Vec<PackedParticle>,
    params: SettleParams,
) -> Result<SettledBed, SettleError> {
    let mut still = held_bodies(scene);
    still.vibration = None;
    // Nothing leaves while the bed settles (its orifice is shut).
    still.sink = None;
    let loaded = LoadedScene::from_parts(still, particles)?;
    let mut engine = DemEngine::new(&loaded);
    // The boundaries stay where they start (a drum does not turn while its bed settles), the
    // shutters closed.
    engine.close_shutters();
    engine.stop_vibration();
    // The `[[place]]` bodies (the first particles) stay where the scene puts them.
    for i in 0..scene.place.len() {
        engine.hold(i);
    }
    relax(&mut engine, params, &mut |_| {})?;
    Ok(settled(&loaded, &engine, 0.0))
}

/// The scene with its `[[body]]`s fixed where they start (a driven one at its motion's rest
/// pose): the bed settles around them, as around the `[[place]]` bodies.
fn held_bodies(scene: &Scene) -> Scene {
    let mut held = scene.clone();
    for b in &mut held.body {
        b.fixed = true;
        b.motion = None;
    }
    held
}

/// The paper's preparation: the large sphere (a species of count 1, on the axis) held to the
/// base, high-frequency vibration until the bed height is steady, then the vibration off and
/// the large sphere released while the bed relaxes.
pub fn compact_and_settle(
    scene: &Scene,
    particles: Vec<PackedParticle>,
    compact: CompactParams,
    params: SettleParams,
    progress: &mut dyn FnMut(&PrepareProgress),
) -> Result<SettledBed, SettleError> {
    let mut shaken = held_bodies(scene);
    shaken.sink = None;
    shaken.vibration = Some(crate::scene::VibrationParams {
        amplitude: compact.amplitude,
        frequency: compact.frequency,
        gamma: None,
        changes: Vec::new(),
    });
    let held_species: Vec<String> = lone_large_species(scene).into_iter().collect();
    let loaded = LoadedScene::from_parts(shaken, particles)?;
    let mut engine = DemEngine::new(&loaded);
    engine.close_shutters();
    // The lone large sphere, and the `[[place]]` bodies (the first particles).
    for (i, p) in loaded.particles.iter().enumerate() {
        if held_species.iter().any(|s| **s == *p.species) || i < scene.place.len() {
            engine.hold(i);
        }
    }
    let small: Vec<usize> = (0..loaded.particles.len())
        .filter(|&i| {
            !held_species
                .iter()
                .any(|s| **s == *loaded.particles[i].species)
        })
        .collect();
    let window_steps =
        ((compact.window_periods as f64 / compact.frequency) / engine.dt()).round() as u64;
    let mut previous: Option<f64> = None;
    loop {
        let mut height_sum = 0.0;
        for _ in 0..window_steps {
            engine.step()?;
            height_sum += small
                .iter()
                .map(|&i| engine.particles().position[i].z)
                .sum::<f64>()
                / small.len().max(1) as f64;
        }
        let height = height_sum / window_steps as f64;
        progress(&PrepareProgress {
            phase: "compacting",
            time: engine.time(),
            value: height,
        });
        let steady = previous.is_some_and(|h| ((height - h) / h).abs() < compact.steady_tolerance);
        previous = Some(height);
        if steady || engine.time() >= compact.max_time {
            break;
        }
    }
    // Stop the vibration at a whole number of periods, where the base is back at z = 0.
    let vibration_time = engine.time();
    let periods = (vibration_time * compact.frequency).round();
    while engine.time() * compact.frequency < periods - 0.5 * engine.dt() * compact.frequency {
        engine.step()?;
    }
    engine.stop_vibration();
    engine.release_all();
    relax(&mut engine, params, progress)?;
    Ok(settled(&loaded, &engine, vibration_time))
}

/// Where preparation is, for a progress display.
#[derive(Debug, Clone, Copy)]
pub struct PrepareProgress {
    /// `compacting` or `relaxing`.
    pub phase: &'static str,
    /// Simulated time, t0.
    pub time: f64,
    /// Compacting: the window's mean height of the small spheres (d0); relaxing: the kinetic
    /// energy per particle (m0 g d0).
    pub value: f64,
}

/// Steps until the kinetic energy per particle is below the threshold or time runs out.
fn relax(
    engine: &mut DemEngine,
    params: SettleParams,
    progress: &mut dyn FnMut(&PrepareProgress),
) -> Result<f64, EngineError> {
    let n = engine.particles().len() as f64;
    let check_every = (0.05 / engine.dt()).ceil() as u64;
    let start = engine.time();
    loop {
        engine.step()?;
        if engine.steps().is_multiple_of(check_every) {
            let ke = engine.particles().kinetic_energy() / n;
            progress(&PrepareProgress {
                phase: "relaxing",
                time: engine.time(),
                value: ke,
            });
            if ke < params.kinetic_energy_per_particle || engine.time() - start >= params.max_time {
                return Ok(ke);
            }
        }
    }
}

/// The species placed on the axis: the largest, when it has a single particle.
fn lone_large_species(scene: &Scene) -> Option<String> {
    scene
        .species
        .iter()
        .filter(|s| s.count == 1 && scene.species.len() > 1)
        .max_by(|a, b| a.diameter.total_cmp(&b.diameter))
        .map(|s| s.name.clone())
}

fn settled(loaded: &LoadedScene, engine: &DemEngine, vibration_time: f64) -> SettledBed {
    let p = engine.particles();
    let particles = loaded
        .particles
        .iter()
        .enumerate()
        .map(|(i, original)| PackedParticle {
            position: p.position[i],
            // A `[[place]]` body (the first particles) leaves with its own velocity.
            velocity: loaded
                .scene
                .place
                .get(i)
                .map_or(Vector::ZERO, |place| Vector::from(place.velocity)),
            spin: Vector::ZERO,
            ..original.clone()
        })
        .collect();
    // The highest sphere top (below z = 0 in a drum centred on its axis).
    let bed_height = (0..p.len())
        .map(|i| p.position[i].z + p.radius[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let packing_fraction = crate::post::packing::packing_fraction(
        &loaded.scene,
        &p.position,
        &p.radius,
        engine.time(),
    );
    SettledBed {
        particles,
        vibration_time,
        time: engine.time() - vibration_time,
        kinetic_energy_per_particle: p.kinetic_energy() / p.len() as f64,
        bed_height,
        packing_fraction,
        coordination: 2.0 * engine.summary().particle_contacts as f64 / p.len() as f64,
    }
}

#[derive(Debug, thiserror::Error)]
/// Why a bed could not be settled.
pub enum SettleError {
    #[error(transparent)]
    /// The scene is invalid.
    Scene(#[from] SceneError),
    #[error(transparent)]
    /// The bed turned unphysical.
    Engine(#[from] EngineError),
}

/// `bnp prepare`: reads the scene (its packing need not exist yet), builds, compacts (unless
/// `compact` is None) and relaxes a bed, and writes it as a packing CSV.
pub fn prepare_file(
    scene_path: &std::path::Path,
    overrides: &[String],
    out: &std::path::Path,
    overwrite: bool,
    how: &PrepareParams,
    progress: &mut dyn FnMut(&PrepareProgress),
) -> Result<SettledBed, PrepareError> {
    if out.exists() && !overwrite {
        return Err(PrepareError::Exists(out.to_owned()));
    }
    let scene = crate::scene::read_scene(scene_path, overrides)?;
    prepare_packing(&scene, scene_path, out, how, progress)
}

/// Builds, compacts and relaxes `scene`'s bed (its packing need not exist) and writes it to
/// `out` (replacing it; written beside and renamed, so `out` is never half written), with the
/// record of how it was made naming `scene_path`.
pub fn prepare_packing(
    scene: &Scene,
    scene_path: &std::path::Path,
    out: &std::path::Path,
    how: &PrepareParams,
    progress: &mut dyn FnMut(&PrepareProgress),
) -> Result<SettledBed, PrepareError> {
    let (compact, params) = (how.compact, how.settle);
    scene.validate()?;
    let estimate = PrepareEstimate::of(scene, compact.as_ref(), &params);
    crate::run::resources::check_memory(
        &format!("preparing {} particles", estimate.particles),
        estimate.bytes,
        "lower the species counts",
    )
    .map_err(PrepareError::Resources)?;
    let seed = how.seed.unwrap_or(scene.run.seed);
    let lattice = lattice_bed_with(scene, seed, how.layout)?;
    // Compaction shakes the paper's container; a `[[boundary]]` bed is relaxed only.
    let compact = compact.filter(|_| scene.boundary.is_empty());
    let bed = match compact {
        Some(c) => compact_and_settle(scene, lattice, c, params, progress)?,
        None => settle(scene, lattice, params)?,
    };
    let write_err = |path: &std::path::Path| {
        let path = path.to_owned();
        move |source| PrepareError::Write { path, source }
    };
    let staged = out.with_extension(format!("partial-{}.csv", std::process::id()));
    crate::scene::write_packing(&staged, &bed.particles).map_err(write_err(&staged))?;
    std::fs::rename(&staged, out).map_err(write_err(out))?;
    let record = prepare_record(scene_path, seed, &bed, &params);
    let side = prepare_record_path(out);
    std::fs::write(&side, record).map_err(write_err(&side))?;
    Ok(bed)
}

/// How `bnp prepare` makes a bed: the lattice seed (default `run.seed`), the compaction (None:
/// relax the lattice only) and the relaxation.
#[derive(Debug, Clone, Copy)]
pub struct PrepareParams {
    /// Seed of the lattice jitter and polydisperse sizes (default `run.seed`).
    pub seed: Option<u64>,
    /// High-frequency compaction (None: relax the lattice only).
    pub compact: Option<CompactParams>,
    /// When relaxation stops.
    pub settle: SettleParams,
    /// How the species are arranged.
    pub layout: Layout,
}

/// What preparing a scene's bed will take, from the measured cost of a `dem` engine.
#[derive(Debug, Clone, Copy)]
pub struct PrepareEstimate {
    /// Particles in the bed.
    pub particles: usize,
    /// Resident memory, bytes.
    pub bytes: f64,
    /// Longest time (compaction and relaxation to their time limits), seconds on one core.
    pub max_seconds: f64,
}

impl PrepareEstimate {
    /// The estimate for `scene`'s bed with `compact` and `params`.
    pub fn of(scene: &Scene, compact: Option<&CompactParams>, params: &SettleParams) -> Self {
        let particles: usize = scene.species.iter().map(|s| s.count).sum();
        let mut resolved = scene.clone();
        resolved.resolve_defaults();
        let dt = resolved.run.dt.expect("resolve_defaults sets dt");
        let simulated = compact.map_or(0.0, |c| c.max_time) + params.max_time;
        PrepareEstimate {
            particles,
            bytes: particles as f64 * crate::run::resources::DEM_BYTES_PER_PARTICLE,
            max_seconds: particles as f64
                * (simulated / dt)
                * crate::run::resources::DEM_SECONDS_PER_PARTICLE_STEP,
        }
    }
}

/// The packing `out` as a scene at `scene_path` names it: relative to the scene's folder
/// (`../packings/bed.csv`), or absolute when the two share no root.
pub fn packing_path_for(scene_path: &std::path::Path, out: &std::path::Path) -> std::path::PathBuf {
    use std::path::{Component, PathBuf};
    // Components as owned names, `.` dropped.
    let absolute = |p: &std::path::Path| {
        let p = std::path::absolute(p).unwrap_or_else(|_| p.to_owned());
        p.components()
            .filter(|c| *c != Component::CurDir)
            .map(|c| c.as_os_str().to_owned())
            .collect::<Vec<_>>()
    };
    let target = absolute(out);
    let folder = match scene_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => absolute(p),
        _ => absolute(std::path::Path::new(".")),
    };
    let common = target
        .iter()
        .zip(&folder)
        .take_while(|(a, b)| a == b)
        .count();
    if common == 0 {
        return target.iter().collect();
    }
    let mut relative: PathBuf = folder[common..].iter().map(|_| "..").collect();
    relative.extend(&target[common..]);
    relative
}

/// The file beside a packing that says how it was made and how relaxed it is.
pub fn prepare_record_path(packing: &std::path::Path) -> std::path::PathBuf {
    packing.with_extension("prepare.toml")
}

fn prepare_record(
    scene_path: &std::path::Path,
    seed: u64,
    bed: &SettledBed,
    params: &SettleParams,
) -> String {
    format!(
        "# written by bnp prepare {} (reduced units)\nscene = {:?}\nseed = {seed}\nparticles = {}\nrelaxed = {}\nkinetic_energy_per_particle = {:e}  # m0 g d0\nkinetic_energy_target = {:e}  # m0 g d0\nvibration_time = {}  # t0\nrelaxation_time = {}  # t0\nbed_height = {}  # d0\n{}coordination = {}\n",
        env!("CARGO_PKG_VERSION"),
        scene_path.display().to_string(),
        bed.particles.len(),
        bed.is_relaxed(params),
        bed.kinetic_energy_per_particle,
        params.kinetic_energy_per_particle,
        bed.vibration_time,
        bed.time,
        bed.bed_height,
        bed.packing_fraction
            .map_or(String::new(), |f| format!("packing_fraction = {f}\n")),
        bed.coordination
    )
}

#[derive(Debug, thiserror::Error)]
/// Why `bnp prepare` could not make a bed.
pub enum PrepareError {
    #[error(transparent)]
    /// The scene is invalid.
    Scene(#[from] SceneError),
    #[error(transparent)]
    /// Settling failed.
    Settle(#[from] SettleError),
    #[error("cannot write {path}: {source}")]
    /// The packing could not be written.
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("{0} exists (a packing other scenes may use); pass another --out, or --overwrite to replace it")]
    /// The output exists (pass --overwrite).
    Exists(std::path::PathBuf),
    #[error("{0}")]
    /// The bed would not fit in memory.
    Resources(String),
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_packing_is_named_relative_to_its_scene() {
        let name = |scene: &str, out: &str| packing_path_for(Path::new(scene), Path::new(out));
        assert_eq!(
            name("scenes/boundaries/drum.toml", "scenes/packings/drum.csv"),
            Path::new("../packings/drum.csv")
        );
        assert_eq!(
            name("scenes/a.toml", "scenes/packings/a.csv"),
            Path::new("packings/a.csv")
        );
        assert_eq!(name("a.toml", "./b.csv"), Path::new("b.csv"));
    }
}

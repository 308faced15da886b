//! `bnp bench bodies`: what rigid bodies cost among the paper's 7601 spheres. The bed is
//! stepped as it is (the large sphere a particle), with the large sphere replaced by a cube of
//! its volume and density (the small spheres it would overlap removed), and with 100 small
//! spheres replaced as well by convex hulls of 52 points on their sphere (100 triangles
//! each, inscribed, so nothing overlaps more than before), in turns of 50 timed steps on one
//! thread from the same packing.

use crate::body::{BodyParams, BodyShapeKind};
use crate::engine::{DemEngine, Engine};
use crate::scene::{LoadedScene, PackedParticle};
use std::path::Path;
use std::time::Instant;

/// Hull bodies in the third variant.
const HULLS: usize = 100;

/// Steps each bed advances in one timed turn.
const SLICE: u64 = 50;

/// The timings of one benchmark.
#[derive(Debug, Clone)]
pub struct BodiesBenchReport {
    /// Spheres in the plain bed.
    pub particles: usize,
    /// Steps per timed run.
    pub steps: u64,
    /// Wall seconds of each round: no body, one cube, the cube and 100 hulls.
    pub rounds: Vec<[f64; 3]>,
}

impl BodiesBenchReport {
    /// Variant `k`'s time over the plain bed's, the median over the rounds.
    pub fn median_ratio(&self, k: usize) -> f64 {
        let mut ratios: Vec<f64> = self.rounds.iter().map(|r| r[k] / r[0]).collect();
        ratios.sort_by(f64::total_cmp);
        ratios[ratios.len() / 2]
    }
}

impl std::fmt::Display for BodiesBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} spheres, {} steps per run, one thread",
            self.particles, self.steps
        )?;
        for (k, [none, one, many]) in self.rounds.iter().enumerate() {
            writeln!(
                f,
                "round {k}: no body {none:.3} s, one cube {one:.3} s, cube + {HULLS} hulls {many:.3} s"
            )?;
        }
        writeln!(
            f,
            "one cube: {:+.1}% a step (median; the bound is 5%)",
            100.0 * (self.median_ratio(1) - 1.0)
        )?;
        write!(
            f,
            "the cube and {HULLS} hulls of 100 triangles: {:+.1}% a step (median; the bound is 30%)",
            100.0 * (self.median_ratio(2) - 1.0)
        )
    }
}

/// 52 points spread over the sphere of `radius` (a Fibonacci lattice): a hull of 100
/// triangles.
fn sphere_points(radius: f64) -> Vec<[f64; 3]> {
    let n = 52;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            [radius * r * phi.cos(), radius * r * phi.sin(), radius * z]
        })
        .collect()
}

/// The three beds: as loaded; the large sphere a cube; and 100 small spheres hulls too.
fn variants(loaded: &LoadedScene) -> Result<[LoadedScene; 3], String> {
    let scene = &loaded.scene;
    let large = scene
        .large_species()
        .ok_or("the scene has one species: no large sphere to make a cube of")?;
    let large_name = scene.species[large].name.clone();
    let at = (loaded.particles.iter())
        .position(|p| *p.species == *large_name)
        .ok_or("the packing has no large sphere")?;
    let sphere = &loaded.particles[at];
    let edge = (std::f64::consts::PI / 6.0).cbrt() * 2.0 * sphere.radius;
    let cube = BodyParams {
        name: "cube".into(),
        density: Some(scene.species[large].density),
        ..BodyParams::cuboid("cube", [edge; 3], 1.0, sphere.position.to_array())
    };
    let (checked, _) =
        BodyParams::checked(&cube, &scene.dir, scene.gravity.g).map_err(|e| e.to_string())?;
    let pose = checked.shape_pose(&checked.initial);
    let rest: Vec<PackedParticle> = (loaded.particles.iter())
        .filter(|p| *p.species != *large_name)
        .filter(|p| checked.touch_sphere(&pose, p.position, p.radius).is_none())
        .cloned()
        .collect();
    let with = |bodies: Vec<BodyParams>, particles: Vec<PackedParticle>| {
        let mut s = scene.clone();
        s.run.threads = 1;
        s.body = bodies;
        for species in &mut s.species {
            species.count = particles
                .iter()
                .filter(|p| *p.species == *species.name)
                .count();
        }
        LoadedScene::from_parts(s, particles).map_err(|e| e.to_string())
    };
    let every = rest.len() / HULLS;
    let mut hulls = vec![cube.clone()];
    let mut kept = Vec::with_capacity(rest.len());
    for (k, p) in rest.iter().enumerate() {
        if k % every == every / 2 && hulls.len() <= HULLS {
            let density = (scene.species.iter())
                .find(|s| *s.name == *p.species)
                .map_or(1.0, |s| s.density);
            hulls.push(BodyParams {
                name: format!("hull{}", hulls.len()),
                shape: BodyShapeKind::Convex,
                points: Some(sphere_points(p.radius)),
                density: Some(density),
                position: p.position.to_array(),
                velocity: p.velocity.to_array(),
                ..Default::default()
            });
        } else {
            kept.push(p.clone());
        }
    }
    let mut plain = loaded.scene.clone();
    plain.run.threads = 1;
    Ok([
        LoadedScene::from_parts(plain, loaded.particles.clone()).map_err(|e| e.to_string())?,
        with(vec![cube], rest)?,
        with(hulls, kept)?,
    ])
}

/// Times `steps` steps of each variant of the scene at `scene_path`, `rounds` times.
pub fn bench_bodies(
    scene_path: &Path,
    steps: u64,
    rounds: usize,
) -> Result<BodiesBenchReport, String> {
    let loaded = crate::scene::load_scene(scene_path, &[]).map_err(|e| e.to_string())?;
    let beds = variants(&loaded)?;
    let mut report = BodiesBenchReport {
        particles: loaded.particles.len(),
        steps,
        rounds: Vec::new(),
    };
    for _ in 0..rounds {
        // The three advance in turns of SLICE steps, each turn timed: the machine's speed
        // drifts on a shared host, and turns this short see the same drift.
        let mut engines: Vec<DemEngine> = beds.iter().map(DemEngine::new).collect();
        let mut seconds = [0.0; 3];
        let mut done = 0;
        while done < steps {
            let slice = SLICE.min(steps - done);
            for (engine, total) in engines.iter_mut().zip(&mut seconds) {
                let start = Instant::now();
                for _ in 0..slice {
                    engine.step().map_err(|e| e.to_string())?;
                }
                *total += start.elapsed().as_secs_f64();
            }
            done += slice;
        }
        report.rounds.push(seconds);
    }
    Ok(report)
}

//! `bnp bench mesh`: what a triangle-mesh wall costs against the analytic shape it stands for.
//! The half-depth Brazil-nut bed (3801 spheres) is shaken at Table I's Gamma and f in a tube of
//! the paper's radius on a floor, once with the analytic cylinder and once with a mesh of the
//! same tube (written to a temporary OBJ, its facets touching the circle), in alternating
//! timed pairs from the same packing.

use crate::engine::{DemEngine, Engine};
use crate::scene::{LoadedScene, Scene};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The timings of one benchmark.
#[derive(Debug, Clone)]
pub struct MeshBenchReport {
    /// Triangles in the mesh tube.
    pub triangles: usize,
    /// Particles in the bed.
    pub particles: usize,
    /// Steps per timed run.
    pub steps: u64,
    /// (analytic, mesh) wall seconds of each pair.
    pub pairs: Vec<(f64, f64)>,
}

impl MeshBenchReport {
    /// Mesh time over analytic time, the median over the pairs.
    pub fn median_ratio(&self) -> f64 {
        let mut ratios: Vec<f64> = self.pairs.iter().map(|(a, m)| m / a).collect();
        ratios.sort_by(f64::total_cmp);
        ratios[ratios.len() / 2]
    }
}

impl std::fmt::Display for MeshBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} spheres, {} steps per run; mesh tube of {} triangles against the analytic cylinder",
            self.particles, self.steps, self.triangles
        )?;
        for (k, (a, m)) in self.pairs.iter().enumerate() {
            writeln!(
                f,
                "pair {k}: analytic {a:.3} s, mesh {m:.3} s, ratio {:.3}",
                m / a
            )?;
        }
        write!(
            f,
            "median ratio (mesh / analytic): {:.3}",
            self.median_ratio()
        )
    }
}

/// The OBJ of an open tube of `radius` about z from z = 0 to `height`, `around` x `along`
/// quads of two triangles wound towards the axis, its vertices at radius / cos(pi / around) so
/// that each facet's middle line touches the circle (the tube holds what the circle holds).
pub fn tube_obj(radius: f64, height: f64, around: usize, along: usize) -> String {
    let r = radius / (std::f64::consts::PI / around as f64).cos();
    let mut text = String::new();
    for j in 0..=along {
        let z = height * j as f64 / along as f64;
        for i in 0..around {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / around as f64;
            let _ = writeln!(
                text,
                "v {:.17e} {:.17e} {:.17e}",
                r * phi.cos(),
                r * phi.sin(),
                z
            );
        }
    }
    let id = |i: usize, j: usize| j * around + i % around + 1;
    for j in 0..along {
        for i in 0..around {
            // Seen from the axis, (i, j) -> (i, j+1) -> (i+1, j+1) turns counter-clockwise.
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            let _ = writeln!(text, "f {a} {d} {c}\nf {a} {c} {b}");
        }
    }
    text
}

/// The scene of the benchmark with the wall `wall` (a `[[boundary]]` table's keys).
fn scene_with_wall(wall: &str) -> Result<Scene, String> {
    let shake = "group = \"container\"\n[boundary.motion]\nkind = \"sine\"\naxis = [0, 0, 1]\nfrequency = 0.107\ngamma = 3.39\n";
    let text = format!(
        "name = \"mesh_bench\"\n[run]\nduration = 1000\nsnapshots = []\non_guard = \"warn\"\nthreads = 1\n\
         [[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 3800\n\
         [[species]]\nname = \"large\"\ndiameter = 3.16\ndensity = 13.54\ncount = 1\n\
         [[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n{shake}\
         [[boundary]]\nname = \"wall\"\n{wall}{shake}"
    );
    Scene::from_toml_str(&text, Path::new("mesh_bench.toml")).map_err(|e| e.to_string())
}

/// Times `steps` steps of the half-depth bed (the packing `packing`) in the analytic tube and
/// in a mesh tube of `around` x `along` quads, `pairs` alternating pairs, on one thread.
pub fn bench_mesh(
    packing: &Path,
    around: usize,
    along: usize,
    steps: u64,
    pairs: usize,
) -> Result<MeshBenchReport, String> {
    let (radius, height) = (6.125, 80.0);
    let dir = std::env::temp_dir().join(format!("bnp-mesh-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let obj = dir.join("tube.obj");
    std::fs::write(&obj, tube_obj(radius, height, around, along)).map_err(|e| e.to_string())?;
    let particles = crate::scene::read_packing(packing).map_err(|e| e.to_string())?;
    let analytic = scene_with_wall(&format!(
        "shape = \"cylinder\"\ncenter = [0, 0, {}]\naxis = [0, 0, 1]\nradius = {radius}\nlength = {height}\n",
        0.5 * height
    ))?;
    let mesh = scene_with_wall(&format!("shape = \"mesh\"\nfile = \"{}\"\n", obj.display()))?;
    let load =
        |scene: Scene| LoadedScene::from_parts(scene, particles.clone()).map_err(|e| e.to_string());
    let (analytic, mesh) = (load(analytic)?, load(mesh)?);
    let time = |loaded: &LoadedScene| -> Result<f64, String> {
        let mut engine = DemEngine::new(loaded);
        // The first step outside the timing (it finds the first pairs).
        engine.step().map_err(|e| e.to_string())?;
        let start = Instant::now();
        for _ in 0..steps {
            engine.step().map_err(|e| e.to_string())?;
        }
        Ok(start.elapsed().as_secs_f64())
    };
    let mut timed = Vec::with_capacity(pairs);
    for _ in 0..pairs {
        timed.push((time(&analytic)?, time(&mesh)?));
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(MeshBenchReport {
        triangles: 2 * around * along,
        particles: particles.len(),
        steps,
        pairs: timed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tube_mesh_faces_its_axis_and_holds_what_the_circle_holds() {
        let dir = tempfile::tempdir().unwrap();
        let obj = dir.path().join("tube.obj");
        std::fs::write(&obj, tube_obj(6.125, 10.0, 40, 5)).unwrap();
        let mesh = crate::boundary::mesh::TriangleMesh::read(
            &obj,
            1.0,
            rapier3d_f64::math::Vector::ZERO,
            &[0.5],
        )
        .unwrap();
        assert_eq!(mesh.triangles.len(), 400);
        // A sphere touching the circle from inside touches the mesh no deeper; one well inside
        // does not touch it; the contact pushes towards the axis.
        let mut deepest = 0.0f64;
        let mut touched = 0;
        for k in 0..100 {
            let phi = 0.0731 * k as f64;
            let x = rapier3d_f64::math::Vector::new(5.7 * phi.cos(), 5.7 * phi.sin(), 5.0);
            mesh.touches(x, 0.5, false, |t| {
                touched += 1;
                deepest = deepest.max(t.overlap);
                assert!(t.normal.dot(x.with_z(0.0)) < 0.0, "towards the axis");
            });
        }
        assert!(
            touched > 0 && deepest <= 0.5 + 5.7 - 6.125 + 1e-12,
            "{deepest}"
        );
    }
}

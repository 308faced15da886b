//! A bed's packing fraction: its spheres' volume over the space they fill. In the paper's
//! cylinder that space is the cylinder up to the bed's top; among `[[boundary]]` walls it is
//! the space the boundaries leave within the bed's bounding box, counted on a grid.

use crate::scene::Scene;
use rapier3d_f64::math::Vector;

/// Points per axis of the grid [`boundary_space_volume`] counts.
const SPACE_SAMPLES: usize = 64;

/// The packing fraction of spheres at `positions` with `radii` in `scene`'s container, its
/// boundaries (shutters closed) where they are at `time`; None without a sphere or a space.
pub fn packing_fraction(
    scene: &Scene,
    positions: &[Vector],
    radii: &[f64],
    time: f64,
) -> Option<f64> {
    let volume: f64 = radii
        .iter()
        .map(|a| 4.0 / 3.0 * std::f64::consts::PI * a.powi(3))
        .sum();
    let space = if scene.boundary.is_empty() {
        let top = positions
            .iter()
            .zip(radii)
            .map(|(x, a)| x.z + a)
            .fold(0.0, f64::max);
        std::f64::consts::PI * (scene.container.diameter / 2.0).powi(2) * top
    } else {
        boundary_space_volume(scene, positions, radii, time)
    };
    (space > 0.0 && volume > 0.0).then_some(volume / space)
}

/// The volume of the space a `[[boundary]]` scene's boundaries (shutters closed, where they
/// are at `time`) leave to the particles within the bed's bounding box (its spheres' extent,
/// up to the highest top), d0^3: the share of a regular grid of points in that box the
/// boundaries enclose. 64^3 points: the share is good to a few 0.1% for a bed of many cells.
fn boundary_space_volume(scene: &Scene, positions: &[Vector], radii: &[f64], time: f64) -> f64 {
    let boundaries = scene
        .boundary_set(&scene.container())
        .with_shutters_closed()
        .at(time);
    let (mut lo, mut hi) = (
        Vector::splat(f64::INFINITY),
        Vector::splat(f64::NEG_INFINITY),
    );
    for (x, &a) in positions.iter().zip(radii) {
        lo = lo.min(*x - Vector::splat(a));
        hi = hi.max(*x + Vector::splat(a));
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0;
    }
    let n = SPACE_SAMPLES;
    let step = (hi - lo) / n as f64;
    let mut inside = 0usize;
    for k in 0..n * n * n {
        let (a, b, c) = (k % n, (k / n) % n, k / (n * n));
        let x = lo + step * Vector::new(a as f64 + 0.5, b as f64 + 0.5, c as f64 + 0.5);
        if boundaries.iter().all(|boundary| boundary.encloses(x)) {
            inside += 1;
        }
    }
    let box_volume = step.x * step.y * step.z * (n * n * n) as f64;
    box_volume * inside as f64 / (n * n * n) as f64
}

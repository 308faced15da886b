//! A scene's `[[body]]`s checked against its container, its packing and each other, as the
//! packing's spheres are: inside, and overlapping nothing beyond `packing.overlap_tolerance`
//! (of the sphere's diameter, or of the smaller body's volume-equivalent diameter).

use super::{LoadedScene, SceneError};
use crate::body::{Body, BoundaryCollider, PointTouch};
use crate::boundary::{BoundarySet, PlacedBoundary};

/// Checks every body of the scene at t = 0; the error names the body's key path.
pub(super) fn validate_bodies(loaded: &LoadedScene) -> Result<(), SceneError> {
    let scene = &loaded.scene;
    if scene.body.is_empty() {
        return Ok(());
    }
    let (bodies, _) = scene.bodies()?;
    let tolerance = scene.packing.overlap_tolerance;
    let set = scene.boundary_set(&scene.container());
    let placed = set.at(0.0);
    let invalid = |k: usize, key: &str, message: String| SceneError::Invalid {
        key: format!("body.{}.{key}", bodies[k].name),
        message,
    };
    let mut touches: Vec<PointTouch> = Vec::new();
    for (k, body) in bodies.iter().enumerate() {
        let state = &body.initial;
        let pose = body.shape_pose(state);
        if let Some(problem) = outside(&set, &placed, state.position) {
            return Err(invalid(
                k,
                "position",
                format!(
                    "its centre of mass {:.4?} is {problem}; move the body inside",
                    state.position.to_array()
                ),
            ));
        }
        for b in &placed {
            let shape = &set.boundaries[b.index].shape;
            let Some(collider) = BoundaryCollider::of(shape, crate::body::BOUNDARY_EXTENT) else {
                continue;
            };
            body.touch_shape(&pose, &*collider.shape, &collider.placed(b), &mut touches);
            let deepest = touches.iter().map(|t| t.overlap).fold(0.0, f64::max);
            if deepest > tolerance * body.diameter {
                return Err(invalid(k, "position", format!(
                    "the body cuts {deepest:.4} d0 into boundary `{}` (more than packing.overlap_tolerance of its {:.3} d0 size); move it or turn it (orientation)",
                    set.boundaries[b.index].name, body.diameter
                )));
            }
        }
        for p in &loaded.particles {
            if let Some(t) = body.touch_sphere(&pose, p.position, p.radius) {
                if t.overlap > tolerance * 2.0 * p.radius {
                    return Err(invalid(k, "position", format!(
                        "the body overlaps particle {} by {:.4} d0 (more than packing.overlap_tolerance); move the body, or prepare the bed around it (bnp prepare)",
                        p.id, t.overlap
                    )));
                }
            }
        }
        for (k2, other) in bodies.iter().enumerate().skip(k + 1) {
            overlap_of_bodies(body, other, &mut touches);
            let deepest = touches.iter().map(|t| t.overlap).fold(0.0, f64::max);
            if deepest > tolerance * body.diameter.min(other.diameter) {
                return Err(invalid(k, "position", format!(
                    "the body overlaps body `{}` by {deepest:.4} d0 (more than packing.overlap_tolerance); move one of them",
                    bodies[k2].name
                )));
            }
        }
    }
    Ok(())
}

/// The contact points of two bodies at t = 0.
fn overlap_of_bodies(a: &Body, b: &Body, touches: &mut Vec<PointTouch>) {
    let (pa, pb) = (a.shape_pose(&a.initial), b.shape_pose(&b.initial));
    a.touch_shape(&pa, &*b.shape, &pb, touches);
}

/// Why `x` is outside the scene's boundaries (None: inside).
fn outside(
    set: &BoundarySet,
    placed: &[PlacedBoundary],
    x: rapier3d_f64::math::Vector,
) -> Option<String> {
    if let Some(c) = set.container() {
        let base = c.base_z(0.0);
        if x.x.hypot(x.y) >= c.radius {
            return Some(format!(
                "outside the wall (r = {:.4}, container.diameter = {})",
                x.x.hypot(x.y),
                2.0 * c.radius
            ));
        }
        if x.z <= base || x.z >= base + c.height {
            return Some(format!(
                "outside the container in z (base at {base}, container.height = {})",
                c.height
            ));
        }
        return None;
    }
    placed
        .iter()
        .find(|b| !b.encloses(x))
        .map(|b| format!("outside boundary `{}`", set.boundaries[b.index].name))
}

//! A `[[boundary]]` scene's walls in a LAMMPS deck: each boundary a region (plane, cylinder,
//! cone, block, sphere) with its motion as the region's `move` or `rotate` variables, and a
//! `fix wall/gran/region` with its law. What LAMMPS has no region for (a disk) or cannot move
//! as bnp does is refused naming the boundary and why.

use super::error::ExportError;
use crate::boundary::{Boundary, Motion, Shape};
use crate::scene::Scene;
use rapier3d_f64::math::Vector;
use std::fmt::Write as _;

/// The coordinate axis `axis` lies along (0, 1, 2 for x, y, z) and whether it points the
/// coordinate's way; None for an oblique axis.
fn coordinate_axis(axis: Vector) -> Option<(usize, bool)> {
    (0..3).find_map(|k| {
        let rest: f64 = (0..3).filter(|&j| j != k).map(|j| axis[j].abs()).sum();
        (rest < 1e-12 && (axis[k].abs() - 1.0).abs() < 1e-12).then_some((k, axis[k] > 0.0))
    })
}

const DIMS: [&str; 3] = ["x", "y", "z"];

/// Half the height of the flat cone a disk becomes, d0: LAMMPS has no disk region, and a cone
/// frustum from the hole's radius to the disk's over 2e-6 d0 is an annulus (or a disk) within
/// 1e-6 d0 of flat, 1/500 of a silo's overlaps. (An intersect of a puck and the hole's
/// cylinder, tried first, clogged a silo that flows in bnp: docs/scenes.md.)
const DISK_HALF_HEIGHT: f64 = 1e-6;

/// The `region` arguments of a shape (after the region's id), or why LAMMPS cannot have it.
fn region_of(shape: &Shape) -> Result<String, String> {
    let side = |inside: bool| if inside { "in" } else { "out" };
    let along = |axis: Vector, what: &str| {
        coordinate_axis(axis).ok_or(format!(
            "a LAMMPS {what} region lies along x, y or z; this one's axis is {:?}",
            axis.to_array()
        ))
    };
    let across = |k: usize, c: Vector| {
        let others: Vec<f64> = (0..3).filter(|&j| j != k).map(|j| c[j]).collect();
        (others[0], others[1])
    };
    Ok(match *shape {
        Shape::Plane { point, normal } => format!(
            "plane {:e} {:e} {:e} {:e} {:e} {:e} side in",
            point.x, point.y, point.z, normal.x, normal.y, normal.z
        ),
        Shape::Cylinder {
            center,
            axis,
            radius,
            length,
            inside,
        } => {
            let (k, _) = along(axis, "cylinder")?;
            let (c1, c2) = across(k, center);
            let (lo, hi, open) = match length {
                Some(l) => (
                    format!("{:e}", center[k] - 0.5 * l),
                    format!("{:e}", center[k] + 0.5 * l),
                    " open 1 open 2",
                ),
                None => ("INF".into(), "INF".into(), ""),
            };
            format!(
                "cylinder {} {c1:e} {c2:e} {radius:e} {lo} {hi} side {}{open}",
                DIMS[k],
                side(inside)
            )
        }
        Shape::Cone {
            center,
            axis,
            radius_bottom,
            radius_top,
            length,
            inside,
        } => {
            let (k, up) = along(axis, "cone")?;
            let (c1, c2) = across(k, center);
            // LAMMPS gives the radius at the lower coordinate first.
            let (radlo, radhi) = if up {
                (radius_bottom, radius_top)
            } else {
                (radius_top, radius_bottom)
            };
            format!(
                "cone {} {c1:e} {c2:e} {radlo:e} {radhi:e} {:e} {:e} side {} open 1 open 2",
                DIMS[k],
                center[k] - 0.5 * length,
                center[k] + 0.5 * length,
                side(inside)
            )
        }
        Shape::Box {
            center,
            size,
            inside,
        } => {
            let (lo, hi) = (center - 0.5 * size, center + 0.5 * size);
            format!(
                "block {:e} {:e} {:e} {:e} {:e} {:e} side {}",
                lo.x,
                hi.x,
                lo.y,
                hi.y,
                lo.z,
                hi.z,
                side(inside)
            )
        }
        Shape::Sphere {
            center,
            radius,
            inside,
        } => format!(
            "sphere {:e} {:e} {:e} {radius:e} side {}",
            center.x,
            center.y,
            center.z,
            side(inside)
        ),
        Shape::Mesh { ref mesh, .. } => {
            return Err(format!(
                "a triangle mesh ({}) has no LAMMPS region (fix wall/gran/region takes analytic regions only)",
                mesh.file
            ))
        }
        Shape::Disk {
            center,
            normal,
            radius,
            hole,
        } => {
            // The particles outside a flat cone from the hole's rim to the disk's.
            let (k, _) = along(normal, "disk (a flat cone)")?;
            let (c1, c2) = across(k, center);
            format!(
                "cone {} {c1:e} {c2:e} {hole:e} {radius:e} {:e} {:e} side out open 1 open 2",
                DIMS[k],
                center[k] - DISK_HALF_HEIGHT,
                center[k] + DISK_HALF_HEIGHT
            )
        }
    })
}

/// The `move`/`rotate` keywords of a motion, with the equal-style variables they read
/// (written into `vars`, prefixed `name`), or why LAMMPS cannot move the region so.
fn motion_of(name: &str, motion: &Motion, vars: &mut String) -> Result<String, String> {
    let translation = |vars: &mut String, axis: Vector, along: String| {
        let names: Vec<String> = (0..3)
            .map(|k| {
                if axis[k] == 0.0 {
                    return "NULL".to_string();
                }
                let var = format!("{name}_d{}", DIMS[k]);
                let _ = writeln!(vars, "variable {var} equal \"{:e}*({along})\"", axis[k]);
                format!("v_{var}")
            })
            .collect();
        format!(" move {}", names.join(" "))
    };
    Ok(match *motion {
        Motion::Still => String::new(),
        Motion::Sine {
            axis,
            amplitude,
            omega,
            phase,
        } => translation(
            vars,
            axis,
            format!("{amplitude:e}*sin({omega:e}*time+{phase:e})"),
        ),
        Motion::Taps {
            axis,
            peak_acceleration,
            duration,
            period,
        } => {
            // A half-sine pulse at the start of each period: tau = time mod period.
            let k = std::f64::consts::PI / duration;
            let h = peak_acceleration / (k * k);
            let tau = format!("(time-{period:e}*floor(time/{period:e}))");
            translation(
                vars,
                axis,
                format!("({tau}<{duration:e})*{h:e}*sin({k:e}*{tau})"),
            )
        }
        Motion::Rotate {
            axis,
            point,
            omega,
            ramp,
        } => {
            let var = format!("{name}_angle");
            let angle = if ramp > 0.0 {
                format!(
                    "(time<{ramp:e})*{:e}*time^2+(time>={ramp:e})*{omega:e}*(time-{:e})",
                    0.5 * omega / ramp,
                    0.5 * ramp
                )
            } else {
                format!("{omega:e}*time")
            };
            let _ = writeln!(vars, "variable {var} equal \"{angle}\"");
            format!(
                " rotate v_{var} {:e} {:e} {:e} {:e} {:e} {:e}",
                point.x, point.y, point.z, axis.x, axis.y, axis.z
            )
        }
        Motion::Held(_) | Motion::Drive { .. } => {
            return Err(
                "the motion is bnp's own (a held or driven container), not a scene's".into(),
            )
        }
    })
}

/// The deck's lines for every boundary of `scene`: variables, regions and walls, each wall
/// with its boundary's law as the five gran coefficients `coefficients` gives.
pub(super) fn boundary_walls(
    scene: &Scene,
    coefficients: impl Fn(&crate::contact::law::LawParams) -> String,
) -> Result<String, ExportError> {
    let boundaries = scene.boundaries().map_err(|e| ExportError::Unsupported {
        feature: "an invalid [[boundary]]".into(),
        why: e.to_string(),
        key: "boundary".into(),
    })?;
    let mut s = String::new();
    for (params, b) in scene.boundary.iter().zip(&boundaries) {
        let refuse = |why: String| ExportError::Unsupported {
            feature: format!("boundary `{}`", b.name),
            why,
            key: format!("boundary.{}", b.name),
        };
        if b.shutter {
            continue;
        }
        let Boundary {
            name,
            shape,
            motion,
            ..
        } = b;
        let region = region_of(shape).map_err(refuse)?;
        let mut vars = String::new();
        let moves = motion_of(name, motion, &mut vars).map_err(refuse)?;
        s.push_str(&vars);
        let _ = writeln!(s, "region {name} {region}{moves} units box");
        let _ = writeln!(
            s,
            "fix wall_{name} all wall/gran/region {} region {name}",
            coefficients(&scene.boundary_law(params))
        );
    }
    Ok(s)
}

/// The box a `[[boundary]]` scene's deck needs: the particles and every finite boundary where
/// it can go (a sine's or tap's reach added, a rotating one's sweep about its axis point), 2 d0
/// beyond; the sink's floor or box bounds it where it has one (a particle past it is lost).
pub(super) fn deck_box(scene: &Scene, positions: &[Vector]) -> (Vector, Vector) {
    let mut lo = Vector::splat(f64::INFINITY);
    let mut hi = Vector::splat(f64::NEG_INFINITY);
    for &x in positions {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    for b in scene.boundaries().unwrap_or_default() {
        let infinite = matches!(
            b.shape,
            Shape::Plane { .. } | Shape::Cylinder { length: None, .. }
        );
        if infinite {
            continue;
        }
        let vertices = b.shape.surface(0.0).vertices;
        match b.motion {
            Motion::Rotate { point, .. } => {
                let r = (vertices.iter())
                    .map(|&v| (v - point).length())
                    .fold(0.0, f64::max);
                lo = lo.min(point - Vector::splat(r));
                hi = hi.max(point + Vector::splat(r));
            }
            ref motion => {
                let reach = match *motion {
                    Motion::Sine { amplitude, .. } => amplitude.abs(),
                    Motion::Taps {
                        peak_acceleration,
                        duration,
                        ..
                    } => peak_acceleration * (duration / std::f64::consts::PI).powi(2),
                    _ => 0.0,
                };
                for &v in &vertices {
                    lo = lo.min(v - Vector::splat(reach));
                    hi = hi.max(v + Vector::splat(reach));
                }
            }
        }
    }
    let (mut lo, mut hi) = (lo - Vector::splat(2.0), hi + Vector::splat(2.0));
    if let Some(sink) = &scene.sink {
        if let Some(z) = sink.z {
            lo.z = z;
        }
        if let (Some(min), Some(max)) = (sink.min, sink.max) {
            lo = lo.max(Vector::from(min));
            hi = hi.min(Vector::from(max));
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_lie_along_coordinate_axes_and_a_disk_is_a_flat_cone() {
        let tube = Shape::Cylinder {
            center: Vector::new(1.0, 2.0, 5.0),
            axis: -Vector::Z,
            radius: 3.0,
            length: Some(4.0),
            inside: true,
        };
        assert_eq!(
            region_of(&tube).unwrap(),
            "cylinder z 1e0 2e0 3e0 3e0 7e0 side in open 1 open 2"
        );
        let funnel = Shape::Cone {
            center: Vector::ZERO,
            axis: -Vector::Y,
            radius_bottom: 1.0,
            radius_top: 4.0,
            length: 2.0,
            inside: true,
        };
        // Pointing down y: the radius at the lower y is the top's.
        assert!(region_of(&funnel)
            .unwrap()
            .starts_with("cone y 0e0 0e0 4e0 1e0 -1e0 1e0"));
        let oblique = Shape::Cylinder {
            center: Vector::ZERO,
            axis: Vector::new(0.0, 0.6, 0.8),
            radius: 3.0,
            length: None,
            inside: true,
        };
        assert!(region_of(&oblique).unwrap_err().contains("along x, y or z"));
        let disk = Shape::Disk {
            center: Vector::ZERO,
            normal: Vector::X,
            radius: 1.0,
            hole: 0.0,
        };
        assert_eq!(
            region_of(&disk).unwrap(),
            "cone x 0e0 0e0 0e0 1e0 -1e-6 1e-6 side out open 1 open 2"
        );
        let floor = Shape::Disk {
            center: Vector::ZERO,
            normal: Vector::X,
            radius: 1.0,
            hole: 0.5,
        };
        assert!(region_of(&floor)
            .unwrap()
            .starts_with("cone x 0e0 0e0 5e-1 1e0"));
    }
}

//! The angle of a bed's free surface, e.g. the dynamic angle of repose in a rotating drum
//! (issue 14's drum). Method: the particles are seen along the drum's horizontal axis; across
//! it, the highest particle top in each bin of one diameter is the surface; the middle 60% of
//! the surface's width (away from the wall, where it bends) is fitted with a line by least
//! squares; the angle is the line's slope from horizontal.

use rapier3d_f64::math::Vector;

/// Share of the surface's width fitted, about its middle.
const FITTED_MIDDLE: f64 = 0.6;

/// A free surface's angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceAngle {
    /// From horizontal, degrees; positive when the surface rises along `up_direction`.
    pub degrees: f64,
    /// The horizontal direction across the axis the angle is measured along.
    pub up_direction: Vector,
    /// Bins fitted.
    pub bins: usize,
}

/// The free-surface angle of particles at `positions` with `radii`, seen along the unit
/// horizontal `axis`, with bins `bin` d0 wide (None with fewer than three bins to fit).
pub fn free_surface_angle(
    positions: &[Vector],
    radii: &[f64],
    axis: Vector,
    bin: f64,
) -> Option<SurfaceAngle> {
    let across = axis.cross(Vector::Z).normalize();
    let c: Vec<f64> = positions.iter().map(|x| x.dot(across)).collect();
    let (lo, hi) = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let bins = ((hi - lo) / bin).ceil().max(1.0) as usize;
    let mut top = vec![f64::NEG_INFINITY; bins];
    for ((&ck, x), &a) in c.iter().zip(positions).zip(radii) {
        let k = (((ck - lo) / bin) as usize).min(bins - 1);
        top[k] = top[k].max(x.z + a);
    }
    let margin = 0.5 * (1.0 - FITTED_MIDDLE) * bins as f64;
    let points: Vec<(f64, f64)> = top
        .iter()
        .enumerate()
        .filter(|&(k, t)| {
            t.is_finite() && (k as f64) >= margin && (k as f64) < bins as f64 - margin
        })
        .map(|(k, &t)| (lo + (k as f64 + 0.5) * bin, t))
        .collect();
    if points.len() < 3 {
        return None;
    }
    let slope = crate::post::line_fit::fit_line(&points)?.slope;
    Some(SurfaceAngle {
        degrees: slope.atan().to_degrees(),
        up_direction: across,
        bins: points.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bed whose surface is a plane tilted by a known angle gives that angle back.
    #[test]
    fn a_tilted_bed_gives_its_tilt() {
        let tilt = 28f64.to_radians();
        let (mut positions, mut radii) = (Vec::new(), Vec::new());
        // A dense column of spheres below the line z = tan(tilt) y, for y in [-8, 8].
        for iy in 0..160 {
            let y = -8.0 + 0.1 * iy as f64;
            for iz in 0..40 {
                let z = y * tilt.tan() - 0.5 - 0.25 * iz as f64;
                positions.push(Vector::new(0.0, y, z));
                radii.push(0.5);
            }
        }
        let angle = free_surface_angle(&positions, &radii, Vector::X, 1.0).unwrap();
        // x × z = -y: the angle is signed along `up_direction`.
        let signed = angle.degrees * angle.up_direction.y.signum();
        assert!((signed - 28.0).abs() < 0.5, "{angle:?}");
        assert!(angle.bins >= 8);
    }
}

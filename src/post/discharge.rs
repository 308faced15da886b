//! A silo's discharge (issue 14's hopper validation): the steady mass flow through its orifice
//! from the removals of a run with a `[sink]`, and Beverloo's law fitted to the flows of
//! several orifices.
//!
//! Beverloo, Leniger & van de Velde, Chem. Eng. Sci. 15, 260 (1961):
//! W = C rho_b sqrt(g) (D - k d)^(5/2), with rho_b the bed's bulk density, D the orifice's
//! diameter and d the grains'.

use crate::post::line_fit::fit_line;

/// The steady part of one discharge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discharge {
    /// Mass flow, m0/t0: the least-squares slope of the discharged mass against time over
    /// the window.
    pub rate: f64,
    /// The mass flow over the window's first and second halves, m0/t0: equal for a flow
    /// that does not depend on the fill height.
    pub halves: (f64, f64),
    /// The window, t0: from when 10% of the run's discharge has left to when 90% of it has
    /// left or the silo has lost half its mass, whichever is first.
    pub window: (f64, f64),
    /// Mass that left over the whole run, m0.
    pub discharged: f64,
}

/// The steady discharge of a run whose removals are `removed` (time in t0, mass in m0, in
/// time order) from a silo that held `initial_mass`; None with too few removals to tell (a
/// clogged orifice).
pub fn steady_discharge(removed: &[(f64, f64)], initial_mass: f64) -> Option<Discharge> {
    let mut cumulative = Vec::with_capacity(removed.len());
    let mut mass = 0.0;
    for &(t, m) in removed {
        mass += m;
        cumulative.push((t, mass));
    }
    let discharged = mass;
    let (from, to) = (0.1 * discharged, (0.9 * discharged).min(0.5 * initial_mass));
    let window: Vec<(f64, f64)> = (cumulative.iter().copied())
        .filter(|&(_, m)| m >= from && m <= to)
        .collect();
    if window.len() < 20 {
        return None;
    }
    let (start, end) = (window[0].0, window[window.len() - 1].0);
    let middle = 0.5 * (start + end);
    let (first, second): (Vec<_>, Vec<_>) = window.iter().partition(|&&(t, _)| t <= middle);
    let rate_of = |points: &[(f64, f64)]| fit_line(points).map_or(f64::NAN, |f| f.slope);
    Some(Discharge {
        rate: rate_of(&window),
        halves: (rate_of(&first), rate_of(&second)),
        window: (start, end),
        discharged,
    })
}

/// Beverloo's C and k fitted to a set of discharges, with their standard errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beverloo {
    /// The discharge coefficient C.
    pub c: f64,
    /// Its standard error.
    pub c_error: f64,
    /// The empty annulus k (in grain diameters).
    pub k: f64,
    /// Its standard error.
    pub k_error: f64,
}

/// Fits W = C rho_b sqrt(g) (D - k d)^(5/2) to `flows` (D in d0, W in m0/t0) with bulk density
/// `rho_b` (m0/d0^3), gravity `g` and grain diameter `d` (d0): the law made linear,
/// W^(2/5) = (C rho_b sqrt g)^(2/5) (D - k d), fitted as a line in D (Beverloo's own way),
/// the errors carried from the line's. None below two orifices.
pub fn fit_beverloo(flows: &[(f64, f64)], rho_b: f64, g: f64, d: f64) -> Option<Beverloo> {
    let points: Vec<(f64, f64)> = flows.iter().map(|&(o, w)| (o, w.powf(0.4))).collect();
    let line = fit_line(&points)?;
    let (s, i) = (line.slope, line.intercept);
    // D - k d = 0 where the line crosses zero: k = -i / (s d).
    let k = -i / (s * d);
    let dk_ds = i / (s * s * d);
    let dk_di = -1.0 / (s * d);
    let k_variance = dk_ds * dk_ds * line.slope_error.powi(2)
        + dk_di * dk_di * line.intercept_error.powi(2)
        + 2.0 * dk_ds * dk_di * line.covariance;
    let scale = rho_b * g.sqrt();
    Some(Beverloo {
        c: s.powf(2.5) / scale,
        c_error: 2.5 * s.powf(1.5) * line.slope_error / scale,
        k,
        k_error: k_variance.sqrt(),
    })
}

/// The bulk density of a bed of particles (centre heights `z`, masses `mass`) resting on a
/// floor at z = 0 in a cylinder of radius `radius`, m0/d0^3: its mass over the volume it fills,
/// the bed taken as uniform up to twice its mass-weighted mean centre height. (A slab's count
/// depends on where its edges cut the bed's layers, by several percent in a settled bed.)
pub fn bulk_density(z: &[f64], mass: &[f64], radius: f64) -> f64 {
    let total: f64 = mass.iter().sum();
    let mean_height = z.iter().zip(mass).map(|(z, m)| z * m).sum::<f64>() / total;
    total / (std::f64::consts::PI * radius * radius * 2.0 * mean_height)
}

/// The bulk density of a bed (centre heights `z`, masses `mass`) in a conical hopper under a
/// tube, m0/d0^3: the mass of the centres between the cone's bottom rim and a cut 3 d0 below
/// the bed's top, over the volume of the cone (from its bottom rim (z, radius) to its top
/// rim, the tube's radius) and of the tube up to the cut. The cut through a bed poured on a
/// cone is not at a layer, so counting centres is fair there.
pub fn hopper_bulk_density(
    z: &[f64],
    mass: &[f64],
    (bottom, rim): (f64, f64),
    (top, radius): (f64, f64),
) -> f64 {
    let cut = z.iter().copied().fold(f64::NEG_INFINITY, f64::max) - 3.0;
    let held: f64 = (z.iter().zip(mass))
        .filter(|(&z, _)| (bottom..cut).contains(&z))
        .map(|(_, m)| m)
        .sum();
    let pi = std::f64::consts::PI;
    let cone = pi * (top - bottom) / 3.0 * (rim * rim + rim * radius + radius * radius);
    held / (cone + pi * radius * radius * (cut - top))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beverloo_s_c_and_k_come_back_from_flows_that_follow_the_law() {
        let (c, k, rho_b) = (0.58, 1.5, 1.15);
        let flows: Vec<(f64, f64)> = [4.0, 5.0, 6.0, 8.0, 10.0]
            .iter()
            .map(|&o: &f64| (o, c * rho_b * (o - k).powf(2.5)))
            .collect();
        let fit = fit_beverloo(&flows, rho_b, 1.0, 1.0).unwrap();
        assert!(
            (fit.c - c).abs() < 1e-12 && (fit.k - k).abs() < 1e-12,
            "{fit:?}"
        );
        assert!(fit.c_error < 1e-9 && fit.k_error < 1e-9, "{fit:?}");

        // Flows 5% off alternately: the fit moves and says by how much.
        let noisy: Vec<(f64, f64)> = (flows.iter().enumerate())
            .map(|(n, &(o, w))| (o, w * if n % 2 == 0 { 1.05 } else { 0.95 }))
            .collect();
        let fit = fit_beverloo(&noisy, rho_b, 1.0, 1.0).unwrap();
        assert!((fit.c - c).abs() < 3.0 * fit.c_error + 0.05, "{fit:?}");
        assert!(fit.c_error > 1e-3 && fit.k_error > 1e-3, "{fit:?}");
    }

    #[test]
    fn a_steady_discharge_has_its_rate_and_equal_halves_and_a_trickle_has_none() {
        // A particle of mass 2 every 0.25 t0: 8 m0/t0, after a slow start.
        let mut removed: Vec<(f64, f64)> = (0..10).map(|n| (n as f64, 2.0)).collect();
        removed.extend((0..400).map(|n| (10.0 + 0.25 * n as f64, 2.0)));
        let d = steady_discharge(&removed, 10_000.0).unwrap();
        assert!((d.rate - 8.0).abs() < 1e-9, "{d:?}");
        assert!((d.halves.0 - 8.0).abs() < 1e-9 && (d.halves.1 - 8.0).abs() < 1e-9);
        assert!(
            d.window.0 >= 10.0,
            "the slow start is outside the window: {d:?}"
        );
        assert_eq!(d.discharged, 820.0);
        // A silo that loses half its mass: the window ends there.
        let d = steady_discharge(&removed, 1000.0).unwrap();
        assert!(d.window.1 <= 10.0 + 0.25 * 250.0, "{d:?}");
        assert!(steady_discharge(&removed[..15], 1000.0).is_none());
    }

    #[test]
    fn the_bulk_density_of_a_uniform_column_is_its_mass_over_its_volume() {
        // One particle of mass pi per unit height, from 0.5 to 99.5, in a cylinder of radius 1:
        // the column fills 0..100 with density 1.
        let z: Vec<f64> = (0..100).map(|k| k as f64 + 0.5).collect();
        let mass = vec![std::f64::consts::PI; 100];
        let rho = bulk_density(&z, &mass, 1.0);
        assert!((rho - 1.0).abs() < 1e-12, "{rho}");
    }

    #[test]
    fn a_uniform_hopper_fill_gives_its_density_back() {
        use rand::{Rng, SeedableRng};
        // Points spread uniformly through a cone from radius 2 at z = 0 to 10 at z = 8 and the
        // tube of radius 10 above it up to z = 30, each of mass 0.5.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut z, mut mass) = (Vec::new(), Vec::new());
        while z.len() < 40_000 {
            let p = [
                rng.random_range(-10.0..10.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(0.0..30.0),
            ];
            let wall = if p[2] < 8.0 { 2.0 + p[2] } else { 10.0 };
            if p[0] * p[0] + p[1] * p[1] <= wall * wall {
                z.push(p[2]);
                mass.push(0.5);
            }
        }
        let pi = std::f64::consts::PI;
        let volume = pi * 8.0 / 3.0 * (4.0 + 20.0 + 100.0) + pi * 100.0 * 22.0;
        let density = 0.5 * 40_000.0 / volume;
        let measured = hopper_bulk_density(&z, &mass, (0.0, 2.0), (8.0, 10.0));
        assert!(
            (measured / density - 1.0).abs() < 0.02,
            "{measured} against {density}"
        );
    }
}

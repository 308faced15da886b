//! How mixed two kinds of sphere are: Lacey's index (Lacey 1954; the form of Rhodes,
//! "Introduction to Particle Technology", 2008, ch. 10). The bed is cut into cubic cells; in
//! each cell with enough spheres the concentration c is the tracked spheres' share of the
//! cell's sphere volume. With p the tracked share of the whole bed's volume,
//!
//!   M = (s0^2 - s^2) / (s0^2 - sr^2),
//!
//! s^2 the cells' variance of c about p (weighted by their volume), s0^2 = p (1 - p) that of a
//! bed fully segregated, sr^2 = p (1 - p) / n that of a random mixture of n spheres a cell. So
//! M is 0 when segregated, about 1 when randomly mixed. Where the grid falls matters when the
//! cells are not much smaller than the bed's layers (a cell across the boundary of two layers
//! sees them mixed), so the index is the mean over the eight grids shifted by half a cell
//! along each axis.

use rapier3d_f64::math::Vector;

/// Cells hold at least this many spheres to count (a cell cut by the surface or a wall holds
/// few, whose concentration is noise).
const MIN_PER_CELL: usize = 4;

/// Lacey's mixing index of spheres at `positions` with `radii`, `tracked` the ones whose
/// share is measured, on cubic cells of side `cell` d0: the mean over the eight grids, anchored
/// at the origin and shifted by half a cell along each axis. None when no grid has a cell of
/// four spheres or more, or for a bed of one kind.
pub fn lacey_index(
    positions: &[Vector],
    radii: &[f64],
    tracked: &[bool],
    cell: f64,
) -> Option<f64> {
    let shifts = (0..8).map(|k| {
        Vector::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64) * (0.5 * cell)
    });
    let indices: Vec<f64> = shifts
        .filter_map(|shift| lacey_on_grid(positions, radii, tracked, cell, shift))
        .collect();
    (!indices.is_empty()).then(|| indices.iter().sum::<f64>() / indices.len() as f64)
}

/// Lacey's index on the grid of cells of side `cell` whose corners are at `shift` plus whole
/// cells.
fn lacey_on_grid(
    positions: &[Vector],
    radii: &[f64],
    tracked: &[bool],
    cell: f64,
    shift: Vector,
) -> Option<f64> {
    let mut cells: std::collections::BTreeMap<[i64; 3], (f64, f64, usize)> = Default::default();
    for ((x, a), &is_tracked) in positions.iter().zip(radii).zip(tracked) {
        let x = *x - shift;
        let key = [x.x, x.y, x.z].map(|c| (c / cell).floor() as i64);
        let volume = a.powi(3);
        let entry = cells.entry(key).or_default();
        entry.0 += volume;
        entry.1 += if is_tracked { volume } else { 0.0 };
        entry.2 += 1;
    }
    let counted: Vec<&(f64, f64, usize)> = cells.values().filter(|c| c.2 >= MIN_PER_CELL).collect();
    let volume: f64 = counted.iter().map(|c| c.0).sum();
    let spheres: usize = counted.iter().map(|c| c.2).sum();
    if counted.is_empty() || volume <= 0.0 {
        return None;
    }
    let p = counted.iter().map(|c| c.1).sum::<f64>() / volume;
    let segregated = p * (1.0 - p);
    let random = segregated * counted.len() as f64 / spheres as f64;
    if segregated <= 0.0 || segregated <= random {
        return None;
    }
    let variance = counted
        .iter()
        .map(|c| c.0 / volume * (c.1 / c.0 - p).powi(2))
        .sum::<f64>();
    Some((segregated - variance) / (segregated - random))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A cubic lattice of `side`^3 unit spheres, 1 d0 apart, its cells 4 d0 wide.
    fn lattice(side: usize) -> (Vec<Vector>, Vec<f64>) {
        let positions = (0..side.pow(3))
            .map(|k| {
                let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
                Vector::new(i as f64 + 0.5, j as f64 + 0.5, l as f64 + 0.5)
            })
            .collect();
        (positions, vec![0.5; side.pow(3)])
    }

    #[test]
    fn a_segregated_bed_is_near_zero_wherever_its_layers_fall_and_a_random_one_is_one() {
        let (positions, radii) = lattice(16);
        // The lower half tracked. On the grids whose cells do not straddle z = 8 every cell is
        // all of one kind (M = 0); on the four shifted up by half a cell, one layer of cells
        // in four straddles it: M = 0.2 or so, the mean near 0.1. Moving the layers' boundary
        // half a cell moves the mean by little (a single grid gave 0 and 0.2).
        for boundary in [8.0, 10.0] {
            let layered: Vec<bool> = positions.iter().map(|x| x.z < boundary).collect();
            let m = lacey_index(&positions, &radii, &layered, 4.0).unwrap();
            assert!(m > -0.05 && m < 0.2, "segregated at z = {boundary}: {m}");
        }
        // Each sphere tracked at random with p = 0.3: M = 1 within its sampling noise (64
        // cells of 64 spheres: the variance's relative error is about sqrt(2 / 64)).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let random: Vec<bool> = positions.iter().map(|_| rng.random_bool(0.3)).collect();
        let m = lacey_index(&positions, &radii, &random, 4.0).unwrap();
        assert!((m - 1.0).abs() < 0.1, "random: {m}");
        // Half the bed segregated, half random: between.
        let half: Vec<bool> = (positions.iter().zip(&random))
            .map(|(x, &r)| if x.x < 8.0 { x.z < 8.0 } else { r })
            .collect();
        let m = lacey_index(&positions, &radii, &half, 4.0).unwrap();
        assert!(m > 0.2 && m < 0.8, "half mixed: {m}");
        // One kind only: no index.
        assert_eq!(
            lacey_index(&positions, &radii, &vec![false; radii.len()], 4.0),
            None
        );
    }
}

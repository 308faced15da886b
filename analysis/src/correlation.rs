//! Force-force spatial correlation, Eq. 12:
//! F(r) = sum_{i<j} delta(r_ij - r) f_i f_j / sum_{i<j} delta(r_ij - r), over contact points,
//! with f the normalised normal force and delta a bin of width `bin_width` on [0, r_max).
//!
//! A cell list of cell size r_max finds the pairs in O(N). Products are summed in 2^-40
//! fixed point (exact integer sums, so the result does not depend on the order pairs are
//! visited: any thread count or cell order gives the same bits). One sweep serves nested
//! subsets: each point has a level, and the correlation of level k uses the pairs whose points
//! both have level <= k (the contacts recovered by MST pass k).

use crate::cells::CellList;
use serde::Serialize;

/// Scale of the fixed-point sums: products are rounded to multiples of 2^-40 (~1e-12).
const FIXED_POINT: f64 = (1u64 << 40) as f64;

/// `(x * 2^40).round() as i128`, without the library calls `round` and the i128 conversion
/// are on a baseline x86-64 target: below 2^52 the value is truncated by one instruction and
/// its exact fraction decides the rounding (half away from zero, as `round`).
#[inline]
fn to_fixed_point(x: f64) -> i128 {
    let scaled = x * FIXED_POINT;
    if scaled.abs() < (1u64 << 52) as f64 {
        let whole = scaled as i64;
        let fraction = scaled - whole as f64;
        (whole + i64::from(fraction >= 0.5) - i64::from(fraction <= -0.5)) as i128
    } else {
        scaled.round() as i128
    }
}

/// The correlation function on bins [k w, (k+1) w).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Correlation {
    /// Bin centres, d0.
    pub r: Vec<f64>,
    /// F(r); NaN (null in JSON) in a bin without pairs.
    pub value: Vec<f64>,
    /// Pairs per bin.
    #[serde(skip)]
    pub pairs: Vec<u64>,
    /// Bin width, d0.
    pub bin_width: f64,
}

/// Bin settings.
#[derive(Debug, Clone, Copy)]
pub struct CorrelationParams {
    /// Bin width, d0.
    pub bin_width: f64,
    /// Largest pair distance binned, d0.
    pub r_max: f64,
}

impl Default for CorrelationParams {
    fn default() -> Self {
        CorrelationParams {
            bin_width: 0.1,
            r_max: 6.0,
        }
    }
}

/// Fixed-point sums and pair counts per (level, bin).
struct Accumulator {
    sums: Vec<Vec<i128>>,
    pairs: Vec<Vec<u64>>,
    params: CorrelationParams,
}

impl Accumulator {
    fn new(params: CorrelationParams, levels: usize) -> Self {
        let bins = (params.r_max / params.bin_width).ceil() as usize;
        Accumulator {
            sums: vec![vec![0; bins]; levels],
            pairs: vec![vec![0; bins]; levels],
            params,
        }
    }

    /// Adds the pair at squared distance `r2`.
    fn add(&mut self, r2: f64, product: f64, level: usize) {
        let r = r2.sqrt();
        if r < self.params.r_max {
            let bins = self.pairs[level].len();
            let k = ((r / self.params.bin_width) as usize).min(bins - 1);
            self.sums[level][k] += to_fixed_point(product);
            self.pairs[level][k] += 1;
        }
    }

    /// Correlation of every level, each including the pairs of the levels below it.
    fn finish(self) -> Vec<Correlation> {
        let w = self.params.bin_width;
        let bins = self.pairs.first().map_or(0, Vec::len);
        let (mut sums, mut pairs) = (vec![0i128; bins], vec![0u64; bins]);
        let mut result = Vec::with_capacity(self.sums.len());
        for (level_sums, level_pairs) in self.sums.iter().zip(&self.pairs) {
            for k in 0..bins {
                sums[k] += level_sums[k];
                pairs[k] += level_pairs[k];
            }
            result.push(Correlation {
                r: (0..bins).map(|k| (k as f64 + 0.5) * w).collect(),
                value: sums
                    .iter()
                    .zip(&pairs)
                    .map(|(&s, &n)| {
                        if n > 0 {
                            s as f64 / FIXED_POINT / n as f64
                        } else {
                            f64::NAN
                        }
                    })
                    .collect(),
                pairs: pairs.clone(),
                bin_width: w,
            });
        }
        result
    }
}

/// Eq. 12 by cell list.
pub fn force_correlation(points: &[[f64; 3]], f: &[f64], params: CorrelationParams) -> Correlation {
    force_correlations_by_level(points, f, &vec![0; points.len()], 1, params)
        .pop()
        .expect("one level")
}

/// Eq. 12 for nested subsets in one sweep: entry k of the result uses the points with
/// `level <= k`, for k in 0..levels (points with level >= levels take part in none).
pub fn force_correlations_by_level(
    points: &[[f64; 3]],
    f: &[f64],
    level: &[usize],
    levels: usize,
    params: CorrelationParams,
) -> Vec<Correlation> {
    let cells = CellList::new(points, params.r_max);
    let mut acc = Accumulator::new(params, levels);
    // Forces and levels in the cell list's slot order, read in sequence as the pairs are.
    let (f, level): (Vec<f64>, Vec<usize>) =
        cells.members().iter().map(|&k| (f[k], level[k])).unzip();
    cells.for_each_pair(params.r_max, |a, b, r2| {
        let pair_level = level[a].max(level[b]);
        if pair_level < levels {
            acc.add(r2, f[a] * f[b], pair_level);
        }
    });
    acc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fixed_point_rounding_is_rounds_half_away_from_zero() {
        let step = 1.0 / FIXED_POINT;
        let mut values = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5 * step,
            -0.5 * step,
            1.5 * step,
            -2.5 * step,
        ];
        values.extend([
            3.7,
            -3.7,
            1e-13,
            -1e-13,
            123.456789,
            4096.0 + 0.5 * step,
            1e5,
            -1e5,
        ]);
        let mut x = 0.1;
        for _ in 0..1000 {
            x = (x * 7.31 + 0.37) % 50.0 - 25.0;
            values.push(x);
            values.push(x * step * 3.0);
        }
        for v in values {
            assert_eq!(to_fixed_point(v), (v * FIXED_POINT).round() as i128, "{v}");
        }
    }
}

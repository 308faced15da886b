//! Force-force spatial correlation, Eq. 12:
//! F(r) = sum_{i<j} delta(r_ij - r) f_i f_j / sum_{i<j} delta(r_ij - r), over contact points,
//! with f the normalised normal force and delta a bin of width `bin_width` on [0, r_max).
//!
//! A cell list of cell size r_max finds the pairs in O(N). Products are summed in 2^-40
//! fixed point (exact integer sums, so the result does not depend on the order pairs are
//! visited: any thread count or cell order gives the same bits), the sweep on the thread pool. One sweep serves nested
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

/// Fixed-point sums and pair counts per (level, bin), level-major in one array each.
struct Accumulator<'a> {
    sums: Vec<i128>,
    pairs: Vec<u64>,
    bins: &'a Bins,
}

/// The bin of a pair from its squared distance without a square root or a division per pair
/// (their throughput was a third of the sweep's time), and exactly the bin
/// `floor(sqrt(r2) / w)` of the definition. `start[k]` is the least r2 whose bin (so
/// computed) is k or more, found once by bisection over the floats (the bin is monotone in
/// r2). A table keyed by r2's exponent and the top bits of its mantissa (enough of them that
/// no key spans two bin edges) holds the bin of each key's least r2; one comparison without a
/// branch (a coin toss the predictor would lose) steps on to the pair's.
struct Bins {
    count: usize,
    /// Bin width, d0.
    width: f64,
    /// Least r2 of bin k, for k in 0..=count (start[count]: the least r2 at r_max or beyond),
    /// then infinity, so the step never runs off it.
    start: Vec<f64>,
    /// The bin of the least r2 whose bits shifted right by `shift` are `first_key + k`.
    table: Vec<u32>,
    shift: u32,
    first_key: u64,
}

/// Largest table [`Bins`] builds (entries): bins far narrower than their distance from 0 would
/// need more, and are refused.
const MAX_TABLE: u64 = 1 << 22;

impl Bins {
    fn new(params: CorrelationParams) -> Bins {
        let count = (params.r_max / params.bin_width).ceil() as usize;
        // The definition: a pair at r2 counts when sqrt(r2) < r_max, in bin
        // min(floor(sqrt(r2) / w), count - 1).
        let bin = |r2: f64| {
            let r = r2.sqrt();
            if r < params.r_max {
                ((r / params.bin_width) as usize).min(count - 1)
            } else {
                count
            }
        };
        // The least non-negative float at which `reached` turns true (bisection over the
        // bits of the non-negative floats, whose order is their value's).
        let least = |reached: &dyn Fn(f64) -> bool| {
            let (mut lo, mut hi) = (0u64, f64::INFINITY.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if reached(f64::from_bits(mid)) {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            f64::from_bits(lo)
        };
        let mut start: Vec<f64> = (0..=count).map(|k| least(&|r2| bin(r2) >= k)).collect();
        // Fewest mantissa bits for which each key's floats span at most one bin edge.
        let (mut shift, mut table, mut first_key) = (52, Vec::new(), 0);
        for bits in 4..=52u32 {
            shift = 52 - bits;
            let key = |r2: f64| r2.to_bits() >> shift;
            first_key = key(start[1.min(count)]).saturating_sub(1);
            let keys = key(start[count]) + 1 - first_key;
            assert!(
                keys <= MAX_TABLE,
                "correlation bins of {} d0 up to {} d0 need a table of more than {MAX_TABLE} entries",
                params.bin_width,
                params.r_max
            );
            let spans_one_edge = |k: u64| {
                let (low, high) = (
                    f64::from_bits(k << shift),
                    f64::from_bits(((k + 1) << shift) - 1),
                );
                bin(high) <= bin(low) + 1
            };
            if (first_key..first_key + keys).all(spans_one_edge) {
                table = (first_key..first_key + keys)
                    .map(|k| bin(f64::from_bits(k << shift)) as u32)
                    .collect();
                break;
            }
        }
        start.push(f64::INFINITY);
        Bins {
            count,
            width: params.bin_width,
            start,
            table,
            shift,
            first_key,
        }
    }

    /// The bin of squared distance `r2`, or `count` at r_max and beyond.
    #[inline]
    fn of(&self, r2: f64) -> usize {
        let key = (r2.to_bits() >> self.shift).saturating_sub(self.first_key);
        let mut k = self.table[(key as usize).min(self.table.len() - 1)] as usize;
        k += usize::from(r2 >= self.start[k + 1]);
        k
    }
}

impl<'a> Accumulator<'a> {
    fn new(bins: &'a Bins, levels: usize) -> Self {
        Accumulator {
            sums: vec![0; bins.count * levels],
            pairs: vec![0; bins.count * levels],
            bins,
        }
    }

    /// Adds the pair at squared distance `r2`.
    #[inline]
    fn add(&mut self, r2: f64, product: f64, level: usize) {
        let k = self.bins.of(r2);
        if k < self.bins.count {
            let slot = level * self.bins.count + k;
            self.sums[slot] += to_fixed_point(product);
            self.pairs[slot] += 1;
        }
    }

    /// Adds `other`'s sums and counts (exact: integers, in any order).
    fn merge(mut self, other: &Accumulator<'a>) -> Self {
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            *a += b;
        }
        for (a, b) in self.pairs.iter_mut().zip(&other.pairs) {
            *a += b;
        }
        self
    }

    /// Correlation of every level, each including the pairs of the levels below it.
    fn finish(self) -> Vec<Correlation> {
        let (w, bins) = (self.bins.width, self.bins.count);
        let (mut sums, mut pairs) = (vec![0i128; bins], vec![0u64; bins]);
        let mut result = Vec::with_capacity(self.sums.len() / bins.max(1));
        for (level_sums, level_pairs) in self.sums.chunks(bins).zip(self.pairs.chunks(bins)) {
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
    // Forces and levels in the cell list's slot order, read in sequence as the pairs are.
    let (f, level): (Vec<f64>, Vec<usize>) =
        cells.members().iter().map(|&k| (f[k], level[k])).unzip();
    // Each run of slots sums into its own accumulator on the thread pool; the integer sums
    // merge to the same bits on any thread count.
    let bins = Bins::new(params);
    let parts = cells.fold_pairs(
        params.r_max,
        || Accumulator::new(&bins, levels),
        |acc, a, b, r2| {
            let pair_level = level[a].max(level[b]);
            if pair_level < levels {
                acc.add(r2, f[a] * f[b], pair_level);
            }
        },
    );
    parts
        .iter()
        .fold(Accumulator::new(&bins, levels), Accumulator::merge)
        .finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table's bin is the definition's, `floor(sqrt(r2) / w)` counted below r_max, at
    /// every bin edge, the float on each side of it, and on a dense sweep, for bins from
    /// coarse to fine.
    #[test]
    fn the_bin_table_gives_the_definitions_bin_exactly() {
        for (bin_width, r_max) in [
            (0.1, 6.0),
            (0.01, 6.0),
            (0.25, 3.0),
            (0.07, 10.0),
            (1.0, 1.0),
        ] {
            let params = CorrelationParams { bin_width, r_max };
            let bins = Bins::new(params);
            let count = (r_max / bin_width).ceil() as usize;
            let definition = |r2: f64| {
                let r = r2.sqrt();
                if r < r_max {
                    ((r / bin_width) as usize).min(count - 1)
                } else {
                    count
                }
            };
            let mut probes: Vec<f64> = vec![0.0, f64::MIN_POSITIVE, 1e-300, 4.0 * r_max * r_max];
            for &edge in &bins.start[..=count] {
                probes.extend([
                    edge,
                    f64::from_bits(edge.to_bits().saturating_sub(1)),
                    f64::from_bits(edge.to_bits() + 1),
                ]);
            }
            probes.extend((0..200_000).map(|k| k as f64 * 1.3e-5 * r_max * r_max));
            for r2 in probes {
                assert_eq!(
                    bins.of(r2),
                    definition(r2),
                    "r2 = {r2:e}, w = {bin_width}, r_max = {r_max}"
                );
            }
        }
    }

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

//! Force-force spatial correlation, Eq. 12:
//! F(r) = sum_{i<j} delta(r_ij - r) f_i f_j / sum_{i<j} delta(r_ij - r), over contact points,
//! with f the normalised normal force and delta a bin of width `bin_width` on [0, r_max).
//! A cell list of cell size r_max finds the pairs in O(N); each point's partners are visited
//! in increasing index so the sums are bit-for-bit those of the plain double loop.

use serde::Serialize;
use std::collections::HashMap;

/// The correlation function on bins [k w, (k+1) w).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Correlation {
    /// Bin centres, d0.
    pub r: Vec<f64>,
    /// F(r); NaN in a bin without pairs.
    pub value: Vec<f64>,
    /// Pairs per bin.
    #[serde(skip)]
    pub pairs: Vec<u64>,
    pub bin_width: f64,
}

/// Bin settings.
#[derive(Debug, Clone, Copy)]
pub struct CorrelationParams {
    pub bin_width: f64,
    pub r_max: f64,
}

impl Default for CorrelationParams {
    fn default() -> Self {
        CorrelationParams { bin_width: 0.1, r_max: 6.0 }
    }
}

struct Accumulator {
    sums: Vec<f64>,
    pairs: Vec<u64>,
    params: CorrelationParams,
}

impl Accumulator {
    fn new(params: CorrelationParams) -> Self {
        let bins = (params.r_max / params.bin_width).ceil() as usize;
        Accumulator { sums: vec![0.0; bins], pairs: vec![0; bins], params }
    }

    fn add(&mut self, a: [f64; 3], b: [f64; 3], product: f64) {
        let r = crate::snapshot::distance(a, b);
        if r < self.params.r_max {
            let k = ((r / self.params.bin_width) as usize).min(self.sums.len() - 1);
            self.sums[k] += product;
            self.pairs[k] += 1;
        }
    }

    fn finish(self) -> Correlation {
        let w = self.params.bin_width;
        Correlation {
            r: (0..self.sums.len()).map(|k| (k as f64 + 0.5) * w).collect(),
            value: self.sums.iter().zip(&self.pairs).map(|(s, &n)| if n > 0 { s / n as f64 } else { f64::NAN }).collect(),
            pairs: self.pairs,
            bin_width: w,
        }
    }
}

/// Eq. 12 by cell list.
pub fn force_correlation(points: &[[f64; 3]], f: &[f64], params: CorrelationParams) -> Correlation {
    let cell = params.r_max;
    let key = |p: [f64; 3]| [(p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64, (p[2] / cell).floor() as i64];
    let mut cells: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (k, &p) in points.iter().enumerate() {
        cells.entry(key(p)).or_default().push(k);
    }
    let mut acc = Accumulator::new(params);
    let mut partners = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        let c = key(p);
        partners.clear();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(members) = cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        partners.extend(members.iter().copied().filter(|&j| j > i));
                    }
                }
            }
        }
        partners.sort_unstable();
        for &j in &partners {
            acc.add(p, points[j], f[i] * f[j]);
        }
    }
    acc.finish()
}

/// Eq. 12 by the O(N^2) double loop: the oracle the cell list is tested against.
pub fn force_correlation_brute_force(points: &[[f64; 3]], f: &[f64], params: CorrelationParams) -> Correlation {
    let mut acc = Accumulator::new(params);
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            acc.add(points[i], points[j], f[i] * f[j]);
        }
    }
    acc.finish()
}

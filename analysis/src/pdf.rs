//! The normal-force PDF of f = F_n / mean(F_n): a histogram of uniform bins of width
//! `bin_width` (default 0.1) from 0 to the largest f, density = count / (N bin_width), and
//! Poisson errors sqrt(count) / (N bin_width) for the fits.

use serde::Serialize;

/// A histogram estimate of a probability density.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Pdf {
    /// Bin centres.
    pub f: Vec<f64>,
    /// Probability density of each bin (integrates to 1).
    pub density: Vec<f64>,
    /// One-sigma Poisson error of each density.
    #[serde(skip)]
    pub error: Vec<f64>,
    /// Samples per bin.
    #[serde(skip)]
    pub counts: Vec<usize>,
    /// Bin width, in units of the mean force.
    pub bin_width: f64,
    /// Forces binned.
    pub samples: usize,
}

/// Histogram of `values` (already normalised) with uniform bins starting at 0.
pub fn histogram(values: &[f64], bin_width: f64) -> Pdf {
    let max = values.iter().copied().fold(0.0, f64::max);
    let bins = ((max / bin_width).floor() as usize + 1).max(1);
    let mut counts = vec![0usize; bins];
    for &v in values {
        counts[((v / bin_width).floor() as usize).min(bins - 1)] += 1;
    }
    let norm = values.len().max(1) as f64 * bin_width;
    Pdf {
        f: (0..bins).map(|k| (k as f64 + 0.5) * bin_width).collect(),
        density: counts.iter().map(|&c| c as f64 / norm).collect(),
        error: counts.iter().map(|&c| (c as f64).sqrt() / norm).collect(),
        counts,
        bin_width,
        samples: values.len(),
    }
}

/// Normal forces divided by their mean.
pub fn normalised(forces: &[f64]) -> Vec<f64> {
    let mean = forces.iter().sum::<f64>() / forces.len().max(1) as f64;
    forces.iter().map(|f| f / mean).collect()
}

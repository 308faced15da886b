//! Ordinary least squares of a straight line, with the parameters' standard errors: the rise
//! rate, the free surface's slope and Beverloo's linearised law all fit one.

/// y = slope x + intercept fitted to points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// dy/dx.
    pub slope: f64,
    /// y at x = 0.
    pub intercept: f64,
    /// Standard errors of the slope and the intercept, from the residuals (NaN with two
    /// points: a line through two points has no residual to judge it by).
    pub slope_error: f64,
    /// See `slope_error`.
    pub intercept_error: f64,
    /// Covariance of the slope and the intercept (NaN with two points).
    pub covariance: f64,
}

/// The least-squares line through `points` (x, y); None below two points or with every x
/// equal.
pub fn fit_line(points: &[(f64, f64)]) -> Option<LineFit> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let residual_sq: f64 = (points.iter())
        .map(|(x, y)| (y - intercept - slope * x).powi(2))
        .sum();
    // The residual variance over n - 2 degrees of freedom.
    let variance = if points.len() > 2 {
        residual_sq / (n - 2.0)
    } else {
        f64::NAN
    };
    Some(LineFit {
        slope,
        intercept,
        slope_error: (variance / sxx).sqrt(),
        intercept_error: (variance * (1.0 / n + mx * mx / sxx)).sqrt(),
        covariance: -mx * variance / sxx,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_recovered_and_its_errors_match_the_textbook_formulas() {
        let exact: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, 3.0 - 2.0 * k as f64)).collect();
        let fit = fit_line(&exact).unwrap();
        assert!((fit.slope + 2.0).abs() < 1e-14 && (fit.intercept - 3.0).abs() < 1e-14);
        assert!(fit.slope_error < 1e-14);

        // y = 0, 1, 1, 3 at x = 0..3: slope 0.9, intercept -0.1, residuals 0.1, 0.2, -0.7,
        // 0.4 (sum of squares 0.7), so s^2 = 0.35, Sxx = 5, mean x = 1.5.
        let fit = fit_line(&[(0.0, 0.0), (1.0, 1.0), (2.0, 1.0), (3.0, 3.0)]).unwrap();
        assert!((fit.slope - 0.9).abs() < 1e-14 && (fit.intercept + 0.1).abs() < 1e-14);
        assert!((fit.slope_error - (0.35f64 / 5.0).sqrt()).abs() < 1e-14);
        assert!((fit.intercept_error - (0.35f64 * (0.25 + 2.25 / 5.0)).sqrt()).abs() < 1e-14);
        assert!((fit.covariance + 1.5 * 0.35 / 5.0).abs() < 1e-14);

        assert!(fit_line(&[(1.0, 2.0)]).is_none());
        assert!(fit_line(&[(1.0, 2.0), (1.0, 3.0)]).is_none());
    }
}

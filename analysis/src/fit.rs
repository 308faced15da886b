//! Least-squares fits of the force PDF (levenberg-marquardt crate):
//! Eq. 11, P(f) = a (1 - b e^(-f^2)) e^(-beta f) (Mueth et al.), and Eq. 13 with
//! alpha = gamma, P(f) = a (1 - b e^(-(f - alpha)^2)) e^(-beta (f - alpha)), the shifted form
//! the paper uses for MST-sampled forces. (With alpha and gamma both free, a and gamma enter
//! only as a e^(beta gamma) and cannot be told apart.) Bins are weighted by their Poisson
//! errors; empty bins are left out. Uncertainties are the square roots of the diagonal of
//! (J^T J)^-1 scaled by the reduced chi-square.

use crate::pdf::Pdf;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use serde::Serialize;

/// Which equation is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Model {
    /// Eq. 11: parameters a, b, beta.
    Eq11,
    /// Eq. 13 with alpha = gamma: parameters a, b, beta, alpha.
    Eq13,
}

impl Model {
    fn parameters(self) -> usize {
        match self {
            Model::Eq11 => 3,
            Model::Eq13 => 4,
        }
    }

    /// P(f) and its gradient with respect to the parameters.
    fn evaluate(self, p: &[f64], f: f64) -> (f64, [f64; 4]) {
        let (a, b, beta) = (p[0], p[1], p[2]);
        let shift = if self == Model::Eq13 { p[3] } else { 0.0 };
        let x = f - shift;
        let gauss = (-x * x).exp();
        let tail = (-beta * x).exp();
        let value = a * (1.0 - b * gauss) * tail;
        let d_shift = a * tail * (-b * gauss * 2.0 * x) + value * beta;
        (value, [value / a, -a * gauss * tail, -x * value, d_shift])
    }

    /// P(f) at the fitted parameters.
    pub fn value(self, p: &[f64], f: f64) -> f64 {
        self.evaluate(p, f).0
    }
}

/// A fit's parameters, their one-sigma errors, and its quality.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    /// Eq. 11 or Eq. 13.
    pub model: Model,
    /// Prefactor a of the exponential (Eq. 11).
    pub a: f64,
    /// Coefficient b of the exponent.
    pub b: f64,
    /// Exponent beta of F_n.
    pub beta: f64,
    /// alpha = gamma of Eq. 13; None (null in JSON) for Eq. 11, which has no such parameter.
    pub alpha: Option<f64>,
    /// One-sigma error of a.
    pub a_err: f64,
    /// One-sigma error of b.
    pub b_err: f64,
    /// One-sigma error of beta.
    pub beta_err: f64,
    /// One-sigma error of alpha (Eq. 13 only).
    pub alpha_err: Option<f64>,
    /// Some parameter's one-sigma error exceeds its magnitude: the data do not determine the
    /// fit (too few or too noisy bins), so its values are not to be quoted.
    pub unconstrained: bool,
    /// Weighted sum of squared residuals divided by the degrees of freedom.
    pub reduced_chi_square: f64,
    /// Root-mean-square of the unweighted residuals (density units).
    pub rms_residual: f64,
    /// Bins with samples that the fit used.
    pub bins_used: usize,
}

impl Fit {
    /// The parameters in the order the model takes them: a, b, beta, alpha (0 for Eq. 11).
    pub fn parameters(&self) -> Vec<f64> {
        vec![self.a, self.b, self.beta, self.alpha.unwrap_or(0.0)]
    }

    /// The fitted density at F_n / <F_n> = `f`.
    pub fn value(&self, f: f64) -> f64 {
        self.model.value(&self.parameters(), f)
    }
}

struct PdfProblem<'a> {
    model: Model,
    f: &'a [f64],
    density: &'a [f64],
    weight: &'a [f64],
    params: DVector<f64>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for PdfProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.params.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let p = self.params.as_slice();
        Some(DVector::from_iterator(
            self.f.len(),
            (0..self.f.len())
                .map(|k| (self.model.evaluate(p, self.f[k]).0 - self.density[k]) * self.weight[k]),
        ))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let p = self.params.as_slice();
        let n = self.model.parameters();
        let mut jacobian = DMatrix::zeros(self.f.len(), n);
        for k in 0..self.f.len() {
            let (_, gradient) = self.model.evaluate(p, self.f[k]);
            for c in 0..n {
                jacobian[(k, c)] = gradient[c] * self.weight[k];
            }
        }
        Some(jacobian)
    }
}

/// Fits `model` to the histogram. Eq. 11 starts from the paper's a = 2.46, b = 0.83,
/// beta = 1.35; Eq. 13 starts from the Eq. 11 fit with alpha = 0. Returns `None` with fewer
/// non-empty bins than parameters + 1 or when the fit does not converge.
pub fn fit_pdf(pdf: &Pdf, model: Model) -> Option<Fit> {
    match model {
        Model::Eq11 => fit_from(pdf, model, [2.46, 0.83, 1.35, 0.0]),
        Model::Eq13 => {
            let start = fit_from(pdf, Model::Eq11, [2.46, 0.83, 1.35, 0.0])?;
            fit_from(pdf, model, [start.a, start.b, start.beta, 0.0])
        }
    }
}

fn fit_from(pdf: &Pdf, model: Model, start: [f64; 4]) -> Option<Fit> {
    let used: Vec<usize> = (0..pdf.f.len()).filter(|&k| pdf.counts[k] > 0).collect();
    let n = model.parameters();
    if used.len() <= n {
        return None;
    }
    let f: Vec<f64> = used.iter().map(|&k| pdf.f[k]).collect();
    let density: Vec<f64> = used.iter().map(|&k| pdf.density[k]).collect();
    let weight: Vec<f64> = used.iter().map(|&k| 1.0 / pdf.error[k]).collect();
    let problem = PdfProblem {
        model,
        f: &f,
        density: &density,
        weight: &weight,
        params: DVector::from_column_slice(&start[..n]),
    };
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if !report.termination.was_successful() {
        return None;
    }
    let residuals = problem.residuals()?;
    let dof = (used.len() - n) as f64;
    let reduced_chi_square = residuals.norm_squared() / dof;
    let jacobian = problem.jacobian()?;
    let covariance = (jacobian.transpose() * &jacobian).try_inverse()? * reduced_chi_square;
    let p = problem.params();
    let err = |k: usize| {
        if k < n {
            covariance[(k, k)].max(0.0).sqrt()
        } else {
            0.0
        }
    };
    let rms_residual = ((0..f.len())
        .map(|k| (model.value(p.as_slice(), f[k]) - density[k]).powi(2))
        .sum::<f64>()
        / f.len() as f64)
        .sqrt();
    let unconstrained = (0..n).any(|k| err(k).is_nan() || err(k) > p[k].abs());
    Some(Fit {
        model,
        a: p[0],
        b: p[1],
        beta: p[2],
        alpha: (n > 3).then(|| p[3]),
        a_err: err(0),
        b_err: err(1),
        beta_err: err(2),
        alpha_err: (n > 3).then(|| err(3)),
        unconstrained,
        reduced_chi_square,
        rms_residual,
        bins_used: used.len(),
    })
}

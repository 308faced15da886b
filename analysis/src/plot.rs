//! SVG plots (plotters): the force PDF with its Eq. 11 fit and the per-pass PDFs (Figs. 12a,
//! 14), and the force correlation of all contacts and per pass (Figs. 12b, 16).

use crate::report::Analysis;
use crate::snapshot::AnalysisError;
use plotters::prelude::*;
use std::path::Path;

fn plot_error(path: &Path, e: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Write {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

const PASS_COLOURS: [RGBColor; 5] = [RED, GREEN, BLUE, MAGENTA, CYAN];

/// Writes pdf.svg and correlation.svg into `dir`.
pub fn write_plots(analysis: &Analysis, dir: &Path) -> Result<(), AnalysisError> {
    write_pdf_plot(analysis, &dir.join("pdf.svg"))?;
    write_correlation_plot(analysis, &dir.join("correlation.svg"))
}

fn write_pdf_plot(analysis: &Analysis, path: &Path) -> Result<(), AnalysisError> {
    let root = SVGBackend::new(path, (800, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let pdf = &analysis.pdf;
    let f_max = pdf.f.last().copied().unwrap_or(1.0).max(1.0);
    let positive = |d: &f64| *d > 0.0;
    let d_min = pdf
        .density
        .iter()
        .copied()
        .filter(positive)
        .fold(f64::INFINITY, f64::min)
        .min(1.0)
        * 0.5;
    let d_max = pdf.density.iter().copied().fold(0.0, f64::max).max(1e-3) * 2.0;
    let mut chart = ChartBuilder::on(&root)
        .caption("normal-force PDF, f = F_n / mean F_n", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..f_max, (d_min..d_max).log_scale())
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("f")
        .y_desc("P(f)")
        .draw()
        .map_err(|e| plot_error(path, e))?;
    let points: Vec<(f64, f64)> = pdf
        .f
        .iter()
        .zip(&pdf.density)
        .filter(|(_, d)| **d > 0.0)
        .map(|(f, d)| (*f, *d))
        .collect();
    chart
        .draw_series(points.iter().map(|&p| Circle::new(p, 3, BLACK)))
        .map_err(|e| plot_error(path, e))?
        .label("all contacts")
        .legend(|(x, y)| Circle::new((x, y), 3, BLACK));
    if let Some(fit) = &pdf.fit {
        let curve: Vec<(f64, f64)> = (0..200)
            .map(|k| k as f64 / 199.0 * f_max)
            .map(|f| (f, fit.value(f)))
            .filter(|(_, d)| *d > d_min)
            .collect();
        chart
            .draw_series(LineSeries::new(curve, BLACK.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(format!(
                "Eq. 11: a = {:.2}, b = {:.2}, beta = {:.2}{}",
                fit.a,
                fit.b,
                fit.beta,
                if fit.unconstrained {
                    " (unconstrained: errors exceed values)"
                } else {
                    ""
                }
            ))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    for (k, pass) in analysis.mst.passes.iter().enumerate() {
        let colour = PASS_COLOURS[k % PASS_COLOURS.len()];
        // On a log axis an empty bin has no point: each run of non-empty bins is its own line,
        // so no line is drawn across a gap.
        for (n, run) in non_empty_runs(&pass.pdf.f, &pass.pdf.density)
            .into_iter()
            .enumerate()
        {
            let drawn = chart
                .draw_series(LineSeries::new(run, colour))
                .map_err(|e| plot_error(path, e))?;
            if n == 0 {
                drawn
                    .label(format!("MST pass {}", pass.pass))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            }
        }
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))
}

/// The (f, density) points of consecutive non-empty bins, one list per run of them.
fn non_empty_runs(f: &[f64], density: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for (&x, &d) in f.iter().zip(density) {
        if d > 0.0 {
            current.push((x, d));
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

fn write_correlation_plot(analysis: &Analysis, path: &Path) -> Result<(), AnalysisError> {
    let root = SVGBackend::new(path, (800, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let c = &analysis.correlation;
    let finite = |v: &f64| v.is_finite();
    let all_values = c.value.iter().chain(
        analysis
            .mst
            .passes
            .iter()
            .flat_map(|p| p.correlation.value.iter()),
    );
    let v_max = all_values.copied().filter(finite).fold(1.0, f64::max) * 1.1;
    let r_max = c.r.last().copied().unwrap_or(1.0) + c.bin_width / 2.0;
    let mut chart = ChartBuilder::on(&root)
        .caption("force-force correlation, Eq. 12", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..r_max, 0.0..v_max)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("r / d0")
        .y_desc("F(r)")
        .draw()
        .map_err(|e| plot_error(path, e))?;
    let series = |r: &[f64], v: &[f64]| -> Vec<(f64, f64)> {
        r.iter()
            .zip(v)
            .filter(|(_, v)| v.is_finite())
            .map(|(r, v)| (*r, *v))
            .collect()
    };
    chart
        .draw_series(LineSeries::new(
            series(&c.r, &c.value),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| plot_error(path, e))?
        .label("all contacts")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (k, pass) in analysis.mst.passes.iter().enumerate() {
        let colour = PASS_COLOURS[k % PASS_COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                series(&pass.correlation.r, &pass.correlation.value),
                colour,
            ))
            .map_err(|e| plot_error(path, e))?
            .label(format!("MST pass {}", pass.pass))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))
}

/// Histograms of a diff's differences (log10, a bin per quarter decade), one panel per
/// compared quantity, into the SVG at `path`.
pub fn write_diff_histograms(diff: &crate::diff::Diff, path: &Path) -> Result<(), AnalysisError> {
    let panels: Vec<&crate::diff::Compared> = diff.particles.iter().chain(&diff.contacts).collect();
    if panels.is_empty() {
        return Err(AnalysisError::Usage(
            "nothing was compared, so there is nothing to plot".into(),
        ));
    }
    let root = SVGBackend::new(path, (800, 260 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    for (area, compared) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        const BINS_PER_DECADE: f64 = 4.0;
        let bin = |x: f64| (x * BINS_PER_DECADE).floor() as i64;
        let mut counts = std::collections::BTreeMap::new();
        for &x in &compared.log10 {
            *counts.entry(bin(x)).or_insert(0usize) += 1;
        }
        let (lo, hi) = (
            *counts
                .keys()
                .next()
                .expect("a compared quantity has entries"),
            *counts
                .keys()
                .last()
                .expect("a compared quantity has entries"),
        );
        let top = counts.values().copied().max().unwrap_or(1);
        let mut chart = ChartBuilder::on(area)
            .caption(compared.quantity, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (lo as f64 / BINS_PER_DECADE - 0.5)..((hi + 1) as f64 / BINS_PER_DECADE + 0.5),
                0usize..top + top / 10 + 1,
            )
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("log10 of the difference")
            .y_desc("entries")
            .draw()
            .map_err(|e| plot_error(path, e))?;
        chart
            .draw_series(counts.iter().map(|(&k, &n)| {
                let x0 = k as f64 / BINS_PER_DECADE;
                Rectangle::new([(x0, 0), (x0 + 1.0 / BINS_PER_DECADE, n)], BLUE.filled())
            }))
            .map_err(|e| plot_error(path, e))?;
    }
    root.present().map_err(|e| plot_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::non_empty_runs;

    #[test]
    fn empty_bins_split_the_line() {
        let runs = non_empty_runs(&[0.5, 1.5, 2.5, 3.5, 4.5], &[1.0, 0.5, 0.0, 0.2, 0.0]);
        assert_eq!(runs, vec![vec![(0.5, 1.0), (1.5, 0.5)], vec![(3.5, 0.2)]]);
    }
}

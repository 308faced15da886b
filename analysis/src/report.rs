//! The whole analysis of one snapshot, as the JSON object of design.md §6, a Table II-style
//! summary, and CSV tables.

use crate::correlation::{force_correlations_by_level, Correlation, CorrelationParams};
use crate::fit::{fit_pdf, Fit, Model};
use crate::mst::{largest_extent, multipass};
use crate::network::{components, strong_subnetwork, Component, Rest, StrongNetworks};
use crate::pdf::{histogram, normalised, Pdf};
use crate::snapshot::{AnalysisError, Snapshot};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Analysis settings.
#[derive(Debug, Clone, Copy)]
pub struct AnalysisParams {
    pub passes: usize,
    pub elongation: f64,
    pub pdf_bin_width: f64,
    pub correlation: CorrelationParams,
}

impl Default for AnalysisParams {
    fn default() -> Self {
        AnalysisParams {
            passes: 5,
            elongation: 1.2,
            pdf_bin_width: 0.1,
            correlation: CorrelationParams::default(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct NetworkSummary {
    pub count: usize,
    pub largest: Component,
    pub rest: Rest,
}

#[derive(Debug, Clone, Serialize)]
pub struct PdfSummary {
    pub f: Vec<f64>,
    pub density: Vec<f64>,
    pub bin_width: f64,
    /// Eq. 11 fit (None when too few bins or no convergence).
    pub fit: Option<Fit>,
    /// Eq. 13 fit with alpha = gamma.
    pub fit_eq13: Option<Fit>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PassSummary {
    pub pass: usize,
    pub largest: Component,
    pub rest: Rest,
    pub new_edges: usize,
    pub recovered: usize,
    pub pdf: PdfSummary,
    pub correlation: Correlation,
}

#[derive(Debug, Clone, Serialize)]
pub struct MstSummary {
    pub elongation: f64,
    pub cutoff: f64,
    pub missed_particles: usize,
    pub passes: Vec<PassSummary>,
}

/// Wall time of each part, seconds (`pdf` includes the per-pass PDFs and fits, `correlation`
/// the per-pass correlations).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub networks: f64,
    pub pdf: f64,
    pub correlation: f64,
    pub mst: f64,
    pub length_scale: f64,
}

/// Everything `bnp analyze` reports about one snapshot.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    pub particles: usize,
    pub contacts: usize,
    pub coordination: f64,
    pub networks: NetworkSummary,
    pub strong: StrongNetworks,
    pub pdf: PdfSummary,
    pub correlation: Correlation,
    pub mst: MstSummary,
    /// Largest distance between two particles of the largest network, d0.
    pub length_scale: f64,
    pub timings: Timings,
}

fn pdf_summary(pdf: Pdf) -> PdfSummary {
    PdfSummary {
        fit: fit_pdf(&pdf, Model::Eq11),
        fit_eq13: fit_pdf(&pdf, Model::Eq13),
        f: pdf.f,
        density: pdf.density,
        bin_width: pdf.bin_width,
    }
}

/// Runs every part of Sections III B-C on `snapshot`.
pub fn analyze(snapshot: &Snapshot, params: &AnalysisParams) -> Analysis {
    let mut timings = Timings::default();
    let n = snapshot.particles.len();
    let edges: Vec<(usize, usize)> = snapshot.contacts.iter().map(|c| (c.i, c.j)).collect();
    let forces: Vec<f64> = snapshot.contacts.iter().map(|c| c.normal_force).collect();

    let clock = Instant::now();
    let networks = components(n, &edges);
    let strong = strong_subnetwork(n, &edges, &forces);
    timings.networks = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let mean = snapshot.mean_normal_force();
    let f = normalised(&forces);
    let pdf = pdf_summary(histogram(&f, params.pdf_bin_width));
    timings.pdf = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let centres: Vec<[f64; 3]> = snapshot.particles.iter().map(|p| p.position).collect();
    let result = multipass(&centres, &edges, params.passes, params.elongation);
    timings.mst = clock.elapsed().as_secs_f64();

    // One sweep gives the correlation of every pass's recovered contacts and of all contacts:
    // level k - 1 holds the contacts first recovered in pass k, level `passes` the rest.
    let clock = Instant::now();
    let points: Vec<[f64; 3]> = snapshot.contacts.iter().map(|c| c.point).collect();
    let level: Vec<usize> = result
        .first_pass
        .iter()
        .map(|&p| {
            if p == usize::MAX {
                params.passes
            } else {
                p - 1
            }
        })
        .collect();
    let mut correlations =
        force_correlations_by_level(&points, &f, &level, params.passes + 1, params.correlation);
    let correlation = correlations.pop().expect("the all-contacts level");
    timings.correlation = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let passes = result
        .passes
        .iter()
        .zip(correlations)
        .map(|(pass, correlation)| {
            // Forces of the MST-sampled contacts, normalised by the mean of all contacts.
            let sampled: Vec<f64> = pass
                .recovered_contacts
                .iter()
                .map(|&c| forces[c] / mean)
                .collect();
            PassSummary {
                pass: pass.pass,
                largest: pass.largest,
                rest: pass.rest,
                new_edges: pass.new_edges,
                recovered: pass.recovered,
                pdf: pdf_summary(histogram(&sampled, params.pdf_bin_width)),
                correlation,
            }
        })
        .collect();
    timings.pdf += clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let largest_members: Vec<usize> = (0..n).filter(|&k| networks.labels[k] == 0).collect();
    let length_scale = largest_extent(&centres, &largest_members);
    timings.length_scale = clock.elapsed().as_secs_f64();

    Analysis {
        particles: n,
        contacts: edges.len(),
        coordination: snapshot.coordination(),
        networks: NetworkSummary {
            count: networks.count,
            largest: networks.largest,
            rest: networks.rest,
        },
        strong,
        pdf,
        correlation,
        mst: MstSummary {
            elongation: result.elongation,
            cutoff: result.cutoff,
            missed_particles: result.missed_particles,
            passes,
        },
        length_scale,
        timings,
    }
}

fn fit_line(name: &str, fit: &Option<Fit>) -> String {
    match fit {
        Some(f) if f.model == Model::Eq11 => format!(
            "{name}: a = {:.3} ± {:.3}, b = {:.3} ± {:.3}, beta = {:.3} ± {:.3} (reduced chi² {:.2}, rms residual {:.3e}, {} bins)",
            f.a, f.a_err, f.b, f.b_err, f.beta, f.beta_err, f.reduced_chi_square, f.rms_residual, f.bins_used
        ),
        Some(f) => format!(
            "{name}: a = {:.3} ± {:.3}, b = {:.3} ± {:.3}, beta = {:.3} ± {:.3}, alpha = gamma = {:.3} ± {:.3} (reduced chi² {:.2}, rms residual {:.3e})",
            f.a, f.a_err, f.b, f.b_err, f.beta, f.beta_err, f.alpha, f.alpha_err, f.reduced_chi_square, f.rms_residual
        ),
        None => format!("{name}: not fitted (too few non-empty bins, or the fit did not converge)"),
    }
}

impl Analysis {
    /// A readable report with a Table II-style table.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let n = &self.networks;
        let _ = writeln!(
            s,
            "particles {}, particle-particle contacts {}, coordination {:.3}",
            self.particles, self.contacts, self.coordination
        );
        let _ = writeln!(
            s,
            "force networks {}: largest {} particles, {} edges, coordination {:.3}; the rest {} networks, {} edges",
            n.count, n.largest.particles, n.largest.edges, n.largest.coordination, n.rest.count, n.rest.edges
        );
        let st = &self.strong;
        let _ = writeln!(
            s,
            "strong subnetwork (F_n > mean F_n = {:.4}): {} components, largest {} particles, {} edges",
            st.mean_fn, st.count, st.largest.particles, st.largest.edges
        );
        let _ = writeln!(
            s,
            "length scale (largest distance in the largest network) {:.3} d0",
            self.length_scale
        );
        let _ = writeln!(s, "{}", fit_line("force PDF, Eq. 11", &self.pdf.fit));
        let _ = writeln!(s, "{}", fit_line("force PDF, Eq. 13", &self.pdf.fit_eq13));
        let _ = writeln!(s, "\nmultipass MST (elongation {}, neighbour cutoff {:.3} d0; {} contacting particles missed by pass 1)", self.mst.elongation, self.mst.cutoff, self.mst.missed_particles);
        let _ = writeln!(
            s,
            "{:>16} | {:>8} {:>8} | {:>8} {:>8}",
            "pass", "N_P", "N_E", "N_T", "N_E"
        );
        for p in &self.mst.passes {
            let _ = writeln!(
                s,
                "{:>16} | {:>8} {:>8} | {:>8} {:>8}",
                p.pass, p.largest.particles, p.largest.edges, p.rest.count, p.rest.edges
            );
        }
        let _ = writeln!(
            s,
            "{:>16} | {:>8} {:>8} | {:>8} {:>8}",
            "force networks", n.largest.particles, n.largest.edges, n.rest.count, n.rest.edges
        );
        let t = &self.timings;
        let _ = write!(
            s,
            "\ntime: networks {:.4} s, pdf + fits {:.4} s, correlation {:.4} s, mst {:.4} s, length scale {:.4} s",
            t.networks, t.pdf, t.correlation, t.mst, t.length_scale
        );
        s
    }

    /// Writes pdf.csv, fits.csv, correlation.csv, mst_passes.csv, networks.csv and the SVG
    /// plots into a fresh directory `out`, building it beside the target and renaming it into
    /// place, so `out` is never left half-written.
    pub fn write_tables(&self, out: &Path) -> Result<(), AnalysisError> {
        let write_err = |path: &Path, e: &dyn std::fmt::Display| AnalysisError::Write {
            path: path.to_owned(),
            message: e.to_string(),
        };
        if out.exists() {
            return Err(AnalysisError::Usage(format!(
                "{} exists; choose a new --out directory",
                out.display()
            )));
        }
        let staging = staging_dir(out);
        std::fs::create_dir_all(&staging).map_err(|e| write_err(&staging, &e))?;
        let files = [
            ("pdf.csv", self.pdf_table()),
            ("fits.csv", self.fit_table()),
            ("correlation.csv", self.correlation_table()),
            ("mst_passes.csv", self.pass_table()),
            ("networks.csv", self.network_table()),
        ];
        for (name, text) in files {
            let path = staging.join(name);
            std::fs::write(&path, text).map_err(|e| write_err(&path, &e))?;
        }
        crate::plot::write_plots(self, &staging)?;
        std::fs::rename(&staging, out).map_err(|e| write_err(out, &e))
    }

    fn pdf_table(&self) -> String {
        let mut s = String::from("f,density_all");
        for p in &self.mst.passes {
            let _ = write!(s, ",density_pass{}", p.pass);
        }
        s.push('\n');
        for (k, f) in self.pdf.f.iter().enumerate() {
            let _ = write!(s, "{f},{}", self.pdf.density[k]);
            for p in &self.mst.passes {
                let _ = write!(s, ",{}", p.pdf.density.get(k).copied().unwrap_or(0.0));
            }
            s.push('\n');
        }
        s
    }

    fn fit_table(&self) -> String {
        let mut s = String::from("sample,model,a,a_err,b,b_err,beta,beta_err,alpha,alpha_err,reduced_chi_square,rms_residual\n");
        let mut row = |sample: &str, fit: &Option<Fit>| {
            if let Some(f) = fit {
                let _ = writeln!(
                    s,
                    "{sample},{:?},{},{},{},{},{},{},{},{},{},{}",
                    f.model,
                    f.a,
                    f.a_err,
                    f.b,
                    f.b_err,
                    f.beta,
                    f.beta_err,
                    f.alpha,
                    f.alpha_err,
                    f.reduced_chi_square,
                    f.rms_residual
                );
            }
        };
        row("all", &self.pdf.fit);
        row("all", &self.pdf.fit_eq13);
        for p in &self.mst.passes {
            row(&format!("pass{}", p.pass), &p.pdf.fit);
            row(&format!("pass{}", p.pass), &p.pdf.fit_eq13);
        }
        s
    }

    fn correlation_table(&self) -> String {
        let mut s = String::from("r,all");
        for p in &self.mst.passes {
            let _ = write!(s, ",pass{}", p.pass);
        }
        s.push('\n');
        for (k, r) in self.correlation.r.iter().enumerate() {
            let _ = write!(s, "{r},{}", self.correlation.value[k]);
            for p in &self.mst.passes {
                let _ = write!(s, ",{}", p.correlation.value[k]);
            }
            s.push('\n');
        }
        s
    }

    fn pass_table(&self) -> String {
        let mut s = String::from(
            "pass,largest_particles,largest_edges,rest_count,rest_edges,new_edges,recovered\n",
        );
        for p in &self.mst.passes {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                p.pass,
                p.largest.particles,
                p.largest.edges,
                p.rest.count,
                p.rest.edges,
                p.new_edges,
                p.recovered
            );
        }
        let n = &self.networks;
        let _ = writeln!(
            s,
            "networks,{},{},{},{},,{}",
            n.largest.particles, n.largest.edges, n.rest.count, n.rest.edges, self.contacts
        );
        s
    }

    fn network_table(&self) -> String {
        let mut s = String::from("kind,count,largest_particles,largest_edges,largest_coordination,rest_count,rest_edges\n");
        let n = &self.networks;
        let _ = writeln!(
            s,
            "force,{},{},{},{},{},{}",
            n.count,
            n.largest.particles,
            n.largest.edges,
            n.largest.coordination,
            n.rest.count,
            n.rest.edges
        );
        let st = &self.strong;
        let _ = writeln!(
            s,
            "strong,{},{},{},{},{},{}",
            st.count,
            st.largest.particles,
            st.largest.edges,
            st.largest.coordination,
            st.rest.count,
            st.rest.edges
        );
        s
    }
}

fn staging_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "analysis".into());
    out.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

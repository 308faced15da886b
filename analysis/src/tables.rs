//! `bnp analyze --out`: an [`Analysis`] as CSV tables and SVG plots in a directory staged
//! beside the target and renamed into place, so it is never left half-written. Kept apart from
//! `report` (which computes) and `plot` (which draws), so neither depends on the other.

use crate::fit::Fit;
use crate::report::Analysis;
use crate::snapshot::AnalysisError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

impl Analysis {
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
        #[cfg(feature = "plots")]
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
        let mut s = String::from("sample,model,a,a_err,b,b_err,beta,beta_err,alpha,alpha_err,reduced_chi_square,rms_residual,unconstrained\n");
        let optional = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let mut row = |sample: &str, fit: &Option<Fit>| {
            if let Some(f) = fit {
                let _ = writeln!(
                    s,
                    "{sample},{:?},{},{},{},{},{},{},{},{},{},{},{}",
                    f.model,
                    f.a,
                    f.a_err,
                    f.b,
                    f.b_err,
                    f.beta,
                    f.beta_err,
                    optional(f.alpha),
                    optional(f.alpha_err),
                    f.reduced_chi_square,
                    f.rms_residual,
                    f.unconstrained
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

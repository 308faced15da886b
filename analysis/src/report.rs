//! The whole analysis of one snapshot, as the JSON object of docs/analysis.md, a Table II-style
//! summary, and CSV tables.

use crate::correlation::{force_correlations_by_level, Correlation, CorrelationParams};
use crate::fit::{fit_pdf, Fit, Model};
use crate::mst::{largest_extent, multipass};
use crate::network::{components, strong_subnetwork, Component, Rest, StrongNetworks};
use crate::pdf::{histogram, normalised, Pdf};
use crate::snapshot::Snapshot;
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Instant;

/// Analysis settings.
#[derive(Debug, Clone, Copy)]
pub struct AnalysisParams {
    /// Multipass MST passes (Table II has 5).
    pub passes: usize,
    /// Factor each chosen edge's length is multiplied by before the next pass (1.2 in the paper).
    pub elongation: f64,
    /// Bin width of the force PDF, in units of the mean force.
    pub pdf_bin_width: f64,
    /// Bins of the force-force correlation.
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

impl AnalysisParams {
    /// Bytes the binned parts (force PDF and correlation, for all contacts and each MST pass)
    /// will allocate for `snapshot`: what a too-fine bin costs, checked before the work starts.
    pub fn binned_memory(&self, snapshot: &Snapshot) -> f64 {
        let forces: Vec<f64> = snapshot.contacts.iter().map(|c| c.normal_force).collect();
        let mean = forces.iter().sum::<f64>() / forces.len().max(1) as f64;
        let largest = forces.iter().copied().fold(0.0, f64::max) / mean.max(f64::MIN_POSITIVE);
        let levels = (self.passes + 1) as f64;
        let pdf_bins = largest / self.pdf_bin_width + 1.0;
        let correlation_bins = self.correlation.r_max / self.correlation.bin_width + 1.0;
        // PDF: centre, density, error, count; correlation: two sums, then r and value.
        levels * (32.0 * pdf_bins + 40.0 * correlation_bins)
    }
}

#[derive(Debug, Clone, Serialize)]
/// The force networks of a snapshot (Section III B).
pub struct NetworkSummary {
    /// Number of networks (components of two or more particles).
    pub count: usize,
    /// The network with the most particles.
    pub largest: Component,
    /// The other networks together.
    pub rest: Rest,
}

#[derive(Debug, Clone, Serialize)]
/// The force networks with the rigid bodies as nodes too, counted apart from the particles.
pub struct BodyNetworks {
    /// Bodies in the snapshot.
    pub bodies: usize,
    /// Pushing contacts of each body (with particles and other bodies), in order.
    pub coordination: Vec<usize>,
    /// Each body's share of the force its contacts carry: their summed F_n, m0 g.
    pub normal_force: Vec<f64>,
    /// Number of networks of the graph of particles and bodies.
    pub count: usize,
    /// Particles in the largest of them.
    pub largest_particles: usize,
    /// Bodies in the largest of them.
    pub largest_bodies: usize,
}

/// The networks of the particles and the bodies together (bodies numbered after the
/// particles).
fn body_networks(snapshot: &Snapshot, particle_edges: &[(usize, usize)]) -> Option<BodyNetworks> {
    if snapshot.bodies.is_empty() {
        return None;
    }
    let n = snapshot.particles.len();
    let b = snapshot.bodies.len();
    let mut edges = particle_edges.to_vec();
    let mut coordination = vec![0; b];
    let mut normal_force = vec![0.0; b];
    for c in &snapshot.body_contacts {
        let other = match (c.particle, c.other_body) {
            (Some(p), _) => p,
            (None, Some(o)) => {
                coordination[o] += 1;
                normal_force[o] += c.normal_force;
                n + o
            }
            (None, None) => continue,
        };
        coordination[c.body] += 1;
        normal_force[c.body] += c.normal_force;
        edges.push((n + c.body, other));
    }
    let networks = components(n + b, &edges);
    let in_largest = |k: usize| networks.labels[k] == 0;
    Some(BodyNetworks {
        bodies: b,
        coordination,
        normal_force,
        count: networks.count,
        largest_particles: (0..n).filter(|&k| in_largest(k)).count(),
        largest_bodies: (n..n + b).filter(|&k| in_largest(k)).count(),
    })
}

#[derive(Debug, Clone, Serialize)]
/// A force PDF and its fits (Section III C).
pub struct PdfSummary {
    /// Bin centres, F_n over its mean.
    pub f: Vec<f64>,
    /// Probability density of each bin.
    pub density: Vec<f64>,
    /// Bin width, in units of the mean force.
    pub bin_width: f64,
    /// Eq. 11 fit (None when too few bins or no convergence).
    pub fit: Option<Fit>,
    /// Eq. 13 fit with alpha = gamma.
    pub fit_eq13: Option<Fit>,
}

#[derive(Debug, Clone, Serialize)]
/// One row of Table II with the pass's own PDF and correlation.
pub struct PassSummary {
    /// Pass number, from 1.
    pub pass: usize,
    /// The largest tree of connected particles (TCP): N_P and N_E.
    pub largest: Component,
    /// The other TCPs: N_T and their edges.
    pub rest: Rest,
    /// Contact edges recovered for the first time in this pass.
    pub new_edges: usize,
    /// Contact edges recovered by this pass and the earlier ones.
    pub recovered: usize,
    /// PDF of the forces on the contacts recovered so far.
    pub pdf: PdfSummary,
    /// Correlation of the forces on the contacts recovered so far.
    pub correlation: Correlation,
}

#[derive(Debug, Clone, Serialize)]
/// The multipass minimum spanning tree (Table II).
pub struct MstSummary {
    /// The elongation factor used.
    pub elongation: f64,
    /// Neighbour cutoff the spanning trees were built within, d0 (exact: see `mst`).
    pub cutoff: f64,
    /// Particles with a contact that no pass-1 tree reaches.
    pub missed_particles: usize,
    /// Every pass, in order.
    pub passes: Vec<PassSummary>,
}

/// Wall time of each part, seconds (`pdf` includes the per-pass PDFs and fits, `correlation`
/// the per-pass correlations).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    /// Force networks and the strong subnetwork.
    pub networks: f64,
    /// The force PDF and its fits, for all contacts and each pass.
    pub pdf: f64,
    /// The force correlation, for all contacts and each pass.
    pub correlation: f64,
    /// The multipass MST.
    pub mst: f64,
    /// The length scale.
    pub length_scale: f64,
}

/// Everything `bnp analyze` reports about one snapshot.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// Particles in the snapshot.
    pub particles: usize,
    /// Particle-particle contacts with F_n > 0.
    pub contacts: usize,
    /// 2 contacts / particles.
    pub coordination: f64,
    /// The force networks.
    pub networks: NetworkSummary,
    /// The strong subnetwork (F_n above the mean).
    pub strong: StrongNetworks,
    /// The force PDF of all contacts and its fits.
    pub pdf: PdfSummary,
    /// The force-force correlation of Eq. 12 over all contacts.
    pub correlation: Correlation,
    /// The multipass MST (Table II).
    pub mst: MstSummary,
    /// Largest distance between two particles of the largest network, d0.
    pub length_scale: f64,
    /// The rigid bodies as nodes of the force networks (None: the snapshot has none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bodies: Option<BodyNetworks>,
    /// Wall time of each part.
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

    let bodies = body_networks(snapshot, &edges);
    Analysis {
        bodies,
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
    let flag = |f: &Fit| {
        if f.unconstrained {
            " UNCONSTRAINED: errors exceed values, do not quote"
        } else {
            ""
        }
    };
    match fit {
        Some(f) if f.model == Model::Eq11 => format!(
            "{name}: a = {:.3} ± {:.3}, b = {:.3} ± {:.3}, beta = {:.3} ± {:.3} (reduced chi² {:.2}, rms residual {:.3e}, {} bins){}",
            f.a, f.a_err, f.b, f.b_err, f.beta, f.beta_err, f.reduced_chi_square, f.rms_residual, f.bins_used, flag(f)
        ),
        Some(f) => format!(
            "{name}: a = {:.3} ± {:.3}, b = {:.3} ± {:.3}, beta = {:.3} ± {:.3}, alpha = gamma = {:.3} ± {:.3} (reduced chi² {:.2}, rms residual {:.3e}){}",
            f.a, f.a_err, f.b, f.b_err, f.beta, f.beta_err, f.alpha.unwrap_or(f64::NAN), f.alpha_err.unwrap_or(f64::NAN), f.reduced_chi_square, f.rms_residual, flag(f)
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
}

#[cfg(test)]
mod body_tests {
    use super::*;
    use crate::snapshot::{Contact, Particle};

    /// Two pairs of particles, apart, joined only through a body: with the body as a node
    /// they are one network of 4 particles and the body.
    #[test]
    fn a_body_joins_the_networks_it_touches_and_is_counted_apart() {
        let particle = |id, x| Particle {
            id,
            radius: 0.5,
            position: [x, 0.0, 0.0],
        };
        let contact = |i, j| Contact {
            i,
            j,
            normal_force: 1.0,
            point: [0.0; 3],
        };
        let mut snapshot = Snapshot {
            particles: vec![
                particle(1, 0.0),
                particle(2, 1.0),
                particle(3, 5.0),
                particle(4, 6.0),
            ],
            contacts: vec![contact(0, 1), contact(2, 3)],
            ..Snapshot::default()
        };
        let plain = body_networks(&snapshot, &[(0, 1), (2, 3)]);
        assert!(plain.is_none());
        snapshot.add_body_contact(-1_000_000, (Some(1), 2), 2.0);
        snapshot.add_body_contact(-1_000_000, (Some(2), 3), 3.0);
        let with = body_networks(&snapshot, &[(0, 1), (2, 3)]).unwrap();
        assert_eq!((with.bodies, with.count), (1, 1));
        assert_eq!((with.largest_particles, with.largest_bodies), (4, 1));
        assert_eq!((with.coordination[0], with.normal_force[0]), (2, 5.0));
        // The particles' own statistics do not see the body.
        let analysis = analyze(&snapshot, &AnalysisParams::default());
        assert_eq!((analysis.networks.count, analysis.contacts), (2, 2));
    }
}

//! Analysing another code's contacts with `bnp-analysis`: a LAMMPS `dump custom` of the
//! particles and a `dump local` of the pair forces (the sample in tests/fixtures, a settled bed
//! of 501 spheres made with LAMMPS' gran/hooke/history), its columns named in order, then the
//! whole analysis of Sections III B-C.
//!
//!     cargo run --release -p bnp-analysis --example lammps_dump_pair [PARTICLES CONTACTS]

use bnp_analysis::read::{read_snapshot, Format};
use bnp_analysis::report::{analyze, AnalysisParams};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sample = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/lammps-sample");
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let files = match (args.next(), args.next()) {
        (Some(p), Some(c)) => vec![p, c],
        _ => vec![sample.join("particles.dump"), sample.join("contacts.dump")],
    };
    // What each column of the local dump holds, in order: the two atom ids, the centre
    // distance, the normal force, its vector, the tangential force vector.
    let columns = bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS;
    let snapshot = read_snapshot(&files, Format::Lammps, columns, None)?;
    let analysis = analyze(&snapshot, &AnalysisParams::default());
    println!(
        "{} particles, {} contacts (coordination {:.3})",
        analysis.particles, analysis.contacts, analysis.coordination
    );
    println!(
        "force networks: {}, the largest {} particles and {} edges",
        analysis.networks.count,
        analysis.networks.largest.particles,
        analysis.networks.largest.edges
    );
    println!(
        "strong subnetwork (F_n > {:.4}): {} components, the largest {} particles",
        analysis.strong.mean_fn, analysis.strong.count, analysis.strong.largest.particles
    );
    let passes: Vec<usize> = analysis
        .mst
        .passes
        .iter()
        .map(|p| p.largest.edges)
        .collect();
    println!("MST passes, edges of the largest tree: {passes:?}");
    println!("length scale {:.3} d0", analysis.length_scale);
    if let Some(fit) = &analysis.pdf.fit {
        println!(
            "Eq. 11 fit: a {:.3}, b {:.3}, beta {:.3}",
            fit.a, fit.b, fit.beta
        );
    }
    Ok(())
}

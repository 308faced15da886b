//! `bnp bench analysis`: the cost of each part of a snapshot's analysis.

use std::time::Instant;

/// Fastest of `repeats` whole analyses (networks, PDF + fits, correlation to r = 6, 5-pass
/// MST with per-pass PDFs and correlations, length scale), with the time of each part.
pub fn bench_analysis(snapshot: &bnp_analysis::Snapshot, repeats: usize) -> String {
    use bnp_analysis::report::{analyze, AnalysisParams};
    let params = AnalysisParams::default();
    let runs: Vec<(f64, bnp_analysis::report::Timings)> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            let analysis = analyze(snapshot, &params);
            (start.elapsed().as_secs_f64(), analysis.timings)
        })
        .collect();
    let (total, t) = runs
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("at least one repeat");
    format!(
        "analysis of {} particles, {} contacts (best of {repeats}, one core): total {total:.3} s\n\
         networks + strong {:.4} s, pdf + fits (all and per pass) {:.4} s, correlation (all and per pass, one sweep) {:.4} s, mst (5 passes) {:.4} s, length scale {:.4} s",
        snapshot.particles.len(),
        snapshot.contacts.len(),
        t.networks,
        t.pdf,
        t.correlation,
        t.mst,
        t.length_scale
    )
}

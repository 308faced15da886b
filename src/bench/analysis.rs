//! `bnp bench analysis`: the cost of each part of a snapshot's analysis.

use std::time::Instant;

/// Fastest of `repeats` whole analyses (networks, PDF + fits, correlation to r = 6, 5-pass
/// MST with per-pass PDFs and correlations, length scale), with the time of each part, on one
/// thread and on every core (the correlation and the MST's neighbour graph share the cores).
pub fn bench_analysis(snapshot: &bnp_analysis::Snapshot, repeats: usize) -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (one, one_total) = fastest_on(1, snapshot, repeats);
    let (every, every_total) = fastest_on(cores, snapshot, repeats);
    format!(
        "analysis of {} particles, {} contacts (best of {repeats}):
{}
{}
every core against one thread: {:.2}x",
        snapshot.particles.len(),
        snapshot.contacts.len(),
        one,
        every,
        one_total / every_total
    )
}

/// The fastest of `repeats` analyses on a pool of `threads`: its report line and its total.
fn fastest_on(threads: usize, snapshot: &bnp_analysis::Snapshot, repeats: usize) -> (String, f64) {
    use bnp_analysis::report::{analyze, AnalysisParams};
    let params = AnalysisParams::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    let runs: Vec<(f64, bnp_analysis::report::Timings)> = pool.install(|| {
        (0..repeats)
            .map(|_| {
                let start = Instant::now();
                let analysis = analyze(snapshot, &params);
                (start.elapsed().as_secs_f64(), analysis.timings)
            })
            .collect()
    });
    let (total, t) = runs
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("at least one repeat");
    let line = format!(
        "{threads} thread(s): total {total:.3} s (networks + strong {:.4} s, pdf + fits (all and per pass) {:.4} s, correlation (all and per pass, one sweep) {:.4} s, mst (5 passes) {:.4} s, length scale {:.4} s)",
        t.networks, t.pdf, t.correlation, t.mst, t.length_scale
    );
    (line, total)
}

//! `bnp bench in-run`: what the in-run analysis and the contact stream cost a run. The same
//! steps of a scene run three ways, alternating: with no extra output, with the networks and the
//! strong subnetwork analysed at every step, and with the contact stream written every
//! `stream_every` steps; the overheads are ratios of wall times from the same invocation.

use crate::run::{run_scene, RunError, RunObserver, RunOptions};
use crate::scene::{Interval, LoadedScene};
use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Hears nothing: the bench times the runs itself.
pub(crate) struct Silent;

impl RunObserver for Silent {
    fn warn(&mut self, _message: &str) {}
    fn progress(&mut self, _progress: &crate::run::Progress) {}
    fn finish(&mut self, _progress: &crate::run::Progress) {}
}

/// The three configurations.
#[derive(Clone, Copy)]
pub(crate) enum Extra {
    Nothing,
    NetworksEveryStep,
    Stream(u64),
}

/// `loaded` shortened to `steps` steps with `extra` as its only optional output.
pub(crate) fn configured(loaded: &LoadedScene, steps: u64, extra: Extra) -> LoadedScene {
    let mut l = loaded.clone();
    let length = steps as f64 * loaded.dt() / l.scene.time_unit();
    let run = &mut l.scene.run;
    (run.cycles, run.duration) = (length, length);
    run.snapshots.clear();
    run.checkpoint_every = None;
    (run.analyze_every, run.analyses, run.contacts_every) = (None, Vec::new(), 0);
    (
        run.pdf_every,
        run.mst_every,
        run.correlation_every,
        run.length_every,
    ) = (None, None, None, None);
    match extra {
        Extra::Nothing => {}
        Extra::NetworksEveryStep => {
            run.analyze_every = Some(Interval::Steps(1));
            run.analyses = vec!["networks".into(), "strong".into()];
        }
        Extra::Stream(every) => run.contacts_every = every,
    }
    l
}

/// Runs each configuration `repeats` times, alternating, and reports the best wall times,
/// the overheads and the stream's size.
pub fn bench_in_run(
    loaded: &LoadedScene,
    steps: u64,
    stream_every: u64,
    repeats: usize,
) -> Result<String, RunError> {
    let root = std::env::temp_dir().join(format!("bnp-bench-in-run-{}", std::process::id()));
    let extras = [
        Extra::Nothing,
        Extra::NetworksEveryStep,
        Extra::Stream(stream_every),
    ];
    let mut best = [f64::INFINITY; 3];
    let mut stream_bytes = 0;
    let mut rows = 0;
    for repeat in 0..repeats {
        for (k, &extra) in extras.iter().enumerate() {
            let out = root.join(format!("{k}-{repeat}"));
            let options = RunOptions {
                out: out.clone(),
                overwrite: false,
                resume: false,
            };
            let clock = Instant::now();
            run_scene(
                &configured(loaded, steps, extra),
                &options,
                &AtomicBool::new(false),
                &mut Silent,
            )?;
            best[k] = best[k].min(clock.elapsed().as_secs_f64());
            let dir = crate::output::RunDirectory::open(&out);
            if let Extra::Stream(_) = extra {
                stream_bytes = std::fs::metadata(dir.contact_stream()).map_or(0, |m| m.len());
            }
            if let Extra::NetworksEveryStep = extra {
                rows = std::fs::read_to_string(dir.analysis_csv())
                    .map_or(0, |t| t.lines().count() - 1);
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    let _ = std::fs::remove_dir_all(&root);
    let frames = steps / stream_every;
    let particles = loaded.particles.len() as u64;
    let frame_bytes =
        stream_bytes.saturating_sub(bnp_analysis::stream::HEADER_BYTES) / frames.max(1);
    let contacts = frame_bytes.saturating_sub(
        bnp_analysis::stream::FRAME_HEADER_BYTES + particles * bnp_analysis::stream::PARTICLE_BYTES,
    ) / bnp_analysis::stream::CONTACT_BYTES;
    let per_step = |s: f64| 1e3 * s / steps as f64;
    let mut report = String::new();
    let _ = writeln!(
        report,
        "{} particles, {steps} steps, best of {repeats} alternating runs",
        particles
    );
    let _ = writeln!(
        report,
        "no extra output           {:.3} s ({:.3} ms/step)",
        best[0],
        per_step(best[0])
    );
    let _ = writeln!(
        report,
        "networks + strong, every step  {:.3} s ({:.3} ms/step): +{:.1}% ({:.3} ms per analysed step, {rows} rows)",
        best[1],
        per_step(best[1]),
        100.0 * (best[1] / best[0] - 1.0),
        per_step(best[1] - best[0])
    );
    let _ = writeln!(
        report,
        "contact stream every {stream_every} steps  {:.3} s: +{:.1}% ({:.2} ms per frame); {frames} frames, {:.2} MB per frame ({contacts} contacts: {} B each, {} B per particle)",
        best[2],
        100.0 * (best[2] / best[0] - 1.0),
        1e3 * (best[2] - best[0]) / frames.max(1) as f64,
        frame_bytes as f64 / 1e6,
        bnp_analysis::stream::CONTACT_BYTES,
        bnp_analysis::stream::PARTICLE_BYTES
    );
    Ok(report)
}

//! `bnp bench view`: what the live view costs a run. The same steps of a scene run four ways,
//! alternating: plain; with the view served and no browser; with one client reading every
//! frame it is sent (a browser); with one client that connects and never reads (a stalled
//! browser). Overheads are ratios of wall times from the same invocation; the frame's size
//! and its encoding time are measured on the scene's bed.

use super::in_run::{configured, Extra, Silent};
use crate::engine::{build_engine, Recording};
use crate::output::{encode_frame, FrameClock};
use crate::run::{run_scene, run_scene_with, RunError, RunOptions};
use crate::scene::LoadedScene;
use crate::view::{live_hub, ViewServer};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Who watches.
#[derive(Clone, Copy, PartialEq)]
enum Watcher {
    /// No view at all.
    Plain,
    /// The view served, nobody connected.
    Nobody,
    /// A client that reads every frame.
    Reader,
    /// A client that connects and never reads.
    Stalled,
}

/// Runs `loaded` for `steps` steps in each configuration `repeats` times, alternating.
pub fn bench_view(loaded: &LoadedScene, steps: u64, repeats: usize) -> Result<String, RunError> {
    let root = std::env::temp_dir().join(format!("bnp-bench-view-{}", std::process::id()));
    let watchers = [
        Watcher::Plain,
        Watcher::Nobody,
        Watcher::Reader,
        Watcher::Stalled,
    ];
    let plain = configured(loaded, steps, Extra::Nothing);
    let mut best = [f64::INFINITY; 4];
    let mut frames_read = 0;
    let mut reader_seconds = 0.0;
    for repeat in 0..repeats {
        for (k, &watcher) in watchers.iter().enumerate() {
            let options = RunOptions {
                out: root.join(format!("{k}-{repeat}")),
                overwrite: false,
                resume: false,
            };
            let stop = Arc::new(AtomicBool::new(false));
            let (seconds, read) = timed_run(&plain, &options, watcher, &stop)?;
            if seconds < best[k] {
                best[k] = seconds;
                if watcher == Watcher::Reader {
                    (frames_read, reader_seconds) = (read, seconds);
                }
            }
            let _ = std::fs::remove_dir_all(&options.out);
        }
    }
    let _ = std::fs::remove_dir_all(&root);
    let (bytes, encode_ms, chains) = frame_cost(loaded);
    let record_ms = recording_cost(loaded, repeats);
    let mut report = String::new();
    let per_step = |s: f64| 1e3 * s / steps as f64;
    let _ = writeln!(
        report,
        "{} particles, {steps} steps, best of {repeats} alternating runs",
        loaded.particles.len()
    );
    let _ = writeln!(
        report,
        "no view                   {:.3} s ({:.3} ms/step)",
        best[0],
        per_step(best[0])
    );
    for (k, name) in [
        (1, "view, no browser"),
        (2, "view, one browser"),
        (3, "view, stalled browser"),
    ] {
        let _ = writeln!(
            report,
            "{name:<25} {:.3} s ({:.3} ms/step): {:+.1}%",
            best[k],
            per_step(best[k]),
            100.0 * (best[k] / best[0] - 1.0)
        );
    }
    let _ = writeln!(
        report,
        "the browser read {frames_read} frames in {reader_seconds:.2} s ({:.1} per second; at most {})",
        frames_read as f64 / reader_seconds.max(1e-9),
        crate::view::FRAME_RATE
    );
    let _ = writeln!(
        report,
        "a frame of this bed after a step: {bytes} B ({chains} force chains), encoded in {encode_ms:.3} ms"
    );
    let per_frame = encode_ms + record_ms;
    let _ = writeln!(
        report,
        "the run's own cost per frame: encoding {encode_ms:.3} ms + recording the step's pushing pairs {record_ms:.3} ms = {per_frame:.3} ms; at {} frames per wall second, {:.2}% of the run's time",
        crate::view::FRAME_RATE,
        100.0 * per_frame * crate::view::FRAME_RATE / 1e3
    );
    Ok(report)
}

/// One run with `watcher`: its wall time and the frames a reading client got.
fn timed_run(
    loaded: &LoadedScene,
    options: &RunOptions,
    watcher: Watcher,
    stop: &Arc<AtomicBool>,
) -> Result<(f64, u64), RunError> {
    if watcher == Watcher::Plain {
        let clock = Instant::now();
        run_scene(loaded, options, stop, &mut Silent)?;
        return Ok((clock.elapsed().as_secs_f64(), 0));
    }
    let particles = crate::engine::ParticleSet::from_scene(loaded);
    let (hub, controls) = live_hub(&loaded.scene, &particles);
    let server =
        ViewServer::start([127, 0, 0, 1].into(), 0, hub.clone()).map_err(RunError::Resume)?;
    let read = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let client = match watcher {
        Watcher::Reader | Watcher::Stalled => {
            let (read, done) = (read.clone(), done.clone());
            let url = server.url.replace("http://", "ws://") + "ws";
            let reads = watcher == Watcher::Reader;
            Some(std::thread::spawn(move || watch(&url, reads, &read, &done)))
        }
        _ => None,
    };
    // Wait for the client to be counted, so the whole run is watched.
    let wanted = usize::from(client.is_some());
    while hub.clients() < wanted {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let sinks = crate::view::live_sinks(hub, controls, stop.clone(), loaded.scene.clone(), false);
    let clock = Instant::now();
    run_scene_with(loaded, options, sinks, stop, &mut Silent)?;
    let seconds = clock.elapsed().as_secs_f64();
    done.store(true, Ordering::Relaxed);
    drop(server);
    if let Some(client) = client {
        let _ = client.join();
    }
    Ok((seconds, read.load(Ordering::Relaxed)))
}

/// A WebSocket client of the view: reads frames (counting them) or just holds the socket.
fn watch(url: &str, reads: bool, read: &AtomicU64, done: &AtomicBool) {
    let Ok((mut socket, _)) = tungstenite::connect(url) else {
        return;
    };
    while !done.load(Ordering::Relaxed) {
        if !reads {
            std::thread::sleep(std::time::Duration::from_millis(20));
            continue;
        }
        match socket.read() {
            Ok(tungstenite::Message::Binary(_)) => {
                read.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
}

/// What recording the pushing pairs adds to a step, ms: steps with and without it,
/// alternating in blocks, best of `repeats`.
fn recording_cost(loaded: &LoadedScene, repeats: usize) -> f64 {
    let mut engine = build_engine(loaded);
    let block = 100;
    let mut best = [f64::INFINITY; 2];
    for _ in 0..repeats {
        for (k, level) in [Recording::Off, Recording::PushingPairs]
            .into_iter()
            .enumerate()
        {
            let clock = Instant::now();
            for _ in 0..block {
                engine.set_recording(level);
                if engine.step().is_err() {
                    return f64::NAN;
                }
                // As the run loop does between frames: recording off again after the frame.
                engine.set_recording(Recording::Off);
            }
            best[k] = best[k].min(1e3 * clock.elapsed().as_secs_f64() / block as f64);
        }
    }
    (best[1] - best[0]).max(0.0)
}

/// (bytes, encoding time in ms, force chains) of a frame of the bed after one step.
fn frame_cost(loaded: &LoadedScene) -> (usize, f64, usize) {
    let mut engine = build_engine(loaded);
    engine.set_recording(Recording::PushingPairs);
    if engine.step().is_err() {
        return (0, 0.0, 0);
    }
    let mut bytes = Vec::new();
    let run_ids = engine.particles().ids.clone();
    let repeats = 50;
    let clock = Instant::now();
    for _ in 0..repeats {
        bytes.clear();
        encode_frame(engine.as_ref(), FrameClock::default(), &run_ids, &mut bytes);
    }
    let ms = 1e3 * clock.elapsed().as_secs_f64() / repeats as f64;
    let chains = crate::output::decode_frame(&bytes).map_or(0, |f| f.chains.len());
    (bytes.len(), ms, chains)
}

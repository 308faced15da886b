//! The teaching view (design §11, docs/teaching.md): a page served from the binary that shows
//! a run live (`bnp run --view`) or replays its frame file (`bnp view`), and pictures for
//! slides drawn without a browser (`bnp render`).
//!
//! The run loop hands each step to a [`LiveView`] sink, which publishes a compact frame
//! ([`crate::output::frame`]) into a [`Hub`] at the display's rate; the [`ViewServer`] pushes the newest
//! frame to each browser on its own thread, and passes the page's controls back to the sink,
//! which acts on the engine before the next step.

mod live;
pub mod render;
mod server;

pub use live::{LiveView, FRAME_RATE};
pub use server::{Control, ControlRequest, Hub, Source, ViewServer};

use crate::output::{FrameFile, RunDirectory, SeriesColumn, SeriesTable, ViewMeta};
use std::path::Path;
use std::sync::{mpsc, Arc, Mutex};

/// A live view's hub and the receiving end of its controls, for a run of `scene` over
/// `particles`.
pub fn live_hub(
    scene: &crate::scene::Scene,
    particles: &crate::engine::ParticleSet,
) -> (Arc<Hub>, mpsc::Receiver<ControlRequest>) {
    let (send, receive) = mpsc::channel();
    let meta = ViewMeta::of_run(scene, particles);
    (
        Hub::new(meta, Source::Live(Mutex::new(send)), Vec::new()),
        receive,
    )
}

/// The extra sinks of a live run, for [`crate::run::run_scene_with`]: its [`LiveView`] in the
/// run's directory, publishing into `hub` (from [`live_hub`]) and obeying `controls`.
pub fn live_sinks<'a>(
    hub: Arc<Hub>,
    controls: mpsc::Receiver<ControlRequest>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    scene: crate::scene::Scene,
    paused: bool,
) -> impl FnOnce(&RunDirectory) -> Vec<Box<dyn crate::output::Sink + 'a>> {
    move |dir: &RunDirectory| -> Vec<Box<dyn crate::output::Sink + 'a>> {
        let view = LiveView::new(hub, controls, stop, dir.clone(), scene, paused);
        vec![Box::new(view)]
    }
}

/// `bnp run --view`: the run of `loaded` into `options.out` with a live view served on
/// `bind:port` (`on_url` hears the server, for its URLs, before the first step), waiting for the page's Resume
/// when `paused`. The server comes back with the run's summary, so the page can go on showing
/// the end. A scene whose particles leave through a `[sink]` sends frames of the particles
/// still there (their indices in the meta's, see [`crate::output::frame`]).
pub fn run_with_live_view(
    loaded: &crate::scene::LoadedScene,
    options: &crate::run::RunOptions,
    (bind, port): (std::net::IpAddr, u16),
    paused: bool,
    stop: Arc<std::sync::atomic::AtomicBool>,
    observer: &mut dyn crate::run::RunObserver,
    on_url: impl FnOnce(&ViewServer),
) -> Result<(crate::run::RunSummary, ViewServer), crate::run::RunError> {
    let particles = crate::engine::ParticleSet::from_scene(loaded);
    let (hub, controls) = live_hub(&loaded.scene, &particles);
    let server =
        ViewServer::start(bind, port, hub.clone()).map_err(crate::run::RunError::Request)?;
    on_url(&server);
    let scene = crate::run::recorded_scene(loaded);
    let live = live_sinks(hub, controls, stop.clone(), scene, paused);
    let summary = crate::run::run_scene_with(loaded, options, live, &stop, observer)?;
    Ok((summary, server))
}

/// The hub of a replay of the run in `dir`: its frame file, and its rise curve from
/// `series.csv` (empty when that is missing).
pub fn replay_hub(dir: &Path) -> Result<Arc<Hub>, String> {
    let frames = FrameFile::open(dir)?;
    let meta = frames.meta.clone();
    let history = match SeriesTable::read(&RunDirectory::open(dir).series_path(), String::new()) {
        Ok(series) => {
            let column = |c| series.column(c);
            let (cycle, base) = (column(SeriesColumn::Cycle), column(SeriesColumn::BaseZ));
            let (large, com) = (
                column(SeriesColumn::LargeZ),
                column(SeriesColumn::SmallComZ),
            );
            (0..cycle.len().min(base.len()).min(com.len()))
                .map(|k| {
                    let above = large.get(k).map_or(f64::NAN, |z| z - base[k]);
                    [cycle[k], above, com[k] - base[k]]
                })
                .collect()
        }
        Err(_) => Vec::new(),
    };
    Ok(Hub::new(
        meta,
        Source::Replay(Box::new(Mutex::new(frames))),
        history,
    ))
}

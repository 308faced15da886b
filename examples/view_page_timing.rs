//! The view page's cost in headless Chromium (software WebGL, SwiftShader: no GPU here):
//! runs a scene with the live view, opens the page, and prints the page's time to place a
//! frame's spheres and chains (`draw`), to render the scene, the frames it received per second
//! and the size of a frame.
//!
//! `cargo run --release --example view_page_timing [SCENE] [SECONDS] [SCREENSHOT.png]`
//! (default `scenes/bnp_7601.toml`, 20 s of watching); needs `chromium` on the PATH. With a
//! third argument it also saves a screenshot taken when the bed is in compression (the most
//! force chains of the frames it polled).

#[path = "../tests/common/browser.rs"]
mod browser;

use bnp::run::{run_scene_with, Progress, RunObserver, RunOptions};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The example prints its own figures.
struct Silent;

impl RunObserver for Silent {
    fn warn(&mut self, _message: &str) {}
    fn progress(&mut self, _progress: &Progress) {}
    fn finish(&mut self, _progress: &Progress) {}
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scene = args.next().unwrap_or_else(|| "scenes/bnp_7601.toml".into());
    let seconds: f64 = args.next().map_or(Ok(20.0), |s| s.parse())?;
    let screenshot = args.next();
    let loaded = bnp::scene::load_scene(scene.as_ref(), &["run.snapshots=[]".to_string()])?;
    let particles = bnp::engine::ParticleSet::from_scene(&loaded);
    let (hub, controls) = bnp::view::live_hub(&loaded.scene, &particles);
    let server = bnp::view::ViewServer::start([127, 0, 0, 1].into(), 0, hub.clone())
        .map_err(anyhow::Error::msg)?;
    let out = tempfile::tempdir()?;
    let stop = Arc::new(AtomicBool::new(false));
    let run = {
        let (stop, scene) = (stop.clone(), loaded.scene.clone());
        let options = RunOptions {
            out: out.path().join("run"),
            overwrite: false,
            resume: false,
        };
        std::thread::spawn(move || {
            let sinks = bnp::view::live_sinks(hub, controls, stop.clone(), scene, false);
            run_scene_with(&loaded, &options, sinks, &stop, &mut Silent).map(|s| s.steps)
        })
    };
    let mut page = browser::Browser::open(&server.url);
    page.wait_for("window.bnpView !== undefined && window.bnpView.framesReceived > 0");
    page.eval("window.bnpView.measure = true");
    let (first, clock) = (page.eval("window.bnpView.framesReceived"), Instant::now());
    let mut most_chains = 0;
    while clock.elapsed().as_secs_f64() < seconds {
        std::thread::sleep(Duration::from_millis(250));
        let chains = page
            .eval("window.bnpView.lastFrame.chains")
            .as_u64()
            .unwrap_or(0);
        if let (Some(path), true) = (&screenshot, chains > most_chains) {
            most_chains = chains;
            std::fs::write(path, page.screenshot())?;
        }
    }
    let last = page.eval("window.bnpView.framesReceived");
    let watched = clock.elapsed().as_secs_f64();
    let stats = page.eval(
        "JSON.stringify({ spheres: window.bnpView.sphereCount, draw: window.bnpView.drawMs, \
         render: window.bnpView.renderMs, chains: window.bnpView.lastFrame.chains })",
    );
    let stats: serde_json::Value = serde_json::from_str(stats.as_str().unwrap_or("{}"))?;
    let frames = last.as_f64().unwrap_or(0.0) - first.as_f64().unwrap_or(0.0);
    let spheres = stats["spheres"].as_u64().unwrap_or(0);
    let chains = stats["chains"].as_u64().unwrap_or(0);
    println!("{spheres} spheres in headless Chromium (software WebGL, SwiftShader; no GPU)");
    println!(
        "page: draw {:.1} ms per frame (placing spheres and {chains} chains), render {:.1} ms per frame",
        stats["draw"].as_f64().unwrap_or(f64::NAN),
        stats["render"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "frames received: {frames} in {watched:.1} s ({:.1} per second; the server sends at most {})",
        frames / watched,
        bnp::view::FRAME_RATE
    );
    println!(
        "a frame: 64 + 16 x {spheres} + 12 x chains bytes = {} kB with {chains} chains",
        (64 + 16 * spheres + 12 * chains) / 1000
    );
    if !page.errors.is_empty() {
        anyhow::bail!("the page logged errors: {:?}", page.errors);
    }
    drop(page);
    stop.store(true, Ordering::Relaxed);
    let steps = run.join().expect("the run thread")?;
    println!("the run stepped {steps} steps meanwhile");
    if let Some(path) = screenshot {
        println!("screenshot (at {most_chains} force chains) in {path}");
    }
    Ok(())
}

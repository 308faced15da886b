//! The teaching view: the live stream against the run's own state, the drive controls and
//! their record, the page in a real headless Chromium, replays, `bnp render`, bad input.

mod common;

use bnp::output::{decode_frame, FrameFile, ViewFrame};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

const SMALL_BED: &str = "scenes/small_bed.toml";

fn bnp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bnp"))
}

/// A `bnp` that serves a view: the child and the URL it printed first.
struct Served {
    child: Child,
    url: String,
}

impl Served {
    fn start(args: &[&str]) -> Served {
        let mut child = bnp()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("bnp starts");
        let mut line = String::new();
        BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line.trim().to_string();
        assert!(
            url.starts_with("http://") && url.contains(":") && url.contains('/'),
            "the first line is the URL, got {url:?}"
        );
        Served { child, url }
    }

    /// host:port of the URL.
    fn address(&self) -> String {
        let rest = self.url.trim_start_matches("http://");
        rest[..rest.find('/').unwrap()].to_string()
    }

    /// One HTTP request: (status, body).
    fn request(&self, method: &str, path: &str, body: &str) -> (u16, Vec<u8>) {
        let mut stream = std::net::TcpStream::connect(self.address()).unwrap();
        write!(
            stream,
            "{method} {path} HTTP/1.1\r\nHost: {}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.address(),
            body.len()
        )
        .unwrap();
        let mut reply = Vec::new();
        stream.read_to_end(&mut reply).unwrap();
        let split = reply
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .expect("an HTTP reply");
        let head = String::from_utf8_lossy(&reply[..split]).to_string();
        let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
        (status, reply[split + 4..].to_vec())
    }

    fn control(&self, body: &str) -> (u16, serde_json::Value) {
        let (status, reply) = self.request("POST", "/control", body);
        (
            status,
            serde_json::from_slice(&reply).expect("a JSON answer"),
        )
    }

    /// The live frame stream.
    fn connect(&self) -> tungstenite::WebSocket<std::net::TcpStream> {
        let stream = std::net::TcpStream::connect(self.address()).unwrap();
        let (socket, _) = tungstenite::client(format!("ws://{}/ws", self.address()), stream)
            .expect("the WebSocket handshake");
        socket
    }

    /// Ctrl-C, then the exit status and what the program wrote to stderr.
    fn interrupt(mut self) -> (std::process::ExitStatus, String) {
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        let status = self.child.wait().unwrap();
        let mut stderr = String::new();
        self.child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        (status, stderr)
    }

    /// Waits until the served run in `dir` has finished (its end-of-run plots exist); fails
    /// if the program exits first.
    fn wait_for_plots(&mut self, dir: &Path) {
        common::wait_while_running(&mut self.child, "the run's plots", || {
            dir.join("plots").join("rise.svg").exists()
        });
    }
}

/// A test that ends without `interrupt` (or fails) leaves no server behind.
impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn next_frame(socket: &mut tungstenite::WebSocket<std::net::TcpStream>) -> ViewFrame {
    loop {
        match socket.read().expect("a frame") {
            tungstenite::Message::Binary(bytes) => return decode_frame(&bytes).unwrap(),
            tungstenite::Message::Close(_) => panic!("the stream closed"),
            _ => {}
        }
    }
}

fn path_arg(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Particle positions of a CSV snapshot, by row.
fn snapshot_positions(path: &Path) -> Vec<[f64; 3]> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            [2, 3, 4].map(|k| r[k].parse::<f64>().unwrap())
        })
        .collect()
}

#[test]
fn the_live_stream_shows_the_runs_own_state_and_changes_no_result() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let (live, plain) = (dir.path().join("live"), dir.path().join("plain"));
    let common = [
        "run",
        SMALL_BED,
        "--cycles",
        "0.04",
        "--quiet",
        "--set",
        "run.snapshots=[0.02, 0.04]",
    ];
    let mut served = Served::start(
        &[
            &common[..],
            &[
                "--set",
                "run.frames_every=\"1 step\"",
                "--out",
                path_arg(&live),
                "--view",
                "--paused",
                "--port",
                "0",
            ],
        ]
        .concat(),
    );
    let mut socket = served.connect();
    let first = next_frame(&mut socket);
    assert_eq!(first.step, 0, "a paused run shows its start");
    assert!(first.clock.paused);
    assert_eq!(first.positions.len(), 1501);
    let (status, answer) = served.control(r#"{"action": "resume"}"#);
    assert_eq!(status, 200, "{answer}");
    let mut frames = vec![first];
    loop {
        let frame = next_frame(&mut socket);
        // The last step, 0.04 cycles, is always sent (within half a step: dt ~ 2e-4 t0).
        let done = frame.scene_time > 0.04 - 1.1e-5;
        frames.push(frame);
        if done {
            break;
        }
    }
    served.wait_for_plots(&live);
    let (status, _) = served.interrupt();
    assert!(status.success(), "{status}");
    assert!(frames.len() >= 2, "frames arrived while the run went on");
    assert!(
        frames[..frames.len() - 1]
            .iter()
            .filter(|f| f.step > 0)
            .all(|f| !f.chains.is_empty()),
        "every frame sent while the bed rests on the base carries its force chains"
    );

    // Every streamed frame whose step the frame file holds is that frame, byte for byte in
    // its state; the frame file's frames are the snapshots' states to f32 precision.
    let mut file = FrameFile::open(&live).unwrap();
    let steps: Vec<u64> = (0..file.len())
        .map(|k| file.frame(k).unwrap().step)
        .collect();
    let mut matched = 0;
    for frame in &frames {
        if let Ok(k) = steps.binary_search(&frame.step) {
            let stored = file.frame(k).unwrap();
            assert_eq!(stored.positions, frame.positions, "step {}", frame.step);
            assert_eq!(stored.speeds, frame.speeds);
            assert_eq!(stored.base_z, frame.base_z);
            matched += 1;
        }
    }
    assert_eq!(matched, frames.len(), "the frame file holds every step");
    for (stem, time) in [("0.020", 0.02), ("0.040", 0.04)] {
        let snapshot = snapshot_positions(&live.join(format!("snapshots/particles_{stem}.csv")));
        let k = (0..file.len())
            .find(|&k| {
                let f = file.frame(k).unwrap();
                (f.scene_time - time).abs() < 1.1e-5
            })
            .expect("a frame at each snapshot time");
        let frame = file.frame(k).unwrap();
        for (a, b) in frame.positions.iter().zip(&snapshot) {
            assert_eq!(*a, b.map(|x| x as f32), "snapshot {stem}");
        }
    }

    // The same run without the view (and without its frame file) writes the same series.
    let status = bnp()
        .args(common)
        .args(["--out", path_arg(&plain)])
        .status()
        .unwrap();
    assert!(status.success());
    let read = |d: &PathBuf| std::fs::read(d.join("series.csv")).unwrap();
    assert_eq!(read(&live), read(&plain), "--view changed the series");
}

/// Time paused in the view is left out of the progress rate and ETA, and said.
#[test]
fn progress_leaves_out_the_time_the_run_was_paused() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut served = Served::start(&[
        "run",
        SMALL_BED,
        "--cycles",
        "0.05",
        "--out",
        path_arg(&out),
        "--view",
        "--paused",
        "--port",
        "0",
    ]);
    // Held paused for at least 2 s (a lower bound: the test then waits on the run's end).
    std::thread::sleep(std::time::Duration::from_secs(2));
    let (status, answer) = served.control(r#"{"action": "resume"}"#);
    assert_eq!(status, 200, "{answer}");
    served.wait_for_plots(&out);
    let (_, stderr) = served.interrupt();
    let last = stderr
        .lines()
        .rfind(|l| l.starts_with("progress "))
        .unwrap_or_else(|| panic!("progress lines off a terminal: {stderr}"));
    let number_before = |marker: &str| -> f64 {
        let head = &last[..last
            .find(marker)
            .unwrap_or_else(|| panic!("{marker}: {last}"))];
        head.rsplit(' ')
            .next()
            .unwrap()
            .trim_start_matches('(')
            .parse()
            .unwrap()
    };
    let (elapsed, paused) = (
        number_before(" s elapsed"),
        number_before(" s of it paused"),
    );
    assert!(paused >= 2.0 && paused <= elapsed, "{last}");
    assert!(!last.contains("t0, t0"), "{last}");
}

/// A small bed shaken fast (2 t0 a cycle), so a drive change shows within seconds.
const FAST: [&str; 4] = [
    "--set",
    "vibration.frequency=0.5",
    "--set",
    "vibration.amplitude=1.0",
];

/// Largest |base_z| over the series rows with cycle in [from, to).
fn base_amplitude(series: &Path, from: f64, to: f64) -> f64 {
    let mut reader = csv::Reader::from_path(series).unwrap();
    let headers = reader.headers().unwrap().clone();
    let column = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (cycle, base) = (column("cycle"), column("base_z"));
    reader
        .records()
        .map(|r| r.unwrap())
        .filter_map(|r| {
            let c: f64 = r[cycle].parse().unwrap();
            (c >= from && c < to).then(|| r[base].parse::<f64>().unwrap().abs())
        })
        .fold(0.0, f64::max)
}

/// Two cycles of the fast small bed into `out`, served and paused at the start.
fn paused_fast_run(out: &Path) -> Served {
    Served::start(
        &[
            &["run", SMALL_BED, "--cycles", "2", "--quiet"][..],
            &FAST[..],
            &["--set", "run.series_every=0.01", "--out", path_arg(out)],
            &["--view", "--paused", "--port", "0"],
        ]
        .concat(),
    )
}

/// The base of the fast run in `series` moved with the amplitude of Gamma = 0.5 in cycle 1.
fn assert_gamma_half_from_cycle_1(series: &Path) {
    let new_amplitude = 0.5 / (2.0 * std::f64::consts::PI * 0.5f64).powi(2);
    let after = base_amplitude(series, 1.0, 2.0);
    assert!(
        (after - new_amplitude).abs() < 1e-3,
        "cycle 1 moves with A = {new_amplitude} (Gamma = 0.5): {after}"
    );
}

#[test]
fn a_drive_change_takes_effect_at_the_next_cycle_start_and_the_runs_scene_replays_it() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let (live, rerun) = (dir.path().join("live"), dir.path().join("rerun"));
    let mut served = paused_fast_run(&live);
    // Malformed and refused controls change nothing; the run goes on.
    let (status, answer) = served.control("{not json");
    assert_eq!(status, 400, "{answer}");
    let (status, answer) = served.control(r#"{"action": "drive", "frequency": -1}"#);
    assert_eq!(status, 422, "{answer}");
    let (status, answer) = served.control(r#"{"action": "drive", "gamma": 1e6}"#);
    assert_eq!(
        status, 422,
        "a drive too violent for dt is refused: {answer}"
    );
    let (status, answer) = served.control(r#"{"action": "drive"}"#);
    assert_eq!(status, 422, "a change of nothing: {answer}");
    assert!(answer["message"].as_str().unwrap().contains("needs gamma"));
    let (status, answer) = served.control(r#"{"action": "drive", "gamma": -1}"#);
    assert_eq!(status, 422, "{answer}");
    assert!(
        answer["message"]
            .as_str()
            .unwrap()
            .contains("gamma must be"),
        "the field the user sent: {answer}"
    );
    let (status, answer) = served.control(&format!(
        r#"{{"action": "drive", "gamma": 0.5, "pad": "{}"}}"#,
        "x".repeat(5000)
    ));
    assert_eq!(status, 413, "the body is capped: {answer}");
    // Two changes asked before the first takes effect: the second replaces it (both from
    // cycle 1), and only it is recorded. Gamma = 0.5 at f = 0.5: A = 0.5 g / (2 pi 0.5)^2.
    let (status, answer) = served.control(r#"{"action": "drive", "gamma": 0.8}"#);
    assert_eq!(status, 200, "{answer}");
    let (status, answer) = served.control(r#"{"action": "drive", "gamma": 0.5}"#);
    assert_eq!(status, 200, "{answer}");
    let message = answer["message"].as_str().unwrap();
    assert!(
        message.contains("from cycle 1.000") && message.contains("replaces"),
        "{message}"
    );
    served.control(r#"{"action": "resume"}"#);
    served.wait_for_plots(&live);
    let (status, stderr) = served.interrupt();
    assert!(status.success(), "{stderr}");
    assert!(stderr.contains("malformed control"), "{stderr}");

    let new_amplitude = 0.5 / (2.0 * std::f64::consts::PI * 0.5f64).powi(2);
    let series = live.join("series.csv");
    let before = base_amplitude(&series, 0.0, 1.0);
    let after = base_amplitude(&series, 1.0, 2.0);
    assert!(
        (before - 1.0).abs() < 1e-3,
        "cycle 0 moves with A = 1: {before}"
    );
    assert!(
        (after - new_amplitude).abs() < 1e-3,
        "cycle 1 moves with A = {new_amplitude}: {after}"
    );
    let log = std::fs::read_to_string(live.join("drive_changes.csv")).unwrap();
    assert_eq!(log.lines().count(), 2, "{log}");
    assert!(log.starts_with("step,t,at_cycle,amplitude,frequency,gamma"));
    let scene = std::fs::read_to_string(live.join("scene.toml")).unwrap();
    assert!(scene.contains("# drive changed at t = "), "{scene}");

    // The run's own scene.toml replays the change: the same series, bit for bit.
    let status = bnp()
        .args(["run", path_arg(&live.join("scene.toml")), "--quiet"])
        .args(["--out", path_arg(&rerun)])
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(
        std::fs::read(&series).unwrap(),
        std::fs::read(rerun.join("series.csv")).unwrap(),
        "the rerun of the run's scene differs"
    );
}

#[test]
fn several_browsers_watch_at_once_and_one_going_away_mid_stream_does_not_stop_the_run() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // A run far longer than the test (100 cycles), paused at the start: no frame read below
    // can race the run's end. Ctrl-C ends it.
    let served = Served::start(
        &[
            &["run", SMALL_BED, "--cycles", "100", "--quiet"][..],
            &FAST[..],
            &["--out", path_arg(&out), "--view", "--paused", "--port", "0"],
        ]
        .concat(),
    );
    // Two browsers at once both get frames; then three go away without a close handshake.
    let (mut one, mut two) = (served.connect(), served.connect());
    let (a, b) = (next_frame(&mut one), next_frame(&mut two));
    assert_eq!((a.step, b.step), (0, 0), "both see the paused start");
    let (status, answer) = served.control(r#"{"action": "resume"}"#);
    assert_eq!(status, 200, "{answer}");
    // Frames sent before the resume may still be queued: each browser sees the run move on.
    for socket in [&mut one, &mut two] {
        while next_frame(socket).step == 0 {}
    }
    drop((one, two));
    let mut socket = served.connect();
    let before = next_frame(&mut socket).step;
    drop(socket);
    // The run went on without them: a new browser sees it further on.
    let mut socket = served.connect();
    let after = loop {
        let step = next_frame(&mut socket).step;
        if step > before {
            break step;
        }
    };
    drop(socket);
    let (status, stderr) = served.interrupt();
    assert_eq!(status.code(), Some(130), "stopped by Ctrl-C: {stderr}");
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let columns = series.lines().next().unwrap().split(',').count();
    assert!(
        series.ends_with('\n') && series.lines().all(|l| l.split(',').count() == columns),
        "the run, stopped after step {after}, left whole rows:\n{series}"
    );
}

#[test]
fn serving_on_a_taken_port_or_a_foreign_address_is_a_clear_error_that_writes_nothing() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = dir.path().join("run");
    let output = bnp()
        .args(["run", SMALL_BED, "--cycles", "0.01", "--quiet", "--view"])
        .args(["--port", &port, "--out", path_arg(&out)])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("in use") && stderr.contains("--port 0"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing is written before the view serves");
    // 192.0.2.1 is TEST-NET-1: never an address of this machine (no traffic is sent).
    let output = bnp()
        .args(["run", SMALL_BED, "--cycles", "0.01", "--quiet", "--view"])
        .args([
            "--bind",
            "192.0.2.1",
            "--port",
            "0",
            "--out",
            path_arg(&out),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("--bind"), "{stderr}");
    let output = bnp().args(["run", SMALL_BED, "--paused"]).output().unwrap();
    assert!(!output.status.success(), "--paused needs --view");
}

/// Served beyond loopback, the view's controls need the random token of the URL bnp printed:
/// a page without it is told it may not steer (the page then shows no controls), and a control
/// without it is refused (403) and logged. On loopback no token is asked (the other tests).
#[test]
fn beyond_loopback_the_controls_need_the_printed_token() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let served = Served::start(&[
        "run",
        SMALL_BED,
        "--cycles",
        "100",
        "--quiet",
        "--out",
        path_arg(&out),
        "--view",
        "--paused",
        "--bind",
        "0.0.0.0",
        "--port",
        "0",
    ]);
    let token = served
        .url
        .split_once("?token=")
        .map(|(_, t)| t.to_string())
        .unwrap_or_else(|| panic!("the teacher's URL carries the token: {}", served.url));
    assert_eq!(token.len(), 32, "128 random bits: {token}");
    let meta = |path: &str| -> serde_json::Value {
        let (status, body) = served.request("GET", path, "");
        assert_eq!(status, 200);
        serde_json::from_slice(&body).unwrap()
    };
    assert_eq!(
        meta("/meta")["controls"],
        false,
        "a watcher's page has no controls"
    );
    assert_eq!(meta(&format!("/meta?token={token}"))["controls"], true);
    let resume = r#"{"action": "resume"}"#;
    for path in ["/control".to_string(), "/control?token=0123".to_string()] {
        let (status, _) = served.request("POST", &path, resume);
        assert_eq!(status, 403, "{path}");
    }
    // The page a watcher opens shows no controls; the teacher's shows them.
    let port = served.address().rsplit(':').next().unwrap().to_string();
    for (query, hidden) in [(String::new(), true), (format!("?token={token}"), false)] {
        let mut page = browser::Browser::open(&format!("http://127.0.0.1:{port}/{query}"));
        page.wait_for("window.bnpView !== undefined && window.bnpView.framesReceived > 0");
        assert_eq!(
            page.eval("document.getElementById('live-controls').hidden"),
            serde_json::json!(hidden),
            "controls hidden: {hidden} at {query:?}"
        );
    }
    let (status, body) = served.request("POST", &format!("/control?token={token}"), resume);
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    let (_, stderr) = served.interrupt();
    assert!(
        stderr.contains("refused a control from") && stderr.contains("without the control token"),
        "{stderr}"
    );
    assert!(
        stderr.contains("share http://"),
        "the watchers' URL is printed: {stderr}"
    );
}

fn finished_run_with_frames(dir: &Path) -> PathBuf {
    let out = dir.join("run");
    let status = bnp()
        .args(["run", SMALL_BED, "--cycles", "0.5", "--quiet"])
        .args(FAST)
        .args(["--set", "run.frames_every=0.05", "--out", path_arg(&out)])
        .status()
        .unwrap();
    assert!(status.success());
    out
}

#[test]
fn a_replay_serves_every_frame_of_the_file_and_a_run_without_frames_is_named() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = finished_run_with_frames(dir.path());
    let mut file = FrameFile::open(&out).unwrap();
    assert_eq!(file.len(), 11, "t = 0 and every 0.05 cycles to 0.5");
    let served = Served::start(&["view", path_arg(&out), "--port", "0"]);
    let (status, meta) = served.request("GET", "/meta", "");
    assert_eq!(status, 200);
    let meta: serde_json::Value = serde_json::from_slice(&meta).unwrap();
    assert_eq!(meta["live"], false);
    assert_eq!(meta["frame_times"].as_array().unwrap().len(), 11);
    assert!(
        !meta["history"].as_array().unwrap().is_empty(),
        "the rise curve from series.csv"
    );
    for k in [0, 5, 10] {
        let (status, bytes) = served.request("GET", &format!("/frame/{k}"), "");
        assert_eq!(status, 200);
        assert_eq!(decode_frame(&bytes).unwrap(), file.frame(k).unwrap());
    }
    let (status, _) = served.request("GET", "/frame/11", "");
    assert_eq!(status, 404);
    let (status, _) = served.control(r#"{"action": "pause"}"#);
    assert_eq!(status, 409, "a replay has no controls");
    served.interrupt();

    let bare = dir.path().join("bare");
    let status = bnp()
        .args([
            "run",
            SMALL_BED,
            "--cycles",
            "0.01",
            "--quiet",
            "--out",
            path_arg(&bare),
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let pics = dir.path().join("pics");
    for (command, extra) in [
        ("view", ["--port", "0"]),
        ("render", ["--out", path_arg(&pics)]),
    ] {
        let output = bnp()
            .args([command, path_arg(&bare)])
            .args(extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{command}");
        assert!(stderr.contains("run.frames_every"), "{command}: {stderr}");
    }
}

/// A frame whose particle count is damaged (2^32 - 1: 120 GB) is refused before anything is
/// allocated: `bnp render` fails naming it, and a replay's server answers 500 for it and goes
/// on serving the others.
#[test]
fn a_damaged_frame_is_refused_naming_it_and_the_replay_goes_on() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = finished_run_with_frames(dir.path());
    let frames_bin = out.join("frames.bin");
    let mut bytes = std::fs::read(&frames_bin).unwrap();
    let fifth = FrameFile::open(&out).unwrap().bytes(5).unwrap();
    let at = bytes
        .windows(fifth.len())
        .position(|w| w == &fifth[..])
        .expect("frame 5 is in the file");
    bytes[at + 4..at + 8].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&frames_bin, &bytes).unwrap();

    let output = bnp()
        .args(["render", path_arg(&out), "--out"])
        .arg(dir.path().join("pics"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("frame 5 is damaged"), "{stderr}");

    let served = Served::start(&["view", path_arg(&out), "--port", "0"]);
    let (status, body) = served.request("GET", "/frame/5", "");
    assert_eq!(status, 500);
    assert!(String::from_utf8_lossy(&body).contains("frame 5 is damaged"));
    let (status, body) = served.request("GET", "/frame/4", "");
    assert_eq!(status, 200, "the server goes on");
    assert_eq!(decode_frame(&body).unwrap().positions.len(), 1501);
    served.interrupt();
}

/// Pixel luminance variance of a PNG, and its size.
fn picture_variance(png: &[u8]) -> (f64, (u32, u32)) {
    let pixmap = tiny_skia::Pixmap::decode_png(png).unwrap();
    let luminance: Vec<f64> = pixmap
        .pixels()
        .iter()
        .map(|p| 0.3 * p.red() as f64 + 0.6 * p.green() as f64 + 0.1 * p.blue() as f64)
        .collect();
    let mean = luminance.iter().sum::<f64>() / luminance.len() as f64;
    let variance =
        luminance.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / luminance.len() as f64;
    (variance, (pixmap.width(), pixmap.height()))
}

#[test]
fn render_draws_pictures_of_the_requested_size_that_show_spheres() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = finished_run_with_frames(dir.path());
    let pics = dir.path().join("pics");
    for view in ["side", "cutaway", "top"] {
        let status = bnp()
            .args([
                "render",
                path_arg(&out),
                "--out",
                path_arg(&pics.join(view)),
            ])
            .args([
                "--every", "5", "--view", view, "--size", "320x240", "--chains", "--gif",
            ])
            .status()
            .unwrap();
        assert!(status.success());
        let names: Vec<String> = std::fs::read_dir(pics.join(view))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 4, "frames 0, 5, 10 and the GIF: {names:?}");
        let png = std::fs::read(pics.join(view).join("frame_00005.png")).unwrap();
        let (variance, size) = picture_variance(&png);
        assert_eq!(size, (320, 240));
        assert!(
            variance > 100.0,
            "{view}: the picture is nearly uniform ({variance})"
        );
        let gif = std::fs::read(pics.join(view).join("frames.gif")).unwrap();
        assert!(gif.starts_with(b"GIF89a"));
    }
    let output = bnp()
        .args([
            "render",
            path_arg(&out),
            "--out",
            path_arg(&pics),
            "--size",
            "20x20",
        ])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--size"));
    // Rendering again into a directory of pictures would mix two renders: refused, and the
    // earlier pictures are left as they were.
    let side = pics.join("side");
    let before = std::fs::read(side.join("frames.gif")).unwrap();
    let output = bnp()
        .args([
            "render",
            path_arg(&out),
            "--out",
            path_arg(&side),
            "--every",
            "2",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("holds an earlier render"), "{stderr}");
    assert_eq!(std::fs::read(side.join("frames.gif")).unwrap(), before);
    assert!(!side.join("frame_00002.png").exists());
}

#[path = "common/browser.rs"]
mod browser;

#[test]
fn the_page_in_a_real_browser_draws_the_bed_and_its_controls_change_the_running_drive() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live");
    let mut served = paused_fast_run(&out);
    let mut page = browser::Browser::open(&served.url);
    page.wait_for("window.bnpView !== undefined && window.bnpView.framesReceived > 0");
    assert_eq!(
        page.eval("window.bnpView.sphereCount"),
        serde_json::json!(1501)
    );
    // The paper's mix names its curves as the paper does; the clock counts cycles once.
    assert_eq!(
        page.eval("document.getElementById('legend-large').textContent"),
        serde_json::json!("large sphere above the base")
    );
    // The Gamma slider holds the clock's two decimals (at a step of 0.05 it showed 3.40 for
    // 3.39): set to 3.39 it reads back 3.39.
    assert_eq!(
        page.eval("(() => { const g = document.getElementById('gamma'); g.value = '3.39'; return g.value; })()"),
        serde_json::json!("3.39")
    );
    let clock = page.eval("document.getElementById('clock').textContent");
    assert!(clock.as_str().unwrap().contains(" t0   cycle "), "{clock}");
    // Set Gamma = 0.5 and resume through the page's own controls, as a teacher would (in
    // that order: a run resumed first may finish its first cycle before the change arrives).
    page.eval(
        "(() => { const g = document.getElementById('gamma'); g.value = '0.5'; \
         g.dispatchEvent(new Event('input')); document.getElementById('apply').click(); })()",
    );
    page.wait_for("document.getElementById('status').textContent.startsWith('from cycle 1.000')");
    page.eval("document.getElementById('pause').click()");
    page.wait_for("document.getElementById('status').textContent === 'running'");
    page.wait_for("window.bnpView.lastFrame.sceneTime > 0.3");
    let png = page.screenshot();
    std::fs::write(dir.path().join("live.png"), &png).unwrap();
    let (variance, _) = picture_variance(&png);
    assert!(variance > 100.0, "the page is nearly blank ({variance})");
    assert!(page.errors.is_empty(), "console errors: {:?}", page.errors);
    drop(page);
    served.wait_for_plots(&out);
    served.interrupt();
    // The page's Gamma moved the base from cycle 1.
    assert_gamma_half_from_cycle_1(&out.join("series.csv"));

    // A replay in the browser: the slider's frames load and draw.
    let replayed = finished_run_with_frames(&dir.path().join("replay"));
    let served = Served::start(&["view", path_arg(&replayed), "--port", "0"]);
    let mut page = browser::Browser::open(&served.url);
    page.wait_for("window.bnpView !== undefined && window.bnpView.ready === true");
    page.eval(
        "(() => { const s = document.getElementById('slider'); s.value = '10'; \
         s.dispatchEvent(new Event('input')); })()",
    );
    page.wait_for("window.bnpView.lastFrame.sceneTime > 0.49");
    let png = page.screenshot();
    std::fs::write(dir.path().join("replay.png"), &png).unwrap();
    assert!(picture_variance(&png).0 > 100.0);
    assert!(page.errors.is_empty(), "console errors: {:?}", page.errors);
    if let Ok(keep) = std::env::var("BNP_KEEP_SCREENSHOTS") {
        for name in ["live.png", "replay.png"] {
            std::fs::copy(dir.path().join(name), Path::new(&keep).join(name)).unwrap();
        }
    }
}

/// Issue 29 item 10: a discharge (a `[sink]`) was refused the live view and the frame file. A
/// teacher's hopper demo: live, the frames hold the grains still in the silo, named by their
/// indices; the replay in a real browser draws the last frame's grains and no others.
#[test]
fn a_discharge_is_watched_live_and_replayed_in_a_real_browser() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("silo");
    let mut served = Served::start(&[
        "run",
        "scenes/boundaries/silo.toml",
        "--set",
        "run.duration=5",
        "--set",
        "run.frames_every=0.5",
        "--set",
        "run.snapshots=[]",
        "--quiet",
        "--out",
        path_arg(&out),
        "--view",
        "--port",
        "0",
    ]);
    let mut socket = served.connect();
    let frame = loop {
        let frame = next_frame(&mut socket);
        if frame.indices.is_some() {
            break frame;
        }
    };
    let indices = frame.indices.unwrap();
    assert!(
        indices.len() < 6000
            && indices.windows(2).all(|w| w[0] < w[1])
            && indices[indices.len() - 1] < 6000,
        "the grains still in the silo, in the run's order: {} of 6000",
        indices.len()
    );
    drop(socket);
    served.wait_for_plots(&out);
    served.interrupt();

    let mut file = FrameFile::open(&out).unwrap();
    let last = file.len() - 1;
    let remaining = file.frame(last).unwrap().positions.len();
    assert!(remaining < 6000, "{remaining}");
    let served = Served::start(&["view", path_arg(&out), "--port", "0"]);
    let mut page = browser::Browser::open(&served.url);
    page.wait_for("window.bnpView !== undefined && window.bnpView.ready === true");
    page.eval(&format!(
        "(() => {{ const c = document.getElementById('cutaway'); c.checked = false; \
         c.dispatchEvent(new Event('change')); \
         const s = document.getElementById('slider'); s.value = '{last}'; \
         s.dispatchEvent(new Event('input')); }})()"
    ));
    page.wait_for(&format!(
        "window.bnpView.lastFrame.step === {}",
        file.frame(last).unwrap().step
    ));
    // Nothing cut away: the page draws every grain the frame holds, none the sink took.
    for count in ["particles", "shown"] {
        assert_eq!(
            page.eval(&format!("window.bnpView.lastFrame.{count}")),
            serde_json::json!(remaining),
            "{count}"
        );
    }
    assert!(page.errors.is_empty(), "console errors: {:?}", page.errors);
}

/// Issue 32: rigid bodies in the view. Two bodies tumbling on a shaken floor: every frame holds
/// each body's pose, `bnp render` draws them, and the replay in a real browser places each
/// body's mesh where the frame puts it.
#[test]
fn bodies_are_in_the_frames_the_pictures_and_the_page() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tumbling.toml");
    std::fs::write(
        &scene,
        "name = \"tumbling\"\n[run]\ncycles = 1.0\nsnapshots = []\nframes_every = 0.1\n[damping]\nbackground = 0.1\n\
         [[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 0\n\
         [[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n\
         [boundary.motion]\nkind = \"sine\"\nfrequency = 0.5\namplitude = 0.5\n\
         [[boundary]]\nname = \"bin\"\nshape = \"box\"\ncenter = [0, 0, 5]\nsize = [8, 8, 12]\n\
         [[body]]\nname = \"cube\"\nshape = \"cuboid\"\nsize = [1.0, 1.0, 1.0]\ndensity = 2.0\nposition = [0, 0, 0.6]\nomega = [0, 0, 3.0]\n\
         [[body]]\nname = \"rod\"\nshape = \"capsule\"\nradius = 0.3\nlength = 2.0\ndensity = 2.0\nposition = [2.0, 0, 0.9]\naxis_angle = [1, 1, 0, 1.2]\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let ran = Command::new(env!("CARGO_BIN_EXE_bnp"))
        .args(["run", path_arg(&scene), "--out", path_arg(&out), "--quiet"])
        .status()
        .unwrap();
    assert!(ran.success());
    let mut file = FrameFile::open(&out).unwrap();
    let last = file.len() - 1;
    let frame = file.frame(last).unwrap();
    assert_eq!(frame.bodies.len(), 2);
    // The last frame is the run's end: the series' last row places the bodies the same.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    let row: Vec<f64> = (series.lines().last().unwrap().split(','))
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    for (k, name) in ["cube", "rod"].iter().enumerate() {
        for (c, axis) in ["x", "y", "z"].iter().enumerate() {
            let column = header
                .iter()
                .position(|h| *h == format!("body_{name}_{axis}"))
                .unwrap();
            assert!(
                (frame.bodies[k][c] as f64 - row[column]).abs() < 1e-4,
                "{name} {axis}"
            );
        }
    }
    // The picture shows the bodies' colour.
    let picture = dir.path().join("pictures");
    let rendered = Command::new(env!("CARGO_BIN_EXE_bnp"))
        .args([
            "render",
            path_arg(&out),
            "--out",
            path_arg(&picture),
            "--view",
            "side",
        ])
        .status()
        .unwrap();
    assert!(rendered.success());
    let png = std::fs::read_dir(&picture)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let image = tiny_skia::Pixmap::load_png(&png).unwrap();
    let orange = image
        .pixels()
        .iter()
        .filter(|p| p.red() > p.green() + 40 && p.green() > p.blue() + 20)
        .count();
    assert!(orange > 200, "{orange} pixels of the bodies' colour");
    // The page places each body's mesh at its pose.
    let served = Served::start(&["view", path_arg(&out), "--port", "0"]);
    let mut page = browser::Browser::open(&served.url);
    page.wait_for("window.bnpView !== undefined && window.bnpView.ready === true");
    assert_eq!(page.eval("window.bnpView.bodyCount"), serde_json::json!(2));
    page.eval(&format!(
        "(() => {{ const s = document.getElementById('slider'); s.value = '{last}'; \
         s.dispatchEvent(new Event('input')); }})()"
    ));
    page.wait_for(&format!("window.bnpView.lastFrame.step === {}", frame.step));
    let placed = page.eval("window.bnpView.bodyPositions");
    for k in 0..2 {
        for c in 0..3 {
            let shown = placed[k][c].as_f64().unwrap();
            assert!(
                (shown - frame.bodies[k][c] as f64).abs() < 1e-5,
                "body {k}: {placed}"
            );
        }
    }
    assert!(page.errors.is_empty(), "console errors: {:?}", page.errors);
}

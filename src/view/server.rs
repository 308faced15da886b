//! The view's web server: tiny_http (a small, synchronous, long-kept HTTP server, so the run
//! loop needs no async runtime) serving the page from the binary, the run's facts, its frames
//! (pushed over a WebSocket, tungstenite, for a live run; by number for a replay) and the
//! controls. Each browser gets its own thread, which sends only the newest frame: a slow or
//! absent browser skips frames, it never holds up the run.

use crate::output::FrameFile;
use crate::output::ViewMeta;
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::time::Duration;

/// The page and its scripts, served from the binary (three.js vendored, with its licence).
const ASSETS: [(&str, &str, &[u8]); 5] = [
    (
        "/",
        "text/html; charset=utf-8",
        include_bytes!("assets/index.html"),
    ),
    (
        "/app.js",
        "text/javascript",
        include_bytes!("assets/app.js"),
    ),
    (
        "/vendor/three.module.min.js",
        "text/javascript",
        include_bytes!("assets/vendor/three.module.min.js"),
    ),
    (
        "/vendor/OrbitControls.js",
        "text/javascript",
        include_bytes!("assets/vendor/OrbitControls.js"),
    ),
    (
        "/vendor/LICENSE-three.txt",
        "text/plain; charset=utf-8",
        include_bytes!("assets/vendor/LICENSE-three.txt"),
    ),
];

/// How long a control request waits for the run to answer.
const CONTROL_TIMEOUT: Duration = Duration::from_secs(10);

/// A control message from the page (`POST /control`, JSON).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "action", rename_all = "lowercase", deny_unknown_fields)]
pub enum Control {
    /// Hold the run after its current step.
    Pause,
    /// Go on.
    Resume,
    /// Change the drive from the next cycle start: the amplitude (d0) or Gamma, and the
    /// frequency (1/t0); what is not given stays.
    Drive {
        /// New amplitude A, d0.
        amplitude: Option<f64>,
        /// New Gamma = A (2 pi f)^2 / g (instead of the amplitude).
        gamma: Option<f64>,
        /// New frequency f, 1/t0.
        frequency: Option<f64>,
    },
}

/// A control on its way to the run, with where its answer goes.
pub struct ControlRequest {
    /// What the page asked.
    pub control: Control,
    /// The run's answer: what it did, or why not.
    pub reply: mpsc::Sender<Result<String, String>>,
}

/// What a view serves.
pub enum Source {
    /// A running simulation: frames are published into the hub, controls go to the run.
    Live(Mutex<mpsc::Sender<ControlRequest>>),
    /// A finished run's frame file.
    Replay(Box<Mutex<FrameFile>>),
}

/// What the server shares with the run (or the replay) it shows.
pub struct Hub {
    meta: ViewMeta,
    source: Source,
    /// (generation, the newest frame's bytes).
    /// Shared, not copied, by every browser's thread.
    latest: Mutex<(u64, Option<tungstenite::Bytes>)>,
    fresh: Condvar,
    /// The rise curve so far: (scene time, large-sphere height above the base, small
    /// spheres' centre of mass above the base), d0.
    history: Mutex<Vec<[f64; 3]>>,
    clients: AtomicUsize,
    closing: AtomicBool,
}

/// `GET /meta`: the run's facts and what the page needs to start.
#[derive(Serialize)]
struct MetaReply<'a> {
    #[serde(flatten)]
    meta: &'a ViewMeta,
    live: bool,
    /// Replays: the time (t0) of each frame.
    frame_times: Vec<f64>,
    history: Vec<[f64; 3]>,
    /// Whether this page may steer the run: a live run, asked with the control token when
    /// the server has one.
    controls: bool,
}

impl Hub {
    /// A hub for `meta` over `source`, with the rise curve `history` known so far.
    pub fn new(meta: ViewMeta, source: Source, history: Vec<[f64; 3]>) -> Arc<Hub> {
        Arc::new(Hub {
            meta,
            source,
            latest: Mutex::new((0, None)),
            fresh: Condvar::new(),
            history: Mutex::new(history),
            clients: AtomicUsize::new(0),
            closing: AtomicBool::new(false),
        })
    }

    /// The run's view facts.
    pub fn meta(&self) -> &ViewMeta {
        &self.meta
    }

    /// Makes `frame` the newest; every watching browser is woken to send it.
    pub fn publish(&self, frame: Vec<u8>) {
        let mut latest = self.latest.lock().expect("no thread panics holding it");
        latest.0 += 1;
        latest.1 = Some(tungstenite::Bytes::from(frame));
        self.fresh.notify_all();
    }

    /// Adds a point to the rise curve.
    pub fn add_history(&self, point: [f64; 3]) {
        self.history.lock().expect("not poisoned").push(point);
    }

    /// How many browsers are watching the live stream.
    pub fn clients(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }

    fn meta_json(&self, may_steer: bool) -> String {
        let frame_times = match &self.source {
            Source::Replay(file) => file.lock().expect("not poisoned").times(),
            Source::Live(_) => Vec::new(),
        };
        let reply = MetaReply {
            meta: &self.meta,
            live: matches!(self.source, Source::Live(_)),
            frame_times,
            history: self.history.lock().expect("not poisoned").clone(),
            controls: may_steer && matches!(self.source, Source::Live(_)),
        };
        serde_json::to_string(&reply).expect("the meta always serialises")
    }
}

/// A running view server; dropping it stops it.
pub struct ViewServer {
    /// The page's address, http://host:port/: the controls' too, with `?token=` when the
    /// server has a control token.
    pub url: String,
    /// The address of the page without its controls (for a class to watch), when the controls
    /// need a token.
    pub watch_url: Option<String>,
    hub: Arc<Hub>,
    server: Arc<tiny_http::Server>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ViewServer {
    /// Serves `hub` on `bind`:`port` (`port` 0: a free one). Beyond loopback the controls
    /// need a random token, given in [`Self::url`]: whoever else reaches the address watches.
    pub fn start(bind: IpAddr, port: u16, hub: Arc<Hub>) -> Result<ViewServer, String> {
        let address = SocketAddr::new(bind, port);
        let server = tiny_http::Server::http(address).map_err(|e| {
            let why = e.to_string();
            if why.contains("in use") {
                format!("cannot serve the view on {address}: the port is in use; pass another --port, or --port 0 for a free one")
            } else {
                format!("cannot serve the view on {address} ({why}); --bind takes an address of this machine, e.g. 127.0.0.1")
            }
        })?;
        let server = Arc::new(server);
        let local = server
            .server_addr()
            .to_ip()
            .ok_or("the view server has no IP address")?;
        let token = (!bind.is_loopback()).then(control_token);
        let watch = format!("http://{local}/");
        let (url, watch_url) = match &token {
            Some(token) => (format!("{watch}?token={token}"), Some(watch)),
            None => (watch, None),
        };
        let thread = {
            let (server, hub) = (server.clone(), hub.clone());
            std::thread::Builder::new()
                .name("bnp-view".into())
                .spawn(move || serve(&server, &hub, token.as_deref()))
                .map_err(|e| format!("cannot start the view thread: {e}"))?
        };
        Ok(ViewServer {
            url,
            watch_url,
            hub,
            server,
            thread: Some(thread),
        })
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        self.hub.closing.store(true, Ordering::Relaxed);
        self.hub.fresh.notify_all();
        self.server.unblock();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// 128 random bits as hex, from the operating system's generator.
fn control_token() -> String {
    let bits: u128 = rand::random();
    format!("{bits:032x}")
}

/// Whether `request` carries the control `token` (`?token=` of its URL), or none is needed.
fn may_steer(request: &tiny_http::Request, token: Option<&str>) -> bool {
    let Some(token) = token else {
        return true;
    };
    let query = request.url().split_once('?').map_or("", |(_, q)| q);
    query
        .split('&')
        .any(|pair| pair == format!("token={token}"))
}

/// The request loop, until the server is dropped.
fn serve(server: &tiny_http::Server, hub: &Arc<Hub>, token: Option<&str>) {
    while !hub.closing.load(Ordering::Relaxed) {
        match server.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(request)) => answer(request, hub, token),
            Ok(None) => {}
            Err(_) => break,
        }
    }
}

type Reply = tiny_http::Response<std::io::Cursor<Vec<u8>>>;

fn reply(status: u16, content_type: &str, body: Vec<u8>) -> Reply {
    let header =
        tiny_http::Header::from_bytes("Content-Type", content_type).expect("a valid header");
    tiny_http::Response::from_data(body)
        .with_status_code(status)
        .with_header(header)
}

fn json_reply(status: u16, ok: bool, message: &str) -> Reply {
    let body = serde_json::json!({ "ok": ok, "message": message }).to_string();
    reply(status, "application/json", body.into_bytes())
}

fn answer(mut request: tiny_http::Request, hub: &Arc<Hub>, token: Option<&str>) {
    let url = request.url().split('?').next().unwrap_or("/").to_string();
    let method = request.method().clone();
    let steer = may_steer(&request, token);
    let response = match (method, url.as_str()) {
        (tiny_http::Method::Get, "/ws") => return upgrade(request, hub),
        (tiny_http::Method::Get, "/meta") => {
            reply(200, "application/json", hub.meta_json(steer).into_bytes())
        }
        (tiny_http::Method::Get, path) if path.starts_with("/frame/") => frame_reply(hub, path),
        (tiny_http::Method::Post, "/control") if !steer => {
            eprintln!(
                "warning: view: refused a control from {} without the control token",
                request
                    .remote_addr()
                    .map_or("an unknown address".to_string(), |a| a.to_string())
            );
            json_reply(
                403,
                false,
                "this view is served to watch: its controls need the token of the URL bnp printed",
            )
        }
        (tiny_http::Method::Post, "/control") => {
            // A control is a few dozen bytes: read one byte past the cap to know it was passed.
            let mut body = String::new();
            let read = std::io::Read::read_to_string(
                &mut std::io::Read::take(request.as_reader(), CONTROL_BODY_LIMIT + 1),
                &mut body,
            );
            if body.len() as u64 > CONTROL_BODY_LIMIT {
                json_reply(
                    413,
                    false,
                    &format!("a control message is at most {CONTROL_BODY_LIMIT} bytes"),
                )
            } else {
                control_reply(hub, read.map(|_| body))
            }
        }
        (tiny_http::Method::Get, path) => match ASSETS.iter().find(|(p, _, _)| *p == path) {
            Some((_, kind, bytes)) => reply(200, kind, bytes.to_vec()),
            None => reply(404, "text/plain", b"not found".to_vec()),
        },
        _ => reply(405, "text/plain", b"method not allowed".to_vec()),
    };
    let _ = request.respond(response);
}

/// `GET /frame/K` of a replay.
fn frame_reply(hub: &Hub, path: &str) -> Reply {
    let Source::Replay(file) = &hub.source else {
        return reply(
            404,
            "text/plain",
            b"a live run streams its frames on /ws".to_vec(),
        );
    };
    let mut file = file.lock().expect("not poisoned");
    match path["/frame/".len()..].parse::<usize>() {
        Ok(k) if k < file.len() => match file.bytes(k) {
            Ok(bytes) => reply(200, "application/octet-stream", bytes),
            Err(e) => reply(500, "text/plain", e.into_bytes()),
        },
        _ => reply(
            404,
            "text/plain",
            format!("no frame {path}: the run has {} frames", file.len()).into_bytes(),
        ),
    }
}

/// `POST /control`: hands a well-formed control to the run and returns its answer; a
/// malformed one is refused with a logged warning, and the run goes on.
/// The largest control message read, bytes.
const CONTROL_BODY_LIMIT: u64 = 4096;

fn control_reply(hub: &Hub, body: std::io::Result<String>) -> Reply {
    let Source::Live(sender) = &hub.source else {
        return json_reply(409, false, "a replay has no controls");
    };
    let control = match body
        .map_err(|e| e.to_string())
        .and_then(|b| serde_json::from_str::<Control>(&b).map_err(|e| e.to_string()))
    {
        Ok(control) => control,
        Err(why) => {
            eprintln!(
                "warning: view: ignored a malformed control message ({why}); the run goes on"
            );
            return json_reply(400, false, &format!("malformed control message: {why}; send {{\"action\": \"pause\" | \"resume\" | \"drive\", ...}}"));
        }
    };
    let (reply, answer) = mpsc::channel();
    let sent = sender
        .lock()
        .expect("not poisoned")
        .send(ControlRequest { control, reply });
    if sent.is_err() {
        return json_reply(409, false, "the run has ended");
    }
    match answer.recv_timeout(CONTROL_TIMEOUT) {
        Ok(Ok(message)) => json_reply(200, true, &message),
        Ok(Err(message)) => {
            eprintln!("warning: view: control refused: {message}");
            json_reply(422, false, &message)
        }
        Err(_) => json_reply(504, false, "the run did not answer (it may have ended)"),
    }
}

/// `GET /ws`: the live frame stream, on a thread of its own.
fn upgrade(request: tiny_http::Request, hub: &Arc<Hub>) {
    let key = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("Sec-WebSocket-Key"))
        .map(|h| h.value.to_string());
    let (Some(key), Source::Live(_)) = (key, &hub.source) else {
        let _ = request.respond(reply(
            400,
            "text/plain",
            b"/ws is the WebSocket frame stream of a live run".to_vec(),
        ));
        return;
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let response = tiny_http::Response::new_empty(tiny_http::StatusCode(101)).with_header(
        tiny_http::Header::from_bytes("Sec-WebSocket-Accept", accept).expect("valid header"),
    );
    let stream = request.upgrade("websocket", response);
    let hub = hub.clone();
    let _ = std::thread::Builder::new()
        .name("bnp-view-client".into())
        .spawn(move || stream_frames(stream, &hub));
}

/// Sends each new frame to one browser until it goes away or the server closes.
fn stream_frames(stream: Box<dyn tiny_http::ReadWrite + Send>, hub: &Hub) {
    let mut socket =
        tungstenite::WebSocket::from_raw_socket(stream, tungstenite::protocol::Role::Server, None);
    hub.clients.fetch_add(1, Ordering::Relaxed);
    let mut seen = 0;
    loop {
        let frame = {
            let mut latest = hub.latest.lock().expect("not poisoned");
            while latest.0 == seen && !hub.closing.load(Ordering::Relaxed) {
                latest = hub
                    .fresh
                    .wait_timeout(latest, Duration::from_millis(500))
                    .expect("not poisoned")
                    .0;
            }
            if hub.closing.load(Ordering::Relaxed) {
                break;
            }
            seen = latest.0;
            latest.1.clone()
        };
        let Some(frame) = frame else { continue };
        let message = tungstenite::Message::Binary(frame);
        if socket.send(message).is_err() {
            break;
        }
    }
    let _ = socket.close(None);
    hub.clients.fetch_sub(1, Ordering::Relaxed);
}

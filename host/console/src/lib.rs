//! `omnisurf console`: a web page served by the program itself, showing
//! what one sensor sees (the depth image with the zone and blobs, the
//! touches with their ids and trails on the display, the frame rate and
//! drops) and holding or stepping a replayed recording. The page, its
//! script and its style are compiled into the binary; the page polls the
//! state and the latest picture over plain HTTP.
//!
//! The security model is in [`security`] and docs/console.md.

pub mod guide;
pub mod message;
pub mod player;
pub mod security;
pub mod sim_user;
pub mod terminal;
pub mod view;

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use message::{Control, MAX_MESSAGE};
use omnisurf_core::fusion::FusionConfig;
use omnisurf_frames::Frames;
use omnisurf_frames::{FrameStream, Sequential};
use omnisurf_runtime::sensors::{load_calibrations, Loaded, Sensors};
use omnisurf_runtime::spec::SourceSpec;
use player::{Calibrated, Played, Shared};
use security::{Access, RequestFacts};
use view::{Status, TouchView};

/// Where the console listens unless told otherwise.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8018";

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("console.js");
const STYLE: &str = include_str!("console.css");
/// The page loads only its own script, style and data.
const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; \
                   connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'";

/// What `omnisurf console` was given.
#[derive(Debug, Clone)]
pub struct ConsoleOptions {
    /// Each sensor's source, in the calibration file's order (several: a
    /// fused surface, as `omnisurf run` takes them).
    pub sources: Vec<SourceSpec>,
    /// Their calibration file (without one, only the depth images are shown).
    pub calib: Option<PathBuf>,
    /// Address and port to listen on.
    pub listen: SocketAddr,
    /// The display's size, pixels (the feedback view's extent).
    pub display: (u32, u32),
    /// Seed of a `sim:` source.
    pub seed: u64,
    /// Guided calibration, when `--out` was given.
    pub guide: Option<guide::GuideOptions>,
    /// The `sim:` source plays a user following the guide (tests only).
    pub sim_user: bool,
}

/// The method of the loaded sensors, for the page: "lateral", "surface",
/// or "lateral and surface" for a surface fused from both.
fn method(loaded: &[(u8, Loaded)]) -> &'static str {
    let lateral = loaded.iter().any(|(_, l)| matches!(l, Loaded::Lateral(_)));
    let surface = loaded.iter().any(|(_, l)| matches!(l, Loaded::Surface(..)));
    match (lateral, surface) {
        (true, true) => "lateral and surface",
        (false, true) => "surface",
        _ => "lateral",
    }
}

/// Every sensor of the file at `path`, refused unless there is one per
/// source.
fn load(path: &Path, sources: usize) -> Result<Vec<(u8, Loaded)>, LoadError> {
    let loaded = load_calibrations(&[path.to_owned()]).map_err(LoadError::Load)?;
    if loaded.len() != sources {
        return Err(LoadError::Sources {
            path: path.to_owned(),
            sensors: loaded.len(),
            sources,
        });
    }
    Ok(loaded)
}

/// Why the console's calibration file cannot be used.
#[derive(Debug)]
#[non_exhaustive]
pub enum LoadError {
    /// The file cannot be read, or a sensor's calibration is refused (the
    /// message names the file).
    Load(omnisurf_runtime::sensors::LoadError),
    /// The file calibrates other than one sensor per `--source`; displays
    /// as `<path>: ...`.
    Sources {
        /// The file.
        path: PathBuf,
        /// How many it calibrates.
        sensors: usize,
        /// The sources given.
        sources: usize,
    },
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Load(e) => write!(f, "{e}"),
            Self::Sources {
                path,
                sensors,
                sources,
            } => write!(
                f,
                "{}: {sensors} sensors calibrated for {sources} --source: give one --source \
                 per sensor, in order",
                path.display()
            ),
        }
    }
}

impl std::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Load(e) => Some(e),
            Self::Sources { .. } => None,
        }
    }
}

/// An opened source: a recording (pausable) or a camera.
enum Opened {
    Recorded(Sequential<Box<dyn Frames + Send>>),
    Live(omnisurf_frames::LiveStream),
    SimUser(sim_user::SimUser),
}

impl Opened {
    fn open(spec: &SourceSpec, seed: u64) -> Result<Self, SourceError> {
        let frames: Box<dyn Frames + Send> = match spec {
            SourceSpec::Replay(dir) => {
                Box::new(omnisurf_replay::Recording::open(dir).map_err(SourceError::Replay)?)
            }
            SourceSpec::Fakenect(dir) => {
                Box::new(omnisurf_replay::Fakenect::open(dir).map_err(SourceError::Replay)?)
            }
            SourceSpec::Sim(name) => sim_scenario(name, seed)?.frames,
            SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_) => {
                let live = omnisurf_runtime::live::open(spec).map_err(SourceError::Live)?;
                return Ok(Self::Live(live));
            }
        };
        Ok(Self::Recorded(Sequential::new(frames)))
    }

    fn camera(&self) -> &omnisurf_camera::CameraInfo {
        match self {
            Self::Recorded(s) => s.camera(),
            Self::Live(s) => s.camera(),
            Self::SimUser(s) => s.camera(),
        }
    }

    fn stream(self) -> Box<dyn FrameStream> {
        match self {
            Self::Recorded(s) => Box::new(s),
            Self::Live(s) => Box::new(s),
            Self::SimUser(s) => Box::new(s),
        }
    }
}

/// The `sim:` scenario `name`: a lateral one (20 s for the open-ended
/// ones, as `run` renders them) or a surface one (`calibration-KIND-VIEW`,
/// `session-KIND-VIEW`).
fn sim_scenario(
    name: &str,
    seed: u64,
) -> Result<omnisurf_runtime::scenarios::Scenario, SourceError> {
    use omnisurf_runtime::scenarios;
    match scenarios::surface(name, seed, 20.0) {
        Ok(s) => Ok(scenarios::from_sim(name, s)),
        Err(surface) => {
            scenarios::lateral(name, seed, 20.0).map_err(|lateral| SourceError::Scenario {
                lateral: Box::new(lateral),
                surface: Box::new(surface),
            })
        }
    }
}

/// Why the console's source cannot be opened.
#[derive(Debug)]
#[non_exhaustive]
pub enum SourceError {
    /// A recording or a fakenect dump cannot be opened.
    Replay(omnisurf_replay::ReplayError),
    /// A camera cannot be opened.
    Live(omnisurf_runtime::live::LiveError),
    /// The `sim:` name is neither a lateral nor a surface scenario (the
    /// two reasons boxed, the rarest error kept from making every result
    /// large).
    Scenario {
        /// Why it is no lateral scenario.
        lateral: Box<omnisurf_runtime::scenarios::ScenarioError>,
        /// Why it is no surface scenario.
        surface: Box<omnisurf_runtime::scenarios::ScenarioError>,
    },
    /// `--sim-user` was given with a source other than `sim:`.
    SimUserNeedsSim,
    /// The simulated user cannot play the scenario.
    SimUser(sim_user::SimUserError),
}

impl std::fmt::Display for SourceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Replay(e) => write!(f, "{e}"),
            Self::Live(e) => write!(f, "{e}"),
            Self::Scenario { lateral, surface } => {
                write!(f, "{lateral}; or a surface scenario: {surface}")
            }
            Self::SimUserNeedsSim => f.write_str("--sim-user plays one sim: calibration scenario"),
            Self::SimUser(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SourceError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Replay(e) => Some(e),
            Self::Live(e) => Some(e),
            Self::Scenario { lateral, .. } => Some(lateral.as_ref()),
            Self::SimUserNeedsSim => None,
            Self::SimUser(e) => Some(e),
        }
    }
}

/// The sources, and what the frame loop and the server (or terminal)
/// share; with `sim_user`, the one `sim:` scenario plays a user following
/// the guide.
fn open_sources(
    sources: &[SourceSpec],
    seed: u64,
    sim_user: bool,
) -> Result<(Vec<Opened>, Arc<Shared>), SourceError> {
    let opened = match (sim_user, sources) {
        (true, [SourceSpec::Sim(name)]) => {
            let scenario = sim_scenario(name, seed)?;
            let shared = Arc::new(Shared::new(&[scenario.frames.camera()], false));
            let user = sim_user::SimUser::new(scenario, Arc::clone(&shared))
                .map_err(SourceError::SimUser)?;
            return Ok((vec![Opened::SimUser(user)], shared));
        }
        (true, _) => return Err(SourceError::SimUserNeedsSim),
        (false, specs) => specs
            .iter()
            .map(|spec| Opened::open(spec, seed))
            .collect::<Result<Vec<_>, _>>()?,
    };
    let cameras: Vec<_> = opened.iter().map(Opened::camera).collect();
    let pausable = opened.iter().all(|o| matches!(o, Opened::Recorded(_)));
    let shared = Arc::new(Shared::new(&cameras, pausable));
    Ok((opened, shared))
}

/// The frame loop of `opened` (one per sensor, in order) into `shared`.
/// With `feedback` (the web console's guide), once the guide saved its
/// calibration it is loaded and made the detector as `--calib` is, and
/// touches are detected from the next frame; if it cannot be, the guide's
/// message says why and only pictures go on.
fn play_all(
    opened: Vec<Opened>,
    sensors: Option<&mut Sensors<'_>>,
    shared: &Arc<Shared>,
    feedback: bool,
) {
    let streams = opened.into_iter().map(Opened::stream).collect();
    let Played::Saved(path, rest) = player::play(streams, sensors, shared, feedback) else {
        return;
    };
    let said = |result: Result<(), &dyn std::error::Error>| {
        if let Some(g) = shared.guide().as_mut() {
            g.feedback(result);
        }
    };
    let loaded = match load(&path, rest.len()) {
        Ok(l) => l,
        Err(e) => {
            said(Err(&e));
            return player::resume(rest, None, shared);
        }
    };
    match detector(&loaded) {
        Ok(mut sensors) => {
            shared.set_calibrated(Calibrated {
                method: method(&loaded),
                ids: loaded.iter().map(|(id, _)| *id).collect(),
            });
            said(Ok(()));
            player::resume(rest, Some(&mut sensors), shared);
        }
        Err(e) => {
            said(Err(&e));
            player::resume(rest, None, shared);
        }
    }
}

/// The detector, fusion and tracker of the loaded sensors (one or more,
/// in source order), as `--calib` and a saved guide make them.
fn detector(
    loaded: &[(u8, Loaded)],
) -> Result<Sensors<'_>, omnisurf_runtime::sensors::SensorsError> {
    match loaded {
        [(id, one)] => Sensors::single(one.calibration(), *id),
        all => Sensors::new(
            all.iter().map(|(id, l)| (*id, l.calibration())).collect(),
            FusionConfig::default(),
        ),
    }
}

/// The kind of source, for the page: never its path.
fn source_kind(spec: &SourceSpec) -> &'static str {
    match spec {
        SourceSpec::Replay(_) => "recording",
        SourceSpec::Fakenect(_) => "fakenect dump",
        SourceSpec::Sim(_) => "simulation",
        SourceSpec::V4l2(_) => "V4L2 camera",
        SourceSpec::OpenNi2(_) => "OpenNI2 device",
    }
}

/// What the page is told once and again with every state.
struct PageInfo {
    camera: [u32; 2],
    display: [u32; 2],
    method: Option<&'static str>,
    source: String,
    /// Each sensor's id (its calibration's, else its place), in source order.
    ids: Vec<u8>,
}

impl PageInfo {
    /// The first camera image's height, rows.
    fn height(&self) -> u16 {
        u16::try_from(self.camera[1]).unwrap_or(u16::MAX)
    }
}

/// One sensor in the reply to `/api/state`.
#[derive(Serialize)]
struct SensorReply {
    /// The sensor's id.
    id: u8,
    #[serde(flatten)]
    status: view::SensorStatus,
}

/// The reply to `/api/state`.
#[derive(Serialize)]
struct StateReply<'a> {
    #[serde(flatten)]
    status: &'a Status,
    paused: bool,
    pausable: bool,
    touches: Vec<&'a TouchView>,
    camera: [u32; 2],
    display: [u32; 2],
    method: Option<&'static str>,
    source: &'a str,
    /// Each sensor's counters and picture, in source order.
    sensors: Vec<SensorReply>,
    guide: Option<guide::GuideView>,
}

/// Serves the console until the process is stopped.
pub fn serve(options: &ConsoleOptions) -> Result<(), ServeError> {
    // A bad calibration or source is said before anything listens.
    let n = options.sources.len();
    if options.guide.is_some() && n != 1 {
        return Err(ServeError::GuideOneSensor(n));
    }
    let loaded = options
        .calib
        .as_deref()
        .map(|path| load(path, n))
        .transpose()
        .map_err(ServeError::Load)?;
    let (opened, shared) = open_sources(&options.sources, options.seed, options.sim_user)
        .map_err(ServeError::Source)?;
    let Some(camera) = opened.first().map(Opened::camera) else {
        return Err(ServeError::NoSource);
    };
    if let Some(g) = &options.guide {
        shared.set_guide(guide::Guide::new(g.clone(), camera).map_err(ServeError::Guide)?);
    }
    let kinds: Vec<&str> = options.sources.iter().map(source_kind).collect();
    let page = PageInfo {
        camera: [
            u32::from(camera.intrinsics.width),
            u32::from(camera.intrinsics.height),
        ],
        display: [options.display.0, options.display.1],
        method: loaded.as_deref().map(method),
        source: match kinds.as_slice() {
            [one] => (*one).to_owned(),
            all => format!("{} sensors ({})", all.len(), all.join(", ")),
        },
        ids: match &loaded {
            Some(l) => l.iter().map(|(id, _)| *id).collect(),
            None => (0..n).map(|k| u8::try_from(k).unwrap_or(u8::MAX)).collect(),
        },
    };
    let mut sensors = loaded
        .as_deref()
        .map(detector)
        .transpose()
        .map_err(ServeError::Sensors)?;
    let token = match security::open_without_token(options.listen.ip()) {
        true => None,
        false => Some(security::new_token().map_err(ServeError::Token)?),
    };
    let server = tiny_http::Server::http(options.listen).map_err(|error| ServeError::Listen {
        addr: options.listen,
        error,
    })?;
    let addr = server.server_addr().to_ip().ok_or(ServeError::NoAddress)?;
    let access = Access::new(addr, token);
    let url = match access.token() {
        Some(t) => format!("http://{addr}/?token={t}"),
        None => format!("http://{addr}/"),
    };
    println!("console: {url}");
    if addr.ip().is_unspecified() {
        println!(
            "(from another machine, put this machine's IP address in place of {})",
            addr.ip()
        );
    }
    let _ = std::io::stdout().flush();
    std::thread::scope(|scope| {
        let player = Arc::clone(&shared);
        scope.spawn(move || play_all(opened, sensors.as_mut(), &player, true));
        for request in server.incoming_requests() {
            answer(request, &access, &shared, &page);
        }
    });
    Ok(())
}

/// Why [`serve`] stopped before serving.
#[derive(Debug)]
#[non_exhaustive]
pub enum ServeError {
    /// The calibration file cannot be used.
    Load(LoadError),
    /// The source cannot be opened.
    Source(SourceError),
    /// The guided calibration's options are refused.
    Guide(guide::GuideOptionsError),
    /// `--out` with several sources (the guide calibrates one sensor);
    /// how many.
    GuideOneSensor(usize),
    /// No `--source` was given.
    NoSource,
    /// The calibration's detector cannot be made.
    Sensors(omnisurf_runtime::sensors::SensorsError),
    /// No access token could be made.
    Token(security::TokenError),
    /// The address cannot be listened on; displays as
    /// `--listen <address>: <error>`.
    Listen {
        /// The address.
        addr: SocketAddr,
        /// Why.
        error: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// The server listens on no IP address.
    NoAddress,
}

impl std::fmt::Display for ServeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Load(e) => write!(f, "{e}"),
            Self::Source(e) => write!(f, "{e}"),
            Self::Guide(e) => write!(f, "{e}"),
            Self::GuideOneSensor(n) => write!(
                f,
                "--out: the guided calibration calibrates one sensor, and {n} --source were \
                 given: calibrate each sensor with its own console, then put them in one file"
            ),
            Self::NoSource => f.write_str("--source is required"),
            Self::Sensors(e) => write!(f, "{e}"),
            Self::Token(e) => write!(f, "{e}"),
            Self::Listen { addr, error } => write!(f, "--listen {addr}: {error}"),
            Self::NoAddress => f.write_str("the console's server has no IP address"),
        }
    }
}

impl std::error::Error for ServeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Load(e) => Some(e),
            Self::Source(e) => Some(e),
            Self::Guide(e) => Some(e),
            Self::GuideOneSensor(_) | Self::NoSource => None,
            Self::Sensors(e) => Some(e),
            Self::Token(e) => Some(e),
            Self::Listen { error, .. } => Some(error.as_ref()),
            Self::NoAddress => None,
        }
    }
}

type Reply = tiny_http::Response<std::io::Cursor<Vec<u8>>>;

fn reply(status: u16, content_type: &str, body: Vec<u8>) -> Reply {
    let mut r = tiny_http::Response::from_data(body).with_status_code(status);
    for (k, v) in [
        ("Content-Type", content_type),
        ("Cache-Control", "no-store"),
        ("X-Content-Type-Options", "nosniff"),
        ("Referrer-Policy", "no-referrer"),
        ("Content-Security-Policy", CSP),
    ] {
        if let Ok(h) = tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()) {
            r.add_header(h);
        }
    }
    r
}

fn text(status: u16, body: impl Into<String>) -> Reply {
    reply(
        status,
        "text/plain; charset=utf-8",
        body.into().into_bytes(),
    )
}

fn json(status: u16, value: &impl Serialize) -> Reply {
    match serde_json::to_vec(value) {
        Ok(body) => reply(status, "application/json", body),
        Err(e) => text(500, e.to_string()),
    }
}

/// The sensor a picture is asked of (`?sensor=K`, the first without),
/// one of `sensors`.
fn sensor_param(query: &str, sensors: usize) -> Result<usize, SensorParamError> {
    match query_param(query, "sensor") {
        None => Ok(0),
        Some(k) => k
            .parse::<usize>()
            .ok()
            .filter(|k| *k < sensors)
            .ok_or(SensorParamError { sensors }),
    }
}

/// A `?sensor=K` that is no sensor's place; its `Display` is the reply's
/// body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct SensorParamError {
    /// The sensors there are.
    sensors: usize,
}

impl std::fmt::Display for SensorParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`sensor` must be 0 to {}, the sensor's place in --source order",
            self.sensors.saturating_sub(1)
        )
    }
}

impl std::error::Error for SensorParamError {}

/// The value of `name` in a query string.
fn query_param<'a>(query: &'a str, name: &str) -> Option<&'a str> {
    query
        .split('&')
        .find_map(|kv| kv.strip_prefix(name)?.strip_prefix('='))
}

fn header<'a>(request: &'a tiny_http::Request, name: &'static str) -> Option<&'a str> {
    request
        .headers()
        .iter()
        .find(|h| h.field.equiv(name))
        .map(|h| h.value.as_str())
}

/// Answers one request: checked first, then routed. Only the fixed routes
/// below exist; nothing is served from disk.
fn answer(mut request: tiny_http::Request, access: &Access, shared: &Arc<Shared>, page: &PageInfo) {
    let url = request.url().to_owned();
    let (path, query) = url.split_once('?').unwrap_or((&url, ""));
    let facts = RequestFacts {
        host: header(&request, "Host"),
        origin: header(&request, "Origin"),
        fetch_site: header(&request, "Sec-Fetch-Site"),
        token: query_param(query, "token").or(header(&request, "X-Omnisurf-Token")),
        api: path.starts_with("/api/"),
    };
    let checked = access.check(&facts);
    let method = request.method().clone();
    let json_body = header(&request, "Content-Type")
        .is_some_and(|c| c.split(';').next().map(str::trim) == Some("application/json"));
    let response = match checked {
        Err(refusal) => text(refusal.status, refusal.reason),
        Ok(()) => match (method, path) {
            (tiny_http::Method::Get, "/") => reply(200, "text/html; charset=utf-8", PAGE.into()),
            (tiny_http::Method::Get, "/console.js") => {
                reply(200, "text/javascript; charset=utf-8", SCRIPT.into())
            }
            (tiny_http::Method::Get, "/console.css") => {
                reply(200, "text/css; charset=utf-8", STYLE.into())
            }
            (tiny_http::Method::Get, "/api/state") => state(shared, page),
            (tiny_http::Method::Get, "/api/frame.png") => {
                match sensor_param(query, page.ids.len()) {
                    Err(e) => text(400, e.to_string()),
                    Ok(k) => match shared.view().png(k) {
                        Ok(Some(png)) => reply(200, "image/png", png),
                        Ok(None) => text(204, ""),
                        Err(e) => text(500, e.to_string()),
                    },
                }
            }
            (tiny_http::Method::Get, "/api/fit.png") => {
                match shared.guide().as_ref().and_then(guide::Guide::picture) {
                    Some(png) => reply(200, "image/png", png.to_vec()),
                    None => text(204, ""),
                }
            }
            (tiny_http::Method::Post, "/api/control" | "/api/calibrate") if !json_body => {
                text(415, "control messages are application/json")
            }
            (tiny_http::Method::Post, "/api/control") => {
                let mut body = Vec::new();
                let read = request
                    .as_reader()
                    .take(MAX_MESSAGE as u64 + 1)
                    .read_to_end(&mut body);
                match read
                    .map_err(|e| e.to_string())
                    .and_then(|_| Control::parse(&body).map_err(|e| e.to_string()))
                {
                    Err(e) => text(400, e),
                    Ok(c) => match shared.control(c) {
                        Ok(p) => json(200, &serde_json::json!({ "paused": p.paused })),
                        Err(e) => text(409, e.to_string()),
                    },
                }
            }
            (tiny_http::Method::Post, "/api/calibrate") => {
                let mut body = Vec::new();
                let read = request
                    .as_reader()
                    .take(MAX_MESSAGE as u64 + 1)
                    .read_to_end(&mut body);
                match read.map_err(|e| e.to_string()).and_then(|_| {
                    message::parse_guide(&body, page.height()).map_err(|e| e.to_string())
                }) {
                    Err(e) => text(400, e),
                    Ok(c) => {
                        let answer = match shared.guide().as_mut() {
                            None => text(
                                409,
                                "the console was started without --out: nothing to calibrate",
                            ),
                            Some(g) => match g.command(c) {
                                Ok(()) => json(200, &g.view()),
                                Err(e) => text(409, e.to_string()),
                            },
                        };
                        // L moved after a fit: fitted again.
                        shared.start_fit();
                        answer
                    }
                }
            }
            (
                _,
                "/" | "/console.js" | "/console.css" | "/api/state" | "/api/frame.png"
                | "/api/fit.png" | "/api/control" | "/api/calibrate",
            ) => text(405, "method not allowed"),
            _ => text(404, "not found"),
        },
    };
    let _ = request.respond(response);
}

fn state(shared: &Shared, page: &PageInfo) -> Reply {
    let playback = shared.playback();
    let guide = shared.guide().as_ref().map(guide::Guide::view);
    // A calibration the guide saved since the start is the page's now.
    let calibrated = shared.calibrated();
    let (method, ids) = match &calibrated {
        Some(c) => (Some(c.method), c.ids.as_slice()),
        None => (page.method, page.ids.as_slice()),
    };
    let mut view = shared.view();
    view.touch_watch();
    // The live picture tints the zone the guide would calibrate.
    view.set_guide_zone(guide.as_ref().and_then(|g| g.proposed));
    let reply = StateReply {
        status: &view.status,
        paused: playback.paused,
        pausable: playback.pausable,
        touches: view.touches.values().collect(),
        camera: page.camera,
        display: page.display,
        method,
        source: &page.source,
        sensors: ids
            .iter()
            .zip(view.sensors())
            .map(|(&id, status)| SensorReply { id, status })
            .collect(),
        guide,
    };
    json(200, &reply)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_address_is_loopback_and_open_without_token() {
        let addr: SocketAddr = DEFAULT_LISTEN.parse().unwrap();
        assert_eq!(addr.ip(), std::net::IpAddr::from([127, 0, 0, 1]));
        assert!(security::open_without_token(addr.ip()));
    }

    #[test]
    fn tokens_are_found_in_the_query() {
        assert_eq!(query_param("a=1&token=abc", "token"), Some("abc"));
        assert_eq!(query_param("tokens=abc", "token"), None);
        assert_eq!(query_param("", "token"), None);
    }

    #[test]
    fn pictures_are_asked_of_a_sensor_that_is_there() {
        assert_eq!(sensor_param("", 1), Ok(0));
        assert_eq!(sensor_param("sensor=1&token=x", 2), Ok(1));
        for bad in ["sensor=2", "sensor=-1", "sensor=x", "sensor=../a"] {
            assert!(sensor_param(bad, 2).is_err(), "{bad}");
        }
    }
}

//! Remote sensors over Zenoh (feature `zenoh`, docs/zenoh.md).
//!
//! A sensor node runs its one sensor as usual and publishes each step's
//! detections ([`SensorPublisher`]). A fusing node ([`run_remote`]) takes
//! them as its sources: a time step is formed once every sensor that is
//! not lost or ended has a message queued, from the earliest sensor time
//! stamp and those within [`STEP_WINDOW_US`] of it, as the one-process loop
//! joins frames. A sensor is lost when its liveliness token goes or it is
//! silent for [`STALL_TIMEOUT`] (its touches are cancelled, status `lost`),
//! and back with its next message. Heartbeats go out at 10 Hz of the
//! sensors' time and a JSONL status line per sensor every second, as in
//! one process.

use std::collections::VecDeque;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use omnisurf_core::event::TouchEvent;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::tracker::Detection;
use omnisurf_core::wire::Health;
use omnisurf_sinks::{Sink, SinkStats};
use omnisurf_zenoh::detections::{Dropped, Gate, SensorFrame};
use omnisurf_zenoh::remote::{Remote, Subscriptions};
use omnisurf_zenoh::{LinkState, Record, Topic, ZenohSpec};

use crate::outputs::Outputs;
use crate::run::{
    one_per_sensor, Core, RunError, RunOptions, RunSummary, STALL_TIMEOUT, STATUS_INTERVAL_US,
    STEP_WINDOW_US,
};
use crate::sensors::Sensors;

/// How long a fusing node waits at its start for a sensor it has not heard
/// from before it counts it lost and goes on without it.
pub const START_WAIT: Duration = Duration::from_secs(10);

/// A `--publish zenoh:` link that cannot be started; displays as
/// `--publish zenoh:<text>: <why>`.
#[derive(Debug)]
#[non_exhaustive]
pub enum PublishError {
    /// Its settings do not parse.
    Spec {
        /// What follows `zenoh:`.
        text: String,
        /// Why.
        error: omnisurf_zenoh::Error,
    },
    /// Its link could not start.
    Start {
        /// What follows `zenoh:`.
        text: String,
        /// Why.
        error: omnisurf_zenoh::Error,
    },
}

impl std::fmt::Display for PublishError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spec { text, error } | Self::Start { text, error } => {
                write!(f, "--publish zenoh:{text}: {error}")
            }
        }
    }
}

impl std::error::Error for PublishError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Spec { error, .. } | Self::Start { error, .. } => Some(error),
        }
    }
}

/// A sensor node's `--publish zenoh:KEY`: each step's detections as one
/// message on `KEY/detections`, the liveliness token `KEY/alive`.
pub struct SensorPublisher {
    sink: Sink<Record>,
    state: Arc<LinkState>,
    name: String,
    sensor: u8,
    seq: u64,
    bytes: u64,
}

impl SensorPublisher {
    /// Starts the link of `text` (what follows `zenoh:`) for sensor `sensor`.
    pub fn open(text: &str, sensor: u8) -> Result<Self, PublishError> {
        let spec = ZenohSpec::parse(text).map_err(|error| PublishError::Spec {
            text: text.into(),
            error,
        })?;
        let name = spec
            .key
            .as_str()
            .rsplit('/')
            .next()
            .unwrap_or_default()
            .to_owned();
        let start = |error| PublishError::Start {
            text: text.into(),
            error,
        };
        let (sink, state) =
            omnisurf_zenoh::spawn_sensor(&spec, omnisurf_sinks::DEFAULT_CAPACITY).map_err(start)?;
        // Counted from the clock at start, so a restarted node's messages
        // are newer than the ones before it.
        let seq = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as u64)
            .unwrap_or_default();
        Ok(Self {
            sink,
            state,
            name,
            sensor,
            seq,
            bytes: 0,
        })
    }

    /// Queues one frame's message.
    pub fn publish(&mut self, info: FrameInfo, health: Health, detections: &[Detection]) {
        let payload = SensorFrame {
            sensor: self.sensor,
            name: self.name.clone(),
            seq: self.seq,
            frame: info.index,
            t_us: info.t_us,
            health,
            detections: detections.to_vec(),
        }
        .encode();
        self.seq += 1;
        self.bytes += payload.len() as u64;
        self.sink.push(Record {
            topic: Topic::Detections,
            payload,
        });
    }

    /// Whether the link is up, and its failures so far.
    pub fn link(&self) -> (bool, u64) {
        (self.state.up(), self.state.failures())
    }

    /// Says the sensor ended, flushes for at most `timeout` and stops;
    /// gives the bytes of the messages made and the sink's counts.
    pub fn close(mut self, last: FrameInfo, timeout: Duration) -> (u64, SinkStats) {
        self.publish(last, Health::Ended, &[]);
        (self.bytes, self.sink.close(timeout))
    }
}

/// One remote sensor as the fusing loop sees it (its health is in
/// [`Core`]'s standings).
struct Remote1 {
    gate: Gate,
    queue: VecDeque<SensorFrame>,
    /// Heard from at least once.
    heard_once: bool,
}

/// A `--source zenoh:` text that does not parse.
#[derive(Debug)]
pub struct SourceSpecError {
    /// What follows `zenoh:`.
    pub text: String,
    /// Why it does not parse.
    pub error: omnisurf_zenoh::Error,
}

impl std::fmt::Display for SourceSpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "--source zenoh:{}: {}", self.text, self.error)
    }
}

impl std::error::Error for SourceSpecError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.error)
    }
}

/// The `--source zenoh:` texts (what follows `zenoh:`), parsed.
pub fn specs(texts: &[&String]) -> Result<Vec<ZenohSpec>, SourceSpecError> {
    texts
        .iter()
        .map(|t| {
            ZenohSpec::parse(t).map_err(|error| SourceSpecError {
                text: t.to_string(),
                error,
            })
        })
        .collect()
}

/// What [`run_remote`] did beyond a run's summary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RemoteSummary {
    /// The loop's figures.
    pub run: RunSummary,
    /// Messages dropped, every sensor's together.
    pub dropped: Dropped,
}

/// Runs the fusing node: `specs` (source order, the k-th is the sensors'
/// k-th) through `sensors` to `out`, until every sensor node has ended.
pub fn run_remote(
    specs: &[ZenohSpec],
    sensors: &mut Sensors<'_>,
    out: &mut Outputs,
    options: RunOptions,
    mut on_step: impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
) -> Result<RemoteSummary, RunError> {
    one_per_sensor(specs.len(), sensors)?;
    let (tx, rx) = mpsc::channel();
    let _subscriptions = Subscriptions::open(specs, &tx).map_err(RunError::Subscribe)?;
    drop(tx);
    let started = Instant::now();
    let mut fusing = Fusing {
        remotes: (0..specs.len())
            .map(|_| Remote1 {
                gate: Gate::default(),
                queue: VecDeque::new(),
                heard_once: false,
            })
            .collect(),
        core: Core::new(sensors, out, options, started),
        dropped: Dropped::default(),
        status_at: None,
    };
    loop {
        match rx.recv_timeout(Duration::from_millis(10)) {
            Ok((k, news)) => fusing.take(k, news)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        // Everything already there, before judging silences.
        while let Ok((k, news)) = rx.try_recv() {
            fusing.take(k, news)?;
        }
        fusing.watch(started)?;
        while fusing.step(&mut on_step)? {}
        if fusing
            .core
            .standings
            .iter()
            .all(|s| s.health == Health::Ended)
        {
            break;
        }
    }
    fusing.core.finish(&mut on_step)?;
    Ok(RemoteSummary {
        run: fusing.core.summary,
        dropped: fusing.dropped,
    })
}

struct Fusing<'a, 's> {
    remotes: Vec<Remote1>,
    core: Core<'a, 's>,
    /// Messages dropped, every sensor's together.
    dropped: Dropped,
    /// Frame time of the last JSONL status lines.
    status_at: Option<u64>,
}

impl Fusing<'_, '_> {
    /// One piece of news from source `k`.
    fn take(&mut self, k: usize, news: Remote) -> Result<(), RunError> {
        let (Some(r), Some(st)) = (self.remotes.get_mut(k), self.core.standings.get_mut(k)) else {
            return Ok(());
        };
        match news {
            Remote::Message(bytes) => {
                let before = r.gate.dropped;
                if let Some(m) = r.gate.admit(&bytes, st.sensor) {
                    st.heard = Instant::now();
                    r.heard_once = true;
                    if st.health != Health::Ended {
                        r.queue.push_back(m);
                    }
                }
                let after = r.gate.dropped;
                st.dropped = after.total();
                let d = &mut self.dropped;
                d.malformed += after.malformed - before.malformed;
                d.version += after.version - before.version;
                d.unknown_sensor += after.unknown_sensor - before.unknown_sensor;
                d.stale += after.stale - before.stale;
                self.core.out.zenoh.remote_dropped = d.total();
            }
            Remote::Gone => {
                // A node that ended closes its session after its last message.
                let ending = r.queue.back().is_some_and(|m| m.health == Health::Ended);
                if st.health == Health::Ok && !ending {
                    self.lost(k)?;
                }
            }
        }
        Ok(())
    }

    /// Clock duties: sensors silent too long are lost; heartbeats go on
    /// with the clock while no step is made.
    fn watch(&mut self, started: Instant) -> Result<(), RunError> {
        let now = Instant::now();
        for k in 0..self.remotes.len() {
            let silent = match (self.remotes.get(k), self.core.standings.get(k)) {
                (Some(r), Some(st)) => {
                    st.health == Health::Ok
                        && r.queue.is_empty()
                        && if r.heard_once {
                            now.duration_since(st.heard) >= STALL_TIMEOUT
                        } else {
                            now.duration_since(started) >= START_WAIT
                        }
                }
                _ => false,
            };
            if silent {
                self.lost(k)?;
            }
        }
        self.core.beat_by_clock(now);
        Ok(())
    }

    /// Makes a step if every sensor still counted on has a message queued.
    /// Returns whether it made one.
    fn step(
        &mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<bool, RunError> {
        // A sensor's last message ends it, in its turn.
        for k in 0..self.remotes.len() {
            let ended = match (self.remotes.get_mut(k), self.core.standings.get_mut(k)) {
                (Some(r), Some(st)) => {
                    let end = r.queue.front().is_some_and(|m| m.health == Health::Ended);
                    if end {
                        r.queue.clear();
                        st.health = Health::Ended;
                    }
                    end
                }
                _ => false,
            };
            // As in one process: an ended sensor's touches stay until the
            // others end too (or another sensor's detections end them).
            if ended {
                self.core.health_changed(k, self.core.last)?;
            }
        }
        let waiting = self
            .remotes
            .iter()
            .zip(&self.core.standings)
            .any(|(r, st)| r.queue.is_empty() && st.health == Health::Ok);
        let Some(t0) = self
            .remotes
            .iter()
            .filter_map(|r| r.queue.front().map(|m| m.t_us))
            .min()
        else {
            return Ok(false);
        };
        if waiting {
            return Ok(false);
        }
        let mut taken: Vec<(usize, SensorFrame)> = Vec::new();
        for (k, (r, st)) in self
            .remotes
            .iter_mut()
            .zip(&mut self.core.standings)
            .enumerate()
        {
            if r.queue
                .front()
                .is_some_and(|m| m.t_us <= t0 + STEP_WINDOW_US)
            {
                if let Some(m) = r.queue.pop_front() {
                    st.last = FrameInfo {
                        index: m.frame,
                        t_us: m.t_us,
                    };
                    taken.push((k, m));
                }
            }
        }
        let Some((_, first)) = taken.first() else {
            return Ok(false);
        };
        let info = FrameInfo {
            index: first.frame,
            t_us: t0,
        };
        let detections: Vec<(usize, &[Detection])> = taken
            .iter()
            .map(|(k, m)| (*k, m.detections.as_slice()))
            .collect();
        let core = &mut self.core;
        core.events.clear();
        let stats = core
            .sensors
            .step_remote(&detections, info, &mut core.events);
        let s = &mut core.summary;
        s.frames += 1;
        s.points_dropped += u64::from(stats.frames.points_dropped);
        s.events_dropped += u64::from(stats.frames.events_dropped);
        s.merged += u64::from(stats.fusion.merged);
        core.emit(info, stats.frames.touches_down)?;
        core.frame_end(info);
        for (k, _) in &taken {
            core.back(*k, info)?;
        }
        core.last = info;
        core.beat_by_step(info, 0.0);
        if self
            .status_at
            .is_none_or(|t| info.t_us >= t + STATUS_INTERVAL_US || info.t_us < t)
        {
            core.statuses(info, 0.0)?;
            self.status_at = Some(info.t_us);
        }
        on_step(core.sensors, info, &core.events);
        Ok(true)
    }

    /// Source `k` is lost: its queue is dropped, its touches cancelled.
    fn lost(&mut self, k: usize) -> Result<(), RunError> {
        if let Some(r) = self.remotes.get_mut(k) {
            r.queue.clear();
        }
        self.core.lost(k)
    }
}

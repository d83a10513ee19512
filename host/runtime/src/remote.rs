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

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::tracker::Detection;
use omnisurf_core::wire::Health;
use omnisurf_sinks::{Output, Sink, SinkStats};
use omnisurf_zenoh::detections::{Dropped, Gate, SensorFrame};
use omnisurf_zenoh::remote::{Remote, Subscriptions};
use omnisurf_zenoh::{LinkState, Record, Topic, ZenohSpec};

use crate::jsonl::Status;
use crate::outputs::{Outputs, HEARTBEAT_INTERVAL_US};
use crate::run::{RunOptions, RunSummary, STALL_TIMEOUT, STATUS_INTERVAL_US, STEP_WINDOW_US};
use crate::sensors::{Events, Sensors};

/// How long a fusing node waits at its start for a sensor it has not heard
/// from before it counts it lost and goes on without it.
pub const START_WAIT: Duration = Duration::from_secs(10);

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
    pub fn open(text: &str, sensor: u8) -> Result<Self, String> {
        let spec = ZenohSpec::parse(text).map_err(|e| format!("--publish zenoh:{text}: {e}"))?;
        let name = spec
            .key
            .as_str()
            .rsplit('/')
            .next()
            .unwrap_or_default()
            .to_owned();
        let (sink, state) = omnisurf_zenoh::spawn_sensor(&spec, omnisurf_sinks::DEFAULT_CAPACITY)
            .map_err(|e| format!("--publish zenoh:{text}: {e}"))?;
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

/// One remote sensor as the fusing loop sees it.
struct Remote1 {
    sensor: u8,
    gate: Gate,
    queue: VecDeque<SensorFrame>,
    health: Health,
    /// Heard from at least once.
    heard_once: bool,
    heard: Instant,
    last: FrameInfo,
}

/// The `--source zenoh:` texts (what follows `zenoh:`), parsed.
pub fn specs(texts: &[&String]) -> Result<Vec<ZenohSpec>, String> {
    texts
        .iter()
        .map(|t| ZenohSpec::parse(t).map_err(|e| format!("--source zenoh:{t}: {e}")))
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
) -> Result<RemoteSummary, String> {
    if specs.len() != sensors.len() {
        return Err(format!(
            "{} sources for {} calibrated sensors: give one --source per sensor, in order",
            specs.len(),
            sensors.len()
        ));
    }
    let (tx, rx) = mpsc::channel();
    let _subscriptions = Subscriptions::open(specs, &tx).map_err(|e| e.to_string())?;
    drop(tx);
    let started = Instant::now();
    let mut fusing = Fusing {
        remotes: (0..specs.len())
            .map(|k| Remote1 {
                sensor: sensors.sensor(k).unwrap_or(k as u8),
                gate: Gate::default(),
                queue: VecDeque::new(),
                health: Health::Ok,
                heard_once: false,
                heard: started,
                last: FrameInfo { index: 0, t_us: 0 },
            })
            .collect(),
        sensors,
        out,
        options,
        summary: RemoteSummary::default(),
        events: Events::new(),
        last: FrameInfo { index: 0, t_us: 0 },
        heartbeat_at: None,
        heartbeat_wall: started,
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
        if fusing.remotes.iter().all(|r| r.health == Health::Ended) {
            break;
        }
    }
    fusing.finish(&mut on_step)?;
    Ok(fusing.summary)
}

struct Fusing<'a, 's> {
    remotes: Vec<Remote1>,
    sensors: &'a mut Sensors<'s>,
    out: &'a mut Outputs,
    options: RunOptions,
    summary: RemoteSummary,
    events: Events,
    last: FrameInfo,
    heartbeat_at: Option<u64>,
    heartbeat_wall: Instant,
    /// Frame time of the last JSONL status lines.
    status_at: Option<u64>,
}

fn io(e: std::io::Error) -> String {
    format!("writing events: {e}")
}

impl Fusing<'_, '_> {
    /// One piece of news from source `k`.
    fn take(&mut self, k: usize, news: Remote) -> Result<(), String> {
        let Some(r) = self.remotes.get_mut(k) else {
            return Ok(());
        };
        match news {
            Remote::Message(bytes) => {
                let before = r.gate.dropped;
                if let Some(m) = r.gate.admit(&bytes, r.sensor) {
                    r.heard = Instant::now();
                    r.heard_once = true;
                    if r.health != Health::Ended {
                        r.queue.push_back(m);
                    }
                }
                let after = r.gate.dropped;
                let d = &mut self.summary.dropped;
                d.malformed += after.malformed - before.malformed;
                d.version += after.version - before.version;
                d.unknown_sensor += after.unknown_sensor - before.unknown_sensor;
                d.stale += after.stale - before.stale;
                self.out.zenoh.remote_dropped = d.total();
            }
            Remote::Gone => {
                // A node that ended closes its session after its last message.
                let ending = r.queue.back().is_some_and(|m| m.health == Health::Ended);
                if r.health == Health::Ok && !ending {
                    self.lost(k)?;
                }
            }
        }
        Ok(())
    }

    /// Clock duties: sensors silent too long are lost; heartbeats go on
    /// with the clock while no step is made.
    fn watch(&mut self, started: Instant) -> Result<(), String> {
        let now = Instant::now();
        for k in 0..self.remotes.len() {
            let silent = self.remotes.get(k).is_some_and(|r| {
                r.health == Health::Ok
                    && r.queue.is_empty()
                    && if r.heard_once {
                        now.duration_since(r.heard) >= STALL_TIMEOUT
                    } else {
                        now.duration_since(started) >= START_WAIT
                    }
            });
            if silent {
                self.lost(k)?;
            }
        }
        if now.duration_since(self.heartbeat_wall) >= Duration::from_micros(HEARTBEAT_INTERVAL_US) {
            let since = self
                .remotes
                .iter()
                .map(|r| now.duration_since(r.heard))
                .min()
                .unwrap_or_default();
            let info = FrameInfo {
                t_us: self.last.t_us + since.as_micros() as u64,
                ..self.last
            };
            self.heartbeats(info);
        }
        Ok(())
    }

    /// Makes a step if every sensor still counted on has a message queued.
    /// Returns whether it made one.
    fn step(
        &mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<bool, String> {
        // A sensor's last message ends it, in its turn.
        for k in 0..self.remotes.len() {
            let ended = self.remotes.get_mut(k).is_some_and(|r| {
                let end = r.queue.front().is_some_and(|m| m.health == Health::Ended);
                if end {
                    r.queue.clear();
                    r.health = Health::Ended;
                }
                end
            });
            // As in one process: an ended sensor's touches stay until the
            // others end too (or another sensor's detections end them).
            if ended {
                self.health_changed(k, self.last)?;
            }
        }
        let waiting = self
            .remotes
            .iter()
            .any(|r| r.queue.is_empty() && r.health == Health::Ok);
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
        for (k, r) in self.remotes.iter_mut().enumerate() {
            if r.queue
                .front()
                .is_some_and(|m| m.t_us <= t0 + STEP_WINDOW_US)
            {
                if let Some(m) = r.queue.pop_front() {
                    r.last = FrameInfo {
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
        self.events.clear();
        let stats = self
            .sensors
            .step_remote(&detections, info, &mut self.events);
        let s = &mut self.summary.run;
        s.frames += 1;
        s.points_dropped += u64::from(stats.frames.points_dropped);
        s.events_dropped += u64::from(stats.frames.events_dropped);
        s.merged += u64::from(stats.fusion.merged);
        self.emit(info, stats.frames.touches_down)?;
        self.frame_end(info);
        for (k, _) in &taken {
            let back = self.remotes.get_mut(*k).is_some_and(|r| {
                let back = r.health == Health::Lost;
                if back {
                    r.health = Health::Ok;
                }
                back
            });
            if back {
                self.health_changed(*k, info)?;
            }
        }
        self.last = info;
        if self
            .heartbeat_at
            .is_none_or(|t| info.t_us >= t + HEARTBEAT_INTERVAL_US || info.t_us < t)
        {
            self.heartbeats(info);
            self.heartbeat_at = Some(info.t_us);
        }
        if self
            .status_at
            .is_none_or(|t| info.t_us >= t + STATUS_INTERVAL_US || info.t_us < t)
        {
            for r in &self.remotes {
                let status = self.status_of(r, info);
                self.out.status(&status).map_err(io)?;
            }
            self.status_at = Some(info.t_us);
        }
        on_step(self.sensors, info, &self.events);
        Ok(true)
    }

    /// Source `k` is lost: its touches are cancelled and its health said at once.
    fn lost(&mut self, k: usize) -> Result<(), String> {
        let Some(r) = self.remotes.get_mut(k) else {
            return Ok(());
        };
        r.health = Health::Lost;
        r.queue.clear();
        let at = FrameInfo {
            index: r.last.index,
            t_us: self.last.t_us.max(r.last.t_us),
        };
        self.summary.run.sources_lost += 1;
        self.events.clear();
        let down = self.sensors.sensor_lost(k, at, &mut self.events);
        self.emit(at, down)?;
        self.frame_end(at);
        self.health_changed(k, at)
    }

    fn emit(&mut self, info: FrameInfo, touches_down: u16) -> Result<(), String> {
        let s = &mut self.summary.run;
        s.events += self.events.len() as u64;
        s.touches += self
            .events
            .iter()
            .filter(|e| e.phase == Phase::Start)
            .count() as u64;
        for e in &self.events {
            self.out.event(e, touches_down).map_err(io)?;
        }
        self.out.gestures(info, &self.events, false).map_err(io)
    }

    fn frame_end(&mut self, info: FrameInfo) {
        self.out.sinks.push(Output::FrameEnd {
            frame: info.index,
            t_us: info.t_us,
        });
    }

    fn status_of(&self, r: &Remote1, info: FrameInfo) -> Status {
        let s = &self.summary.run;
        Status {
            frame: info.index,
            t_us: info.t_us,
            sensor: r.sensor,
            fps: 0.0,
            health: r.health,
            frames_dropped: s.frames_dropped + r.gate.dropped.total(),
            points_dropped: s.points_dropped,
            events_dropped: s.events_dropped,
            touches: self.sensors.tracker().touches_down() as u16,
        }
    }

    fn health_changed(&mut self, k: usize, at: FrameInfo) -> Result<(), String> {
        let Some(r) = self.remotes.get(k) else {
            return Ok(());
        };
        let status = self.status_of(r, at);
        self.out.heartbeat(&status, self.options.calibration_id);
        self.out.status(&status).map_err(io)?;
        self.out.flush().map_err(io)
    }

    fn heartbeats(&mut self, info: FrameInfo) {
        for r in &self.remotes {
            let status = self.status_of(r, info);
            self.out.heartbeat(&status, self.options.calibration_id);
        }
        self.heartbeat_wall = Instant::now();
    }

    /// Every sensor has ended: touches still down are cancelled.
    fn finish(
        &mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<(), String> {
        let last = self.last;
        self.events.clear();
        let down = self.sensors.all_lost(last, &mut self.events);
        self.emit(last, down)?;
        self.out.gestures(last, &[], true).map_err(io)?;
        self.frame_end(last);
        for k in 0..self.remotes.len() {
            if let Some(r) = self.remotes.get_mut(k) {
                r.health = Health::Ended;
            }
            self.health_changed(k, last)?;
        }
        on_step(self.sensors, last, &self.events);
        Ok(())
    }
}

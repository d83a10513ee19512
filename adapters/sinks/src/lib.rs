//! The queue in front of every output link.
//!
//! The frame loop pushes [`Output`]s into a [`Sink`]; each sink owns one
//! worker thread that takes them from a bounded queue and hands them to its
//! [`Link`] (a serial port, an SLCAN adapter, a UDP socket…). A push never
//! blocks: when the queue is full, the oldest queued output is dropped and
//! counted. A link that is down loses the outputs it is given, and counts
//! them too; a link that panics stops only its own worker (its queue then
//! overflows and counts). [`Sinks`] fans one stream out to several sinks.
//!
//! Every message (not [`Output::FrameEnd`]) gets a sequence number when it is
//! pushed, so a receiver sees queue drops as gaps in the sequence counter.

use std::collections::VecDeque;
use std::io;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::io::EventSink;
use omnisurf_core::wire::{Gesture, Heartbeat};

/// One thing for the sinks to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// A touch event; `fingers` is the number of touches down.
    Touch {
        /// The event.
        event: TouchEvent,
        /// Touches down.
        fingers: u16,
    },
    /// A gesture event.
    Gesture {
        /// Time, µs.
        t_us: u64,
        /// The gesture.
        gesture: Gesture,
    },
    /// A heartbeat. Its `sink_dropped` is filled in by each sink with its
    /// own drop count.
    Heartbeat {
        /// Time, µs.
        t_us: u64,
        /// The heartbeat.
        heartbeat: Heartbeat,
    },
    /// All events of a frame have been pushed (TUIO sends its bundle here).
    FrameEnd {
        /// The frame index.
        frame: u32,
        /// Its time, µs.
        t_us: u64,
    },
}

impl Output {
    /// Whether this output is a message with a sequence number.
    pub fn is_message(&self) -> bool {
        !matches!(self, Self::FrameEnd { .. })
    }
}

/// What a sink's queue holds: [`Output`] for the binary links; a link that
/// sends already encoded records (Zenoh's JSON objects) queues its own type.
pub trait Item: Send + 'static {
    /// Whether this item takes a sequence number when pushed.
    fn is_message(&self) -> bool {
        true
    }
}

impl Item for Output {
    fn is_message(&self) -> bool {
        Output::is_message(self)
    }
}

/// What a link did with one output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Written out.
    Sent,
    /// Nothing to write for this output on this link (e.g. `FrameEnd` on a
    /// serial link).
    Ignored,
    /// The link is down or the write failed: the output is lost.
    Lost,
}

/// What the worker tells a link along with an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Context {
    /// The message's sequence number (0 for `FrameEnd`).
    pub seq: u32,
    /// Outputs this sink has dropped so far (queue overflow and link loss).
    pub dropped: u64,
}

/// The far side of a sink: runs on the sink's own thread, so it may block
/// (briefly: the queue fills meanwhile).
pub trait Link<T = Output>: Send + 'static {
    /// Delivers one output.
    fn deliver(&mut self, out: &T, ctx: &Context) -> Delivery;
    /// Called when no output came for a while (about every 20 ms): reopen a
    /// port, answer an adapter's commands, etc.
    fn idle(&mut self) {}
    /// Whether the link is up now.
    fn is_up(&self) -> bool {
        true
    }
}

/// Counters of one sink.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SinkStats {
    /// Outputs pushed.
    pub pushed: u64,
    /// Outputs written out.
    pub sent: u64,
    /// Outputs dropped because the queue was full (oldest first).
    pub dropped_overflow: u64,
    /// Outputs lost because the link was down or a write failed.
    pub dropped_link: u64,
    /// Outputs queued now.
    pub queued: usize,
    /// Whether the link is up.
    pub link_up: bool,
    /// Whether the worker thread is still running.
    pub worker_alive: bool,
}

impl SinkStats {
    /// All drops.
    pub fn dropped(&self) -> u64 {
        self.dropped_overflow + self.dropped_link
    }
}

struct Shared<T> {
    queue: Mutex<VecDeque<(u32, T)>>,
    ready: Condvar,
    capacity: usize,
    closed: AtomicBool,
    busy: AtomicBool,
    seq: AtomicU32,
    pushed: AtomicU64,
    sent: AtomicU64,
    dropped_overflow: AtomicU64,
    dropped_link: AtomicU64,
    link_up: AtomicBool,
    worker_alive: AtomicBool,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, VecDeque<(u32, T)>> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }
    fn dropped(&self) -> u64 {
        self.dropped_overflow.load(Ordering::Relaxed) + self.dropped_link.load(Ordering::Relaxed)
    }
}

/// One output behind a bounded queue and a worker thread.
pub struct Sink<T = Output> {
    name: String,
    shared: Arc<Shared<T>>,
    worker: Option<JoinHandle<()>>,
}

/// The default queue capacity (outputs).
pub const DEFAULT_CAPACITY: usize = 256;

/// How often an idle worker calls [`Link::idle`].
pub const IDLE_TICK: Duration = Duration::from_millis(20);

impl<T: Item> Sink<T> {
    /// Starts a worker for `link` behind a queue of `capacity` outputs.
    pub fn spawn<L: Link<T>>(name: &str, link: L, capacity: usize) -> io::Result<Self> {
        let capacity = capacity.max(1);
        let shared = Arc::new(Shared {
            queue: Mutex::new(VecDeque::with_capacity(capacity)),
            ready: Condvar::new(),
            capacity,
            closed: AtomicBool::new(false),
            busy: AtomicBool::new(false),
            seq: AtomicU32::new(0),
            pushed: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped_overflow: AtomicU64::new(0),
            dropped_link: AtomicU64::new(0),
            link_up: AtomicBool::new(link.is_up()),
            worker_alive: AtomicBool::new(true),
        });
        let s = Arc::clone(&shared);
        let worker = std::thread::Builder::new()
            .name(format!("sink {name}"))
            .spawn(move || run(link, &s))?;
        Ok(Self {
            name: name.to_owned(),
            shared,
            worker: Some(worker),
        })
    }

    /// The name given at spawn (the `--sink` text, say).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Queues one output; never blocks. When the queue is full the oldest
    /// output is dropped and counted.
    pub fn push(&self, out: T) {
        let seq = if out.is_message() {
            self.shared.seq.fetch_add(1, Ordering::Relaxed)
        } else {
            0
        };
        self.shared.pushed.fetch_add(1, Ordering::Relaxed);
        {
            let mut q = self.shared.lock();
            if q.len() >= self.shared.capacity {
                q.pop_front();
                self.shared.dropped_overflow.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back((seq, out));
        }
        self.shared.ready.notify_one();
    }

    /// The counters now.
    pub fn stats(&self) -> SinkStats {
        let s = &self.shared;
        SinkStats {
            pushed: s.pushed.load(Ordering::Relaxed),
            sent: s.sent.load(Ordering::Relaxed),
            dropped_overflow: s.dropped_overflow.load(Ordering::Relaxed),
            dropped_link: s.dropped_link.load(Ordering::Relaxed),
            queued: s.lock().len(),
            link_up: s.link_up.load(Ordering::Relaxed),
            worker_alive: s.worker_alive.load(Ordering::Relaxed),
        }
    }

    /// Waits until the queue is empty and the worker idle, or `timeout`
    /// passes; returns whether it emptied. (For shutdown and tests; the
    /// frame loop never calls it.)
    pub fn flush(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        loop {
            let empty = self.shared.lock().is_empty() && !self.shared.busy.load(Ordering::SeqCst);
            if empty || !self.shared.worker_alive.load(Ordering::Relaxed) {
                return empty;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Flushes for at most `timeout`, then stops the worker.
    pub fn close(mut self, timeout: Duration) -> SinkStats {
        self.flush(timeout);
        self.stop();
        self.stats()
    }
}

impl<T> Sink<T> {
    fn stop(&mut self) {
        self.shared.closed.store(true, Ordering::SeqCst);
        self.shared.ready.notify_all();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

impl<T> Drop for Sink<T> {
    fn drop(&mut self) {
        self.stop();
    }
}

struct AliveGuard<'a, T>(&'a Shared<T>);
impl<T> Drop for AliveGuard<'_, T> {
    fn drop(&mut self) {
        self.0.worker_alive.store(false, Ordering::SeqCst);
        self.0.busy.store(false, Ordering::SeqCst);
    }
}

fn run<T, L: Link<T>>(mut link: L, s: &Shared<T>) {
    let _guard = AliveGuard(s);
    let mut last_idle = Instant::now();
    loop {
        let next = {
            let mut q = s.lock();
            if q.is_empty() && !s.closed.load(Ordering::SeqCst) {
                q = s
                    .ready
                    .wait_timeout(q, IDLE_TICK)
                    .map(|(g, _)| g)
                    .unwrap_or_else(|e| e.into_inner().0);
            }
            let next = q.pop_front();
            if next.is_some() {
                s.busy.store(true, Ordering::SeqCst);
            }
            next
        };
        match next {
            Some((seq, out)) => {
                let ctx = Context {
                    seq,
                    dropped: s.dropped(),
                };
                match link.deliver(&out, &ctx) {
                    Delivery::Sent => {
                        s.sent.fetch_add(1, Ordering::Relaxed);
                    }
                    Delivery::Ignored => {}
                    Delivery::Lost => {
                        s.dropped_link.fetch_add(1, Ordering::Relaxed);
                    }
                }
                s.busy.store(false, Ordering::SeqCst);
            }
            None => {
                if s.closed.load(Ordering::SeqCst) {
                    return;
                }
            }
        }
        if last_idle.elapsed() >= IDLE_TICK {
            link.idle();
            last_idle = Instant::now();
        }
        s.link_up.store(link.is_up(), Ordering::Relaxed);
    }
}

/// Several sinks fed the same outputs.
#[derive(Default)]
pub struct Sinks {
    sinks: Vec<Sink>,
    down: Vec<u16>,
}

impl Sinks {
    /// No sinks.
    pub fn new() -> Self {
        Self::default()
    }
    /// Adds a sink.
    pub fn add(&mut self, sink: Sink) {
        self.sinks.push(sink);
    }
    /// The sinks.
    pub fn sinks(&self) -> &[Sink] {
        &self.sinks
    }
    /// Pushes one output to every sink.
    pub fn push(&self, out: Output) {
        for s in &self.sinks {
            s.push(out);
        }
    }
    /// Drops summed over all sinks (for the heartbeat's `sink_dropped`).
    pub fn dropped(&self) -> u64 {
        self.sinks.iter().map(|s| s.stats().dropped()).sum()
    }
    /// Closes every sink, flushing each for at most `timeout`.
    pub fn close(self, timeout: Duration) -> Vec<(String, SinkStats)> {
        self.sinks
            .into_iter()
            .map(|s| (s.name().to_owned(), s.close(timeout)))
            .collect()
    }
}

/// Pushes touch events, counting touches down from their phases.
impl EventSink for Sinks {
    type Error = std::convert::Infallible;
    fn send(&mut self, event: &TouchEvent) -> Result<(), Self::Error> {
        match event.phase {
            Phase::Start => {
                if !self.down.contains(&event.id) {
                    self.down.push(event.id);
                }
            }
            Phase::End | Phase::Cancel => self.down.retain(|&i| i != event.id),
            Phase::Move => {}
        }
        let fingers = u16::try_from(self.down.len()).unwrap_or(u16::MAX);
        self.push(Output::Touch {
            event: *event,
            fingers,
        });
        Ok(())
    }
}

/// Splits `PATH@RATE` (the rate part optional): the path and the rate.
pub fn split_rate(spec: &str, default_rate: u32) -> Result<(&str, u32), RateError> {
    match spec.rsplit_once('@') {
        Some((path, rate)) => {
            rate.parse()
                .map(|r| (path, r))
                .map_err(|error| RateError::NotANumber {
                    spec: spec.to_owned(),
                    rate: rate.to_owned(),
                    error,
                })
        }
        None => Ok((spec, default_rate)),
    }
}

/// Why a `PATH@RATE` does not split (see [`split_rate`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum RateError {
    /// The part after `@` is not a whole number; displays as
    /// `bad rate "<rate>" in "<spec>"`.
    NotANumber {
        /// The whole `PATH@RATE`.
        spec: String,
        /// The part after `@`.
        rate: String,
        /// Why it did not parse.
        error: std::num::ParseIntError,
    },
}

impl std::fmt::Display for RateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotANumber { spec, rate, .. } => write!(f, "bad rate {rate:?} in {spec:?}"),
        }
    }
}

impl std::error::Error for RateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotANumber { error, .. } => Some(error),
        }
    }
}

/// A fixed, scripted run for tests, examples and benchmarks: `frames` frames
/// at 30 fps in which up to three touches start, move and end (one is
/// cancelled), a heartbeat every third frame, and a `FrameEnd` after each
/// frame's events.
pub fn scripted_run(frames: u32) -> Vec<Output> {
    use omnisurf_core::wire::Health;
    let mut out = Vec::new();
    let mut down: Vec<u16> = Vec::new();
    for f in 0..frames {
        let t_us = u64::from(f) * 33_333;
        // Touch k is down for frames [start, end).
        for (id, start, end, cancel) in [
            (1u16, 2u32, 20u32, false),
            (2, 5, 14, false),
            (7, 9, 28, true),
        ] {
            let phase = if f == start {
                Phase::Start
            } else if f > start && f < end {
                Phase::Move
            } else if f == end {
                if cancel {
                    Phase::Cancel
                } else {
                    Phase::End
                }
            } else {
                continue;
            };
            match phase {
                Phase::Start => down.push(id),
                Phase::End | Phase::Cancel => down.retain(|&d| d != id),
                Phase::Move => {}
            }
            let s = (f - start) as f32;
            out.push(Output::Touch {
                event: TouchEvent {
                    frame: f,
                    t_us,
                    sensor: 0,
                    id,
                    phase,
                    u: 100.0 * f32::from(id) + 7.25 * s,
                    v: 50.0 + 3.5 * s + f32::from(id),
                    x_mm: -120.0 + 2.5 * s + 10.0 * f32::from(id),
                    y_mm: 80.25 - 1.5 * s,
                    height_mm: 1.0 + 0.5 * f32::from(id),
                },
                fingers: u16::try_from(down.len()).unwrap_or(u16::MAX),
            });
        }
        if f % 3 == 0 {
            out.push(Output::Heartbeat {
                t_us,
                heartbeat: Heartbeat {
                    frame: f,
                    sensor: 0,
                    health: if f + 1 == frames {
                        Health::Ended
                    } else {
                        Health::Ok
                    },
                    fps_centi: 2997,
                    calibration_id: 0x00C0_FFEE,
                    frames_dropped: f / 10,
                    points_dropped: 3 * f,
                    events_dropped: 0,
                    sink_dropped: 0,
                    touches: u16::try_from(down.len()).unwrap_or(u16::MAX),
                    interval_ms: 100,
                },
            });
        }
        out.push(Output::FrameEnd { frame: f, t_us });
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    struct Slow {
        delay: Duration,
        tx: mpsc::Sender<u32>,
    }
    impl Link for Slow {
        fn deliver(&mut self, _out: &Output, ctx: &Context) -> Delivery {
            std::thread::sleep(self.delay);
            let _ = self.tx.send(ctx.seq);
            Delivery::Sent
        }
    }

    struct Panicky;
    impl Link for Panicky {
        #[allow(clippy::panic)]
        fn deliver(&mut self, _: &Output, _: &Context) -> Delivery {
            panic!("broken link")
        }
    }

    fn hb() -> Output {
        Output::FrameEnd { frame: 0, t_us: 0 }
    }

    fn ev() -> Output {
        Output::Touch {
            event: TouchEvent {
                frame: 0,
                t_us: 0,
                sensor: 0,
                id: 1,
                phase: Phase::Move,
                u: 0.0,
                v: 0.0,
                x_mm: 0.0,
                y_mm: 0.0,
                height_mm: 0.0,
            },
            fingers: 1,
        }
    }

    #[test]
    fn slow_link_drops_oldest_and_never_blocks() {
        let (tx, rx) = mpsc::channel();
        let sink = Sink::spawn(
            "slow",
            Slow {
                delay: Duration::from_millis(5),
                tx,
            },
            8,
        )
        .unwrap();
        let t0 = Instant::now();
        for _ in 0..200 {
            sink.push(ev());
        }
        // Blocking on the 5 ms link would take a second; a busy machine
        // may preempt the pushes for a few ms.
        assert!(t0.elapsed() < Duration::from_millis(500), "push blocked");
        let st = sink.close(Duration::from_secs(2));
        let got: Vec<u32> = rx.try_iter().collect();
        assert!(st.dropped_overflow >= 150, "{st:?}");
        assert_eq!(st.sent as usize, got.len());
        assert_eq!(st.sent + st.dropped_overflow, 200);
        // The newest outputs survive: the last one delivered is the last pushed.
        assert_eq!(got.last(), Some(&199));
        assert!(got.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn a_panicking_link_stops_only_itself() {
        let (tx, rx) = mpsc::channel();
        let mut sinks = Sinks::new();
        sinks.add(Sink::spawn("bad", Panicky, 4).unwrap());
        sinks.add(
            Sink::spawn(
                "good",
                Slow {
                    delay: Duration::ZERO,
                    tx,
                },
                64,
            )
            .unwrap(),
        );
        for _ in 0..20 {
            sinks.push(ev());
            sinks.push(hb());
        }
        let t0 = Instant::now();
        while sinks.sinks()[0].stats().worker_alive && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        for _ in 0..20 {
            sinks.push(ev());
        }
        let bad = sinks.sinks()[0].stats();
        assert!(!bad.worker_alive);
        assert!(bad.dropped_overflow > 0);
        assert!(sinks.sinks()[1].flush(Duration::from_secs(1)));
        assert_eq!(rx.try_iter().count(), 60);
        let _ = sinks.close(Duration::from_millis(10));
    }

    #[test]
    fn rates_split() {
        assert_eq!(
            split_rate("/dev/ttyUSB0@115200", 9600),
            Ok(("/dev/ttyUSB0", 115200))
        );
        assert_eq!(split_rate("/dev/ttyUSB0", 9600), Ok(("/dev/ttyUSB0", 9600)));
        let err = split_rate("/dev/x@fast", 1).unwrap_err();
        assert_eq!(err.to_string(), r#"bad rate "fast" in "/dev/x@fast""#);
        assert!(
            std::error::Error::source(&err).is_some(),
            "keeps the parse error"
        );
    }
}

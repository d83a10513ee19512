//! omnisurf-core's lateral pipeline as Cortex-M firmware: depth frames from
//! flash, through a `DepthSource` shaped like a DMA-filled camera buffer,
//! into the pipeline; events out over semihosting, one per line; then the
//! budgets (RAM, instructions per frame), and an exit code for the test.
//!
//! Run with `bash run-test.sh` (both QEMU machines, compared with
//! `expected/`), or `cargo run --release` (mps2-an386 only).
#![no_std]
#![no_main]

/// One line of output. By default semihosting text (`hprintln!`); with the
/// `defmt` feature a defmt `println!` of the same line (formatted on the
/// target with `core::fmt`), since raw defmt frames and text cannot share
/// semihosting stdout. Defined before the modules, for textual scope.
#[cfg(not(feature = "defmt"))]
macro_rules! out {
    ($($arg:tt)*) => { cortex_m_semihosting::hprintln!($($arg)*) };
}
#[cfg(feature = "defmt")]
macro_rules! out {
    ($($arg:tt)*) => {
        defmt::println!("{}", defmt::Display2Format(&format_args!($($arg)*)))
    };
}

// The defmt global logger: frames written to semihosting stdout.
#[cfg(feature = "defmt")]
use defmt_semihosting as _;

mod measure;
mod source;

#[allow(clippy::all, missing_docs)]
mod fixture {
    include!("../fixtures/fixture.rs");
}

use core::mem::{size_of, size_of_val, MaybeUninit};
use core::panic::PanicInfo;

use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::debug;
use omnisurf_core::ccl::Labels;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::gesture::{GestureConfig, GestureEvent, GestureStats, Recogniser};
use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};
use omnisurf_core::pipeline::{LateralDetector, Pipeline};
use omnisurf_core::stats::FrameStats;
use omnisurf_core::tracker::Tracker;
use omnisurf_core::wire::Health;
use omnisurf_core::zone::ZonePoint;

use measure::{InstructionClock, StackProbe};
use omnisurf_board_report::link::{self, GestureLine, Link, HEARTBEAT_FRAMES};
use omnisurf_board_report::report::{Digest, EventLine, Totals};
use source::{FixtureSource, FRAME_PIXELS, STAGING_BYTES};

/// Zone points kept per frame (the demo keeps at most ~230).
const POINTS: usize = 1024;
/// Blobs per frame (the demo finds at most 16).
const BLOBS: usize = 32;
/// Tracks at once.
const TRACKS: usize = 10;
/// Workspace polygon vertices (the wall rig's Q has 16).
const POLYGON: usize = 16;

/// This board's capacities.
type BoardPipeline = Pipeline<POINTS, BLOBS, TRACKS, POLYGON>;
type Events = heapless::Vec<TouchEvent, MAX_EVENTS>;
/// Gesture events of one frame (a frame ends a few groups at most).
const GESTURES: usize = 8;
type Gestures = heapless::Vec<GestureEvent, GESTURES>;
type BoardRecogniser = Recogniser<TRACKS>;

/// The camera's DMA target: a full 640x480 depth frame, of which the camera
/// interface fills only the zone rows.
static mut FRAME: [u16; FRAME_PIXELS] = [0; FRAME_PIXELS];
/// The fixture's inflated zone rows (stands for the camera link).
static mut STAGING: [u8; STAGING_BYTES] = [0; STAGING_BYTES];
/// The pipeline state, in a static so that it is counted as static RAM.
static mut PIPELINE: MaybeUninit<BoardPipeline> = MaybeUninit::uninit();

#[entry]
fn main() -> ! {
    match run() {
        Ok(()) => {
            out!("ok");
            debug::exit(debug::EXIT_SUCCESS);
        }
        Err(e) => {
            out!("FAILED: {}", e);
            debug::exit(debug::EXIT_FAILURE);
        }
    }
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Stack painted below the frame loop before every frame (the deepest
/// frame measured so far is a few KiB deep).
const FRAME_PAINT_BYTES: usize = 64 * 1024;
/// Stack painted below `init`.
const INIT_PAINT_BYTES: usize = 256 * 1024;

fn run() -> Result<(), &'static str> {
    let peripherals = cortex_m::Peripherals::take().ok_or("peripherals taken twice")?;
    let clock = InstructionClock::new(peripherals.SYST);
    out!(
        "omnisurf qemu-mps2: lateral pipeline on {}",
        fixture::DESCRIPTION
    );

    // SAFETY: `run` is called once, from the entry point, and these are the
    // only references ever made to the three statics: no alias exists, and
    // no interrupt handler touches them.
    let (frame, staging, pipeline_slot) = unsafe {
        (
            &mut *core::ptr::addr_of_mut!(FRAME),
            &mut *core::ptr::addr_of_mut!(STAGING),
            &mut *core::ptr::addr_of_mut!(PIPELINE),
        )
    };
    let init_probe = StackProbe::paint(INIT_PAINT_BYTES);
    let pipeline = init(pipeline_slot)?;
    let init_stack = init_probe.used();
    let mut source = FixtureSource::new(frame, staging);
    let mut events = Events::new();
    let mut recogniser = BoardRecogniser::new(GestureConfig::default());
    let mut gestures = Gestures::new();
    let mut link = Link::new();
    let (mut gestures_dropped, mut ambiguous) = (0u32, 0u32);
    let mut totals = Totals::default();
    let mut digest = Digest::new();
    let mut count = 0u32;
    let (mut max_insns, mut sum_insns, mut max_fill) = (0u64, 0u64, 0u64);
    let (mut max_process, mut sum_process, mut max_send) = (0u64, 0u64, 0u64);
    let (mut process_stack, mut fill_stack, mut send_stack) = (0, 0, 0);
    // How deep the frame loop's own stack pointer is (painting nothing).
    let loop_depth = StackProbe::paint(0).base_depth();
    let mut last = FrameInfo { index: 0, t_us: 0 };

    loop {
        events.clear();
        let probe = StackProbe::paint(FRAME_PAINT_BYTES);
        let fill_start = clock.now();
        let next = next_frame(&mut source);
        let fill = clock.insns_since(fill_start);
        fill_stack = fill_stack.max(probe.used());
        let (frame, info) = match next {
            Ok(f) => f,
            Err(SourceError::End) => break,
            Err(_) => return Err("a fixture frame did not inflate"),
        };
        let probe = StackProbe::paint(FRAME_PAINT_BYTES);
        let start = clock.now();
        let stats = process(pipeline, &frame, info, &mut events);
        let insns = clock.insns_since(start);
        process_stack = process_stack.max(probe.used());
        let stats = stats.map_err(|_| "frame refused by the pipeline")?;
        totals.frame(&stats);
        // Gestures, and every message encoded (wire and CAN).
        let beat = (totals.frames - 1) % HEARTBEAT_FRAMES == 0;
        let probe = StackProbe::paint(FRAME_PAINT_BYTES);
        let start_send = clock.now();
        let sent = send(
            &mut recogniser,
            &mut link,
            &totals,
            info,
            &events,
            stats.touches_down,
            beat,
            &mut gestures,
        );
        let send_insns = clock.insns_since(start_send);
        send_stack = send_stack.max(probe.used());
        let sent = sent?;
        gestures_dropped += u32::from(sent.dropped);
        ambiguous += u32::from(sent.ambiguous);
        max_process = max_process.max(insns);
        sum_process += insns;
        max_send = max_send.max(send_insns);
        max_insns = max_insns.max(insns + send_insns);
        sum_insns += insns + send_insns;
        max_fill = max_fill.max(fill);
        for e in &events {
            out!("{}", EventLine(e));
            digest.event(e);
            count += 1;
        }
        for g in &gestures {
            out!("{}", GestureLine(g));
        }
        last = info;
    }
    // The source has ended: touches still down are cancelled; a waiting
    // tap fires; a last heartbeat says so.
    events.clear();
    gestures.clear();
    let stats = pipeline.source_lost(last, &mut events);
    totals.lost(&stats);
    let g = recogniser.update(last, &events, &mut gestures);
    let f = recogniser.finish(last, &mut gestures);
    gestures_dropped += u32::from(g.dropped) + u32::from(f.dropped);
    ambiguous += u32::from(g.ambiguous) + u32::from(f.ambiguous);
    for e in &events {
        link.touch(e, stats.touches_down)?;
        out!("{}", EventLine(e));
        digest.event(e);
        count += 1;
    }
    for g in &gestures {
        link.gesture(g)?;
        out!("{}", GestureLine(g));
    }
    let end = link::heartbeat(
        last.index,
        Health::Ended,
        totals.points_dropped,
        totals.events_dropped,
        0,
    );
    link.heartbeat(last.t_us, &end)?;
    out!("{}", totals);
    out!("summary events={} digest={:016x}", count, digest.0);
    out!(
        "summary gestures={} gestures_dropped={} ambiguous={} gesture_digest={:016x}",
        link.gestures,
        gestures_dropped,
        ambiguous,
        link.gesture_digest.0
    );
    out!(
        "summary wire_frames={} wire_bytes={} wire_digest={:016x} can_frames={} can_digest={:016x} heartbeats={}",
        link.wire_frames,
        link.wire_bytes,
        link.wire_digest.0,
        link.can_frames,
        link.can_digest.0,
        link.heartbeats
    );

    // Budgets: lines starting with `measure` are checked against budgets.toml.
    let pipeline_bytes = size_of::<BoardPipeline>();
    let events_bytes = size_of::<Events>();
    let outputs_bytes = size_of::<BoardRecogniser>() + size_of::<Gestures>() + size_of::<Link>();
    let scratch = process_stack.max(send_stack);
    out!(
        "measure ram recogniser_bytes={} gestures_bytes={} link_bytes={} outputs_bytes={}",
        size_of::<BoardRecogniser>(),
        size_of::<Gestures>(),
        size_of::<Link>(),
        outputs_bytes
    );
    out!(
        "measure ram pipeline_bytes={} detector_bytes={} points_bytes={} labels_bytes={} tracker_bytes={} events_bytes={}",
        pipeline_bytes,
        size_of::<LateralDetector<POINTS, BLOBS, POLYGON>>(),
        size_of::<heapless::Vec<ZonePoint, POINTS>>(),
        size_of::<Labels<POINTS>>(),
        size_of::<Tracker<TRACKS>>(),
        events_bytes
    );
    out!(
        "measure ram process_stack_bytes={} send_stack_bytes={} state_plus_scratch_bytes={}",
        process_stack,
        send_stack,
        pipeline_bytes + events_bytes + outputs_bytes + scratch
    );
    out!(
        "measure stack loop_depth_bytes={} process_bytes={} send_bytes={} fill_bytes={} init_bytes={} peak_bytes={}",
        loop_depth,
        process_stack,
        send_stack,
        fill_stack,
        init_stack,
        loop_depth + scratch.max(fill_stack).max(init_stack)
    );
    out!(
        "measure flash fixture_bytes={}",
        fixture::BLOB_BYTES + size_of_val(&fixture::INDEX)
    );
    out!(
        "measure ram frame_buffer_bytes={} staging_bytes={} source_bytes={}",
        size_of::<[u16; FRAME_PIXELS]>(),
        STAGING_BYTES,
        size_of::<FixtureSource>()
    );
    out!(
        "measure insns per_frame_max={} per_frame_mean={} process_per_frame_max={} process_per_frame_mean={} send_per_frame_max={} fill_per_frame_max={} frames={}",
        max_insns,
        sum_insns / u64::from(totals.frames.max(1)),
        max_process,
        sum_process / u64::from(totals.frames.max(1)),
        max_send,
        max_fill,
        totals.frames
    );
    out!(
        "measure insns check_loop_expected=1000000 check_loop_measured={}",
        clock.check(500_000)
    );
    Ok(())
}

/// One frame through the pipeline. Out of line, so that its stack (the
/// core's scratch) lies below the frame loop's and is measured.
#[inline(never)]
fn process(
    pipeline: &mut BoardPipeline,
    frame: &DepthFrame<'_>,
    info: FrameInfo,
    events: &mut Events,
) -> Result<FrameStats, FrameError> {
    pipeline.process(frame, info, events)
}

/// One frame's events to the gesture recogniser, then every touch, gesture
/// and (every `HEARTBEAT_FRAMES` frames) heartbeat encoded as a wire frame
/// and CAN frames. Out of line, to measure its stack and instructions.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn send(
    recogniser: &mut BoardRecogniser,
    link: &mut Link,
    totals: &Totals,
    info: FrameInfo,
    events: &[TouchEvent],
    touches_down: u16,
    beat: bool,
    gestures: &mut Gestures,
) -> Result<GestureStats, &'static str> {
    gestures.clear();
    let stats = recogniser.update(info, events, gestures);
    for e in events {
        link.touch(e, touches_down)?;
    }
    for g in gestures.iter() {
        link.gesture(g)?;
    }
    if beat {
        let h = link::heartbeat(
            info.index,
            Health::Ok,
            totals.points_dropped,
            totals.events_dropped,
            touches_down,
        );
        link.heartbeat(info.t_us, &h)?;
    }
    Ok(stats)
}

/// The next frame from the source, out of line for the same reason.
#[inline(never)]
fn next_frame(source: &mut FixtureSource) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
    source.next_frame()
}

/// Builds the pipeline in its static. Out of line, so that the temporaries
/// of the by-value constructor are measured apart from the frame loop.
#[inline(never)]
fn init(
    slot: &'static mut MaybeUninit<BoardPipeline>,
) -> Result<&'static mut BoardPipeline, &'static str> {
    let calib = fixture::calibration::<POLYGON>().ok_or("fixture calibration does not check")?;
    let pipeline = Pipeline::new(calib, 0).map_err(|_| "calibration refused by the core")?;
    Ok(slot.write(pipeline))
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    out!("PANIC: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

// SAFETY (of the `unsafe fn` cortex-m-rt requires here): the handler only
// reads the stacked frame it is given and reports it; it never returns.
#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    out!("HARD FAULT at pc={:#010x}", frame.pc());
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

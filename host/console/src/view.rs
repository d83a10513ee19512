//! What the live view shows, shared between the thread that reads frames
//! and the server: the last picture (depth, zone, blobs), the touches with
//! their trails, and the source's counters. While a page watches, each
//! frame and what the detector found in it are kept; the picture is drawn
//! and encoded only when a page fetches it, so the cost follows the pages'
//! rate, and an unwatched console costs what `run` does.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use omnisurf_core::event::{Phase, TouchEvent};
use serde::Serialize;

use omnisurf_core::blob::Blob;
use omnisurf_core::zone::ZonePoint;

use omnisurf_picture::{depth_image, draw_blobs};
use omnisurf_runtime::sensors::Sensors;

/// Trail points kept per touch (two seconds at 30 fps).
const TRAIL: usize = 60;
/// Frames kept for the detector to find the one it just processed (the
/// reader runs up to a few frames ahead).
const RECENT_FRAMES: usize = 4;
/// Pictures are drawn while a page asked for one this recently.
const WATCHED: Duration = Duration::from_secs(2);
/// The depth range the grey scale spans, mm.
const DEPTH_RANGE_MM: (f32, f32) = (400.0, 2500.0);

/// One touch as the page draws it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TouchView {
    /// Touch id.
    pub id: u16,
    /// Sensor that saw it best.
    pub sensor: u8,
    /// Fingertip height above the surface, mm.
    pub height_mm: f32,
    /// Display positions, oldest first; the last is where it is now.
    pub trail: VecDeque<[f32; 2]>,
}

/// The source's counters and state, as `/api/state` sends them.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct Status {
    /// Index of the last frame read.
    pub frame: u32,
    /// Frames read.
    pub frames: u64,
    /// Frames per second, by the clock.
    pub fps: f32,
    /// Frames the source could not read (dropped).
    pub unreadable: u64,
    /// Frames through the detector and tracker (with a calibration; fewer
    /// than those read when the detector refuses frames or falls behind).
    pub detected: u64,
    /// Times the source was lost.
    pub lost: u64,
    /// Touches started.
    pub touches_started: u64,
    /// The source has ended.
    pub ended: bool,
    /// Why the frame loop stopped, if it failed.
    pub error: Option<String>,
    /// The picture the page can fetch (its frame index), if any.
    pub picture: Option<u32>,
}

/// A frame to draw and what the detector found in it.
struct Picture {
    index: u32,
    pixels: Vec<u16>,
    points: Vec<ZonePoint>,
    labels: Vec<u16>,
    blobs: Vec<Blob>,
}

/// The shared view.
pub struct View {
    camera: (u32, u32),
    unit_mm: f32,
    /// The last few frames read, by index.
    recent: VecDeque<(u32, Vec<u16>)>,
    /// A buffer to read the next frame into.
    spare: Option<Vec<u16>>,
    /// Zone pixels (lateral method), tinted in every picture.
    zone: Option<Vec<(u16, u16)>>,
    picture: Option<Picture>,
    png: Option<(u32, Vec<u8>)>,
    watched: Option<Instant>,
    /// The last frame through the detector.
    last_stepped: Option<u32>,
    /// Where the frame rate's count started: when, and the frames then.
    fps_window: Option<(Instant, u64)>,
    /// Counters and state.
    pub status: Status,
    /// Touches down.
    pub touches: BTreeMap<u16, TouchView>,
}

impl View {
    /// An empty view of a camera of `camera` pixels whose depths are in
    /// units of `unit_mm`.
    pub fn new(camera: (u32, u32), unit_mm: f32) -> Self {
        Self {
            camera,
            unit_mm,
            recent: VecDeque::new(),
            spare: None,
            zone: None,
            picture: None,
            png: None,
            watched: None,
            fps_window: None,
            last_stepped: None,
            status: Status::default(),
            touches: BTreeMap::new(),
        }
    }

    /// Whether a page looked recently (then pictures are worth drawing).
    fn watched(&self) -> bool {
        self.watched.is_some_and(|t| t.elapsed() < WATCHED)
    }

    /// A frame was read: counted, timed and kept for the picture.
    pub fn frame_read(&mut self, index: u32, pixels: &[u16]) {
        // Frames counted over about a second of the clock.
        let now = Instant::now();
        let (since, counted) = *self.fps_window.get_or_insert((now, self.status.frames));
        let elapsed = now.duration_since(since).as_secs_f32();
        if elapsed >= 1.0 {
            self.status.fps = (self.status.frames - counted) as f32 / elapsed;
            self.fps_window = Some((now, self.status.frames));
        }
        self.status.frame = index;
        self.status.frames += 1;
        if self.watched() {
            let mut buf = if self.recent.len() >= RECENT_FRAMES {
                self.recent.pop_front().map(|(_, b)| b)
            } else {
                self.spare.take()
            }
            .unwrap_or_default();
            buf.clear();
            buf.extend_from_slice(pixels);
            self.recent.push_back((index, buf));
        }
    }

    /// Makes frame `index` (if still kept) the picture, with what the
    /// detector saw in it when there is a calibration.
    pub fn draw(&mut self, index: u32, sensors: Option<&Sensors<'_>>) {
        if !self.watched() {
            return;
        }
        let Some(at) = self.recent.iter().position(|(i, _)| *i == index) else {
            return;
        };
        let Some((_, pixels)) = self.recent.remove(at) else {
            return;
        };
        let lateral = sensors
            .and_then(|s| s.detector(0))
            .and_then(|d| d.lateral());
        let mut picture = Picture {
            index,
            pixels,
            points: Vec::new(),
            labels: Vec::new(),
            blobs: Vec::new(),
        };
        if let Some(detector) = lateral {
            let height = self.camera.1 as u16;
            self.zone.get_or_insert_with(|| {
                let z = detector.zone();
                let mut cells = Vec::new();
                for level in 0..z.spec().rows {
                    for col in 0..z.width() {
                        if let Some(row) = z.row_of(col, level, height) {
                            cells.push((col, row));
                        }
                    }
                }
                cells
            });
            picture.points.extend_from_slice(detector.points());
            picture.labels.extend_from_slice(detector.labels());
            picture.blobs.extend_from_slice(detector.blobs());
        }
        // The picture it replaces lends its buffer to the next frame read.
        self.spare = self.picture.replace(picture).map(|old| old.pixels);
        self.status.picture = Some(index);
    }

    /// The detector and tracker processed frame `index` (counted once: the
    /// run loop's last call, cancelling what is still down, repeats it).
    pub fn stepped(&mut self, index: u32) {
        if self.last_stepped != Some(index) {
            self.status.detected += 1;
            self.last_stepped = Some(index);
        }
    }

    /// A step's touch events: trails grow, ended touches go.
    pub fn events(&mut self, events: &[TouchEvent]) {
        for e in events {
            match e.phase {
                Phase::Start | Phase::Move => {
                    if e.phase == Phase::Start {
                        self.status.touches_started += 1;
                    }
                    let touch = self.touches.entry(e.id).or_insert_with(|| TouchView {
                        id: e.id,
                        sensor: e.sensor,
                        height_mm: e.height_mm,
                        trail: VecDeque::new(),
                    });
                    touch.sensor = e.sensor;
                    touch.height_mm = e.height_mm;
                    if touch.trail.len() >= TRAIL {
                        touch.trail.pop_front();
                    }
                    touch.trail.push_back([e.u, e.v]);
                }
                Phase::End | Phase::Cancel => {
                    self.touches.remove(&e.id);
                }
            }
        }
    }

    /// The picture as PNG, drawn and encoded once per frame however many
    /// pages ask; asking marks the view watched.
    pub fn png(&mut self) -> Result<Option<Vec<u8>>, String> {
        self.watched = Some(Instant::now());
        let Some(p) = &self.picture else {
            return Ok(None);
        };
        if self.png.as_ref().is_none_or(|(i, _)| *i != p.index) {
            let (w, h) = self.camera;
            let mut canvas = depth_image(&p.pixels, w, h, self.unit_mm, DEPTH_RANGE_MM);
            for &(col, row) in self.zone.iter().flatten() {
                canvas.blend(i64::from(col), i64::from(row), [0, 200, 0], 0.3);
            }
            draw_blobs(&mut canvas, &p.points, &p.labels, &p.blobs);
            self.png = Some((p.index, canvas.png()?));
        }
        Ok(self.png.as_ref().map(|(_, bytes)| bytes.clone()))
    }

    /// Marks the view watched (the page polls the state even when it has
    /// the latest picture).
    pub fn touch_watch(&mut self) {
        self.watched = Some(Instant::now());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(id: u16, phase: Phase, u: f32) -> TouchEvent {
        TouchEvent {
            frame: 0,
            t_us: 0,
            sensor: 0,
            id,
            phase,
            u,
            v: 10.0,
            x_mm: 0.0,
            y_mm: 0.0,
            height_mm: 1.0,
        }
    }

    #[test]
    fn trails_grow_while_down_and_go_at_the_end() {
        let mut view = View::new((4, 2), 1.0);
        view.events(&[event(3, Phase::Start, 1.0), event(4, Phase::Start, 5.0)]);
        for k in 0..(TRAIL + 5) {
            view.events(&[event(3, Phase::Move, k as f32)]);
        }
        assert_eq!(view.status.touches_started, 2);
        assert_eq!(view.touches[&3].trail.len(), TRAIL);
        assert_eq!(
            view.touches[&3].trail.back(),
            Some(&[(TRAIL + 4) as f32, 10.0])
        );
        view.events(&[event(3, Phase::End, 0.0), event(4, Phase::Cancel, 0.0)]);
        assert!(view.touches.is_empty());
        for index in [0, 1, 2, 2] {
            view.stepped(index);
        }
        assert_eq!(
            view.status.detected, 3,
            "the run loop's closing call is not a frame"
        );
    }

    #[test]
    fn pictures_are_drawn_only_while_watched() {
        let mut view = View::new((4, 2), 1.0);
        view.frame_read(0, &[800; 8]);
        view.draw(0, None);
        assert_eq!(view.png(), Ok(None), "nobody asked: nothing drawn");
        view.frame_read(1, &[800; 8]);
        view.draw(1, None);
        assert_eq!(view.status.picture, Some(1));
        let png = view.png().unwrap().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(view.status.frames, 2);
    }
}

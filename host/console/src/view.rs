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

use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::LateralDetector;
use omnisurf_picture::{depth_image, draw_blobs, EncodeError};
use omnisurf_runtime::sensors::Sensors;

/// Trail points kept per touch (two seconds at 30 fps).
const TRAIL: usize = 60;
/// Frames kept for the detector to find the one it just processed (the
/// reader runs up to a few frames ahead).
const RECENT_FRAMES: usize = 4;
/// Another sensor's frame this near a step's time is its frame of the
/// step, µs: the run loop's window.
const SAME_STEP_US: u64 = omnisurf_runtime::run::STEP_WINDOW_US;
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

/// The sources' counters and state, as `/api/state` sends them: the
/// first sensor's frame, rate and picture, everyone's frames, drops and
/// losses summed, and the fused touches' counts.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct Status {
    /// Index of the first sensor's last frame read.
    pub frame: u32,
    /// Frames read, all sensors.
    pub frames: u64,
    /// The first sensor's frames per second, by the clock.
    pub fps: f32,
    /// Frames the sources could not read (dropped).
    pub unreadable: u64,
    /// Steps through the detectors and tracker (with a calibration; fewer
    /// than those read when the detector refuses frames or falls behind).
    pub detected: u64,
    /// Times a source was lost.
    pub lost: u64,
    /// Touches started.
    pub touches_started: u64,
    /// The sources have ended.
    pub ended: bool,
    /// Why the frame loop stopped, if it failed.
    pub error: Option<String>,
    /// The first sensor's picture the page can fetch (its frame index), if any.
    pub picture: Option<u32>,
    /// Times the zone tinted in the first sensor's picture changed (a
    /// guided calibration's L moved): the picture of the same frame is
    /// drawn again.
    pub zone_changes: u32,
}

/// One sensor's counters, as `/api/state` sends them for each.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct SensorStatus {
    /// The camera's size, pixels.
    pub camera: [u32; 2],
    /// Index of the last frame read.
    pub frame: u32,
    /// Frames read.
    pub frames: u64,
    /// Frames per second, by the clock.
    pub fps: f32,
    /// Frames that could not be read.
    pub unreadable: u64,
    /// Times the source was lost.
    pub lost: u64,
    /// The source has ended.
    pub ended: bool,
    /// The picture the page can fetch at `/api/frame.png?sensor=K` (its
    /// frame index), if any.
    pub picture: Option<u32>,
    /// Times the zone tinted in the picture changed.
    pub zone_changes: u32,
}

/// L (two image points) and τh, as a guided calibration shows them.
pub type GuideZone = ([[f32; 2]; 2], u16);

/// The pixels of the band of `rows` rows above the line through `line` in
/// an image of `camera` pixels, as the detector's zone lays them out (L's
/// row rounded in each column).
fn band(line: [[f32; 2]; 2], rows: u16, camera: (u32, u32)) -> Vec<(u16, u16)> {
    let [[u0, v0], [u1, v1]] = line;
    let slope = if (u1 - u0).abs() < 1.0 {
        0.0
    } else {
        (v1 - v0) / (u1 - u0)
    };
    let (w, h) = (
        u16::try_from(camera.0).unwrap_or(u16::MAX),
        i64::from(camera.1),
    );
    let mut cells = Vec::new();
    for col in 0..w {
        let base = (v0 + slope * (f32::from(col) - u0)).round() as i64;
        for level in 0..i64::from(rows) {
            if let Ok(row) = u16::try_from(base - level) {
                if i64::from(row) < h {
                    cells.push((col, row));
                }
            }
        }
    }
    cells
}

/// A frame to draw and what the detector found in it.
struct Picture {
    index: u32,
    pixels: Vec<u16>,
    points: Vec<ZonePoint>,
    labels: Vec<u16>,
    blobs: Vec<Blob>,
}

/// One sensor's part of the view: its last frames, its picture and counters.
struct SensorView {
    camera: (u32, u32),
    unit_mm: f32,
    /// The last few frames read: index, time stamp, pixels.
    recent: VecDeque<(u32, u64, Vec<u16>)>,
    /// A buffer to read the next frame into.
    spare: Option<Vec<u16>>,
    /// Zone pixels (lateral method), tinted in every picture.
    zone: Option<Vec<(u16, u16)>>,
    /// Without a calibration, the zone of a guided calibration's L and τh
    /// (proposed or moved), and its pixels.
    guide_zone: Option<(GuideZone, Vec<(u16, u16)>)>,
    picture: Option<Picture>,
    png: Option<(u32, Vec<u8>)>,
    /// Where the frame rate's count started: when, and the frames then.
    fps_window: Option<(Instant, u64)>,
    status: SensorStatus,
}

impl SensorView {
    fn new(camera: (u32, u32), unit_mm: f32) -> Self {
        Self {
            camera,
            unit_mm,
            recent: VecDeque::new(),
            spare: None,
            zone: None,
            guide_zone: None,
            picture: None,
            png: None,
            fps_window: None,
            status: SensorStatus {
                camera: [camera.0, camera.1],
                ..SensorStatus::default()
            },
        }
    }

    fn frame_read(&mut self, index: u32, t_us: u64, pixels: &[u16], keep: bool) {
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
        if keep {
            let mut buf = if self.recent.len() >= RECENT_FRAMES {
                self.recent.pop_front().map(|(_, _, b)| b)
            } else {
                self.spare.take()
            }
            .unwrap_or_default();
            buf.clear();
            buf.extend_from_slice(pixels);
            self.recent.push_back((index, t_us, buf));
        }
    }

    /// Makes the kept frame of the step `info` the picture: the frame
    /// `info.index` of the first sensor, else the one nearest its time.
    fn draw(&mut self, info: FrameInfo, detector: Option<&LateralDetector>) {
        let Some(at) = self
            .recent
            .iter()
            .enumerate()
            .filter(|(_, (i, t, _))| *i == info.index || t.abs_diff(info.t_us) <= SAME_STEP_US)
            .min_by_key(|(_, (i, t, _))| (*i != info.index, t.abs_diff(info.t_us)))
            .map(|(at, _)| at)
        else {
            return;
        };
        let Some((index, _, pixels)) = self.recent.remove(at) else {
            return;
        };
        let mut picture = Picture {
            index,
            pixels,
            points: Vec::new(),
            labels: Vec::new(),
            blobs: Vec::new(),
        };
        if let Some(detector) = detector {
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

    fn set_guide_zone(&mut self, zone: Option<GuideZone>) {
        if self.guide_zone.as_ref().map(|(z, _)| *z) == zone {
            return;
        }
        self.guide_zone = zone.map(|z| (z, band(z.0, z.1, self.camera)));
        self.png = None;
        self.status.zone_changes = self.status.zone_changes.wrapping_add(1);
    }

    fn png(&mut self) -> Result<Option<Vec<u8>>, EncodeError> {
        let Some(p) = &self.picture else {
            return Ok(None);
        };
        if self.png.as_ref().is_none_or(|(i, _)| *i != p.index) {
            let (w, h) = self.camera;
            let mut canvas = depth_image(&p.pixels, w, h, self.unit_mm, DEPTH_RANGE_MM);
            let zone = self
                .zone
                .as_ref()
                .or(self.guide_zone.as_ref().map(|(_, cells)| cells));
            for &(col, row) in zone.into_iter().flatten() {
                canvas.blend(i64::from(col), i64::from(row), [0, 200, 0], 0.3);
            }
            draw_blobs(&mut canvas, &p.points, &p.labels, &p.blobs);
            self.png = Some((p.index, canvas.png()?));
        }
        Ok(self.png.as_ref().map(|(_, bytes)| bytes.clone()))
    }
}

/// The shared view.
pub struct View {
    /// Each sensor's, in source order.
    sensors: Vec<SensorView>,
    watched: Option<Instant>,
    /// The last step through the detector.
    last_stepped: Option<u32>,
    /// Counters and state.
    pub status: Status,
    /// Touches down (fused, with several sensors).
    pub touches: BTreeMap<u16, TouchView>,
}

impl View {
    /// An empty view of cameras of `cameras` pixels (one per sensor, in
    /// source order) whose depths are in units of the second of each.
    pub fn new(cameras: &[((u32, u32), f32)]) -> Self {
        Self {
            sensors: cameras
                .iter()
                .map(|&(size, unit)| SensorView::new(size, unit))
                .collect(),
            watched: None,
            last_stepped: None,
            status: Status::default(),
            touches: BTreeMap::new(),
        }
    }

    /// Whether a page looked recently (then pictures are worth drawing).
    fn watched(&self) -> bool {
        self.watched.is_some_and(|t| t.elapsed() < WATCHED)
    }

    /// Sensor `k` read frame `index`, stamped `t_us`: counted, timed and
    /// kept for the picture.
    pub fn frame_read(&mut self, k: usize, index: u32, t_us: u64, pixels: &[u16]) {
        let keep = self.watched();
        let Some(sensor) = self.sensors.get_mut(k) else {
            return;
        };
        sensor.frame_read(index, t_us, pixels, keep);
        self.status.frames += 1;
        if k == 0 {
            self.status.frame = index;
            self.status.fps = sensor.status.fps;
        }
    }

    /// Sensor `k`'s source could not read a frame.
    pub fn unreadable(&mut self, k: usize) {
        self.status.unreadable += 1;
        if let Some(s) = self.sensors.get_mut(k) {
            s.status.unreadable += 1;
        }
    }

    /// Sensor `k`'s source was lost.
    pub fn lost(&mut self, k: usize) {
        self.status.lost += 1;
        if let Some(s) = self.sensors.get_mut(k) {
            s.status.lost += 1;
        }
    }

    /// Sensor `k`'s source ended.
    pub fn ended(&mut self, k: usize) {
        if let Some(s) = self.sensors.get_mut(k) {
            s.status.ended = true;
        }
        self.status.ended = self.sensors.iter().all(|s| s.status.ended);
    }

    /// Each sensor's counters, in source order.
    pub fn sensors(&self) -> Vec<SensorStatus> {
        self.sensors.iter().map(|s| s.status.clone()).collect()
    }

    /// Makes each sensor's frame of the step `info` (if still kept) its
    /// picture, with what its detector saw in it when there is a
    /// calibration; without one, `info` is the one sensor `only`'s frame.
    pub fn draw(&mut self, info: FrameInfo, sensors: Option<&Sensors<'_>>, only: Option<usize>) {
        if !self.watched() {
            return;
        }
        for (k, view) in self.sensors.iter_mut().enumerate() {
            if only.is_some_and(|o| o != k) {
                continue;
            }
            let lateral = sensors
                .and_then(|s| s.detector(k))
                .and_then(|d| d.lateral());
            view.draw(info, lateral);
        }
        if let Some(first) = self.sensors.first() {
            self.status.picture = first.status.picture;
        }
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

    /// The zone of a guided calibration to tint in the first sensor's
    /// picture (none: none), when the detector has none; a change draws
    /// the picture again.
    pub fn set_guide_zone(&mut self, zone: Option<GuideZone>) {
        if let Some(first) = self.sensors.first_mut() {
            first.set_guide_zone(zone);
            self.status.zone_changes = first.status.zone_changes;
        }
    }

    /// Sensor `k`'s picture as PNG, drawn and encoded once per frame
    /// however many pages ask; asking marks the view watched.
    pub fn png(&mut self, k: usize) -> Result<Option<Vec<u8>>, EncodeError> {
        self.watched = Some(Instant::now());
        match self.sensors.get_mut(k) {
            Some(s) => s.png(),
            None => Ok(None),
        }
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
        let mut view = View::new(&[((4, 2), 1.0)]);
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
        let mut view = View::new(&[((4, 2), 1.0)]);
        let at = |index| FrameInfo {
            index,
            t_us: u64::from(index) * 33_333,
        };
        view.frame_read(0, 0, 0, &[800; 8]);
        view.draw(at(0), None, None);
        assert!(
            matches!(view.png(0), Ok(None)),
            "nobody asked: nothing drawn"
        );
        view.frame_read(0, 1, 33_333, &[800; 8]);
        view.draw(at(1), None, None);
        assert_eq!(view.status.picture, Some(1));
        let png = view.png(0).unwrap().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(view.status.frames, 2);
    }

    /// Two sensors: each keeps its own frames and picture, the first's
    /// frame and picture are the state's, the frames read are summed.
    #[test]
    fn each_sensor_has_its_picture() {
        let mut view = View::new(&[((4, 2), 1.0), ((2, 2), 1.0)]);
        view.touch_watch();
        view.frame_read(0, 7, 1_000, &[800; 8]);
        view.frame_read(1, 3, 5_000, &[900; 4]);
        view.frame_read(1, 4, 1_000 + 2 * SAME_STEP_US, &[900; 4]);
        view.draw(
            FrameInfo {
                index: 7,
                t_us: 1_000,
            },
            None,
            None,
        );
        let sensors = view.sensors();
        assert_eq!(sensors[0].picture, Some(7));
        assert_eq!(
            sensors[1].picture,
            Some(3),
            "the nearest in time of the step"
        );
        assert_eq!((sensors[1].frames, sensors[1].frame), (2, 4));
        assert_eq!((view.status.frames, view.status.frame), (3, 7));
        assert_eq!(view.status.picture, Some(7));
        assert!(view.png(1).unwrap().is_some());
        assert!(matches!(view.png(2), Ok(None)));
        view.ended(0);
        assert!(!view.status.ended);
        view.ended(1);
        assert!(view.status.ended);
    }

    #[test]
    fn a_guide_zone_is_the_band_above_l_and_follows_it() {
        let mut view = View::new(&[((4, 10), 1.0)]);
        view.set_guide_zone(Some(([[0.0, 5.0], [3.0, 8.0]], 2)));
        let zone = |view: &View| view.sensors[0].guide_zone.as_ref().map(|(_, c)| c.clone());
        let cells = &zone(&view).unwrap();
        assert_eq!(
            cells,
            &[
                (0, 5),
                (0, 4),
                (1, 6),
                (1, 5),
                (2, 7),
                (2, 6),
                (3, 8),
                (3, 7)
            ]
        );
        assert_eq!(view.status.zone_changes, 1);
        view.set_guide_zone(Some(([[0.0, 5.0], [3.0, 8.0]], 2)));
        assert_eq!(view.status.zone_changes, 1, "the same zone: no change");
        view.set_guide_zone(Some(([[0.0, 9.0], [3.0, 9.0]], 3)));
        assert_eq!(view.status.zone_changes, 2);
        assert_eq!(zone(&view).unwrap().len(), 12);
        view.set_guide_zone(None);
        assert!(zone(&view).is_none());
    }
}

//! The recording readers: arbitrary bytes as a frame PNG, as `camera.toml`,
//! as a fakenect PGM (and as `INDEX.txt`, `frames.csv`, `truth.jsonl`,
//! `targets.csv`), through `omnisurf_replay`'s readers. They read paths, so
//! each input is written into one scratch directory per process.
//!
//! The first byte chooses what the rest is; the second holds options (for a
//! PNG: recompute chunk CRCs, so that mutated chunks get past the CRC check
//! and reach the decoder; for a PGM: prepend a matching header).
//!
//! Must never panic, and must not allocate more than the camera's frame.
#![no_main]

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use omnisurf_replay::{
    read_camera, read_targets, read_truth, validate_camera, write_camera, write_png16, Fakenect,
    Recording, ReplaySource,
};

/// The file an input is, by its first byte (modulo the count).
const KINDS: u8 = 7;
const PNG: u8 = 0;
const CAMERA: u8 = 1;
const PGM: u8 = 2;
const INDEX: u8 = 3;
const FRAMES_CSV: u8 = 4;
const TRUTH: u8 = 5;
const TARGETS: u8 = 6;

/// Largest frame a fuzzed header may declare, pixels.
const MAX_PIXELS: u32 = 1 << 18;

fn scratch() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("omnisurf-fuzz-rec-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("scratch directory");
        dir
    })
}

fn camera_toml(w: u32, h: u32, unit: f32) -> String {
    format!(
        "[camera]\nwidth = {w}\nheight = {h}\nfx = 500.0\nfy = 500.0\ncx = {}\ncy = {}\ndepth_unit_mm = {unit:?}\n",
        w as f32 / 2.0,
        h as f32 / 2.0
    )
}

/// Recomputes every chunk's CRC in a PNG-shaped byte string.
fn fix_crcs(png: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= png.len() {
        let len = u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= png.len()) else {
            return;
        };
        let crc = crc32fast::hash(&png[at + 4..end]);
        png[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// Width and height from an IHDR at the usual place, if small enough.
fn ihdr_size(png: &[u8]) -> Option<(u32, u32)> {
    let be = |i: usize| Some(u32::from_be_bytes(png.get(i..i + 4)?.try_into().ok()?));
    let (w, h) = (be(16)?, be(20)?);
    (w > 0 && h > 0 && w <= 65535 && h <= 65535 && w.checked_mul(h)? <= MAX_PIXELS)
        .then_some((w, h))
}

fn reset(dir: &Path) {
    let _ = fs::remove_dir_all(dir);
    fs::create_dir_all(dir.join("frames")).expect("scratch frames directory");
}

/// Opens a recording and reads all it has, as `omnisurf run` would.
fn read_recording(dir: &Path) {
    let Ok(recording) = Recording::open(dir) else {
        return;
    };
    let mut buf = Vec::new();
    for i in 0..recording.len() {
        if recording.read_frame(i, &mut buf).is_ok() {
            assert_eq!(buf.len(), recording.camera().pixel_count());
        }
        let _ = recording.t_us(i);
    }
    let _ = recording.truth();
    let mut source = ReplaySource::new(recording, false);
    while let Some(next) = source.try_next() {
        if let Ok((frame, _)) = next {
            let _ = frame.raw(0, 0);
        }
    }
}

fn read_fakenect(dir: &Path) {
    let Ok(dump) = Fakenect::open(dir) else {
        return;
    };
    let mut buf = Vec::new();
    for i in 0..dump.len() {
        if dump.read_frame(i, &mut buf).is_ok() {
            assert_eq!(buf.len(), dump.camera().pixel_count());
        }
        let _ = dump.t_us(i);
    }
}

fuzz_target!(|data: &[u8]| {
    let [kind, options, rest @ ..] = data else {
        return;
    };
    let dir = scratch().join("rec");
    reset(&dir);
    let png_path = dir.join("frames").join("000000.png");
    match kind % KINDS {
        PNG => {
            let mut png = rest.to_vec();
            if options & 1 != 0 {
                fix_crcs(&mut png);
            }
            let (w, h) = ihdr_size(&png).unwrap_or((4, 3));
            fs::write(dir.join("camera.toml"), camera_toml(w, h, 1.0)).expect("write");
            fs::write(&png_path, &png).expect("write");
            read_recording(&dir);
        }
        CAMERA => {
            fs::write(dir.join("camera.toml"), rest).expect("write");
            let (w, h) = (u32::from(options % 8 + 1), u32::from(options / 32 + 1));
            let px: Vec<u16> = (0..w * h).map(|i| i as u16 * 100).collect();
            write_png16(&png_path, w, h, &px).expect("write png");
            if let Ok(camera) = read_camera(&dir.join("camera.toml")) {
                assert!(
                    validate_camera(&camera).is_ok(),
                    "a loaded camera does not validate"
                );
                let again = dir.join("again.toml");
                write_camera(&camera, &again).expect("save a loaded camera");
                assert_eq!(
                    read_camera(&again).ok(),
                    Some(camera),
                    "camera round trip"
                );
            }
            read_recording(&dir);
            // The same text as a fakenect dump's camera.toml.
            fs::write(dir.join("INDEX.txt"), "d-1.000000-1.pgm\n").expect("write");
            read_fakenect(&dir);
        }
        PGM => {
            let name = "d-1.5-100.pgm";
            fs::write(dir.join("INDEX.txt"), format!("{name}\n")).expect("write");
            let mut pgm = Vec::new();
            if options & 1 != 0 {
                let (w, h) = (
                    u32::from(options >> 4) + 1,
                    u32::from((options >> 1) & 7) + 1,
                );
                fs::write(dir.join("camera.toml"), camera_toml(w, h, 1.0)).expect("write");
                pgm.extend_from_slice(format!("P5 {w} {h} 65535\n").as_bytes());
            }
            pgm.extend_from_slice(rest);
            fs::write(dir.join(name), &pgm).expect("write");
            read_fakenect(&dir);
        }
        INDEX => {
            fs::write(dir.join("INDEX.txt"), rest).expect("write");
            fs::write(dir.join("camera.toml"), camera_toml(2, 2, 1.0)).expect("write");
            if let Ok(text) = std::str::from_utf8(rest) {
                // Give the first listed depth file contents, to read past open.
                if let Some(name) = text
                    .lines()
                    .map(str::trim)
                    .find(|l| l.starts_with("d-") && l.ends_with(".pgm") && !l.contains('/'))
                {
                    let mut pgm = b"P5 2 2 65535\n".to_vec();
                    pgm.extend_from_slice(&[1, 2, 3, 4, 5, 6, 0xff, 0x07]);
                    let _ = fs::write(dir.join(name), pgm);
                }
            }
            read_fakenect(&dir);
        }
        FRAMES_CSV => {
            fs::write(dir.join("camera.toml"), camera_toml(2, 2, 1.0)).expect("write");
            let n = usize::from(options % 4) + 1;
            for i in 0..n {
                let path = dir.join("frames").join(format!("{i:06}.png"));
                write_png16(&path, 2, 2, &[1, 2, 3, 4]).expect("write png");
            }
            fs::write(dir.join("frames.csv"), rest).expect("write");
            read_recording(&dir);
        }
        TRUTH => {
            let path = dir.join("truth.jsonl");
            fs::write(&path, rest).expect("write");
            let _ = read_truth(&path);
        }
        TARGETS => {
            let path = dir.join("targets.csv");
            fs::write(&path, rest).expect("write");
            let _ = read_targets(&path);
        }
        _ => unreachable!(),
    }
});

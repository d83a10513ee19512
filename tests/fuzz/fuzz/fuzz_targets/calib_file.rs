//! The calibration file loader: arbitrary text through
//! `omnisurf_calib::calib_file::CalibrationFile::load` (which takes a path, so the
//! text goes through one temporary file per process), and the same parse
//! step by hand (`toml::from_str` then `SensorCalibration::to_core`).
//!
//! Must never panic; a file that loads must build a pipeline for every
//! sensor, and must load again after being saved.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use omnisurf_calib::calib_file::CalibrationFile;
use omnisurf_core::pipeline::Pipeline;

fn scratch() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("omnisurf-fuzz-calib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch directory");
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let path = scratch().join("calibration.toml");
    std::fs::write(&path, data).expect("write scratch file");
    let loaded = CalibrationFile::load(&path);

    // The parse step by hand: it must agree with `load` on what is usable.
    let by_hand = std::str::from_utf8(data)
        .ok()
        .and_then(|text| toml::from_str::<CalibrationFile>(text).ok())
        .filter(|f| f.version == omnisurf_calib::calib_file::VERSION && !f.sensor.is_empty())
        .filter(|f| f.sensor.iter().all(|s| s.to_lateral_core().is_ok()));
    assert_eq!(
        loaded.is_ok(),
        by_hand.is_some(),
        "load and parse disagree: {loaded:?}"
    );

    let Ok(file) = loaded else {
        return;
    };
    for s in &file.sensor {
        let calib = s.to_lateral_core().expect("checked by load");
        assert!(
            Pipeline::<64, 8, 4, 16>::new(calib, s.id).is_ok(),
            "a calibration that loads is refused by the pipeline"
        );
    }
    let again = scratch().join("saved.toml");
    file.save(&again).expect("save a loaded file");
    if let Err(e) = CalibrationFile::load(&again) {
        panic!("a saved file does not load again: {e}");
    }
});

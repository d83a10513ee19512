//! Replays the checked-in seeds and every saved crash (`regressions/`)
//! through the `pipeline` case without libFuzzer, on stable, in the
//! workspace's tests. A crash found by fuzzing is saved as
//! `regressions/<target>/<name>` and stays here as a regression test once
//! fixed; `tests/fuzz.sh` also runs it under the fuzz build, where overflow
//! checks and AddressSanitizer are on.

use std::path::Path;

fn inputs(dir: &str) -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_none_or(|x| x != "md"))
        .collect();
    paths.sort();
    paths
}

#[test]
fn pipeline_seeds_make_events_and_keep_the_invariants() {
    let seeds = inputs("seeds/pipeline");
    assert!(!seeds.is_empty());
    for path in seeds {
        let data = std::fs::read(&path).unwrap();
        assert!(
            omnisurf_fuzz::pipeline_case(&data) > 0,
            "{}",
            path.display()
        );
    }
}

#[test]
fn pipeline_regressions_do_not_panic() {
    for path in inputs("regressions/pipeline") {
        let data = std::fs::read(&path).unwrap();
        omnisurf_fuzz::pipeline_case(&data);
    }
}

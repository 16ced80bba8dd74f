//! The rerun sink: both sinks at once write their files and the rrd's contents are checked from Python
//! (`tests/test_logs.py`, with rerun-sdk's `RrdReader`). Here: an unwritable `.rrd` path is a typed error that
//! names the file, an episode is on disk once it ends, and finishing twice is harmless.
#![cfg(feature = "rerun")]
#![allow(clippy::unwrap_used)]

use quadgym_baselines::{ControllerConfig, run::run_episode};
use quadgym_env_core::Scenario;
use quadgym_logs::{EpisodeMeta, Error, Recorder, RecorderConfig};

fn short_trace() -> quadgym_baselines::run::Trace {
    let scenario = Scenario {
        duration_secs: 1.0,
        ..Scenario::paper_a()
    };
    run_episode(
        &scenario,
        &ControllerConfig::by_name("af-pd-smc", 0.02).unwrap(),
        0,
    )
    .unwrap()
}

#[test]
fn both_sinks_write_their_files() {
    let dir = std::env::temp_dir().join(format!("quadgym-rrd-{}", std::process::id()));
    let config = RecorderConfig {
        mcap: Some(dir.join("run.mcap")),
        rrd: Some(dir.join("run.rrd")),
        ..RecorderConfig::default()
    };
    let mut rec = Recorder::new(&config, 0.001).unwrap();
    let trace = short_trace();
    trace.record(&mut rec, &EpisodeMeta::default()).unwrap();
    let after_one = std::fs::metadata(dir.join("run.rrd")).unwrap().len();
    assert!(
        after_one > 1000,
        "the first episode is flushed at its end: {after_one} bytes"
    );
    trace.record(&mut rec, &EpisodeMeta::default()).unwrap();
    rec.finish().unwrap();
    rec.finish().unwrap();
    let total = std::fs::metadata(dir.join("run.rrd")).unwrap().len();
    assert!(
        total > after_one,
        "the second episode and the footer follow"
    );
    assert!(!rec.is_active());
}

#[test]
fn an_unwritable_rrd_path_is_a_typed_error_naming_it() {
    let bad = std::path::PathBuf::from("/proc/quadgym-no-such-dir/run.rrd");
    let err = Recorder::new(
        &RecorderConfig {
            rrd: Some(bad),
            ..RecorderConfig::default()
        },
        0.001,
    )
    .unwrap_err();
    match &err {
        Error::Io { path, .. } => assert!(path.contains("quadgym-no-such-dir"), "{err}"),
        other => panic!("expected Error::Io, got {other:?}"),
    }
    assert!(
        err.to_string()
            .contains("/proc/quadgym-no-such-dir/run.rrd")
    );
}

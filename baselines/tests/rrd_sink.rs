//! The rerun sink and the rrd reader: both sinks at once write their files (their contents are checked from
//! Python, `tests/test_recording.py`, also against rerun-sdk's `RrdReader`). Here: an unwritable or full `.rrd`
//! path is a typed error that names the file, an episode is on disk once it ends, finishing twice is harmless,
//! the footer is kept up to its episode limit, and `read_rrd` reads whole and cut files back.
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

/// Whether the file ends with rerun 0.36's footer: walking the messages after the 12-byte file header (each a
/// 16-byte header of kind and length, u64 LE, then the content) meets an `End` message (kind 0).
fn has_footer(path: &std::path::Path) -> bool {
    let data = std::fs::read(path).unwrap();
    let word = |at: usize| u64::from_le_bytes(data[at..at + 8].try_into().unwrap());
    let mut at = 12;
    while at + 16 <= data.len() {
        if word(at) == 0 {
            return true;
        }
        at += 16 + usize::try_from(word(at + 8)).unwrap();
    }
    false
}

#[test]
fn the_rrd_footer_is_kept_up_to_its_episode_limit_and_dropped_past_it() {
    let dir = std::env::temp_dir().join(format!("quadgym-rrd-footer-{}", std::process::id()));
    let trace = short_trace();
    for (episodes, limit, footer) in [(2, 2, true), (3, 2, false), (1, 0, false), (3, 1000, true)] {
        let path = dir.join(format!("run-{episodes}-{limit}.rrd"));
        let mut rec = Recorder::new(
            &RecorderConfig {
                rrd: Some(path.clone()),
                rrd_footer_max_episodes: limit,
                ..RecorderConfig::default()
            },
            0.001,
        )
        .unwrap();
        for _ in 0..episodes {
            trace.record(&mut rec, &EpisodeMeta::default()).unwrap();
        }
        rec.finish().unwrap();
        assert_eq!(
            has_footer(&path),
            footer,
            "{episodes} episodes with a limit of {limit}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_rrd_file_on_a_full_disk_is_an_error_naming_it_and_the_os_reason() {
    let full = std::path::Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let mut rec = Recorder::new(
        &RecorderConfig {
            rrd: Some(full.to_path_buf()),
            ..RecorderConfig::default()
        },
        0.001,
    );
    // The 12-byte file header is written when the file opens, so the disk may refuse it already.
    let err = match rec.as_mut() {
        Ok(rec) => short_trace()
            .record(rec, &EpisodeMeta::default())
            .and_then(|()| rec.finish())
            .unwrap_err(),
        Err(e) => e.clone(),
    };
    let text = err.to_string();
    assert!(
        text.contains("/dev/full") && text.contains("No space left"),
        "{text}"
    );
}

#[test]
fn read_rrd_gives_back_every_episode_in_columns_and_names_a_bad_file() {
    use quadgym_logs::{Column, read_rrd};
    let dir = std::env::temp_dir().join(format!("quadgym-rrd-read-{}", std::process::id()));
    let path = dir.join("run.rrd");
    let trace = short_trace();
    let mut rec = Recorder::new(
        &RecorderConfig {
            rrd: Some(path.clone()),
            ..RecorderConfig::default()
        },
        0.001,
    )
    .unwrap();
    trace.record(&mut rec, &EpisodeMeta::default()).unwrap();
    let one_episode = std::fs::metadata(&path).unwrap().len();
    trace.record(&mut rec, &EpisodeMeta::default()).unwrap();
    rec.finish().unwrap();

    let contents = read_rrd(&path).unwrap();
    let ids: Vec<&str> = contents.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(ids, ["quadgym/episode-0", "quadgym/episode-1"]);
    let errors = &contents[0].1["/errors"];
    let steps = &errors.timelines["step"];
    assert_eq!(steps.len(), 100, "1 s logged at 100 Hz");
    assert!(
        steps.windows(2).all(|w| w[1] == w[0] + 10),
        "every 10th 1 kHz step"
    );
    match &errors.components["Scalars:scalars"] {
        Column::Dense { shape, values } => {
            assert_eq!(shape, &[100, 3]);
            assert!(values.iter().all(|v| v.is_finite()));
        }
        Column::Ragged(_) => panic!("the errors have three values per row"),
    }
    assert!(
        matches!(
            &contents[0].1["/world/trails/body"].components["LineStrips3D:strips"],
            Column::Ragged(rows) if rows.len() == 10
        ),
        "the trails grow: rows of different lengths"
    );

    // Cut inside the second episode: the first comes back whole.
    let data = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &data[..usize::try_from(one_episode).unwrap() + 100]).unwrap();
    let contents = read_rrd(&cut).unwrap();
    assert_eq!(contents[0].1["/errors"].timelines["step"].len(), 100);

    // Cut inside the file header (a writer killed at once): nothing yet, no error.
    for len in [0, 3, 4, 11] {
        std::fs::write(&cut, &data[..len]).unwrap();
        assert!(read_rrd(&cut).unwrap().is_empty(), "cut at {len}");
    }

    // Not an rrd file, and a missing one: errors naming the file.
    let text = dir.join("not.rrd");
    std::fs::write(&text, b"this is not an rrd file").unwrap();
    for bad in [text, dir.join("missing.rrd")] {
        let err = read_rrd(&bad).unwrap_err();
        assert!(
            matches!(&err, Error::Unreadable { path, .. } if path == &bad.display().to_string()),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

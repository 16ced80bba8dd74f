//! MCAP round trip: a recorded episode read back with the `mcap` crate has one message per logged step on each
//! channel (two on `/tf`), log times that never decrease per channel (and strictly increase on all but `/tf`),
//! Foxglove's exact schema names with `protobuf` encodings, messages that decode with the descriptors the file
//! carries, the `world` → `body` frame chain the 3D panel needs, and the simulation's own values, with each chunk
//! compression (zstd, lz4, none). An unwritable path is a typed error.
#![cfg(feature = "foxglove")]
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use std::collections::BTreeMap;

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, Value};

use quadgym_baselines::{ControllerConfig, run::run_episode};
use quadgym_env_core::Scenario;
use quadgym_logs::{EpisodeMeta, Error, McapCompression, Recorder, RecorderConfig};

#[test]
fn recorded_episodes_read_back_exactly() {
    for compression in [
        McapCompression::Zstd,
        McapCompression::Lz4,
        McapCompression::None,
    ] {
        read_back(compression);
    }
}

fn read_back(compression: McapCompression) {
    let dir = std::env::temp_dir().join(format!(
        "quadgym-logs-{}-{}",
        std::process::id(),
        compression.name()
    ));
    let path = dir.join("two.mcap");
    let scenario = Scenario {
        duration_secs: 3.0,
        ..Scenario::paper_b()
    };
    let trace = run_episode(
        &scenario,
        &ControllerConfig::by_name("af-pd-smc", 0.02).unwrap(),
        0,
    )
    .unwrap();
    let mut rec = Recorder::new(
        &RecorderConfig {
            mcap: Some(path.clone()),
            mcap_compression: compression,
            ..RecorderConfig::default()
        },
        0.001,
    )
    .unwrap();
    assert_eq!(rec.every(), 10, "100 Hz logging of 1 kHz control");
    let meta = EpisodeMeta {
        scenario_toml: scenario.to_toml_string().unwrap(),
        ..EpisodeMeta::default()
    };
    trace.record(&mut rec, &meta).unwrap();
    trace.record(&mut rec, &meta).unwrap();
    rec.finish().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let mut descriptors: BTreeMap<String, MessageDescriptor> = BTreeMap::new();
    let mut xs = Vec::new();
    let mut children = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "protobuf");
        assert_eq!(m.channel.message_encoding, "protobuf");
        let expected_schema = match topic.as_str() {
            "/tf" => "foxglove.FrameTransform",
            "/scene" => "foxglove.SceneUpdate",
            "/quadgym/state" => "quadgym.State",
            other => panic!("unexpected topic {other}"),
        };
        assert_eq!(schema.name, expected_schema);
        let descriptor = descriptors.entry(topic.clone()).or_insert_with(|| {
            DescriptorPool::decode(schema.data.as_ref())
                .unwrap()
                .get_message_by_name(&schema.name)
                .unwrap_or_else(|| panic!("{} is not in its own descriptor set", schema.name))
        });
        let decoded = DynamicMessage::decode(descriptor.clone(), m.data.as_ref()).unwrap();
        let prev = last_time.insert(topic.clone(), m.log_time);
        if let Some(p) = prev {
            // /tf carries two transforms per step with the same stamp; everything else strictly increases.
            assert!(
                m.log_time > p || (topic == "/tf" && m.log_time == p),
                "{topic}: {} after {p}",
                m.log_time
            );
        }
        *counts.entry(topic.clone()).or_default() += 1;
        let field = |name: &str| decoded.get_field_by_name(name).unwrap().into_owned();
        match topic.as_str() {
            "/quadgym/state" => {
                let (Value::U64(episode), Value::U64(step), Value::F64(x)) =
                    (field("episode"), field("step"), field("x"))
                else {
                    panic!("quadgym.State fields have the wrong types: {decoded:?}");
                };
                xs.push((episode, step, x));
            }
            "/tf" => {
                let (Value::String(parent), Value::String(child)) =
                    (field("parent_frame_id"), field("child_frame_id"))
                else {
                    panic!("frame ids are not strings: {decoded:?}");
                };
                *children.entry((parent, child)).or_insert(0) += 1;
            }
            _ => {}
        }
    }
    // The 3D panel follows `body`: it must hang off `world`, once per logged step.
    let per_episode = trace.len().div_ceil(10);
    assert_eq!(
        children.get(&("world".to_string(), "body".to_string())),
        Some(&(2 * per_episode))
    );
    assert_eq!(
        children.get(&("world".to_string(), "reference".to_string())),
        Some(&(2 * per_episode))
    );
    assert_eq!(counts["/quadgym/state"], 2 * per_episode);
    assert_eq!(counts["/scene"], 2 * per_episode);
    assert_eq!(counts["/tf"], 4 * per_episode);
    for (episode, step, x) in xs {
        assert!(episode == 0 || episode == 1);
        assert_eq!(
            x, trace.state[step as usize].position_in_world_m[0],
            "values are the simulation's own"
        );
    }
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(
        summary.attachment_indexes.len(),
        2,
        "one scenario TOML per episode"
    );
    assert_eq!(
        summary.metadata_indexes.len(),
        2,
        "one metadata record per episode"
    );
    // Every chunk carries the chosen compression (MCAP names no compression with the empty string).
    let expected = match compression {
        McapCompression::None => "",
        other => other.name(),
    };
    assert!(!summary.chunk_indexes.is_empty());
    for chunk in &summary.chunk_indexes {
        assert_eq!(chunk.compression, expected);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unwritable_path_is_a_clear_error() {
    let err = Recorder::new(
        &RecorderConfig {
            mcap: Some("/proc/quadgym-cannot-write/run.mcap".into()),
            ..RecorderConfig::default()
        },
        0.001,
    )
    .unwrap_err();
    assert!(
        matches!(&err, Error::Io { path, .. } if path.contains("quadgym-cannot-write")),
        "{err}"
    );
}

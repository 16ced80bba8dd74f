//! The MCAP sink: zstd chunks, Foxglove's well-known JSON-schema messages, one file per run.
//!
//! **Channels** (all `json` messages with `jsonschema` schemas):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | world → `body` and world → `reference`, one message each per logged step |
//! | `/scene` | `foxglove.SceneUpdate` | entity `quadrotor` in frame `body` (a 0.46 × 0.46 × 0.08 m box and a thrust arrow scaled by u3 / m g) every logged step; entity `trails` in `world` (the body's and the reference's paths at 10 Hz) every 100th logged step |
//! | `/quadgym/state` | `quadgym.State` | episode, step, sim_time, position, attitude, desired attitude, velocity, rates, errors, u3..u6, per-channel s / k_p / k_d, wind force, reward terms |
//!
//! **Episodes** are told apart by the `episode` field, by a metadata record `episode-<i>` (scenario, seed,
//! controller, crate version) and an attachment `episode-<i>/scenario.toml`. Log times are nanoseconds of a
//! run clock: each episode starts 1 s after the previous one ended, so times never decrease within a channel
//! across the whole file (`/tf` writes two transforms per step with one time, so they are not strictly
//! increasing); `sim_time` is the episode's own clock.
//!
//! **Crash safety.** The current chunk is closed and the file flushed at every episode end, so after a SIGKILL
//! every finished episode is in complete chunks (readable by a non-seeking reader). The sink finishes the file
//! (summary and footer) on [`McapSink::finish`] and on drop. After an I/O error the sink closes itself: later
//! calls return [`Error::Closed`] and what was already written stays valid up to the last flushed chunk.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::record::{EpisodeMeta, StepRecord, rotation_world_from_body};

/// Schema names, exactly as Foxglove expects them.
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
/// See [`FRAME_TRANSFORM`].
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// The project's per-step schema.
pub const STATE: &str = "quadgym.State";

const GAP_BETWEEN_EPISODES_NS: u64 = 1_000_000_000;
/// At most this many points per trail (older points are dropped).
const TRAIL_POINTS: usize = 2000;
/// A trail point is kept every this many logged steps (10 Hz at the default 100 Hz logging).
const TRAIL_EVERY: u64 = 10;
/// The trails entity is re-sent every this many logged steps (1 Hz at 100 Hz logging); the body every step.
const TRAILS_SEND_EVERY: u64 = 100;

fn vec3_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

fn pose_schema() -> Value {
    json!({"type": "object", "properties": {
        "position": vec3_schema(),
        "orientation": {"type": "object", "properties": {
            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}}})
}

fn frame_transform_schema() -> Value {
    json!({"title": FRAME_TRANSFORM, "type": "object", "properties": {
        "timestamp": time_schema(),
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": vec3_schema(),
        "rotation": pose_schema()["properties"]["orientation"]}})
}

fn scene_update_schema() -> Value {
    let color = json!({"type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    json!({"title": SCENE_UPDATE, "type": "object", "properties": {
        "deletions": {"type": "array"},
        "entities": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": time_schema(), "frame_id": {"type": "string"}, "id": {"type": "string"},
            "lifetime": time_schema(), "frame_locked": {"type": "boolean"}, "metadata": {"type": "array"},
            "arrows": {"type": "array", "items": {"type": "object", "properties": {
                "pose": pose_schema(), "shaft_length": {"type": "number"}, "shaft_diameter": {"type": "number"},
                "head_length": {"type": "number"}, "head_diameter": {"type": "number"}, "color": color}}},
            "cubes": {"type": "array", "items": {"type": "object", "properties": {
                "pose": pose_schema(), "size": vec3_schema(), "color": color}}},
            "lines": {"type": "array", "items": {"type": "object", "properties": {
                "type": {"type": "integer"}, "pose": pose_schema(), "thickness": {"type": "number"},
                "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": vec3_schema()},
                "color": color, "colors": {"type": "array"}, "indices": {"type": "array"}}}},
            "spheres": {"type": "array"}, "cylinders": {"type": "array"}, "triangles": {"type": "array"},
            "texts": {"type": "array"}, "models": {"type": "array"}}}}}})
}

/// The names of the numeric fields of `quadgym.State`, in order.
pub const STATE_FIELDS: [&str; 47] = [
    "episode",
    "step",
    "sim_time",
    "x",
    "y",
    "z",
    "theta",
    "phi",
    "psi",
    "theta_d",
    "phi_d",
    "psi_d",
    "vx",
    "vy",
    "vz",
    "theta_rate",
    "phi_rate",
    "psi_rate",
    "x_ref",
    "y_ref",
    "z_ref",
    "e_x",
    "e_y",
    "e_z",
    "u3",
    "u4",
    "u5",
    "u6",
    "s_x",
    "s_y",
    "s_z",
    "s_theta",
    "s_phi",
    "s_psi",
    "kp_x",
    "kp_z",
    "kp_theta",
    "kd_x",
    "kd_z",
    "kd_theta",
    "wind_x",
    "wind_y",
    "wind_z",
    "reward_tracking",
    "reward_effort",
    "reward_smoothness",
    "reward_alive",
];

fn state_schema() -> Value {
    let mut props = serde_json::Map::new();
    for f in STATE_FIELDS {
        props.insert(f.into(), json!({"type": "number"}));
    }
    props.insert("reward_crash".into(), json!({"type": "number"}));
    json!({"title": STATE, "type": "object", "properties": props})
}

/// Appends `v` as a JSON number (shortest round-trip form, always with a fraction or exponent so readers
/// see a float), or `null` if not finite. `ryu` is several times faster than `Display` here, and float
/// formatting is most of the writer's cost.
fn num(out: &mut String, v: f64) {
    if v.is_finite() {
        out.push_str(ryu::Buffer::new().format_finite(v));
    } else {
        out.push_str("null");
    }
}

fn push_time(out: &mut String, ns: u64) {
    use std::fmt::Write as _;
    let _ = write!(
        out,
        "{{\"sec\":{},\"nsec\":{}}}",
        ns / 1_000_000_000,
        ns % 1_000_000_000
    );
}

fn push_v3(out: &mut String, p: [f64; 3]) {
    out.push_str("{\"x\":");
    num(out, p[0]);
    out.push_str(",\"y\":");
    num(out, p[1]);
    out.push_str(",\"z\":");
    num(out, p[2]);
    out.push('}');
}

fn frame_transform_json(ns: u64, child: &str, t: [f64; 3], q: [f64; 4]) -> Vec<u8> {
    let mut o = String::with_capacity(220);
    o.push_str("{\"timestamp\":");
    push_time(&mut o, ns);
    o.push_str(",\"parent_frame_id\":\"world\",\"child_frame_id\":\"");
    o.push_str(child);
    o.push_str("\",\"translation\":");
    push_v3(&mut o, t);
    o.push_str(",\"rotation\":{\"x\":");
    num(&mut o, q[0]);
    o.push_str(",\"y\":");
    num(&mut o, q[1]);
    o.push_str(",\"z\":");
    num(&mut o, q[2]);
    o.push_str(",\"w\":");
    num(&mut o, q[3]);
    o.push_str("}}");
    o.into_bytes()
}

/// A `foxglove.LinePrimitive` line strip (in its entity's frame) through `pts`, written directly: the trails
/// are the longest messages, and a `serde_json::Value` tree of them cost more than all other messages together.
fn push_line(out: &mut String, pts: &[[f64; 3]], color: &str) {
    out.push_str(concat!(
        "{\"type\":0,\"pose\":{\"position\":{\"x\":0,\"y\":0,\"z\":0},",
        "\"orientation\":{\"x\":0,\"y\":0,\"z\":0,\"w\":1}},",
        "\"thickness\":2,\"scale_invariant\":true,\"points\":["
    ));
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        push_v3(out, *p);
    }
    out.push_str("],\"color\":");
    out.push_str(color);
    out.push_str(",\"colors\":[],\"indices\":[]}");
}

struct Open {
    writer: Writer<BufWriter<File>>,
    tf: u16,
    scene: u16,
    state: u16,
    sequence: u32,
    episode: u64,
    episode_start_ns: u64,
    last_ns: u64,
    trail_body: Vec<[f64; 3]>,
    trail_reference: Vec<[f64; 3]>,
    hover_thrust_n: f64,
    logged_in_episode: u64,
}

/// An MCAP file being written.
pub struct McapSink {
    path: PathBuf,
    open: Option<Open>,
    finished: bool,
}

impl std::fmt::Debug for McapSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapSink")
            .field("path", &self.path)
            .field("open", &self.open.is_some())
            .finish_non_exhaustive()
    }
}

impl McapSink {
    /// Creates (truncates) the file and writes the schemas and channels.
    ///
    /// # Errors
    /// [`Error::Io`] naming the path if it cannot be created.
    pub fn create(path: &Path) -> Result<Self> {
        let io = |e: &dyn std::fmt::Display| Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(&e))?;
        }
        let file = File::create(path).map_err(|e| io(&e))?;
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // Level 1: JSON compresses well even at the fastest level, and compression dominates the write cost.
            .compression_level(1)
            .profile("")
            .library(concat!("quadgym-logs ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| io(&e))?;
        let mut add = |name: &str,
                       topic: &str,
                       schema: &Value|
         -> std::result::Result<u16, mcap::McapError> {
            let data = serde_json::to_vec(schema).unwrap_or_default();
            let schema_id = writer.add_schema(name, "jsonschema", &data)?;
            writer.add_channel(schema_id, topic, "json", &BTreeMap::new())
        };
        let tf = add(FRAME_TRANSFORM, "/tf", &frame_transform_schema()).map_err(|e| io(&e))?;
        let scene = add(SCENE_UPDATE, "/scene", &scene_update_schema()).map_err(|e| io(&e))?;
        let state = add(STATE, "/quadgym/state", &state_schema()).map_err(|e| io(&e))?;
        writer.flush().map_err(|e| io(&e))?;
        Ok(Self {
            path: path.to_path_buf(),
            open: Some(Open {
                writer,
                tf,
                scene,
                state,
                sequence: 0,
                episode: 0,
                episode_start_ns: 0,
                last_ns: 0,
                trail_body: Vec::new(),
                trail_reference: Vec::new(),
                hover_thrust_n: 14.715,
                logged_in_episode: 0,
            }),
            finished: false,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn with_open<T>(
        &mut self,
        f: impl FnOnce(&mut Open) -> std::result::Result<T, String>,
    ) -> Result<T> {
        let Some(open) = self.open.as_mut() else {
            return Err(Error::Closed {
                path: self.path.display().to_string(),
            });
        };
        match f(open) {
            Ok(v) => Ok(v),
            Err(message) => {
                // Keep what is on disk: drop the writer without finishing (no more writes to a failing file).
                self.open = None;
                Err(Error::Io {
                    path: self.path.display().to_string(),
                    message,
                })
            }
        }
    }

    /// Starts an episode: writes its metadata record and scenario attachment.
    ///
    /// # Errors
    /// [`Error::Io`] / [`Error::Closed`].
    pub fn begin_episode(&mut self, meta: &EpisodeMeta, hover_thrust_n: f64) -> Result<()> {
        self.with_open(|o| {
            o.episode_start_ns = if o.sequence == 0 {
                0
            } else {
                o.last_ns + GAP_BETWEEN_EPISODES_NS
            };
            let name = format!("episode-{}", o.episode);
            let mut metadata = BTreeMap::new();
            metadata.insert("episode".into(), o.episode.to_string());
            metadata.insert("scenario".into(), meta.scenario.clone());
            metadata.insert("seed".into(), meta.seed.to_string());
            metadata.insert("controller".into(), meta.controller.clone());
            metadata.insert("crate_version".into(), env!("CARGO_PKG_VERSION").into());
            metadata.insert("start_log_time_ns".into(), o.episode_start_ns.to_string());
            o.writer
                .write_metadata(&Metadata {
                    name: name.clone(),
                    metadata,
                })
                .map_err(|e| e.to_string())?;
            o.writer
                .attach(&Attachment {
                    log_time: o.episode_start_ns,
                    create_time: o.episode_start_ns,
                    name: format!("{name}/scenario.toml"),
                    media_type: "application/toml".into(),
                    data: std::borrow::Cow::Borrowed(meta.scenario_toml.as_bytes()),
                })
                .map_err(|e| e.to_string())?;
            o.trail_body.clear();
            o.trail_reference.clear();
            o.hover_thrust_n = hover_thrust_n;
            o.logged_in_episode = 0;
            Ok(())
        })
    }

    /// Writes one step (three channels).
    ///
    /// # Errors
    /// [`Error::Io`] / [`Error::Closed`].
    pub fn record(&mut self, r: &StepRecord) -> Result<()> {
        // Nanoseconds of simulated time; episodes are far shorter than the 584 years a u64 holds.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let sim_ns = (r.sim_time_secs.max(0.0) * 1e9).round() as u64;
        let (ts_ns, episode, hover) = match &self.open {
            Some(o) => (o.episode_start_ns + sim_ns, o.episode, o.hover_thrust_n),
            None => {
                return Err(Error::Closed {
                    path: self.path.display().to_string(),
                });
            }
        };
        let s = &r.state;
        let q = rotation_world_from_body(s.attitude_rad);
        let tf_body =
            frame_transform_json(ts_ns, "body", s.position_in_world_m, [q.i, q.j, q.k, q.w]);
        let tf_ref = frame_transform_json(
            ts_ns,
            "reference",
            r.reference.position_in_world_m,
            [0.0, 0.0, 0.0, 1.0],
        );
        let internals = r.internals.unwrap_or_default();
        let ch = |c: usize| internals.channels[c];
        let terms = r.reward_terms.unwrap_or_default();
        let e = |a: usize| r.reference.position_in_world_m[a] - s.position_in_world_m[a];
        let values: [f64; 47] = [
            episode as f64,
            r.step as f64,
            r.sim_time_secs,
            s.position_in_world_m[0],
            s.position_in_world_m[1],
            s.position_in_world_m[2],
            s.attitude_rad[0],
            s.attitude_rad[1],
            s.attitude_rad[2],
            internals.pitch_desired_rad,
            internals.roll_desired_rad,
            r.reference.yaw_rad,
            s.velocity_in_world_mps[0],
            s.velocity_in_world_mps[1],
            s.velocity_in_world_mps[2],
            s.attitude_rate_radps[0],
            s.attitude_rate_radps[1],
            s.attitude_rate_radps[2],
            r.reference.position_in_world_m[0],
            r.reference.position_in_world_m[1],
            r.reference.position_in_world_m[2],
            e(0),
            e(1),
            e(2),
            r.input[0],
            r.input[1],
            r.input[2],
            r.input[3],
            ch(0).surface,
            ch(1).surface,
            ch(2).surface,
            ch(3).surface,
            ch(4).surface,
            ch(5).surface,
            ch(0).kp,
            ch(2).kp,
            ch(3).kp,
            ch(0).kd,
            ch(2).kd,
            ch(3).kd,
            r.wind_force_in_world_n[0],
            r.wind_force_in_world_n[1],
            r.wind_force_in_world_n[2],
            terms.tracking,
            terms.effort,
            terms.smoothness,
            terms.alive,
        ];
        let mut state = String::with_capacity(1200);
        state.push('{');
        for (k, v) in STATE_FIELDS.iter().zip(values) {
            state.push('"');
            state.push_str(k);
            state.push_str("\":");
            num(&mut state, v);
            state.push(',');
        }
        state.push_str("\"reward_crash\":");
        num(&mut state, terms.crash);
        state.push('}');
        let state = state.into_bytes();
        self.with_open(|o| {
            let n = o.logged_in_episode;
            o.logged_in_episode += 1;
            if n % TRAIL_EVERY == 0 {
                o.trail_body.push(s.position_in_world_m);
                o.trail_reference.push(r.reference.position_in_world_m);
                for trail in [&mut o.trail_body, &mut o.trail_reference] {
                    if trail.len() > TRAIL_POINTS {
                        trail.drain(..trail.len() - TRAIL_POINTS);
                    }
                }
            }
            // Everything but the time stamp and the arrow length is constant; write it directly (json! trees
            // cost more than the rest of the step). The arrow points along body +z: Foxglove arrows point along
            // their pose's +x, so the pose turns −90° about y.
            let mut body = String::with_capacity(700);
            body.push_str("{\"timestamp\":");
            push_time(&mut body, ts_ns);
            body.push_str(concat!(
                ",\"frame_id\":\"body\",\"id\":\"quadrotor\",\"lifetime\":{\"sec\":0,\"nsec\":0},",
                "\"frame_locked\":true,\"metadata\":[],",
                "\"cubes\":[{\"pose\":{\"position\":{\"x\":0,\"y\":0,\"z\":0},",
                "\"orientation\":{\"x\":0,\"y\":0,\"z\":0,\"w\":1}},",
                "\"size\":{\"x\":0.46,\"y\":0.46,\"z\":0.08},\"color\":{\"r\":0.2,\"g\":0.4,\"b\":0.9,\"a\":0.9}}],",
                "\"arrows\":[{\"pose\":{\"position\":{\"x\":0,\"y\":0,\"z\":0},",
                "\"orientation\":{\"x\":0,\"y\":-0.7071067811865476,\"z\":0,\"w\":0.7071067811865476}},",
                "\"shaft_length\":"
            ));
            num(&mut body, 0.3 * r.input[0] / hover.max(1e-9));
            body.push_str(concat!(
                ",\"shaft_diameter\":0.02,\"head_length\":0.06,\"head_diameter\":0.05,",
                "\"color\":{\"r\":1,\"g\":0.5,\"b\":0,\"a\":1}}],",
                "\"lines\":[],\"spheres\":[],\"cylinders\":[],\"triangles\":[],\"texts\":[],\"models\":[]}"
            ));
            let mut scene = String::with_capacity(800);
            scene.push_str("{\"deletions\":[],\"entities\":[");
            scene.push_str(&body);
            if n % TRAILS_SEND_EVERY == 0 {
                scene.push_str(",{\"timestamp\":");
                push_time(&mut scene, ts_ns);
                scene.push_str(concat!(
                    ",\"frame_id\":\"world\",\"id\":\"trails\",\"lifetime\":{\"sec\":0,\"nsec\":0},",
                    "\"frame_locked\":false,\"metadata\":[],\"lines\":["
                ));
                push_line(&mut scene, &o.trail_body, "{\"r\":0.1,\"g\":0.7,\"b\":0.2,\"a\":1}");
                scene.push(',');
                push_line(&mut scene, &o.trail_reference, "{\"r\":0.1,\"g\":0.1,\"b\":0.1,\"a\":1}");
                scene.push_str(concat!(
                    "],\"cubes\":[],\"arrows\":[],\"spheres\":[],\"cylinders\":[],\"triangles\":[],",
                    "\"texts\":[],\"models\":[]}"
                ));
            }
            scene.push_str("]}");
            let scene = scene.into_bytes();
            for (channel, data) in [(o.tf, &tf_body), (o.tf, &tf_ref), (o.scene, &scene), (o.state, &state)] {
                let header = MessageHeader {
                    channel_id: channel,
                    sequence: o.sequence,
                    log_time: ts_ns,
                    publish_time: ts_ns,
                };
                o.writer.write_to_known_channel(&header, data).map_err(|e| e.to_string())?;
                o.sequence = o.sequence.wrapping_add(1);
            }
            o.last_ns = ts_ns;
            Ok(())
        })
    }

    /// Ends the episode: closes the chunk and flushes the file to the OS.
    ///
    /// # Errors
    /// [`Error::Io`] / [`Error::Closed`].
    pub fn end_episode(&mut self) -> Result<()> {
        self.with_open(|o| {
            o.episode += 1;
            o.writer.flush().map_err(|e| e.to_string())
        })
    }

    /// Writes the summary and footer. Idempotent; also done on drop.
    ///
    /// # Errors
    /// [`Error::Io`] if the file cannot be completed.
    pub fn finish(&mut self) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let path = self.path.display().to_string();
        match self.open.take() {
            Some(mut o) => o.writer.finish().map(|_| ()).map_err(|e| Error::Io {
                path,
                message: e.to_string(),
            }),
            None => Ok(()),
        }
    }
}

impl Drop for McapSink {
    fn drop(&mut self) {
        // Errors cannot be reported from drop; an explicit `finish` reports them.
        let _ = self.finish();
    }
}

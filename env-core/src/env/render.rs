//! How an environment's frames are drawn: the render mode, the frame size, the camera and what the frame shows.
//! The physics and the task never read it; the bindings' renderer (`quadgym_logs::render`) does.

use serde::{Deserialize, Serialize};

use crate::env::config::check;
use crate::error::{Error, Result};

/// Largest frame side, px.
pub const MAX_FRAME_SIDE_PX: u32 = 4096;

/// What `render()` gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderMode {
    /// An `(H, W, 3)` `uint8` frame per call.
    RgbArray,
    /// The episode streamed live to a rerun viewer (spawned, or at `viewer_url`) as it is stepped, paced by
    /// `realtime_factor`; `render()` returns nothing.
    Human,
}

/// Where the camera is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderCamera {
    /// Behind and above the vehicle (south-west of it, 25° up), looking at it, at `camera_distance_m`.
    #[default]
    Follow,
    /// The same view of the episode's start point, not moving.
    Fixed,
}

/// The render settings of an env.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// `None`: no rendering (`render()` returns nothing).
    pub mode: Option<RenderMode>,
    /// Frame width, px.
    pub width_px: u32,
    /// Frame height, px.
    pub height_px: u32,
    /// The camera.
    pub camera: RenderCamera,
    /// Distance of the camera from what it looks at, m.
    pub camera_distance_m: f64,
    /// Draw the time and the position error in the top-left corner.
    pub overlay: bool,
    /// Length of the drawn trail of the recent path, s (0: none).
    pub trail_secs: f64,
    /// Draw a ring where the observation puts the vehicle (noisy and delayed where the sensor model is on).
    pub observed_position: bool,
    /// `human`: simulated seconds per wall-clock second that a step is held to (1: wall-clock pace; 0: as fast
    /// as stepped).
    pub realtime_factor: f64,
    /// `human`: the gRPC URL of a running rerun viewer (`rerun+http://127.0.0.1:9876/proxy`); `None` spawns
    /// one (the `rerun` executable on `PATH`).
    pub viewer_url: Option<String>,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            mode: None,
            width_px: 320,
            height_px: 240,
            camera: RenderCamera::Follow,
            camera_distance_m: 2.5,
            overlay: true,
            trail_secs: 2.0,
            observed_position: false,
            realtime_factor: 1.0,
            viewer_url: None,
        }
    }
}

/// Whether `px` is an allowed frame side (1 to [`MAX_FRAME_SIDE_PX`]): the one rule, which the options and the
/// renderer both apply.
pub fn frame_side_ok(px: u32) -> bool {
    (1..=MAX_FRAME_SIDE_PX).contains(&px)
}

impl RenderConfig {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the field (`render.width_px`, ...).
    pub fn validate(&self) -> Result<()> {
        for (field, value) in [
            ("render.width_px", self.width_px),
            ("render.height_px", self.height_px),
        ] {
            if !frame_side_ok(value) {
                return Err(Error::InvalidConfig {
                    field: field.into(),
                    reason: format!("{value} px must be in 1..={MAX_FRAME_SIDE_PX}"),
                });
            }
        }
        check(
            "render.camera_distance_m",
            self.camera_distance_m,
            self.camera_distance_m > 0.0,
            "m must be finite and > 0",
        )?;
        check(
            "render.trail_secs",
            self.trail_secs,
            self.trail_secs >= 0.0,
            "s must be finite and >= 0",
        )?;
        check(
            "render.realtime_factor",
            self.realtime_factor,
            self.realtime_factor >= 0.0,
            "must be finite and >= 0 (0: as fast as stepped)",
        )?;
        let human = self.mode == Some(RenderMode::Human);
        if !human && self.realtime_factor.to_bits() != Self::default().realtime_factor.to_bits() {
            return Err(Error::InvalidConfig {
                field: "render.realtime_factor".into(),
                reason: format!(
                    "{} is only read with render_mode=\"human\"",
                    self.realtime_factor
                ),
            });
        }
        match &self.viewer_url {
            Some(url) if !human => Err(Error::InvalidConfig {
                field: "render.viewer_url".into(),
                reason: format!("{url:?} is only read with render_mode=\"human\""),
            }),
            Some(url) if url.trim().is_empty() => Err(Error::InvalidConfig {
                field: "render.viewer_url".into(),
                reason:
                    "must be a rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy, not empty"
                        .into(),
            }),
            _ => Ok(()),
        }
    }
}

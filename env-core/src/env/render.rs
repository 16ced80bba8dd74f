//! How an environment's frames are drawn: the render mode, the frame size, the camera and what the frame shows.
//! The physics and the task never read it; the bindings' renderer (`quadgym_logs::render`) does.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Largest frame side, px.
pub const MAX_FRAME_SIDE_PX: u32 = 4096;

/// What `render()` gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderMode {
    /// An `(H, W, 3)` `uint8` frame per call.
    RgbArray,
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
        }
    }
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
            if value == 0 || value > MAX_FRAME_SIDE_PX {
                return Err(Error::InvalidConfig {
                    field: field.into(),
                    reason: format!("{value} px must be in 1..={MAX_FRAME_SIDE_PX}"),
                });
            }
        }
        for (field, value, ok, reason) in [
            (
                "render.camera_distance_m",
                self.camera_distance_m,
                self.camera_distance_m > 0.0,
                "m must be finite and > 0",
            ),
            (
                "render.trail_secs",
                self.trail_secs,
                self.trail_secs >= 0.0,
                "s must be finite and >= 0",
            ),
        ] {
            if !(value.is_finite() && ok) {
                return Err(Error::InvalidConfig {
                    field: field.into(),
                    reason: format!("{value} {reason}"),
                });
            }
        }
        Ok(())
    }
}

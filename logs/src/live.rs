//! An env's `render_mode="human"`: its episodes streamed live to a rerun viewer as they are stepped, each step
//! held to a chosen multiple of wall-clock pace.
//!
//! ```text
//! reset / step ──► EnvRecorder (live rerun sink, flushed every step) ──► viewer (spawned, or at a gRPC URL)
//!              └─► Pacer ──► how long the caller sleeps so that sim time keeps to wall time × factor
//! ```
//!
//! The viewer opens at the first reset, not when the env is built, so that an env made only to read its spaces
//! opens nothing. With no URL a viewer is spawned (the `rerun` executable on `PATH`), which needs a display: on
//! Linux with none of `DISPLAY`, `WAYLAND_DISPLAY` or `WAYLAND_SOCKET` set, opening fails at once with an
//! [`Error::NoDisplay`] that says how to watch instead of
//! streaming into a viewer that never started (the bindings then run the env without a viewer, after one
//! warning).

use std::time::{Duration, Instant};

use quadgym_env_core::EnvConfig;
use quadgym_env_core::env::EnvProbe;
use quadgym_env_core::task::RewardTerms;

use crate::error::{Error, Result};
use crate::{EnvRecorder, RecorderConfig};

/// The fastest rate a live view logs at, Hz (a viewer draws at about 60 frames a second).
pub const LIVE_MAX_RATE_HZ: f64 = 100.0;

/// Behind schedule by more than this (a pause between steps), the pacer starts a new schedule instead of
/// rushing through the steps it missed.
const RESYNC_AFTER: Duration = Duration::from_millis(250);

/// Holds simulated time to wall-clock time × a factor.
#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    /// Simulated seconds per wall-clock second; 0: no pacing.
    realtime_factor: f64,
    /// (wall time, simulated time) the schedule counts from.
    anchor: Option<(Instant, f64)>,
}

impl Pacer {
    /// A pacer at `realtime_factor` (1: wall-clock pace; 0 or not finite: none).
    pub fn new(realtime_factor: f64) -> Self {
        Self {
            realtime_factor,
            anchor: None,
        }
    }

    /// Starts a schedule at simulated time `sim_time_secs` now (an episode began).
    pub fn restart(&mut self, sim_time_secs: f64) {
        self.anchor = Some((Instant::now(), sim_time_secs));
    }

    /// How long to wait, from `now`, until simulated time `sim_time_secs` is due; zero if it is due already.
    pub fn wait_at(&mut self, sim_time_secs: f64, now: Instant) -> Duration {
        if !(self.realtime_factor.is_finite() && self.realtime_factor > 0.0) {
            return Duration::ZERO;
        }
        let Some((wall0, sim0)) = self.anchor else {
            self.anchor = Some((now, sim_time_secs));
            return Duration::ZERO;
        };
        let ahead_secs = ((sim_time_secs - sim0) / self.realtime_factor).max(0.0);
        let due = Duration::try_from_secs_f64(ahead_secs)
            .ok()
            .and_then(|d| wall0.checked_add(d));
        match due {
            Some(due) if due > now => due - now,
            Some(due) if now - due <= RESYNC_AFTER => Duration::ZERO,
            _ => {
                self.anchor = Some((now, sim_time_secs));
                Duration::ZERO
            }
        }
    }
}

/// Why a viewer cannot be spawned here, if it cannot: no display on Linux.
fn no_display() -> Option<String> {
    if !cfg!(target_os = "linux") {
        return None;
    }
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    (!(set("DISPLAY") || set("WAYLAND_DISPLAY") || set("WAYLAND_SOCKET"))).then(|| {
        "there is no display (DISPLAY, WAYLAND_DISPLAY and WAYLAND_SOCKET are unset), so no rerun viewer \
         can be spawned and nothing is shown; to watch, run `rerun` where there is one (or `rerun --serve-web` here, and open its web viewer \
         in a browser) and pass render_viewer_url=\"rerun+http://HOST:9876/proxy\", or use \
         render_mode=\"rgb_array\""
            .into()
    })
}

/// The live view of one env.
#[derive(Debug)]
pub struct LiveView {
    recorder: EnvRecorder,
    pacer: Pacer,
}

impl LiveView {
    /// Opens the viewer of `config.render` (spawned, or at its `viewer_url`) for the env of `config`. `label`
    /// names the policy in the episode metadata.
    ///
    /// # Errors
    /// [`Error::NoDisplay`] when there is no display to spawn a viewer on (see the module docs);
    /// [`Error::Viewer`] when the viewer cannot be spawned or the URL is invalid.
    pub fn open(config: &EnvConfig, label: &str) -> Result<Self> {
        let render = &config.render;
        if render.viewer_url.is_none()
            && let Some(message) = no_display()
        {
            return Err(Error::NoDisplay { message });
        }
        let control_dt_secs = config.scenario.control_dt_secs();
        let recorder_config = RecorderConfig {
            rate_hz: (1.0 / control_dt_secs).min(LIVE_MAX_RATE_HZ),
            spawn: render.viewer_url.is_none(),
            connect_grpc: render.viewer_url.clone(),
            run_id: "quadgym-human".into(),
            rerun_live: true,
            ..RecorderConfig::default()
        };
        Ok(Self {
            recorder: EnvRecorder::open(&recorder_config, control_dt_secs, label, true)?,
            pacer: Pacer::new(render.realtime_factor),
        })
    }

    /// An episode began: it opens in the viewer, and the pacing starts again.
    pub fn reset(&mut self, config: &EnvConfig, env: Option<&EnvProbe>) {
        self.recorder.begin(0, config, env, None);
        self.pacer.restart(env.map_or(0.0, |e| e.time_secs));
    }

    /// A step was taken: it goes to the viewer now. Returns how long the caller should wait before the next step
    /// to keep the pace (it sleeps, so that the waiting can let go of any lock it holds).
    pub fn step(&mut self, env: Option<&EnvProbe>, terms: RewardTerms, done: bool) -> Duration {
        self.recorder.step(0, env, terms, done);
        self.recorder.flush();
        env.map_or(Duration::ZERO, |e| {
            self.pacer.wait_at(e.time_secs, Instant::now())
        })
    }

    /// The first error of the viewer connection since the last call, if any (the view is then closed).
    pub fn take_error(&mut self) -> Option<Error> {
        self.recorder.take_error()
    }

    /// Sends the open episode and closes the viewer connection.
    ///
    /// # Errors
    /// The viewer's error, if the last data could not be flushed.
    pub fn finish(&mut self) -> Result<()> {
        self.recorder.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pacer_holds_sim_time_to_wall_time_and_resyncs_after_a_pause() {
        let mut p = Pacer::new(2.0);
        let t0 = Instant::now();
        p.anchor = Some((t0, 10.0));
        // 1 simulated second at twice real time is due 0.5 s after the anchor.
        assert_eq!(p.wait_at(11.0, t0), Duration::from_millis(500));
        assert_eq!(
            p.wait_at(11.0, t0 + Duration::from_millis(200)),
            Duration::from_millis(300)
        );
        // Slightly late: no wait, the schedule stays.
        assert_eq!(
            p.wait_at(11.0, t0 + Duration::from_millis(600)),
            Duration::ZERO
        );
        assert_eq!(p.anchor.map(|a| a.1), Some(10.0));
        // Far behind (a pause): a new schedule from now.
        let late = t0 + Duration::from_secs(5);
        assert_eq!(p.wait_at(11.0, late), Duration::ZERO);
        assert_eq!(p.anchor, Some((late, 11.0)));
        assert_eq!(
            p.wait_at(11.5, late),
            Duration::from_millis(250),
            "half a simulated second at 2x from the new anchor"
        );
    }

    #[test]
    fn a_factor_of_zero_never_waits() {
        let mut p = Pacer::new(0.0);
        p.restart(0.0);
        assert_eq!(p.wait_at(100.0, Instant::now()), Duration::ZERO);
    }
}

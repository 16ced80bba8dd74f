//! C99 sources of the env's own definitions, for running a trained policy outside quadgym (`quadgym-export`):
//!
//! ```text
//! EnvConfig ──► deployment_c(config, prefix) ──► CSource { header, source }
//!   task::OBSERVATION_SEGMENTS ─► <prefix>_observe(state, observation)   every segment, matched exhaustively
//!   action mode, vehicle, rate loop ─► <prefix>_forces(action, ω, dt, loop, forces)
//!                                      motor_forces: f = (1 + a) / 2; body_rates: the rate loop of
//!                                      rate_loop::RateLoopState, J α + C(η̇), the vehicle's mixer
//! ```
//!
//! The observation builder works in `double` (the env's arithmetic, f64) and rounds to float only where the env
//! does, so it reproduces the env's observation of a state to float32 rounding; float32 throughout could not
//! (a position error of tens of metres loses its millimetres). Every constant is written with Rust's shortest
//! round-trip form of the f64, so the C program holds the env's numbers exactly.

use std::fmt::Write as _;

use crate::env::{ActionMode, EnvConfig};
use crate::error::{Error, Result};
use crate::params::{Mixer, RotorLayout};
use crate::task::{OBS_LIMIT, SegmentSource};

/// A C header and source. The header holds declarations only (types, macros, prototypes) and can be pasted
/// into a larger header; the source includes `<math.h>` and the header named by the caller.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CSource {
    /// Declarations.
    pub header: String,
    /// Definitions.
    pub source: String,
}

/// `Ok` when `name` is a C identifier of ASCII letters, digits and `_`, not starting with a digit.
///
/// # Errors
/// [`Error::InvalidConfig`] naming `name` otherwise.
pub fn check_c_identifier(name: &str) -> Result<()> {
    let ok = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            field: "name".into(),
            reason: format!(
                "{name:?} is no C identifier (ASCII letters, digits and _, not starting with a digit)"
            ),
        })
    }
}

/// `v` as a C double literal that reads back as exactly `v`.
fn lit(v: f64) -> String {
    // Debug writes the shortest round-trip form and always a `.` or an exponent: a double literal in C.
    format!("{v:?}")
}

fn not_deployable(part: &'static str, reason: String) -> Error {
    Error::Codegen { part, reason }
}

/// The C sources of `config`'s observation and, in the `motor_forces` and `body_rates` action modes, of the map
/// from an action to normalised motor forces, every name prefixed with `prefix`.
///
/// The header declares `<prefix>_state` (the plain state struct the observation is built from),
/// `int <prefix>_observe(const <prefix>_state *, float *)` and, for the two modes, `<prefix>_rate_loop`,
/// `<prefix>_rate_loop_reset` and `int <prefix>_forces(const float *action, const double *body_rate_radps,
/// double dt_secs, <prefix>_rate_loop *, float forces[4])`. Both functions return 1 when an input is not finite.
///
/// # Errors
/// [`Error::InvalidConfig`] for a prefix that is no C identifier; [`Error::Codegen`] for an action map the C
/// cannot reproduce: a per-episode vehicle (`vehicle_blend`), the `yaw_last` mixer, rotor inertia (its
/// gyroscopic estimate), a rotor-speed range without a positive top speed.
#[allow(clippy::too_many_lines)] // one C template, kept whole so that it reads as the C it writes
pub fn deployment_c(config: &EnvConfig, prefix: &str) -> Result<CSource> {
    check_c_identifier(prefix)?;
    let upper = prefix.to_ascii_uppercase();
    let a = config.action_size();
    let task = &config.task;
    let n = task.observation_size(a);
    let h = task.lookahead_steps;
    let k = task.action_history.max(1);
    let mut header = String::new();
    let mut source = String::new();
    let _ = write!(
        header,
        "/* The observation's length N and the action's length A. */
#define {upper}_OBSERVATION_SIZE {n}
#define {upper}_ACTION_SIZE {a}
/* Look-ahead points H of the observation (lookahead_steps) and the actions it remembers (action_history). */
#define {upper}_LOOKAHEAD_STEPS {h}
#define {upper}_ACTION_HISTORY {k}
/* m g / (4 b Omega_max^2) of the vehicle as designed (params): the observation's last value with
 * observe_hover_thrust. */
#define {upper}_HOVER_THRUST_FRACTION {hover}

/* What the observation is built from: SI units, world frame x forward, y left, z up (z = 0 the ground). */
typedef struct {{
    double position_in_world_m[3];
    double velocity_in_world_mps[3];
    /* Attitude quaternion (w, x, y, z), world <- body; body x forward, y left, z up. Need not be unit. */
    double attitude_quaternion[4];
    /* Angular velocity about body x, y, z (what a gyro measures), rad/s. */
    double body_rate_radps[3];
    /* The reference now: r and its velocity. */
    double reference_position_in_world_m[3];
    double reference_velocity_in_world_mps[3];
    /* r(t + k * {lookahead_dt}) for k = 1..H ({upper}_LOOKAHEAD_STEPS; one unused row when H = 0). */
    double lookahead_in_world_m[{rows}][3];
    /* The policy's last actions, newest first, zeros before the first (as the env's observation holds them). */
    double previous_actions[{upper}_ACTION_HISTORY][{upper}_ACTION_SIZE];
    /* m g / (4 b Omega_max^2) of the vehicle; read only when the observation ends with it. */
    double hover_thrust_fraction;
    /* The reference's yaw psi_d, rad (the paper's psi: about z, from x toward y); read only with
     * observe_yaw_error. */
    double reference_yaw_rad;
}} {prefix}_state;

/* Writes the env's observation of `state` (float32, N values) into `observation`, as the env computes it from
 * the same state. Returns 0, or 1 when an input is not finite (the observation is still written, with the
 * env's rule: a NaN error or rate becomes 0). */
int {prefix}_observe(const {prefix}_state *state, float observation[{upper}_OBSERVATION_SIZE]);
",
        lookahead_dt = lit(task.lookahead_dt_secs),
        rows = h.max(1),
        hover = lit(config.scenario.params.hover_thrust_fraction()),
    );
    let limit = lit(f64::from(OBS_LIMIT));
    let _ = write!(
        source,
        "/* The env's clip of an unbounded component: to +-{limit} in double, then to float; NaN becomes 0. */
static float {prefix}_clip(double v)
{{
    float out;
    v = v < -{limit} ? -{limit} : (v > {limit} ? {limit} : v);
    out = (float)v;
    return out != out ? 0.0f : out;
}}

static double {prefix}_unit(double v)
{{
    return v < -1.0 ? -1.0 : (v > 1.0 ? 1.0 : v);
}}

int {prefix}_observe(const {prefix}_state *s, float o[{upper}_OBSERVATION_SIZE])
{{
    const double *q = s->attitude_quaternion;
    double norm, w, x, y, z, r01, r11, r20, r21, r22, attitude[3], eta_rate[3];
    int i, j, bad = 0;
    const double *all = (const double *)s;
    for (i = 0; i < (int)(sizeof(*s) / sizeof(double)); ++i) {{
        if (!isfinite(all[i])) {{
            bad = 1;
        }}
    }}
    /* The paper's (theta, phi, psi) of R = Rz(psi) Rx(-phi) Ry(-theta), as the rigid body recovers them. */
    norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    w = q[0] / norm;
    x = q[1] / norm;
    y = q[2] / norm;
    z = q[3] / norm;
    r01 = 2.0 * (x * y - w * z);
    r11 = 1.0 - 2.0 * (x * x + z * z);
    r20 = 2.0 * (x * z - w * y);
    r21 = 2.0 * (y * z + w * x);
    r22 = 1.0 - 2.0 * (x * x + y * y);
    attitude[0] = atan2(r20, r22);
    attitude[1] = -asin(r21 < -1.0 ? -1.0 : (r21 > 1.0 ? 1.0 : r21));
    attitude[2] = atan2(-r01, r11);
    /* The rates in the paper's order: (theta', phi', psi') = (-w_y, -w_x, w_z). */
    eta_rate[0] = -s->body_rate_radps[1];
    eta_rate[1] = -s->body_rate_radps[0];
    eta_rate[2] = s->body_rate_radps[2];
    (void)j;
"
    );
    for (start, len, seg) in task.observation_layout(a) {
        let _ = writeln!(
            source,
            "    /* [{start}, {}) {} */",
            start + len,
            seg.content
        );
        // Three components of `reference − state`, each clipped.
        let error = |field: &str| {
            format!(
                "    for (i = 0; i < 3; ++i) {{\n        o[{start} + i] = {prefix}_clip(s->reference_{field}[i] - s->{field}[i]);\n    }}"
            )
        };
        let line = match seg.source {
            SegmentSource::PositionError => error("position_in_world_m"),
            SegmentSource::VelocityError => error("velocity_in_world_mps"),
            SegmentSource::AttitudeSinCos => format!(
                "    for (i = 0; i < 3; ++i) {{\n        o[{start} + 2 * i] = {prefix}_clip(sin(attitude[i]));\n        o[{start} + 2 * i + 1] = {prefix}_clip(cos(attitude[i]));\n    }}"
            ),
            SegmentSource::AttitudeRates => format!(
                "    for (i = 0; i < 3; ++i) {{\n        o[{start} + i] = {prefix}_clip(eta_rate[i]);\n    }}"
            ),
            SegmentSource::Lookahead => format!(
                "    for (j = 0; j < {upper}_LOOKAHEAD_STEPS; ++j) {{\n        for (i = 0; i < 3; ++i) {{\n            o[{start} + 3 * j + i] = {prefix}_clip(s->lookahead_in_world_m[j][i] - s->position_in_world_m[i]);\n        }}\n    }}"
            ),
            SegmentSource::ActionHistory => format!(
                "    for (j = 0; j < {upper}_ACTION_HISTORY; ++j) {{\n        for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{\n            o[{start} + {upper}_ACTION_SIZE * j + i] = (float){prefix}_unit(s->previous_actions[j][i]);\n        }}\n    }}"
            ),
            // wrap_angle_rad's operations: d - 2 pi floor((d + pi) / (2 pi)).
            SegmentSource::YawError => format!(
                "    {{\n        const double d = s->reference_yaw_rad - attitude[2];\n        o[{start}] = {prefix}_clip(d - {tau} * floor((d + {pi}) / {tau}));\n    }}",
                tau = lit(std::f64::consts::TAU),
                pi = lit(std::f64::consts::PI),
            ),
            SegmentSource::HoverThrust => {
                format!("    o[{start}] = (float)s->hover_thrust_fraction;")
            }
        };
        source.push_str(&line);
        source.push('\n');
    }
    source.push_str("    return bad;\n}\n");
    if matches!(
        config.action_mode,
        ActionMode::MotorForces | ActionMode::BodyRates
    ) {
        forces_c(config, prefix, &upper, &mut header, &mut source)?;
    }
    Ok(CSource { header, source })
}

/// The action → normalised motor forces map of the two deployment modes, as the env applies it.
#[allow(clippy::too_many_lines)] // one C template
fn forces_c(
    config: &EnvConfig,
    prefix: &str,
    upper: &str,
    header: &mut String,
    source: &mut String,
) -> Result<()> {
    if config.randomisation.vehicle_blend.is_some() {
        return Err(not_deployable(
            "the action map",
            "vehicle_blend draws the designed vehicle per episode; a controller is built for one vehicle".into(),
        ));
    }
    let p = &config.scenario.params;
    if p.max_rotor_speed_radps <= 0.0 || !p.max_rotor_speed_radps.is_finite() {
        return Err(not_deployable(
            "the action map",
            format!(
                "params.max_rotor_speed_radps = {} gives no full thrust to normalise by",
                p.max_rotor_speed_radps
            ),
        ));
    }
    let top2 = p.max_rotor_speed_radps * p.max_rotor_speed_radps;
    let low2 = p.min_rotor_speed_radps * p.min_rotor_speed_radps;
    let (order, spins) = match p.rotor_layout {
        RotorLayout::Cross => (
            "M1 front-right, M2 rear-right, M3 rear-left, M4 front-left (the Crazyflie firmware's order)",
            "M1, M3 counter-clockwise",
        ),
        RotorLayout::Plus => (
            "1 front (+x), 2 left (+y), 3 rear, 4 right",
            "1, 3 counter-clockwise",
        ),
    };
    let _ = write!(
        header,
        "
/* The rate loop's memory (body_rates), one per vehicle; zero it with {prefix}_rate_loop_reset. */
typedef struct {{
    double integral_rad[3];
    double previous_error_radps[3];
    double derivative_radps2[3];
    int has_previous;
}} {prefix}_rate_loop;

void {prefix}_rate_loop_reset({prefix}_rate_loop *loop);

/* The env's action (A values in [-1, 1], action_mode={mode}) as normalised motor forces: each motor's thrust
 * over its full thrust b Omega_max^2, in [{low}, 1], motors {order}; {spins}. body_rate_radps (body x, y, z) and
 * dt_secs (the time since the last call) feed the rate loop of body_rates; motor_forces ignores them. Returns
 * 0, or 1 when an input or output is not finite (then every force is 0). */
int {prefix}_forces(const float action[{upper}_ACTION_SIZE], const double body_rate_radps[3], double dt_secs,
                 {prefix}_rate_loop *loop, float forces[4]);
",
        mode = config.action_mode.name(),
        low = lit(low2 / top2),
    );
    let _ = write!(
        source,
        "
void {prefix}_rate_loop_reset({prefix}_rate_loop *loop)
{{
    int i;
    for (i = 0; i < 3; ++i) {{
        loop->integral_rad[i] = 0.0;
        loop->previous_error_radps[i] = 0.0;
        loop->derivative_radps2[i] = 0.0;
    }}
    loop->has_previous = 0;
}}

int {prefix}_forces(const float action[{upper}_ACTION_SIZE], const double body_rate_radps[3], double dt_secs,
                 {prefix}_rate_loop *loop, float forces[4])
{{
    double w2[4];
    int i, bad = 0;
    for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
        if (!isfinite(action[i])) {{
            bad = 1;
        }}
    }}
"
    );
    if config.action_mode == ActionMode::MotorForces {
        let _ = write!(
            source,
            "    (void)body_rate_radps;
    (void)dt_secs;
    (void)loop;
    /* f_i = (1 + a_i) / 2 of the full thrust: Omega_i^2 / Omega_max^2. */
    for (i = 0; i < 4; ++i) {{
        double f = 0.5 * (1.0 + (double)action[i]);
        w2[i] = (f > 0.0 ? f : 0.0) * {top2};
    }}
",
            top2 = lit(top2),
        );
    } else {
        body_rates_c(config, source)?;
    }
    let _ = write!(
        source,
        "    /* The rotor-speed limits, then each force as a fraction of the full thrust. */
    for (i = 0; i < 4; ++i) {{
        double speed = sqrt(w2[i] > 0.0 ? w2[i] : 0.0);
        double f;
        speed = speed < {lo} ? {lo} : (speed > {hi} ? {hi} : speed);
        f = speed * speed / {top2};
        forces[i] = (float)f;
        if (!isfinite(forces[i])) {{
            bad = 1;
        }}
    }}
    if (bad) {{
        for (i = 0; i < 4; ++i) {{
            forces[i] = 0.0f;
        }}
    }}
    return bad;
}}
",
        lo = lit(p.min_rotor_speed_radps),
        hi = lit(p.max_rotor_speed_radps),
        top2 = lit(top2),
    );
    Ok(())
}

/// `body_rates`: thrust from a0, rate setpoints from a1..a3, the rate loop, J α + C(η̇), the mixer's Ω².
#[allow(clippy::too_many_lines)] // one C template
fn body_rates_c(config: &EnvConfig, source: &mut String) -> Result<()> {
    let p = &config.scenario.params;
    if p.mixer != Mixer::Direct {
        return Err(not_deployable(
            "the body_rates map",
            "the C mixer is the direct one; params.mixer = \"yaw_last\" has no C form yet".into(),
        ));
    }
    if p.rotor_inertia_kg_m2 > 0.0 {
        return Err(not_deployable(
            "the body_rates map",
            format!(
                "params.rotor_inertia_kg_m2 = {} needs the rotors' gyroscopic estimate, which has no C form yet",
                p.rotor_inertia_kg_m2
            ),
        ));
    }
    let g = &config.action_scaling.rate_loop;
    let s = &config.action_scaling;
    let arr = |v: [f64; 3]| format!("{{{}, {}, {}}}", lit(v[0]), lit(v[1]), lit(v[2]));
    let [ix, iy, iz] = p.inertia_kg_m2;
    let b = p.thrust_factor_n_s2;
    let d = p.drag_torque_factor_n_m_s2;
    let (pitch_div, roll_div) = match p.rotor_layout {
        RotorLayout::Plus => (2.0 * p.arm_length_m * b, 2.0 * p.arm_length_m * b),
        RotorLayout::Cross => (4.0 * p.rotor_lever_m() * b, 4.0 * p.rotor_lever_m() * b),
    };
    let mix = match p.rotor_layout {
        RotorLayout::Plus => {
            "    w2[0] = c + pitch + yaw;\n    w2[1] = c - roll - yaw;\n    w2[2] = c - pitch + yaw;\n    w2[3] = c + roll - yaw;\n"
        }
        RotorLayout::Cross => {
            "    w2[0] = c + pitch + roll - yaw;\n    w2[1] = c - pitch + roll + yaw;\n    w2[2] = c - pitch - roll - yaw;\n    w2[3] = c + pitch - roll + yaw;\n"
        }
    };
    let mg = p.hover_thrust_n();
    let _ = write!(
        source,
        "    {{
        static const double kp[3] = {kp};
        static const double ki[3] = {ki};
        static const double kd[3] = {kd};
        static const double integral_limit[3] = {il};
        static const double top[3] = {top};
        double thrust, setpoint[3], alpha[3], e[3], blend, u[3], rate[3], torque[3], c, pitch, roll, yaw;
        /* u3 = m g (1 + a0) within the thrust limits; rate setpoints {max_rate} rad/s per unit of a1..a3. */
        thrust = {mg} * (1.0 + (double)action[0]);
        thrust = thrust < {lo} ? {lo} : (thrust > {hi} ? {hi} : thrust);
        for (i = 0; i < 3; ++i) {{
            setpoint[i] = (double)action[i + 1] * {max_rate};
            e[i] = setpoint[i] - body_rate_radps[i];
        }}
        /* The rate loop (a PID per body axis; the firmware's structure and converted gains). */
        blend = 1.0 - exp(-{tau} * {cutoff} * dt_secs);
        for (i = 0; i < 3; ++i) {{
            double previous = loop->has_previous ? loop->previous_error_radps[i] : e[i];
            double de = (e[i] - previous) / dt_secs;
            double v;
            loop->integral_rad[i] += e[i] * dt_secs;
            if (loop->integral_rad[i] < -integral_limit[i]) {{
                loop->integral_rad[i] = -integral_limit[i];
            }} else if (loop->integral_rad[i] > integral_limit[i]) {{
                loop->integral_rad[i] = integral_limit[i];
            }}
            loop->derivative_radps2[i] += blend * (de - loop->derivative_radps2[i]);
            v = kp[i] * e[i] + ki[i] * loop->integral_rad[i] + kd[i] * loop->derivative_radps2[i];
            alpha[i] = v < -top[i] ? -top[i] : (v > top[i] ? top[i] : v);
            loop->previous_error_radps[i] = e[i];
        }}
        loop->has_previous = 1;
        /* In the paper's order: u = (theta'', phi'', psi'') = (-alpha_y, -alpha_x, alpha_z), the rates likewise;
         * torque = J u + C(eta') eta' (no rotor inertia). */
        u[0] = -alpha[1];
        u[1] = -alpha[0];
        u[2] = alpha[2];
        rate[0] = -body_rate_radps[1];
        rate[1] = -body_rate_radps[0];
        rate[2] = body_rate_radps[2];
        torque[0] = {iy} * u[0] + (-({iz} - {ix}) * rate[1] * rate[2] - rate[1] * 0.0);
        torque[1] = {ix} * u[1] + (-({iy} - {iz}) * rate[0] * rate[2] + rate[0] * 0.0);
        torque[2] = {iz} * u[2] + -({ix} - {iy}) * rate[1] * rate[0];
        /* The vehicle's mixer (direct: the inverse of its allocation), squared rotor speeds. */
        c = thrust / {four_b};
        pitch = torque[0] / {pitch_div};
        roll = torque[1] / {roll_div};
        yaw = torque[2] / {four_d};
{mix}    }}
",
        kp = arr(g.kp_per_s),
        ki = arr(g.ki_per_s2),
        kd = arr(g.kd),
        il = arr(g.integral_limit_rad),
        top = arr(g.max_angular_accel_radps2),
        max_rate = lit(s.max_body_rate_radps),
        mg = lit(mg),
        lo = lit(p.min_thrust_n),
        hi = lit(p.max_thrust_limit_n()),
        tau = lit(std::f64::consts::TAU),
        cutoff = lit(g.derivative_cutoff_hz),
        ix = lit(ix),
        iy = lit(iy),
        iz = lit(iz),
        four_b = lit(4.0 * b),
        four_d = lit(4.0 * d),
        pitch_div = lit(pitch_div),
        roll_div = lit(roll_div),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::EnvOptions;

    #[test]
    fn a_prefix_must_be_a_c_identifier() {
        for bad in ["", "9lives", "a-b", "naïve", "a b"] {
            assert!(check_c_identifier(bad).is_err(), "{bad:?}");
        }
        for good in ["quadgym_policy", "_p", "P9"] {
            check_c_identifier(good).unwrap();
        }
    }

    #[test]
    fn every_segment_is_written_and_the_modes_without_motor_forces_get_no_action_map() {
        let config = EnvOptions::preset("track")
            .unwrap()
            .to_config("track")
            .unwrap();
        let c = deployment_c(&config, "p").unwrap();
        assert!(c.source.contains("int p_observe("));
        assert!(!c.source.contains("p_forces"));
        for (start, len, seg) in config.task.observation_layout(config.action_size()) {
            assert!(
                c.source
                    .contains(&format!("/* [{start}, {}) {} */", start + len, seg.content)),
                "{}",
                seg.content
            );
        }
    }
}

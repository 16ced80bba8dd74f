//! Benchmark results: one row per run, written as a terminal table, CSV and JSON.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::metrics::Metrics;

/// One run's identity and metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// PD-SMC gain spread (0 for SMC and PID).
    pub gain_spread: f64,
    /// True plant mass, kg (the controllers assume their nominal mass).
    pub plant_mass_kg: f64,
    /// Seed.
    pub seed: u64,
    /// The docs/paper.md §4 metrics.
    pub metrics: Metrics,
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.2}"))
}

/// CSV header and rows, every metric flattened into its own column (RFC 4180, written by the `csv` crate: a
/// field with a comma, a quote or a line break, such as a scenario name from a user's TOML, is quoted).
///
/// # Errors
/// [`Error::Csv`] if the writer fails (it writes to memory, so only on a bug in the writer).
pub fn to_csv(rows: &[ResultRow]) -> Result<String> {
    let max_dist = rows
        .iter()
        .map(|r| r.metrics.disturbances.len())
        .max()
        .unwrap_or(0);
    let mut header = [
        "scenario",
        "controller",
        "gain_spread",
        "plant_mass_kg",
        "seed",
    ]
    .into_iter()
    .chain(crate::metrics::TRACKING_COLUMNS)
    .map(String::from)
    .collect::<Vec<_>>();
    for i in 0..max_dist {
        for f in [
            "start_secs",
            "peak_error_m",
            "recovery_secs",
            "residual_error_m",
        ] {
            header.push(format!("dist{i}_{f}"));
        }
    }
    for f in [
        "tv_u3_n",
        "tv_u4",
        "tv_u5",
        "tv_u6",
        "tv_theta_d_rad",
        "tv_phi_d_rad",
        "tv_kp",
        "tv_kd",
        "thrust_effort_n2_s",
        "angular_effort",
        "max_tilt_command_rad",
    ] {
        header.push(f.into());
    }
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(&header).map_err(|e| csv_error(&e))?;
    for r in rows {
        let m = &r.metrics;
        let mut cols: Vec<String> = vec![
            r.scenario.clone(),
            r.controller.clone(),
            r.gain_spread.to_string(),
            r.plant_mass_kg.to_string(),
            r.seed.to_string(),
        ];
        cols.extend(
            m.rmse_m
                .iter()
                .chain(&m.iae_m_s)
                .chain(&m.itae_m_s2)
                .map(f64::to_string),
        );
        cols.push(m.max_error_m.to_string());
        cols.push(
            m.yaw_settling_secs
                .map_or_else(String::new, |v| v.to_string()),
        );
        cols.push(m.yaw_overshoot_pct.to_string());
        for i in 0..max_dist {
            match m.disturbances.get(i) {
                Some(d) => {
                    cols.push(d.start_secs.to_string());
                    cols.push(d.peak_error_m.to_string());
                    cols.push(d.recovery_secs.map_or_else(String::new, |v| v.to_string()));
                    cols.push(d.residual_error_m.to_string());
                }
                None => cols.extend(std::iter::repeat_n(String::new(), 4)),
            }
        }
        cols.extend(
            m.tv_inputs
                .iter()
                .chain(&m.tv_tilt_commands_rad)
                .chain(&[
                    m.tv_kp,
                    m.tv_kd,
                    m.thrust_effort_n2_s,
                    m.angular_effort,
                    m.max_tilt_command_rad,
                ])
                .map(f64::to_string),
        );
        out.write_record(&cols).map_err(|e| csv_error(&e))?;
    }
    let bytes = out.into_inner().map_err(|e| Error::Csv {
        message: e.to_string(),
    })?;
    String::from_utf8(bytes).map_err(|e| Error::Csv {
        message: e.to_string(),
    })
}

fn csv_error(e: &csv::Error) -> Error {
    Error::Csv {
        message: e.to_string(),
    }
}

/// The terminal table: the headline metrics in mm, s and totals.
pub fn to_table(rows: &[ResultRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<9} {:<10} {:>6} {:>5} | {:>6} {:>6} {:>6} | {:>5} {:>5} | {:>17} {:>17} {:>17} | {:>7} {:>8} {:>7} | {:>8} {:>9}",
        "scenario",
        "controller",
        "spread",
        "mass",
        "rmse_x",
        "rmse_y",
        "rmse_z",
        "yawTs",
        "yawOS",
        "t0=15 pk/rec/res",
        "t0=25 pk/rec/res",
        "t0=40 pk/rec/res",
        "TV u3",
        "TV u4-6",
        "TV kp",
        "E thrust",
        "E angular"
    );
    let _ = writeln!(
        out,
        "{:<9} {:<10} {:>6} {:>5} | {:>6} {:>6} {:>6} | {:>5} {:>5} | {:>17} {:>17} {:>17} | {:>7} {:>8} {:>7} | {:>8} {:>9}",
        "",
        "",
        "",
        "kg",
        "mm",
        "mm",
        "mm",
        "s",
        "%",
        "mm / s / mm",
        "mm / s / mm",
        "mm / s / mm",
        "N",
        "rad/s2",
        "",
        "N2 s",
        "rad2/s3"
    );
    for r in rows {
        let m = &r.metrics;
        let dist = |i: usize| {
            m.disturbances.get(i).map_or_else(
                || "-".to_string(),
                |d| {
                    format!(
                        "{:.1}/{}/{:.1}",
                        d.peak_error_m * 1e3,
                        fmt_opt(d.recovery_secs),
                        d.residual_error_m * 1e3
                    )
                },
            )
        };
        let _ = writeln!(
            out,
            "{:<9} {:<10} {:>6.2} {:>5.2} | {:>6.2} {:>6.2} {:>6.2} | {:>5} {:>5.1} | {:>17} {:>17} {:>17} | {:>7.2} {:>8.1} {:>7.2} | {:>8.3} {:>9.3}",
            r.scenario,
            r.controller,
            r.gain_spread,
            r.plant_mass_kg,
            m.rmse_m[0] * 1e3,
            m.rmse_m[1] * 1e3,
            m.rmse_m[2] * 1e3,
            fmt_opt(m.yaw_settling_secs),
            m.yaw_overshoot_pct,
            dist(0),
            dist(1),
            dist(2),
            m.tv_inputs[0],
            m.tv_inputs[1] + m.tv_inputs[2] + m.tv_inputs[3],
            m.tv_kp,
            m.thrust_effort_n2_s,
            m.angular_effort
        );
    }
    out
}

/// Writes `text` to `path`, naming the path in the error.
///
/// # Errors
/// [`Error::Io`].
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
    }
    std::fs::write(path, text).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

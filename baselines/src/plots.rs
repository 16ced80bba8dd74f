//! PNG plots in the manner of the paper's Figs. 13-18, drawn with plotters (bitmap backend, the DejaVu Sans
//! font embedded through the `dejavu` crate, so no system fonts are needed).
//!
//! For one group of traces (same scenario, spread and mass; one per controller) [`plot_group`] writes:
//! `trajectory_3d.png` and `trajectory_top.png` (Fig. 13), `errors.png` (Fig. 14), `angles.png` (Fig. 15),
//! `gains.png` (Figs. 16-17) and `inputs.png` (Fig. 18).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{Error, Result};
use crate::run::Trace;

/// At most this many points per drawn series (traces are decimated evenly).
const MAX_POINTS: usize = 2000;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The embedded font is valid; if registration ever failed, text would be missing but lines still drawn.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Line colour of a controller (the reference is black).
pub fn colour(controller: &str) -> RGBColor {
    match controller {
        "smc" => RGBColor(214, 39, 40),
        "a-pd-smc" => RGBColor(31, 119, 180),
        "af-pd-smc" => RGBColor(44, 160, 44),
        "pid" => RGBColor(148, 103, 189),
        _ => RGBColor(255, 127, 14),
    }
}

/// One drawn line: legend name, colour, points.
pub type Series = (String, RGBColor, Vec<(f64, f64)>);

/// One time-series panel.
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// (legend name, colour, points).
    pub series: Vec<Series>,
}

fn plot_err<E: std::error::Error + Send + Sync>(
    path: &Path,
) -> impl Fn(DrawingAreaErrorKind<E>) -> Error + '_ {
    move |e| Error::Plot {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, _, pts) in series {
        for &(x, y) in pts {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    ((x0, x1.max(x0 + 1e-9)), (y0 - pad, y1 + pad))
}

/// Draws `panels` on a `rows × cols` grid into `path`.
///
/// # Errors
/// [`Error::Plot`] if the file cannot be drawn or written.
pub fn draw_panels(
    path: &Path,
    rows: usize,
    cols: usize,
    panels: &[Panel],
    size: (u32, u32),
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err(path))?;
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        let ((x0, x1), (y0, y1)) = bounds(&panel.series);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err(path))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(plot_err(path))?;
        for (name, c, pts) in &panel.series {
            let c = *c;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(plot_err(path))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err(path))?;
    }
    root.present().map_err(plot_err(path))?;
    Ok(())
}

fn decimate(n: usize) -> usize {
    n.div_ceil(MAX_POINTS).max(1)
}

fn series(trace: &Trace, f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let step = decimate(trace.len());
    (0..trace.len())
        .step_by(step)
        .map(|k| (trace.time_secs[k], f(k)))
        .collect()
}

fn per_controller(traces: &[&Trace], f: impl Fn(&Trace, usize) -> f64) -> Vec<Series> {
    traces
        .iter()
        .map(|t| {
            (
                t.controller.clone(),
                colour(&t.controller),
                series(t, |k| f(t, k)),
            )
        })
        .collect()
}

/// Writes the six figures for `traces` (one per controller, same scenario) into `dir`; returns the paths.
///
/// # Errors
/// [`Error::Io`] if `dir` cannot be created, [`Error::Plot`] if a figure cannot be drawn.
pub fn plot_group(dir: &Path, traces: &[&Trace]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let Some(first) = traces.first() else {
        return Ok(Vec::new());
    };
    let scenario = first.scenario.as_str();
    let mut written = Vec::new();

    // Fig. 13: 3D and top view.
    let path = dir.join("trajectory_3d.png");
    draw_trajectory_3d(&path, traces)?;
    written.push(path);
    let path = dir.join("trajectory_top.png");
    let mut top = vec![(
        "reference".to_string(),
        BLACK,
        (0..first.len())
            .step_by(decimate(first.len()))
            .map(|k| {
                (
                    first.reference[k].position_in_world_m[0],
                    first.reference[k].position_in_world_m[1],
                )
            })
            .collect::<Vec<_>>(),
    )];
    for t in traces {
        top.push((
            t.controller.clone(),
            colour(&t.controller),
            (0..t.len())
                .step_by(decimate(t.len()))
                .map(|k| {
                    (
                        t.state[k].position_in_world_m[0],
                        t.state[k].position_in_world_m[1],
                    )
                })
                .collect(),
        ));
    }
    draw_xy(
        &path,
        &format!("{scenario}: top view (y against x, m)"),
        &top,
    )?;
    written.push(path);

    // Fig. 14: errors.
    let path = dir.join("errors.png");
    let panels: Vec<Panel> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(a, name)| Panel {
            x_label: "t [s]".into(),
            title: format!("{scenario}: e_{name} = {name}_d − {name}"),
            y_label: format!("e_{name} [m]"),
            series: per_controller(traces, |t, k| {
                t.reference[k].position_in_world_m[a] - t.state[k].position_in_world_m[a]
            }),
        })
        .collect();
    draw_panels(&path, 3, 1, &panels, (1200, 1000))?;
    written.push(path);

    // Fig. 15: angles with their commands.
    let path = dir.join("angles.png");
    let mut panels = Vec::new();
    for (a, name) in ["θ (pitch)", "φ (roll)", "ψ (yaw)"].iter().enumerate() {
        let mut s = per_controller(traces, |t, k| t.state[k].attitude_rad[a]);
        if a == 2 {
            s.push((
                "ψ_d".into(),
                BLACK,
                series(first, |k| first.reference[k].yaw_rad),
            ));
        }
        panels.push(Panel {
            x_label: "t [s]".into(),
            title: format!("{scenario}: {name}"),
            y_label: "rad".into(),
            series: s,
        });
    }
    draw_panels(&path, 3, 1, &panels, (1200, 1000))?;
    written.push(path);

    // Figs. 16-17: gains.
    let path = dir.join("gains.png");
    let mut panels = Vec::new();
    for (gain, label) in [("kp", "k_p"), ("kd", "k_d")] {
        for (c, name) in [(0, "x"), (2, "z"), (3, "θ")] {
            let sel = |t: &Trace, k: usize| {
                let ch = &t.internals[k].channels[c];
                if gain == "kp" { ch.kp } else { ch.kd }
            };
            let pd_only: Vec<&Trace> = traces
                .iter()
                .copied()
                .filter(|t| t.controller.contains("pd-smc"))
                .collect();
            panels.push(Panel {
                x_label: "t [s]".into(),
                title: format!("{label} of {name}"),
                y_label: label.into(),
                series: per_controller(&pd_only, sel),
            });
        }
    }
    draw_panels(&path, 2, 3, &panels, (1500, 800))?;
    written.push(path);

    // Fig. 18: inputs.
    let path = dir.join("inputs.png");
    let names = [
        ("u3 (thrust)", "N"),
        ("u4 = θ̈", "rad/s²"),
        ("u5 = φ̈", "rad/s²"),
        ("u6 = ψ̈", "rad/s²"),
    ];
    let panels: Vec<Panel> = names
        .iter()
        .enumerate()
        .map(|(i, (title, unit))| Panel {
            x_label: "t [s]".into(),
            title: format!("{scenario}: {title}"),
            y_label: (*unit).into(),
            series: per_controller(traces, |t, k| t.input[k][i]),
        })
        .collect();
    draw_panels(&path, 4, 1, &panels, (1200, 1200))?;
    written.push(path);
    Ok(written)
}

/// One chart of named lines (colours from a fixed palette) into `path`, 1000 × 600 px.
///
/// # Errors
/// [`Error::Plot`] if the file cannot be drawn or written.
pub fn draw_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    let series = lines
        .iter()
        .enumerate()
        .map(|(i, (name, pts))| (name.clone(), PALETTE[i % PALETTE.len()], pts.clone()))
        .collect();
    draw_panels(
        path,
        1,
        1,
        &[Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
        }],
        (1000, 600),
    )
}

fn draw_xy(path: &Path, title: &str, series: &[Series]) -> Result<()> {
    draw_panels(
        path,
        1,
        1,
        &[Panel {
            x_label: "x [m]".into(),
            title: title.into(),
            y_label: "y [m]".into(),
            series: series.to_vec(),
        }],
        (900, 900),
    )
}

fn draw_trajectory_3d(path: &Path, traces: &[&Trace]) -> Result<()> {
    register_font();
    let Some(first) = traces.first() else {
        return Ok(());
    };
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err(path))?;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for t in traces {
        for (s, r) in t.state.iter().zip(&t.reference) {
            for a in 0..3 {
                for v in [s.position_in_world_m[a], r.position_in_world_m[a]] {
                    if v.is_finite() {
                        lo[a] = lo[a].min(v);
                        hi[a] = hi[a].max(v);
                    }
                }
            }
        }
    }
    for a in 0..3 {
        if !lo[a].is_finite() || hi[a] - lo[a] < 1e-6 {
            lo[a] = -1.0;
            hi[a] = 1.0;
        }
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: trajectory (x, y, z in m)", first.scenario),
            ("sans-serif", 22),
        )
        .margin(20)
        .build_cartesian_3d(lo[0]..hi[0], lo[2]..hi[2], lo[1]..hi[1])
        .map_err(plot_err(path))?;
    chart.with_projection(|mut p| {
        p.pitch = 0.5;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(plot_err(path))?;
    let step = decimate(first.len());
    let reference = (0..first.len()).step_by(step).map(|k| {
        let p = first.reference[k].position_in_world_m;
        (p[0], p[2], p[1])
    });
    chart
        .draw_series(LineSeries::new(reference, BLACK.stroke_width(2)))
        .map_err(plot_err(path))?
        .label("reference")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    for t in traces {
        let c = colour(&t.controller);
        let pts = (0..t.len()).step_by(decimate(t.len())).map(|k| {
            let p = t.state[k].position_in_world_m;
            (p[0], p[2], p[1])
        });
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(plot_err(path))?
            .label(t.controller.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err(path))?;
    root.present().map_err(plot_err(path))?;
    Ok(())
}

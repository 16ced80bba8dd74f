//! Line charts as SVG text, with no drawing library: the charts of `quadgym-compare` (learning curves, tracking
//! errors), drawn by the Python extension, which links no plotting crate. The benchmark command's PNG figures
//! (`plots`, on plotters) are behind the `plots` feature.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};

/// The line colours, in order (the tab10 palette, as the PNG figures use).
const PALETTE: [&str; 8] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
];
const WIDTH: f64 = 1000.0;
const HEIGHT: f64 = 600.0;
/// Plot area margins: left, right, top, bottom, px.
const MARGIN: [f64; 4] = [80.0, 30.0, 50.0, 60.0];

/// About `n` round tick values (1, 2 or 5 times a power of ten apart) covering [lo, hi].
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let raw = (hi - lo) / n.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let (mut k, last) = ((lo / step).ceil(), (hi / step).floor());
    let mut out = Vec::new();
    while k <= last && out.len() < 100 {
        out.push(k * step);
        k += 1.0;
    }
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The (lo, hi) of the finite values, widened where it is empty or a single value.
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// The SVG document of one chart of named lines; non-finite points break a line.
pub fn lines_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[(String, Vec<(f64, f64)>)],
) -> String {
    let points = || lines.iter().flat_map(|(_, pts)| pts.iter());
    let (x0, x1) = span(points().map(|p| p.0));
    let (y0, y1) = span(points().map(|p| p.1));
    let [left, right, top, bottom] = MARGIN;
    let (w, h) = (WIDTH - left - right, HEIGHT - top - bottom);
    let sx = |x: f64| left + (x - x0) / (x1 - x0) * w;
    let sy = |y: f64| top + h - (y - y0) / (y1 - y0) * h;
    let mut s = String::new();
    // `write!` into a String cannot fail.
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="DejaVu Sans, sans-serif" font-size="13">"#
    );
    let _ = write!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{}" y="28" text-anchor="middle" font-size="18">{}</text>"#,
        WIDTH / 2.0,
        escape(title)
    );
    for x in ticks(x0, x1, 8) {
        let px = sx(x);
        let _ = write!(
            s,
            r##"<line x1="{px:.1}" y1="{top}" x2="{px:.1}" y2="{}" stroke="#e0e0e0"/><text x="{px:.1}" y="{}" text-anchor="middle">{}</text>"##,
            top + h,
            top + h + 18.0,
            format_tick(x)
        );
    }
    for y in ticks(y0, y1, 6) {
        let py = sy(y);
        let _ = write!(
            s,
            r##"<line x1="{left}" y1="{py:.1}" x2="{}" y2="{py:.1}" stroke="#e0e0e0"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            left + w,
            left - 6.0,
            py + 4.0,
            format_tick(y)
        );
    }
    let _ = write!(
        s,
        r#"<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="black"/><text x="{}" y="{}" text-anchor="middle">{}</text><text x="20" y="{}" text-anchor="middle" transform="rotate(-90 20 {})">{}</text>"#,
        left + w / 2.0,
        HEIGHT - 15.0,
        escape(x_label),
        top + h / 2.0,
        top + h / 2.0,
        escape(y_label)
    );
    for (i, (name, pts)) in lines.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        for run in pts.split(|(x, y)| !(x.is_finite() && y.is_finite())) {
            if run.is_empty() {
                continue;
            }
            let path: Vec<String> = run
                .iter()
                .map(|&(x, y)| format!("{:.2},{:.2}", sx(x), sy(y)))
                .collect();
            let _ = write!(
                s,
                r#"<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>"#,
                path.join(" ")
            );
        }
        let ly = top + 18.0 + 18.0 * i as f64;
        let lx = left + w - 200.0;
        let _ = write!(
            s,
            r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{colour}" stroke-width="3"/><text x="{}" y="{}">{}</text>"#,
            lx + 24.0,
            lx + 30.0,
            ly + 4.0,
            escape(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

fn format_tick(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        format!("{v:.1e}")
    } else {
        let text = format!("{v:.3}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// [`lines_svg`] written to `path`.
///
/// # Errors
/// [`Error::Io`] if the file cannot be written.
pub fn write_lines_svg(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    std::fs::write(path, lines_svg(title, x_label, y_label, lines)).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_span() {
        let t = ticks(0.0, 1.0, 5);
        assert_eq!(t.len(), 6);
        assert!(
            t.iter()
                .zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
                .all(|(a, b)| (a - b).abs() < 1e-12),
            "{t:?}"
        );
        // (12.2 + 3.7) / 6 = 2.65 rounds up to a step of 5: 0, 5, 10.
        let t = ticks(-3.7, 12.2, 6);
        assert_eq!(t.len(), 3, "{t:?}");
        assert!(
            t.windows(2).all(|w| (w[1] - w[0] - 5.0).abs() < 1e-12),
            "{t:?}"
        );
        assert!(t[0] >= -3.7 && *t.last().unwrap() <= 12.2);
    }

    #[test]
    fn a_chart_has_one_polyline_per_finite_run_and_escaped_text() {
        let lines = vec![
            (
                "a <b>".to_string(),
                vec![
                    (0.0, 1.0),
                    (1.0, 2.0),
                    (2.0, f64::NAN),
                    (3.0, 1.0),
                    (4.0, 0.0),
                ],
            ),
            ("c".to_string(), vec![(0.0, 0.0)]),
        ];
        let svg = lines_svg("t & u", "x", "y", &lines);
        assert_eq!(svg.matches("<polyline").count(), 3);
        assert!(svg.contains("a &lt;b&gt;") && svg.contains("t &amp; u"));
        assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>\n"));
        // No data at all is still a valid, empty chart.
        assert!(lines_svg("empty", "x", "y", &[]).contains("</svg>"));
    }
}

//! A small dependency-free SVG writer for line plots in the style of the paper's figures:
//! one or more panels stacked vertically, each with axes, ticks, a grid, labelled series and
//! a legend.

use std::fmt::Write as _;

/// One data series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Stroke colour (any SVG colour).
    pub color: &'static str,
    /// Points (x, y); non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
    /// Dashed line.
    pub dashed: bool,
}

impl Series {
    /// A solid line.
    pub fn line(label: &str, color: &'static str, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.to_string(),
            color,
            points,
            markers: false,
            dashed: false,
        }
    }

    /// Markers only.
    pub fn dots(label: &str, color: &'static str, points: Vec<(f64, f64)>) -> Self {
        Self {
            markers: true,
            ..Self::line(label, color, points)
        }
    }

    /// A dashed line.
    pub fn dashed(label: &str, color: &'static str, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::line(label, color, points)
        }
    }
}

/// One panel: a title, axis labels and series.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
}

const W: f64 = 720.0;
const PANEL_H: f64 = 300.0;
const ML: f64 = 70.0;
const MR: f64 = 20.0;
const MT: f64 = 34.0;
const MB: f64 = 46.0;

/// "Nice" tick positions covering [lo, hi].
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 7.0)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut v = Vec::new();
    while t <= hi + 1e-9 * span && v.len() < 20 {
        v.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    v
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Renders panels stacked vertically into an SVG document.
pub fn render(panels: &[Panel]) -> String {
    let h = PANEL_H * panels.len() as f64;
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{h}" viewBox="0 0 {W} {h}" font-family="Helvetica, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect width="{W}" height="{h}" fill="white"/>"#);
    for (i, p) in panels.iter().enumerate() {
        panel(&mut o, p, i as f64 * PANEL_H);
    }
    o.push_str("</svg>\n");
    o
}

fn panel(o: &mut String, p: &Panel, y0: f64) {
    let pts = || {
        p.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts() {
        x_lo = x_lo.min(x);
        x_hi = x_hi.max(x);
        y_lo = y_lo.min(y);
        y_hi = y_hi.max(y);
    }
    if x_lo > x_hi {
        (x_lo, x_hi, y_lo, y_hi) = (0.0, 1.0, 0.0, 1.0);
    }
    if (y_hi - y_lo) < 1e-9 {
        y_lo -= 0.5;
        y_hi += 0.5;
    }
    let pad = 0.06 * (y_hi - y_lo);
    y_lo -= pad;
    y_hi += pad;
    if (x_hi - x_lo) < 1e-12 {
        x_hi = x_lo + 1.0;
    }
    let (px0, px1) = (ML, W - MR);
    let (py0, py1) = (y0 + MT, y0 + PANEL_H - MB);
    let sx = |x: f64| px0 + (x - x_lo) / (x_hi - x_lo) * (px1 - px0);
    let sy = |y: f64| py1 - (y - y_lo) / (y_hi - y_lo) * (py1 - py0);
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="14" font-weight="bold">{}</text>"#,
        (px0 + px1) / 2.0,
        y0 + 20.0,
        esc(&p.title)
    );
    for t in ticks(x_lo, x_hi) {
        let x = sx(t);
        let _ = writeln!(
            o,
            r##"<line x1="{x:.1}" y1="{py0:.1}" x2="{x:.1}" y2="{py1:.1}" stroke="#e0e0e0"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            py1 + 16.0,
            fmt_tick(t)
        );
    }
    for t in ticks(y_lo, y_hi) {
        let y = sy(t);
        let _ = writeln!(
            o,
            r##"<line x1="{px0:.1}" y1="{y:.1}" x2="{px1:.1}" y2="{y:.1}" stroke="#e0e0e0"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            px0 - 6.0,
            y + 4.0,
            fmt_tick(t)
        );
    }
    let _ = writeln!(
        o,
        r#"<rect x="{px0:.1}" y="{py0:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
        px1 - px0,
        py1 - py0
    );
    let _ = writeln!(
        o,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        (px0 + px1) / 2.0,
        py1 + 34.0,
        esc(&p.x_label)
    );
    let _ = writeln!(
        o,
        r#"<text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
        18.0,
        (py0 + py1) / 2.0,
        esc(&p.y_label)
    );
    for s in &p.series {
        if s.markers {
            for &(x, y) in s
                .points
                .iter()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
            {
                let _ = writeln!(
                    o,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="1.6" fill="{}"/>"#,
                    sx(x),
                    sy(y),
                    s.color
                );
            }
            continue;
        }
        let mut d = String::new();
        let mut pen_up = true;
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite()) {
                pen_up = true;
                continue;
            }
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if pen_up { "M" } else { "L" },
                sx(x),
                sy(y)
            );
            pen_up = false;
        }
        let dash = if s.dashed {
            r#" stroke-dasharray="6,4""#
        } else {
            ""
        };
        let _ = writeln!(
            o,
            r#"<path d="{}" fill="none" stroke="{}" stroke-width="1.4"{dash}/>"#,
            d.trim_end(),
            s.color
        );
    }
    // The legend on a white box, so that it reads over the series it may cover.
    let lx = px1 - 230.0;
    if !p.series.is_empty() {
        let _ = writeln!(
            o,
            r##"<rect x="{:.1}" y="{:.1}" width="224" height="{:.1}" fill="#ffffff" fill-opacity="0.85" stroke="#bbbbbb"/>"##,
            lx - 6.0,
            py0 + 3.0,
            16.0 * p.series.len() as f64 + 4.0
        );
    }
    for (i, s) in p.series.iter().enumerate() {
        let ly = py0 + 16.0 + 16.0 * i as f64;
        let dash = if s.dashed {
            r#" stroke-dasharray="6,4""#
        } else {
            ""
        };
        let _ = writeln!(
            o,
            r#"<line x1="{lx:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="2"{dash}/><text x="{:.1}" y="{:.1}">{}</text>"#,
            ly - 4.0,
            lx + 24.0,
            ly - 4.0,
            s.color,
            lx + 30.0,
            ly,
            esc(&s.label)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_panel_with_its_series() {
        let svg = render(&[Panel {
            title: "t<1>".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series::line(
                    "a",
                    "black",
                    vec![(0.0, 1.0), (1.0, 2.0), (f64::NAN, 0.0), (2.0, 1.0)],
                ),
                Series::dots("b", "red", vec![(0.5, 1.5)]),
            ],
        }]);
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("t&lt;1&gt;"));
        assert_eq!(svg.matches("<path").count(), 1);
        // The NaN point lifts the pen: two move-tos.
        assert_eq!(svg.matches('M').count(), 2);
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(svg.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn ticks_cover_the_range() {
        let t = ticks(0.0, 9.7);
        assert_eq!(t.first(), Some(&0.0));
        assert!(t.len() >= 4 && *t.last().unwrap_or(&0.0) <= 9.7);
    }
}

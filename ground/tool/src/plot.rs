//! Figures of a run (the paper's Figs. 8 to 10), from an LCM log of the link
//! (`ground plot FILE --out DIR`) or from the series of an in-memory
//! [`GroundState`] (the demo): each an SVG (plotters, no font library needed) and a PNG
//! (the SVG rasterised by resvg, text in the system's fonts when it has any).
//!
//! | file | what | series |
//! |---|---|---|
//! | `misalignment` | estimated misalignment (with the truth when the test bed sent it) | `reg.ALPHA_E_DEG`, `reg.BETA_E_DEG`, `testbed.TRUE_ALPHA_DEG` |
//! | `trajectory` | the tip's height before and after stiffness compensation: `p.z`, and `(p + (F - f_nom)/k z_c).z` as registration shifts its samples (f_nom = 0, its default) | `arm.TIP_POSE.p.z`, `.q.x`, `.q.y`, `ctrl.NORMAL_FORCE`, `reg.STIFFNESS_N_PER_M` |
//! | `stiffness` | the estimated stiffness | `reg.STIFFNESS_N_PER_M` |
//! | `correction` | the correction rate, both axes | `reg.CORR_Y_DEG_S`, `reg.CORR_X_DEG_S` |
//! | `force` | normal force against its set-point (and the true force when sent) | `ctrl.NORMAL_FORCE`, `ctrl.DESIRED_FORCE`, `testbed.TRUE_NORMAL_N` |
//!
//! Every x axis is on-board time in seconds; every y axis names its unit. A figure whose
//! series never came down is skipped; none at all is an error ([`PlotError::NoData`]).

use crate::client::DownlinkReceiver;
use crate::state::{Config, GroundState, Series};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why figures could not be made.
#[derive(Debug)]
pub enum PlotError {
    /// Reading the log or writing a figure failed.
    Io(String),
    /// The log is not a readable LCM event log.
    Log(String),
    /// Nothing to plot: none of the figures' series is present.
    NoData(String),
    /// Drawing failed.
    Render(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::Io(e) => write!(f, "{e}"),
            PlotError::Log(e) => write!(f, "not a readable LCM log: {e}"),
            PlotError::NoData(e) => write!(f, "nothing to plot: {e}"),
            PlotError::Render(e) => write!(f, "drawing failed: {e}"),
        }
    }
}

impl std::error::Error for PlotError {}

/// Every column the figures use (a [`Config::series_filter`] for a state that only
/// feeds figures).
pub const COLUMNS: [&str; 13] = [
    "reg.ALPHA_E_DEG",
    "reg.BETA_E_DEG",
    "testbed.TRUE_ALPHA_DEG",
    "arm.TIP_POSE.p.z",
    "arm.TIP_POSE.q.x",
    "arm.TIP_POSE.q.y",
    "ctrl.NORMAL_FORCE",
    "ctrl.DESIRED_FORCE",
    "testbed.TRUE_NORMAL_N",
    "reg.STIFFNESS_N_PER_M",
    "reg.CORR_Y_DEG_S",
    "reg.CORR_X_DEG_S",
    "ctrl.CUT_DISTANCE",
];

/// The LCM channel of the test bed's truth in a log (beside the link, never through the
/// flight software): each message a JSON object, `t_s` (on-board time, s) and the
/// values by name (`testbed.TRUE_ALPHA_DEG`, ...).
pub const TRUTH_CHANNEL: &str = "TESTBED_TRUTH";

/// One truth message ([`TRUTH_CHANNEL`]) at on-board time `t_s`.
pub fn truth_message(t_s: f64, values: &[(&str, f64)]) -> Vec<u8> {
    let mut m = serde_json::Map::new();
    m.insert("t_s".into(), serde_json::json!(t_s));
    for (k, v) in values {
        m.insert((*k).to_string(), serde_json::json!(v));
    }
    serde_json::Value::Object(m).to_string().into_bytes()
}

/// Feeds one truth message into `state` (each value as a channel of its name, unit
/// from its suffix: `_DEG` deg, `_N` N); false when it does not parse.
pub fn feed_truth(state: &mut GroundState, bytes: &[u8], ground_s: f64) -> bool {
    let Ok(serde_json::Value::Object(m)) = serde_json::from_slice::<serde_json::Value>(bytes)
    else {
        return false;
    };
    let Some(t) = m.get("t_s").and_then(|v| v.as_f64()) else {
        return false;
    };
    // The truth comes at once, beside the delayed link: it does not tell the link's
    // on-board time (which ages and staleness are measured against).
    let last_obt = state.link.last_obt_s;
    for (k, v) in &m {
        let (true, Some(v)) = (k.starts_with("testbed."), v.as_f64()) else {
            continue;
        };
        let unit = if k.ends_with("_DEG") {
            "deg"
        } else if k.ends_with("_N") {
            "N"
        } else {
            ""
        };
        state.on_named_sample(k, unit, false, std::slice::from_ref(k), t, &[v], ground_s);
    }
    state.link.last_obt_s = last_obt;
    true
}

/// A state configured to keep the figures' series for a whole run (up to 2 million
/// points each).
pub fn state_for_figures() -> GroundState {
    GroundState::with_config(Config {
        series_capacity: 2_000_000,
        series_filter: Some(COLUMNS.iter().map(|s| s.to_string()).collect()),
        ..Config::default()
    })
}

/// Reads an LCM log of the link and feeds its downlink frames (channel `downlink`)
/// and the test bed's truth ([`TRUTH_CHANNEL`], when the demo recorded it) into a
/// [`state_for_figures`]. With `key`, frames are authenticated (refused ones are
/// counted, not plotted); without, their packets are read as they are.
pub fn state_from_log(
    path: &Path,
    key: Option<&link::LinkKey>,
    downlink: &str,
) -> Result<GroundState, PlotError> {
    let f =
        std::fs::File::open(path).map_err(|e| PlotError::Io(format!("{}: {e}", path.display())))?;
    let mut reader = lcm::eventlog::LogReader::new(std::io::BufReader::new(f));
    let mut state = state_for_figures();
    // A log is replayed long after it was written: no freshness limit.
    let mut rx = key.map(|k| DownlinkReceiver::new(k.clone(), 1e9));
    let mut events = 0u64;
    loop {
        let ev = match reader.next_event() {
            Ok(Some(ev)) => ev,
            Ok(None) => break,
            Err(e) => return Err(PlotError::Log(format!("{}: {e:?}", path.display()))),
        };
        events += 1;
        let now_us = ev.utime.max(0) as u64;
        let ground_s = now_us as f64 * 1e-6;
        if ev.channel == TRUTH_CHANNEL {
            feed_truth(&mut state, &ev.data, ground_s);
            continue;
        }
        if ev.channel != downlink {
            continue;
        }
        match &mut rx {
            Some(rx) => state.on_downlink_frame(rx, &ev.data, now_us, ground_s),
            None => {
                let Ok((h, range)) = link::frame::parse(&ev.data, link::Direction::Down) else {
                    state.on_reject(link::Reject::Malformed, ground_s);
                    continue;
                };
                state.on_frame(Some(h.time_us as f64 * 1e-6), ground_s, ground_s);
                let payload = ev.data.get(range).unwrap_or_default();
                if payload.is_empty() {
                    continue;
                }
                match kernel::packet::Packet::decode(payload) {
                    Ok(p) => state.on_packet(&p, ground_s),
                    Err(_) => state.link.malformed_packets += 1,
                }
            }
        }
    }
    if events == 0 {
        return Err(PlotError::Log(format!("{}: no events", path.display())));
    }
    Ok(state)
}

/// A line's points: (on-board time s, value).
pub type Points = Vec<(f64, f64)>;

/// One line of a figure: legend and points (on-board s, value).
struct Line {
    legend: &'static str,
    points: Vec<(f64, f64)>,
}

/// One figure: file stem, title, y label (with its unit), lines.
struct Figure {
    stem: &'static str,
    title: &'static str,
    y_label: &'static str,
    lines: Vec<Line>,
}

fn pts(series: &BTreeMap<String, Series>, col: &str, scale: f64) -> Vec<(f64, f64)> {
    series.get(col).map_or(Vec::new(), |s| {
        s.points
            .iter()
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .map(|(t, v)| (*t, v * scale))
            .collect()
    })
}

/// The latest value of `s` at or before `t` (sample and hold); `s` sorted by time.
fn at(s: &[(f64, f64)], t: f64) -> Option<f64> {
    let i = s.partition_point(|(ts, _)| *ts <= t);
    i.checked_sub(1).and_then(|i| s.get(i)).map(|(_, v)| *v)
}

fn line(legend: &'static str, points: Vec<(f64, f64)>) -> Line {
    Line { legend, points }
}

/// The tip's height (base z, mm) before and after stiffness compensation: measured
/// `p.z`, and `p.z + (F / k) z_c.z` (registration's shift of a sample to f_nom = 0,
/// `z_c.z = 1 - 2 (q.x² + q.y²)` from the tip's orientation) wherever a stiffness was
/// fitted (k > 0).
pub fn trajectory(series: &BTreeMap<String, Series>) -> (Points, Points) {
    let z = pts(series, "arm.TIP_POSE.p.z", 1e3);
    let qx = pts(series, "arm.TIP_POSE.q.x", 1.0);
    let qy = pts(series, "arm.TIP_POSE.q.y", 1.0);
    let force = pts(series, "ctrl.NORMAL_FORCE", 1.0);
    let k = pts(series, "reg.STIFFNESS_N_PER_M", 1.0);
    let after = z
        .iter()
        .filter_map(|(t, zm)| {
            let kk = at(&k, *t).filter(|k| *k > 0.0)?;
            let f = at(&force, *t)?;
            let (x, y) = (at(&qx, *t)?, at(&qy, *t)?);
            let zc_z = 1.0 - 2.0 * (x * x + y * y);
            Some((*t, zm + f / kk * zc_z * 1e3))
        })
        .collect();
    (z, after)
}

fn build(series: &BTreeMap<String, Series>) -> Vec<Figure> {
    let force = pts(series, "ctrl.NORMAL_FORCE", 1.0);
    let k = pts(series, "reg.STIFFNESS_N_PER_M", 1.0);
    let (z, compensated) = trajectory(series);
    vec![
        Figure {
            stem: "misalignment",
            title: "Estimated misalignment",
            y_label: "misalignment (deg)",
            lines: vec![
                line(
                    "alpha_e (estimate, about y_c)",
                    pts(series, "reg.ALPHA_E_DEG", 1.0),
                ),
                line(
                    "beta_e (estimate, about x_c)",
                    pts(series, "reg.BETA_E_DEG", 1.0),
                ),
                line(
                    "alpha (truth, test bed)",
                    pts(series, "testbed.TRUE_ALPHA_DEG", 1.0),
                ),
            ],
        },
        Figure {
            stem: "trajectory",
            title: "Cutter trajectory before and after stiffness compensation",
            y_label: "tip z, base frame (mm)",
            lines: vec![
                line("measured (before)", z),
                line(
                    "shifted by F/k along z_c (after; where k was fitted)",
                    compensated,
                ),
            ],
        },
        Figure {
            stem: "stiffness",
            title: "Estimated stiffness",
            y_label: "stiffness (N/m)",
            lines: vec![line("k (fitted)", k)],
        },
        Figure {
            stem: "correction",
            title: "Correction rate",
            y_label: "correction rate (deg/s)",
            lines: vec![
                line("about y_c", pts(series, "reg.CORR_Y_DEG_S", 1.0)),
                line("about x_c", pts(series, "reg.CORR_X_DEG_S", 1.0)),
            ],
        },
        Figure {
            stem: "force",
            title: "Normal force against its set-point",
            y_label: "normal force (N)",
            lines: vec![
                line("measured", force),
                line("set-point", pts(series, "ctrl.DESIRED_FORCE", 1.0)),
                line("true (test bed)", pts(series, "testbed.TRUE_NORMAL_N", 1.0)),
            ],
        },
    ]
}

/// At most `max` points, evenly picked (the first and last kept).
fn thin(p: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if p.len() <= max {
        return p.to_vec();
    }
    let step = p.len().div_ceil(max);
    let mut v: Vec<(f64, f64)> = p.iter().step_by(step).copied().collect();
    if let Some(last) = p.last() {
        v.push(*last);
    }
    v
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Width and height of every figure (pixels).
pub const SIZE: (u32, u32) = (960, 540);

fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    let lines: Vec<&Line> = fig.lines.iter().filter(|l| !l.points.is_empty()).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for l in &lines {
        for (x, y) in &l.points {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-6 * y1.abs().max(1.0));
    let (y0, y1) = (y0 - pad, y1 + pad);
    let err = |e: &dyn std::fmt::Display| PlotError::Render(format!("{}: {e}", fig.stem));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(fig.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("on-board time (s)")
            .y_desc(fig.y_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|e| err(&e))?;
        for (i, l) in lines.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(thin(&l.points, 4000), c.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(l.legend)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// Rasterises an SVG to PNG bytes (text in the system's fonts, if any).
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, PlotError> {
    use resvg::{tiny_skia, usvg};
    let mut opt = usvg::Options::default();
    let db = opt.fontdb_mut();
    db.load_system_fonts();
    // The figures ask for `sans-serif`: map it to a family this machine has.
    let families: Vec<String> = db
        .faces()
        .flat_map(|f| f.families.iter().map(|(n, _)| n.clone()))
        .collect();
    let pick = [
        "DejaVu Sans",
        "Liberation Sans",
        "Noto Sans",
        "FreeSans",
        "Arial",
    ]
    .iter()
    .find(|p| families.iter().any(|f| f == *p))
    .map(|p| p.to_string())
    .or_else(|| families.first().cloned());
    if let Some(f) = pick {
        db.set_sans_serif_family(f);
    }
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| PlotError::Render(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| PlotError::Render("empty image".into()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap
        .encode_png()
        .map_err(|e| PlotError::Render(e.to_string()))
}

/// Writes the figures of these series into `out` (created if needed): each as
/// `STEM.svg` and `STEM.png`. Returns the paths written, SVG then PNG per figure.
pub fn figures(series: &BTreeMap<String, Series>, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let figs: Vec<Figure> = build(series)
        .into_iter()
        .filter(|f| f.lines.iter().any(|l| !l.points.is_empty()))
        .collect();
    if figs.is_empty() {
        return Err(PlotError::NoData(format!(
            "none of the series {} came down",
            COLUMNS.join(", ")
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| PlotError::Io(format!("{}: {e}", out.display())))?;
    let mut written = Vec::new();
    for f in &figs {
        let svg = render_svg(f)?;
        let png = svg_to_png(&svg)?;
        for (ext, bytes) in [("svg", svg.as_bytes()), ("png", png.as_slice())] {
            let p = out.join(format!("{}.{ext}", f.stem));
            std::fs::write(&p, bytes)
                .map_err(|e| PlotError::Io(format!("{}: {e}", p.display())))?;
            written.push(p);
        }
    }
    Ok(written)
}

/// `ground plot FILE --out DIR [--downlink CH]`: figures from a log; `key` authenticates
/// its frames. Prints one JSON line with the files written.
pub fn run(args: &[String], key: Option<&link::LinkKey>) -> Result<Vec<PathBuf>, PlotError> {
    let mut file = None;
    let mut out = None;
    let mut downlink = crate::transport::DOWNLINK.to_string();
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--out" => {
                out = args.get(i + 1).map(PathBuf::from);
                i += 1;
            }
            "--downlink" => {
                if let Some(d) = args.get(i + 1) {
                    downlink = d.clone();
                }
                i += 1;
            }
            a if file.is_none() && !a.starts_with("--") => file = Some(PathBuf::from(a)),
            a => return Err(PlotError::Io(format!("unexpected argument {a}"))),
        }
        i += 1;
    }
    let (Some(file), Some(out)) = (file, out) else {
        return Err(PlotError::Io("usage: ground plot FILE --out DIR".into()));
    };
    let state = state_from_log(&file, key, &downlink)?;
    let files = figures(&state.series, &out)?;
    println!(
        "{}",
        serde_json::json!({
            "figures": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "frames": state.link.frames_received,
            "frames_rejected": state.link.rejected_total(),
        })
    );
    Ok(files)
}

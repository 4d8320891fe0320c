//! The figures' content: each SVG parses, its lines hold the data that went in (more
//! than 10 points each), its axes name on-board time and the y unit; each PNG decodes
//! and is not blank. From an in-memory state, and from an LCM log of sealed downlink
//! frames (authenticated with the key; a wrong key or a corrupt log is a clear error).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ground::plot::{self, PlotError};
use ground::state::GroundState;
use kernel::packet::{Body, Packet, TlmEntry, TlmPacket};
use kernel::{Time, TimeBase, TlmValue, Value};
use std::path::Path;

fn id(name: &str) -> u32 {
    static DICT: std::sync::OnceLock<ground::dict::Dictionary> = std::sync::OnceLock::new();
    DICT.get_or_init(ground::dict::Dictionary::builtin)
        .channel_id(name)
        .unwrap()
}

/// One telemetry packet at on-board time `t` of a run where the estimate converges.
fn packet(t: f64) -> Packet {
    let alpha = 5.0 * (-t / 4.0).exp();
    let f = 10.0 + (t * 3.0).sin();
    let k = if t > 2.0 { 12_400.0 } else { 0.0 };
    let scalars = [
        ("reg.ALPHA_E_DEG", alpha),
        ("reg.BETA_E_DEG", 0.2 * alpha),
        ("reg.STIFFNESS_N_PER_M", k),
        ("reg.CORR_Y_DEG_S", if alpha > 0.5 { -0.05 } else { 0.0 }),
        ("reg.CORR_X_DEG_S", 0.0),
        ("ctrl.NORMAL_FORCE", f),
        ("ctrl.DESIRED_FORCE", 10.0),
    ];
    let mut tp = TlmPacket::default();
    let time = Time::from_micros(TimeBase::Sim, (t * 1e6).round() as u64);
    for (n, v) in scalars {
        tp.entries
            .push(TlmEntry {
                id: id(n),
                time,
                value: TlmValue::scalar(Value::F64(v)),
            })
            .unwrap();
    }
    // The blanket compresses under the force: the tip sinks by F/k (z_c = base z).
    let pose = kernel::Pose {
        p: kernel::Vec3::new(0.5 + 0.001 * t, 0.0, 0.2 - f / 12_400.0),
        q: kernel::Quat::default(),
    };
    tp.entries
        .push(TlmEntry {
            id: id("arm.TIP_POSE"),
            time,
            value: TlmValue::of(&pose),
        })
        .unwrap();
    Packet::new(0, time, Body::Telemetry(tp))
}

fn run_state() -> GroundState {
    let mut g = plot::state_for_figures();
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        g.on_packet(&packet(t), t);
        // A test-bed truth channel, as the demo feeds it.
        g.on_named_sample(
            "testbed.TRUE_ALPHA_DEG",
            "deg",
            false,
            &["testbed.TRUE_ALPHA_DEG".into()],
            t,
            &[5.0],
            t,
        );
    }
    g
}

/// The polylines' point counts and every text of an SVG.
fn svg_content(path: &Path) -> (Vec<usize>, Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let mut lines = Vec::new();
    let mut texts = Vec::new();
    for n in doc.descendants() {
        match n.tag_name().name() {
            "polyline" => {
                let pts = n.attribute("points").unwrap_or("");
                lines.push(pts.split_whitespace().count());
            }
            "path" => {
                if let Some(d) = n.attribute("d") {
                    lines.push(d.matches(['L', 'l']).count());
                }
            }
            "text" => texts.push(n.text().unwrap_or("").trim().to_string()),
            _ => {}
        }
    }
    (lines, texts)
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    let img = resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
    assert_eq!((img.width(), img.height()), plot::SIZE);
    let px = img.pixels();
    let non_white = px
        .iter()
        .filter(|p| p.red() < 200 || p.green() < 200 || p.blue() < 200)
        .count();
    // Axes, grid and lines: well above nothing, well below everything.
    assert!(
        non_white > px.len() / 200 && non_white < px.len() / 2,
        "{}: {non_white} of {} pixels drawn",
        path.display(),
        px.len()
    );
    // The first series' colour (blue) is there.
    let blue = px
        .iter()
        .filter(|p| p.blue() > 150 && p.red() < 80 && p.green() < 150)
        .count();
    assert!(blue > 200, "{}: {blue} blue pixels", path.display());
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ground-plot-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn figures_from_a_state_carry_the_series_and_units() {
    let g = run_state();
    // GROUND_PLOT_OUT=DIR keeps the figures there, to look at them.
    let keep = std::env::var_os("GROUND_PLOT_OUT").map(std::path::PathBuf::from);
    let out = keep.clone().unwrap_or_else(|| out_dir("state"));
    let files = plot::figures(&g.series, &out).unwrap();
    assert_eq!(files.len(), 10, "{files:?}");
    let expect = [
        ("misalignment", "misalignment (deg)", 3),
        ("trajectory", "tip z, base frame (mm)", 2),
        ("stiffness", "stiffness (N/m)", 1),
        ("correction", "correction rate (deg/s)", 2),
        ("force", "normal force (N)", 2),
    ];
    for (stem, ylabel, n_lines) in expect {
        let svg = out.join(format!("{stem}.svg"));
        let (lines, texts) = svg_content(&svg);
        let data: Vec<usize> = lines.iter().copied().filter(|n| *n > 10).collect();
        assert_eq!(data.len(), n_lines, "{stem}: {lines:?}");
        assert!(
            texts.iter().any(|t| t == "on-board time (s)"),
            "{stem}: {texts:?}"
        );
        assert!(texts.iter().any(|t| t == ylabel), "{stem}: {texts:?}");
        check_png(&out.join(format!("{stem}.png")));
    }
    // The compensated trajectory exists only where a stiffness was fitted (t > 2 s),
    // so it has fewer points than the measured one.
    let (lines, _) = svg_content(&out.join("trajectory.svg"));
    let mut data: Vec<usize> = lines.into_iter().filter(|n| *n > 10).collect();
    data.sort();
    assert!(data[0] < data[1] * 9 / 10, "{data:?}");
    // ... and compensation removes the force's deflection: flat at 200 mm.
    let (before, after) = plot::trajectory(&g.series);
    let span = |p: &[(f64, f64)]| {
        let lo = p.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        let hi = p.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    assert!(span(&before) > 0.1, "{}", span(&before));
    assert!(span(&after) < 1e-6, "{}", span(&after));
    assert!((after[0].1 - 200.0).abs() < 1e-6);
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn a_figure_without_its_series_is_skipped_and_none_is_an_error() {
    let mut g = plot::state_for_figures();
    for k in 0..50 {
        let t = k as f64 * 0.1;
        g.on_sample(id("reg.STIFFNESS_N_PER_M"), t, &[1000.0 + t], t);
    }
    let out = out_dir("partial");
    let files = plot::figures(&g.series, &out).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["stiffness.svg", "stiffness.png"]);
    let empty = GroundState::new();
    let e = plot::figures(&empty.series, &out).unwrap_err();
    assert!(matches!(e, PlotError::NoData(_)), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

fn write_log(path: &Path, key: &link::LinkKey) {
    let mut w = lcm::eventlog::LogWriter::new(std::fs::File::create(path).unwrap());
    let t0 = 1_700_000_000_000_000u64;
    let mut buf = [0u8; kernel::packet::MAX_PACKET];
    for k in 0..600u64 {
        let t = k as f64 * 0.01;
        let n = packet(t).encode(&mut buf).unwrap();
        let mut f = link::FrameBuf::new();
        let sent = t0 + k * 10_000;
        link::frame::seal(key, link::Direction::Down, k + 1, sent, &buf[..n], &mut f).unwrap();
        // Received 2.5 s later; an uplink frame in between is ignored.
        w.write_event((sent + 2_500_000) as i64, ground::transport::DOWNLINK, &f)
            .unwrap();
        if k % 100 == 0 {
            w.write_event(sent as i64, ground::transport::UPLINK, b"up")
                .unwrap();
        }
    }
    w.flush().unwrap();
}

#[test]
fn figures_from_a_log_of_the_link() {
    let key = link::LinkKey::new([9u8; 32]);
    let dir = out_dir("log");
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("run.lcmlog");
    write_log(&log, &key);
    let g = plot::state_from_log(&log, Some(&key), ground::transport::DOWNLINK).unwrap();
    assert_eq!(g.link.frames_received, 600);
    assert!((g.link.one_way_delay_s.unwrap() - 2.5).abs() < 1e-3);
    assert_eq!(g.series("reg.ALPHA_E_DEG").unwrap().points.len(), 600);
    let files = plot::run(
        &[
            log.display().to_string(),
            "--out".into(),
            dir.join("fig").display().to_string(),
        ],
        Some(&key),
    )
    .unwrap();
    assert_eq!(files.len(), 10);
    let (lines, texts) = svg_content(&dir.join("fig/misalignment.svg"));
    assert_eq!(
        lines.iter().filter(|n| **n > 10).count(),
        2,
        "no truth in a log"
    );
    assert!(texts.iter().any(|t| t == "misalignment (deg)"));
    // Without the key the packets are read as they are.
    let g = plot::state_from_log(&log, None, ground::transport::DOWNLINK).unwrap();
    assert_eq!(g.series("ctrl.NORMAL_FORCE").unwrap().points.len(), 600);
    // A wrong key: every frame refused, nothing to plot.
    let wrong = link::LinkKey::new([1u8; 32]);
    let g = plot::state_from_log(&log, Some(&wrong), ground::transport::DOWNLINK).unwrap();
    assert_eq!(g.link.frames_received, 0);
    assert_eq!(g.link.rejected_total(), 600);
    let e = plot::figures(&g.series, &dir.join("none")).unwrap_err();
    assert!(e.to_string().starts_with("nothing to plot"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_corrupt_or_missing_log_is_a_clear_error() {
    let dir = out_dir("corrupt");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.lcmlog");
    std::fs::write(&bad, b"this is not an LCM log at all, just text").unwrap();
    let e = plot::state_from_log(&bad, None, "FSW_DOWNLINK").unwrap_err();
    assert!(matches!(e, PlotError::Log(_)), "{e}");
    assert!(e.to_string().contains("not a readable LCM log"), "{e}");
    let e = plot::state_from_log(&dir.join("missing"), None, "FSW_DOWNLINK").unwrap_err();
    assert!(matches!(e, PlotError::Io(_)), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

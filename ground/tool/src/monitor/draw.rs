//! Rendering of the monitor: a pure function of the [`GroundState`] and the [`UiState`]
//! (no I/O, no clock: ages and stages use the state's ground time).
//!
//! Layout (80x24 and up): the tab bar, the status line (link up/down, on-board time,
//! delays, round trip, frames), the screen, a message line and the help bar.

use super::{ChartKind, Tab, UiState};
use crate::state::{CommandStage, GroundState, TeleopPose};
use kernel::{CmdStatus, Severity};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::canvas::{Canvas, Points};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table, Tabs,
};

/// Draws the whole monitor into `frame`.
pub fn draw(frame: &mut Frame, state: &GroundState, ui: &UiState) {
    let [tabs, status, body, message, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(1),
        Constraint::Min(5),
        Constraint::Length(1),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    let titles: Vec<Line> = Tab::ALL
        .iter()
        .enumerate()
        .map(|(i, t)| Line::from(format!("{} {}", i + 1, t.title())))
        .collect();
    let selected = Tab::ALL.iter().position(|t| *t == ui.tab).unwrap_or(0);
    frame.render_widget(
        Tabs::new(titles)
            .select(selected)
            .highlight_style(Style::new().add_modifier(Modifier::REVERSED | Modifier::BOLD))
            .padding("", "")
            .divider(" "),
        tabs,
    );
    frame.render_widget(status_line(state), status);
    match ui.tab {
        Tab::Values => values(frame, body, state, ui),
        Tab::Events => events(frame, body, state, ui),
        Tab::Commands => commands(frame, body, state, ui),
        Tab::Link => link(frame, body, state),
        Tab::Charts => charts(frame, body, state, ui),
        Tab::Teleop => teleop(frame, body, state, ui),
    }
    let msg = if ui.editing_filter {
        Line::from(vec![
            Span::styled("filter: ", Style::new().fg(Color::Yellow)),
            Span::raw(format!("{}_", ui.filter)),
        ])
    } else {
        Line::from(Span::styled(
            ui.message.clone(),
            Style::new().fg(Color::Yellow),
        ))
    };
    frame.render_widget(Paragraph::new(msg), message);
    frame.render_widget(
        Paragraph::new(Line::from(help_text(ui))).style(Style::new().bg(Color::DarkGray)),
        help,
    );
}

/// The help bar's keys for the screen shown.
pub fn help_text(ui: &UiState) -> String {
    let extra = match ui.tab {
        Tab::Values | Tab::Commands => "Up/Dn scroll  / filter",
        Tab::Events => "s severity  / filter  Up/Dn",
        Tab::Link => "",
        Tab::Charts => "c chart  +/- zoom",
        Tab::Teleop => "arrows jog xy  PgUp/Dn z  [ ] step",
    };
    format!("Tab/1-6 screen  {extra}  Space STOP  q quit")
}

fn secs(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.2} s"))
}

fn status_line(state: &GroundState) -> Paragraph<'static> {
    let up = state.link_up();
    let link = if up {
        Span::styled(" LINK UP ", Style::new().fg(Color::Black).bg(Color::Green))
    } else {
        Span::styled(
            " LINK DOWN ",
            Style::new()
                .fg(Color::White)
                .bg(Color::Red)
                .add_modifier(Modifier::BOLD),
        )
    };
    let text = format!(
        " OBT {}  delay {}  rtt {}  rx {}  rej {}",
        state
            .onboard_now()
            .map_or("-".into(), |t| format!("{t:.2}")),
        secs(state.downlink_delay_s()),
        secs(state.last_round_trip_s()),
        state.link.frames_received,
        state.link.rejected_total()
    );
    Paragraph::new(Line::from(vec![link, Span::raw(text)]))
}

fn matches_filter(ui: &UiState, texts: &[&str]) -> bool {
    if ui.filter.is_empty() {
        return true;
    }
    let f = ui.filter.to_lowercase();
    texts.iter().any(|t| t.to_lowercase().contains(&f))
}

fn title(s: String) -> Block<'static> {
    Block::new().borders(Borders::ALL).title(s)
}

/// Wraps a value's text at `, ` to lines of at most `width` characters.
fn wrap_value(text: &str, width: usize) -> Vec<String> {
    let width = width.max(8);
    let mut lines = vec![String::new()];
    for (i, part) in text.split(", ").enumerate() {
        let piece = if i == 0 {
            part.to_string()
        } else {
            format!(", {part}")
        };
        let last = lines.last_mut().map_or(0, |l| l.len());
        if last > 0 && last + piece.len() > width {
            lines.push(piece.trim_start_matches(", ").to_string());
        } else if let Some(l) = lines.last_mut() {
            l.push_str(&piece);
        }
    }
    lines
}

fn values(frame: &mut Frame, area: Rect, state: &GroundState, ui: &UiState) {
    let shown: Vec<_> = state
        .channels
        .values()
        .filter(|c| matches_filter(ui, &[&c.name]))
        .collect();
    let widths = [
        Constraint::Length(24),
        Constraint::Min(20),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(5),
    ];
    // The value column's width: what is left of the borders, fixed columns and gaps.
    let value_w = (area.width as usize).saturating_sub(2 + 24 + 7 + 8 + 5 + 4);
    let rows: Vec<Row> = shown
        .iter()
        .skip(ui.scroll)
        .map(|c| {
            let stale = state.is_stale(c);
            let lines = wrap_value(&c.value_text(), value_w);
            let h = lines.len() as u16;
            let age = state.age_s(c).map_or("-".into(), |a| format!("{a:.2}"));
            let mark = if stale {
                Cell::from("STALE").style(Style::new().fg(Color::Red).add_modifier(Modifier::BOLD))
            } else if c.on_change {
                Cell::from("chg")
            } else {
                Cell::from("ok").style(Style::new().fg(Color::Green))
            };
            Row::new(vec![
                Cell::from(c.name.clone()),
                Cell::from(Text::from(
                    lines.into_iter().map(Line::from).collect::<Vec<_>>(),
                )),
                Cell::from(c.unit),
                Cell::from(age),
                mark,
            ])
            .height(h.max(1))
        })
        .collect();
    let t = Table::new(rows, widths)
        .header(
            Row::new(vec!["Channel", "Value", "Unit", "Age s", ""])
                .style(Style::new().add_modifier(Modifier::BOLD)),
        )
        .block(title(format!(
            "Latest values ({}/{}){}",
            shown.len(),
            state.channels.len(),
            if ui.filter.is_empty() {
                String::new()
            } else {
                format!(" filter '{}'", ui.filter)
            }
        )));
    frame.render_widget(t, area);
}

/// The colour of a severity.
pub fn severity_style(s: Severity) -> Style {
    match s {
        Severity::Fatal => Style::new()
            .fg(Color::White)
            .bg(Color::Red)
            .add_modifier(Modifier::BOLD),
        Severity::WarningHi => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        Severity::WarningLo => Style::new().fg(Color::Yellow),
        Severity::Command => Style::new().fg(Color::Cyan),
        Severity::ActivityHi => Style::new().fg(Color::Green),
        Severity::ActivityLo => Style::new(),
        Severity::Diagnostic => Style::new().fg(Color::DarkGray),
    }
}

fn events(frame: &mut Frame, area: Rect, state: &GroundState, ui: &UiState) {
    let shown: Vec<_> = state
        .events
        .iter()
        .rev()
        .filter(|e| e.severity <= ui.min_severity && matches_filter(ui, &[&e.name, &e.text]))
        .collect();
    let rows: Vec<Row> = shown
        .iter()
        .skip(ui.scroll)
        .map(|e| {
            Row::new(vec![
                Cell::from(format!("{:.3}", e.obt_s)),
                Cell::from(e.severity.name()),
                Cell::from(e.name.clone()),
                Cell::from(e.text.clone()),
            ])
            .style(severity_style(e.severity))
        })
        .collect();
    let t = Table::new(
        rows,
        [
            Constraint::Length(9),
            Constraint::Length(11),
            Constraint::Length(24),
            Constraint::Min(10),
        ],
    )
    .header(
        Row::new(vec!["OBT s", "Severity", "Event", "Text"])
            .style(Style::new().add_modifier(Modifier::BOLD)),
    )
    .block(title(format!(
        "Events ({}/{}, newest first) >= {}{}",
        shown.len(),
        state.events.len(),
        ui.min_severity.name(),
        if ui.filter.is_empty() {
            String::new()
        } else {
            format!(" filter '{}'", ui.filter)
        }
    )));
    frame.render_widget(t, area);
}

fn rel(now: f64, t: Option<f64>) -> String {
    t.map_or("-".into(), |t| format!("{:+.1}", t - now))
}

fn stage_style(s: CommandStage) -> Style {
    match s {
        CommandStage::Responded(CmdStatus::Ok) => Style::new().fg(Color::Green),
        CommandStage::Responded(_) => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        CommandStage::OnBoard => Style::new().fg(Color::Magenta),
        CommandStage::Sent => Style::new().fg(Color::Yellow),
        CommandStage::Queued => Style::new().fg(Color::DarkGray),
    }
}

/// A sequence number in the 5 columns the table gives it: whole up to 99999, else its
/// last four digits after an ellipsis (the session's numbers persist across runs and grow
/// long; the last digits tell neighbouring commands apart).
fn short_seq(seq: u32) -> String {
    if seq < 100_000 {
        seq.to_string()
    } else {
        format!("\u{2026}{:04}", seq % 10_000)
    }
}

fn commands(frame: &mut Frame, area: Rect, state: &GroundState, ui: &UiState) {
    let now = state.now_s;
    let shown: Vec<_> = state
        .commands
        .iter()
        .rev()
        .filter(|c| matches_filter(ui, &[&c.name]))
        .collect();
    let rows: Vec<Row> = shown
        .iter()
        .skip(ui.scroll)
        .map(|c| {
            let stage = c.stage(now);
            let name = if c.args.is_empty() {
                c.name.clone()
            } else {
                format!("{} {}", c.name, c.args.join(" "))
            };
            Row::new(vec![
                Cell::from(short_seq(c.seq)),
                Cell::from(name),
                Cell::from(stage.name()).style(stage_style(stage)),
                Cell::from(rel(now, Some(c.queued_s))),
                Cell::from(rel(now, c.sent_s)),
                Cell::from(rel(now, c.expected_on_board_s)),
                Cell::from(rel(now, c.response_s)),
                Cell::from(c.round_trip_s().map_or("-".into(), |r| format!("{r:.2}"))),
            ])
        })
        .collect();
    let t = Table::new(
        rows,
        [
            Constraint::Length(5),
            Constraint::Min(16),
            Constraint::Length(16),
            Constraint::Length(6),
            Constraint::Length(6),
            Constraint::Length(6),
            Constraint::Length(6),
            Constraint::Length(5),
        ],
    )
    .header(
        Row::new(vec![
            "Seq", "Command", "Stage", "Queued", "Sent", "Board", "Resp", "RTT",
        ])
        .style(Style::new().add_modifier(Modifier::BOLD)),
    )
    .block(title(format!(
        "Commands ({}, newest first; times in s from now)",
        shown.len()
    )));
    frame.render_widget(t, area);
}

fn link(frame: &mut Frame, area: Rect, state: &GroundState) {
    let l = &state.link;
    let up = state.link_up();
    let mut lines = vec![
        Line::from(vec![
            Span::raw("link            "),
            if up {
                Span::styled(
                    "UP",
                    Style::new().fg(Color::Green).add_modifier(Modifier::BOLD),
                )
            } else {
                Span::styled(
                    "DOWN",
                    Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
                )
            },
        ]),
        Line::from(format!(
            "one-way delay   {} (down, last)  min {}",
            secs(l.one_way_delay_s),
            secs(l.min_delay_s)
        )),
        Line::from(format!(
            "uplink delay    {}{}",
            secs(state.uplink_delay_s()),
            if l.uplink_delay_s.is_some() {
                " (configured)"
            } else {
                " (estimated)"
            }
        )),
        Line::from(format!(
            "round trip      {} (last command)",
            secs(state.last_round_trip_s())
        )),
        Line::from(format!(
            "last frame      {} ago",
            secs(state.since_last_frame_s())
        )),
        Line::from(format!(
            "on-board time   {} (estimated now)",
            secs(state.onboard_now())
        )),
        Line::from(format!("frames sent     {}", l.frames_sent)),
        Line::from(format!("frames received {}", l.frames_received)),
        Line::from(format!(
            "frames rejected {}  (bad packets {})",
            l.rejected_total(),
            l.malformed_packets
        )),
    ];
    for r in link::Reject::ALL {
        let n = l.rejected[r.index()];
        let style = if n > 0 {
            Style::new().fg(Color::Red)
        } else {
            Style::new()
        };
        lines.push(Line::styled(format!("  {:<13} {n}", r.name()), style));
    }
    lines.push(Line::from(format!(
        "events {} (dropped {})  responses unmatched {}",
        state.events.len(),
        state.events_dropped,
        state.unmatched_responses
    )));
    frame.render_widget(Paragraph::new(lines).block(title("Link".into())), area);
}

const LINE_COLOURS: [Color; 4] = [Color::Cyan, Color::Yellow, Color::Magenta, Color::Green];

/// What a chart draws: each line's legend and points, the x bounds and the y bounds.
pub type ChartData = (Vec<(&'static str, Vec<(f64, f64)>)>, [f64; 2], [f64; 2]);

/// The points of each of a chart's lines within its window (at most `max` each), the
/// window's x bounds and the y bounds.
pub fn chart_data(state: &GroundState, kind: ChartKind, window_s: f64, max: usize) -> ChartData {
    let t1 = state.link.last_obt_s.unwrap_or(0.0);
    let t0 = t1 - window_s;
    let mut out = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (col, legend, scale) in kind.lines() {
        let Some(s) = state.series(col) else { continue };
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(t, v)| *t >= t0 && v.is_finite())
            .map(|(t, v)| (*t, v * scale))
            .collect();
        let step = pts.len().div_ceil(max.max(1)).max(1);
        let pts: Vec<(f64, f64)> = pts.into_iter().step_by(step).collect();
        for (_, v) in &pts {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        out.push((*legend, pts));
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(1e-3);
    (out, [t0.max(0.0), t1.max(t0 + 1e-3)], [lo - pad, hi + pad])
}

fn charts(frame: &mut Frame, area: Rect, state: &GroundState, ui: &UiState) {
    let (lines, xb, yb) = chart_data(state, ui.chart, ui.chart_window_s, 400);
    let datasets: Vec<Dataset> = lines
        .iter()
        .enumerate()
        .map(|(i, (name, pts))| {
            Dataset::default()
                .name(*name)
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(LINE_COLOURS[i % LINE_COLOURS.len()]))
                .data(pts)
        })
        .collect();
    let f = |v: f64| format!("{v:.1}");
    let fy = |v: f64| {
        if (yb[1] - yb[0]) < 0.1 {
            format!("{v:.3}")
        } else {
            format!("{v:.1}")
        }
    };
    let chart = Chart::new(datasets)
        .block(title(format!(
            "{} ({}) vs on-board time, last {} s  [c: next chart]",
            ui.chart.title(),
            ui.chart.unit(),
            ui.chart_window_s
        )))
        .x_axis(Axis::default().title("OBT s").bounds(xb).labels(vec![
            f(xb[0]),
            f((xb[0] + xb[1]) / 2.0),
            f(xb[1]),
        ]))
        .y_axis(
            Axis::default()
                .title(ui.chart.unit())
                .bounds(yb)
                .labels(vec![fy(yb[0]), fy((yb[0] + yb[1]) / 2.0), fy(yb[1])]),
        );
    frame.render_widget(chart, area);
}

fn pose_text(p: Option<&TeleopPose>) -> String {
    p.map_or("-".into(), |p| {
        format!(
            "{:8.1} {:8.1} {:8.1}",
            p.position_m[0] * 1e3,
            p.position_m[1] * 1e3,
            p.position_m[2] * 1e3
        )
    })
}

fn teleop(frame: &mut Frame, area: Rect, state: &GroundState, ui: &UiState) {
    let tv = &state.teleop;
    let [left, right] =
        Layout::horizontal([Constraint::Min(46), Constraint::Length(30)]).areas(area);
    let [poses, segs, stop] = Layout::vertical([
        Constraint::Length(5),
        Constraint::Min(3),
        Constraint::Length(3),
    ])
    .areas(left);
    let diff = match (&tv.predicted, &tv.confirmed) {
        (Some(p), Some(c)) => {
            let d: f64 = (0..3)
                .map(|k| (p.position_m[k] - c.position_m[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            format!("{:.1} mm", d * 1e3)
        }
        _ => "-".into(),
    };
    let pose_lines = vec![
        Line::from("            x mm     y mm     z mm"),
        Line::styled(
            format!("predicted {}", pose_text(tv.predicted.as_ref())),
            Style::new().fg(Color::Cyan),
        ),
        Line::styled(
            format!(
                "confirmed {}  @{}",
                pose_text(tv.confirmed.as_ref()),
                tv.confirmed_obt_s.map_or("-".into(), |t| format!("{t:.1}"))
            ),
            Style::new().fg(Color::Green),
        ),
    ];
    frame.render_widget(
        Paragraph::new(pose_lines).block(title(format!(
            "Cutter: predicted vs confirmed (gap {diff})"
        ))),
        poses,
    );
    let now_obt = state.onboard_now();
    let rows: Vec<Row> = tv
        .segments
        .iter()
        .map(|s| {
            let until = now_obt.map_or("-".into(), |n| format!("{:+.1}", s.executes_obt_s - n));
            Row::new(vec![
                Cell::from(format!("{}", s.id)),
                Cell::from(s.label.clone()),
                Cell::from(s.state.name()),
                Cell::from(format!("{:.1}", s.executes_obt_s)),
                Cell::from(until),
            ])
        })
        .collect();
    frame.render_widget(
        Table::new(
            rows,
            [
                Constraint::Length(4),
                Constraint::Min(10),
                Constraint::Length(9),
                Constraint::Length(7),
                Constraint::Length(6),
            ],
        )
        .header(
            Row::new(vec!["Id", "Segment", "State", "Exec", "in s"])
                .style(Style::new().add_modifier(Modifier::BOLD)),
        )
        .block(title(format!(
            "Segments in flight ({}), jog step {} mm",
            tv.segments.len(),
            ui.jog_step_m * 1e3
        ))),
        segs,
    );
    let stop_text = match (tv.stop_effect_in_s, tv.stop_effect_obt_s) {
        (Some(d), Some(t)) => format!("[Space] STOP: takes effect in {d:.1} s (OBT {t:.1})"),
        (Some(d), None) => format!("[Space] STOP: takes effect in {d:.1} s"),
        _ => "[Space] STOP: takes effect after the (unknown) uplink delay".into(),
    };
    frame.render_widget(
        Paragraph::new(Line::styled(
            stop_text,
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        ))
        .block(Block::new().borders(Borders::ALL)),
        stop,
    );
    // The plane of the cut (x, y in mm): path ahead, predicted and confirmed.
    let mut xs: Vec<[f64; 3]> = tv.path_ahead.clone();
    xs.extend(tv.predicted.iter().map(|p| p.position_m));
    xs.extend(tv.confirmed.iter().map(|p| p.position_m));
    let (cx, cy) = xs.last().map_or((0.0, 0.0), |p| (p[0] * 1e3, p[1] * 1e3));
    let span = xs
        .iter()
        .map(|p| ((p[0] * 1e3 - cx).abs()).max((p[1] * 1e3 - cy).abs()))
        .fold(10.0f64, f64::max)
        * 1.2;
    let path: Vec<(f64, f64)> = tv
        .path_ahead
        .iter()
        .map(|p| (p[0] * 1e3, p[1] * 1e3))
        .collect();
    let pred: Vec<(f64, f64)> = tv
        .predicted
        .iter()
        .map(|p| (p.position_m[0] * 1e3, p.position_m[1] * 1e3))
        .collect();
    let conf: Vec<(f64, f64)> = tv
        .confirmed
        .iter()
        .map(|p| (p.position_m[0] * 1e3, p.position_m[1] * 1e3))
        .collect();
    let canvas = Canvas::default()
        .block(title("x-y mm: P pred C conf".into()))
        .marker(Marker::Braille)
        .x_bounds([cx - span, cx + span])
        .y_bounds([cy - span, cy + span])
        .paint(move |ctx| {
            ctx.draw(&Points {
                coords: &path,
                color: Color::DarkGray,
            });
            for (x, y) in &conf {
                ctx.print(*x, *y, Span::styled("C", Style::new().fg(Color::Green)));
            }
            for (x, y) in &pred {
                ctx.print(*x, *y, Span::styled("P", Style::new().fg(Color::Cyan)));
            }
        });
    frame.render_widget(canvas, right);
}

#[cfg(test)]
mod tests {
    use super::short_seq;

    #[test]
    fn long_sequence_numbers_keep_their_last_digits() {
        assert_eq!(short_seq(42), "42");
        assert_eq!(short_seq(99_999), "99999");
        assert_eq!(short_seq(1_234_567_890), "\u{2026}7890");
        assert_eq!(short_seq(1_234_560_007), "\u{2026}0007");
    }
}

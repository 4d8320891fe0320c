//! The monitor's screens, rendered with ratatui's `TestBackend` at 80x24: each shows the
//! values, events, command history, link figures, chart and teleop data that went into
//! the state; the keys switch screens, filter, and produce the operator's actions.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ground::client::encode_command;
use ground::monitor::{self, JogAxis, OperatorAction, Tab, UiState};
use ground::state::{GroundState, SegmentState, SegmentView, TeleopPose};
use kernel::{CmdStatus, Severity};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn id(name: &str) -> u32 {
    static DICT: std::sync::OnceLock<ground::dict::Dictionary> = std::sync::OnceLock::new();
    DICT.get_or_init(ground::dict::Dictionary::builtin)
        .channel_id(name)
        .unwrap()
}

/// A state as after a few seconds of a run: telemetry, events, commands, rejects.
fn state() -> GroundState {
    let mut g = GroundState::new();
    g.set_uplink_delay(Some(2.5));
    g.on_frame(Some(1000.0), 1002.5, 100.0);
    for k in 0..200 {
        let t = 10.0 + k as f64 * 0.01;
        let alpha = 4.0 - k as f64 * 0.01;
        g.on_sample(id("reg.ALPHA_E_DEG"), t, &[alpha], 100.0);
        g.on_sample(
            id("ctrl.NORMAL_FORCE"),
            t,
            &[9.0 + (k % 7) as f64 * 0.1],
            100.0,
        );
        g.on_sample(id("ctrl.DESIRED_FORCE"), t, &[10.0], 100.0);
    }
    // Silent since 5 s on board: stale.
    g.on_sample(id("reg.CORR_Y_DEG_S"), 7.0, &[0.05], 100.0);
    g.on_sample(id("ctrl.MODE"), 3.0, &[3.0], 100.0);
    g.on_sample(
        id("arm.TIP_POSE"),
        11.99,
        &[0.512, -0.034, 0.275, 1.0, 0.0, 0.0, 0.0],
        100.0,
    );
    g.on_event(
        10.5,
        Severity::WarningHi,
        "ctrl.FORCE_LIMIT".into(),
        "normal force 21.5 N above its limit".into(),
        100.0,
    );
    g.on_event(
        11.0,
        Severity::ActivityHi,
        "reg.ESTIMATE_READY".into(),
        "first estimate 3.9 deg".into(),
        100.0,
    );
    g.on_event(
        11.5,
        Severity::Diagnostic,
        "reg.WINDOW".into(),
        "window 40 % full".into(),
        100.0,
    );
    let stop = encode_command("ctrl.STOP", &[], 41).unwrap().opcode;
    let force = encode_command("ctrl.SET_FORCE", &["12".into()], 42)
        .unwrap()
        .opcode;
    g.on_command(41, stop, &[], 95.0);
    g.on_response(41, stop, CmdStatus::Ok, 100.0);
    g.on_command(42, force, &["12".into()], 99.0);
    g.on_response(42, force, CmdStatus::ValidationError, 100.0);
    g.on_command_queued(43, stop, &[], 100.0);
    g.on_reject(link::Reject::BadMac, 100.0);
    g.on_reject(link::Reject::BadMac, 100.0);
    g.on_reject(link::Reject::Replay, 100.0);
    g.tick(100.2);
    g
}

fn render(g: &GroundState, ui: &UiState) -> Vec<String> {
    monitor::render_lines(g, ui, 80, 24)
}

fn on(tab: Tab) -> UiState {
    UiState {
        tab,
        ..UiState::default()
    }
}

fn row_with<'a>(screen: &'a [String], needle: &str) -> &'a str {
    screen
        .iter()
        .find(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("no line with {needle:?} in\n{}", screen.join("\n")))
}

#[test]
fn every_screen_fits_80x24_with_tabs_status_and_help() {
    let g = state();
    for tab in Tab::ALL {
        let s = render(&g, &on(tab));
        assert_eq!(s.len(), 24);
        for t in Tab::ALL {
            assert!(s[0].contains(t.title()), "{tab:?}: tab bar {:?}", s[0]);
        }
        assert!(s[1].contains("LINK UP"), "{:?}", s[1]);
        assert!(
            s[23].contains("q quit") && s[23].contains("Space STOP"),
            "{:?}",
            s[23]
        );
        assert!(s[23].trim_end().len() <= 80);
    }
}

#[test]
fn values_screen_shows_value_unit_age_and_stale_marker() {
    let g = state();
    let s = render(&g, &on(Tab::Values));
    let alpha = row_with(&s, "reg.ALPHA_E_DEG");
    assert!(alpha.contains("2.0100") && alpha.contains("deg"), "{alpha}");
    assert!(alpha.contains(" ok"), "{alpha}");
    // Age: on-board now is 11.99 + 0.2 s since the frame + 2.5 s delay.
    assert!(alpha.contains("2.70"), "{alpha}");
    let corr = row_with(&s, "reg.CORR_Y_DEG_S");
    assert!(corr.contains("STALE") && corr.contains("deg/s"), "{corr}");
    let mode = row_with(&s, "ctrl.MODE");
    assert!(mode.contains("chg") && !mode.contains("STALE"), "{mode}");
    // The structured pose shown whole, wrapped over lines.
    let all = s.join("\n");
    for part in ["0.5120", "-0.0340", "0.2750"] {
        assert!(all.contains(part), "{part} missing in\n{all}");
    }
    let pose_row = s.iter().position(|l| l.contains("arm.TIP_POSE")).unwrap();
    // Seven scalars over two lines: the quaternion's end on the second.
    assert!(
        s[pose_row].contains("[0.5120, -0.0340, 0.2750, 1"),
        "{}",
        s[pose_row]
    );
    assert!(s[pose_row + 1].contains("0, 0]"), "{}", s[pose_row + 1]);
}

#[test]
fn values_filter_keeps_matching_channels() {
    let g = state();
    let mut ui = on(Tab::Values);
    for k in [
        KeyCode::Char('/'),
        KeyCode::Char('f'),
        KeyCode::Char('o'),
        KeyCode::Enter,
    ] {
        monitor::handle_key(&mut ui, KeyEvent::new(k, KeyModifiers::NONE));
    }
    assert_eq!(ui.filter, "fo");
    let s = render(&g, &ui);
    assert!(s.iter().any(|l| l.contains("ctrl.NORMAL_FORCE")));
    assert!(!s.iter().any(|l| l.contains("reg.ALPHA_E_DEG")));
}

#[test]
fn events_screen_newest_first_coloured_and_filtered_by_severity() {
    let g = state();
    let s = render(&g, &on(Tab::Events));
    let hi = s
        .iter()
        .position(|l| l.contains("ctrl.FORCE_LIMIT"))
        .unwrap();
    let act = s
        .iter()
        .position(|l| l.contains("reg.ESTIMATE_READY"))
        .unwrap();
    let diag = s.iter().position(|l| l.contains("reg.WINDOW")).unwrap();
    assert!(diag < act && act < hi, "newest first");
    assert!(s[hi].contains("WARNING_HI") && s[hi].contains("21.5 N"));
    // Colour by severity: the warning's cells are red.
    let mut t = Terminal::new(TestBackend::new(80, 24)).unwrap();
    t.draw(|f| monitor::draw(f, &g, &on(Tab::Events))).unwrap();
    let x = s[hi].find("WARNING_HI").unwrap() as u16;
    let cell = &t.backend().buffer()[(x, hi as u16)];
    assert_eq!(cell.fg, ratatui::style::Color::Red);
    // `s` raises the lowest severity shown: Diagnostic goes first.
    let mut ui = on(Tab::Events);
    monitor::handle_key(
        &mut ui,
        KeyEvent::new(KeyCode::Char('s'), KeyModifiers::NONE),
    );
    assert_eq!(ui.min_severity, Severity::ActivityLo);
    let s = render(&g, &ui);
    assert!(!s.iter().any(|l| l.contains("reg.WINDOW")));
    assert!(s.iter().any(|l| l.contains("reg.ESTIMATE_READY")));
}

#[test]
fn commands_screen_shows_each_stage_status_and_round_trip() {
    let g = state();
    let s = render(&g, &on(Tab::Commands));
    let ok = row_with(&s, "│41 ");
    assert!(
        ok.contains("ctrl.STOP") && ok.contains("OK") && ok.contains("5.00"),
        "{ok}"
    );
    let bad = row_with(&s, "ctrl.SET_FORCE 12");
    assert!(
        bad.contains("VALIDATION_ERROR") && bad.contains("1.00"),
        "{bad}"
    );
    let q = row_with(&s, "│43 ");
    assert!(q.contains("QUEUED"), "{q}");
    // Newest first.
    let i43 = s.iter().position(|l| l.contains("QUEUED")).unwrap();
    let i41 = s.iter().position(|l| l.contains(" OK ")).unwrap();
    assert!(i43 < i41);
}

#[test]
fn link_screen_shows_delay_frames_rejects_by_reason_and_state() {
    let g = state();
    let s = render(&g, &on(Tab::Link));
    assert!(row_with(&s, "one-way delay").contains("2.50 s"));
    assert!(row_with(&s, "frames sent").contains(" 2"));
    assert!(row_with(&s, "frames received").contains(" 1"));
    assert!(row_with(&s, "frames rejected").contains(" 3"));
    assert!(row_with(&s, "bad_mac").contains(" 2"), "{s:#?}");
    assert!(row_with(&s, "replay").contains(" 1"));
    assert!(row_with(&s, "last frame").contains("0.20 s"));
    assert!(row_with(&s, "link  ").contains("UP"));
    // Silence past the timeout: down.
    let mut g = g;
    g.tick(110.0);
    let s = render(&g, &on(Tab::Link));
    assert!(s[1].contains("LINK DOWN"));
}

#[test]
fn charts_screen_draws_several_channels_against_on_board_time() {
    let g = state();
    let mut ui = on(Tab::Charts);
    monitor::handle_key(
        &mut ui,
        KeyEvent::new(KeyCode::Char('c'), KeyModifiers::NONE),
    );
    assert_eq!(ui.chart, monitor::ChartKind::Force);
    let s = render(&g, &ui);
    let all = s.join("\n");
    assert!(all.contains("Normal force vs set-point (N)"), "{all}");
    assert!(all.contains("OBT s") && all.contains("measured") && all.contains("set-point"));
    // The x axis ends at the newest on-board time.
    assert!(all.contains("11.99") || all.contains("12.0"), "{all}");
    let braille = all
        .chars()
        .filter(|c| ('\u{2801}'..='\u{28FF}').contains(c))
        .count();
    assert!(braille > 20, "{braille} plotted cells\n{all}");
    // The data behind it: two lines, both non-empty.
    let (lines, xb, _) = monitor::draw::chart_data(&g, ui.chart, 30.0, 400);
    assert_eq!(lines.len(), 2);
    assert!(lines.iter().all(|(_, p)| p.len() == 200));
    assert!((xb[1] - 11.99).abs() < 1e-9);
}

#[test]
fn teleop_screen_shows_predicted_confirmed_segments_and_when_stop_acts() {
    let mut g = state();
    g.teleop.predicted = Some(TeleopPose {
        position_m: [0.522, -0.034, 0.275],
        quat_wxyz: [1.0, 0.0, 0.0, 0.0],
    });
    g.teleop.segments = vec![
        SegmentView {
            id: 7,
            label: "+x 5 mm".into(),
            state: SegmentState::Sent,
            executes_obt_s: 15.2,
            duration_s: 0.5,
            target: TeleopPose::default(),
        },
        SegmentView {
            id: 8,
            label: "+x 5 mm".into(),
            state: SegmentState::Queued,
            executes_obt_s: 15.7,
            duration_s: 0.5,
            target: TeleopPose::default(),
        },
    ];
    let s = render(&g, &on(Tab::Teleop));
    let all = s.join("\n");
    assert!(row_with(&s, "│predicted").contains("522.0"), "{all}");
    assert!(row_with(&s, "│confirmed").contains("512.0"), "{all}");
    assert!(all.contains("gap 10.0 mm"), "{all}");
    let seg = row_with(&s, "│7 ");
    assert!(seg.contains("sent") && seg.contains("15.2"), "{seg}");
    assert!(row_with(&s, "│8 ").contains("queued"));
    // The stop: uplink delay 2.5 s, on board at now (11.99 + 0.2 + 2.5) + 2.5.
    let stop = row_with(&s, "STOP: takes effect");
    assert!(
        stop.contains("in 2.5 s") && stop.contains("OBT 17.2"),
        "{stop}"
    );
}

#[test]
fn keys_switch_screens_and_produce_operator_actions() {
    let key = |c| KeyEvent::new(c, KeyModifiers::NONE);
    let mut ui = UiState::default();
    assert_eq!(monitor::handle_key(&mut ui, key(KeyCode::Tab)), None);
    assert_eq!(ui.tab, Tab::Events);
    monitor::handle_key(&mut ui, key(KeyCode::BackTab));
    monitor::handle_key(&mut ui, key(KeyCode::BackTab));
    assert_eq!(ui.tab, Tab::Teleop);
    monitor::handle_key(&mut ui, key(KeyCode::Char('3')));
    assert_eq!(ui.tab, Tab::Commands);
    // Arrows scroll outside the teleop screen, jog on it.
    assert_eq!(monitor::handle_key(&mut ui, key(KeyCode::Down)), None);
    assert_eq!(ui.scroll, 1);
    monitor::handle_key(&mut ui, key(KeyCode::Char('6')));
    assert_eq!(
        monitor::handle_key(&mut ui, key(KeyCode::Right)),
        Some(OperatorAction::Jog {
            axis: JogAxis::X,
            step_m: 0.005
        })
    );
    monitor::handle_key(&mut ui, key(KeyCode::Char('[')));
    assert_eq!(
        monitor::handle_key(&mut ui, key(KeyCode::PageDown)),
        Some(OperatorAction::Jog {
            axis: JogAxis::Z,
            step_m: -0.001
        })
    );
    // Stop from any screen; quit.
    monitor::handle_key(&mut ui, key(KeyCode::Char('1')));
    assert_eq!(
        monitor::handle_key(&mut ui, key(KeyCode::Char(' '))),
        Some(OperatorAction::Stop)
    );
    assert_eq!(
        monitor::handle_key(&mut ui, key(KeyCode::Char('q'))),
        Some(OperatorAction::Quit)
    );
    // While typing a filter, keys are text.
    monitor::handle_key(&mut ui, key(KeyCode::Char('/')));
    assert_eq!(monitor::handle_key(&mut ui, key(KeyCode::Char('q'))), None);
    assert_eq!(ui.filter, "q");
    monitor::handle_key(&mut ui, key(KeyCode::Esc));
    assert!(ui.filter.is_empty() && !ui.editing_filter);
}

//! The terminal UI (ratatui, crossterm) of `ground monitor`: it draws a
//! [`GroundState`] in six screens (latest values, events, command history, link,
//! charts, teleoperation) with a status line and a help bar, and fits an 80x24 terminal.
//!
//! The parts are separate so that each can be tested alone:
//! - [`draw`](draw::draw) renders a state and a [`UiState`] into a frame (pure: the
//!   same inputs give the same screen; tested with ratatui's `TestBackend`);
//! - [`handle_key`] turns a key into a change of the [`UiState`] and, for the keys that
//!   ask something of the link (jog, stop, quit), an [`OperatorAction`] that the caller
//!   carries out;
//! - [`run`] is the event loop: it polls a [`MonitorLink`] (the link feeds the state),
//!   draws, reads keys and hands each action to the link.

pub mod draw;
pub mod session_link;

pub use draw::draw;
pub use session_link::{SessionLink, SessionMonitor};

use crate::state::GroundState;
use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use kernel::Severity;
use std::time::Duration;

/// The screens of the monitor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tab {
    /// Latest value of every channel.
    Values,
    /// Events, newest first.
    Events,
    /// Command history, newest first.
    Commands,
    /// Link statistics.
    Link,
    /// Charts against on-board time.
    Charts,
    /// Teleoperation: predicted and confirmed pose, segments in flight, stop.
    Teleop,
}

impl Tab {
    /// Every screen, in tab order.
    pub const ALL: [Tab; 6] = [
        Tab::Values,
        Tab::Events,
        Tab::Commands,
        Tab::Link,
        Tab::Charts,
        Tab::Teleop,
    ];

    /// Its title in the tab bar.
    pub fn title(self) -> &'static str {
        match self {
            Tab::Values => "Values",
            Tab::Events => "Events",
            Tab::Commands => "Commands",
            Tab::Link => "Link",
            Tab::Charts => "Charts",
            Tab::Teleop => "Teleop",
        }
    }

    fn index(self) -> usize {
        Tab::ALL.iter().position(|t| *t == self).unwrap_or(0)
    }
}

/// The charts the Charts screen cycles through (several channels on one chart each).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChartKind {
    /// Estimated misalignment (and the truth when downlinked).
    Misalignment,
    /// Normal force against its set-point.
    Force,
    /// The correction rate, both axes.
    CorrectionRate,
}

impl ChartKind {
    /// Every chart, in cycling order.
    pub const ALL: [ChartKind; 3] = [
        ChartKind::Misalignment,
        ChartKind::Force,
        ChartKind::CorrectionRate,
    ];

    /// Its title.
    pub fn title(self) -> &'static str {
        match self {
            ChartKind::Misalignment => "Estimated misalignment",
            ChartKind::Force => "Normal force vs set-point",
            ChartKind::CorrectionRate => "Correction rate",
        }
    }

    /// The y axis' unit.
    pub fn unit(self) -> &'static str {
        match self {
            ChartKind::Misalignment => "deg",
            ChartKind::Force => "N",
            ChartKind::CorrectionRate => "deg/s",
        }
    }

    /// The columns drawn: (series name, legend, scale to the chart's unit).
    pub fn lines(self) -> &'static [(&'static str, &'static str, f64)] {
        match self {
            ChartKind::Misalignment => &[
                ("reg.ALPHA_E_DEG", "alpha_e", 1.0),
                ("reg.BETA_E_DEG", "beta_e", 1.0),
                ("testbed.TRUE_ALPHA_DEG", "alpha true", 1.0),
            ],
            ChartKind::Force => &[
                ("ctrl.NORMAL_FORCE", "measured", 1.0),
                ("ctrl.DESIRED_FORCE", "set-point", 1.0),
            ],
            ChartKind::CorrectionRate => &[
                ("reg.CORR_Y_DEG_S", "about y_c", 1.0),
                ("reg.CORR_X_DEG_S", "about x_c", 1.0),
            ],
        }
    }
}

/// An axis the operator jogs along (the cutter frame: x along the cut, z the normal).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JogAxis {
    /// Along the cut.
    X,
    /// Across the cut.
    Y,
    /// Along the plate normal.
    Z,
}

/// What the operator asked of the link; the caller of [`run`] (the [`MonitorLink`])
/// carries it out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OperatorAction {
    /// Leave the monitor.
    Quit,
    /// Move the cutter by `step_m` (signed) along `axis`.
    Jog {
        /// The axis.
        axis: JogAxis,
        /// Signed distance (m).
        step_m: f64,
    },
    /// Stop the motion (`ctrl.STOP`, clear the teleop queue).
    Stop,
}

/// The monitor's own state: screen, filter, scroll, chart, jog step, last message.
#[derive(Clone, Debug, PartialEq)]
pub struct UiState {
    /// The screen shown.
    pub tab: Tab,
    /// The text filter (channel names; event names and texts).
    pub filter: String,
    /// True while the filter is being typed.
    pub editing_filter: bool,
    /// Events less severe than this are hidden.
    pub min_severity: Severity,
    /// Rows scrolled from the top of the current table.
    pub scroll: usize,
    /// The chart shown.
    pub chart: ChartKind,
    /// The chart's window of on-board time (s).
    pub chart_window_s: f64,
    /// The distance one jog key moves (m).
    pub jog_step_m: f64,
    /// The last message for the operator (what an action did).
    pub message: String,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            tab: Tab::Values,
            filter: String::new(),
            editing_filter: false,
            min_severity: Severity::Diagnostic,
            scroll: 0,
            chart: ChartKind::Misalignment,
            chart_window_s: 30.0,
            jog_step_m: 0.005,
            message: String::new(),
        }
    }
}

/// Jog steps the `[` and `]` keys choose from (m).
pub const JOG_STEPS_M: [f64; 5] = [0.0005, 0.001, 0.005, 0.01, 0.02];

/// Applies one key to the UI state; returns the operator action it asks for, if any.
///
/// Keys: `Tab`/`Shift-Tab` or `1`..`6` screens, `/` filter (typed, `Enter` keeps it,
/// `Esc` clears it), `s` cycles the lowest event severity shown, `Up`/`Down` scroll,
/// `c` cycles the chart, `+`/`-` the chart window, `Space` stops (any screen), `q` or
/// `Ctrl-C` quits; on the Teleop screen the arrows jog x/y, `PgUp`/`PgDn` z, `[`/`]`
/// change the jog step.
pub fn handle_key(ui: &mut UiState, key: KeyEvent) -> Option<OperatorAction> {
    if key.kind == KeyEventKind::Release {
        return None;
    }
    if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
        return Some(OperatorAction::Quit);
    }
    if ui.editing_filter {
        match key.code {
            KeyCode::Enter => ui.editing_filter = false,
            KeyCode::Esc => {
                ui.editing_filter = false;
                ui.filter.clear();
            }
            KeyCode::Backspace => {
                ui.filter.pop();
            }
            KeyCode::Char(c) => ui.filter.push(c),
            _ => {}
        }
        ui.scroll = 0;
        return None;
    }
    let before = ui.tab;
    let n = Tab::ALL.len();
    let teleop = ui.tab == Tab::Teleop;
    let jog = |axis, sign: f64, ui: &UiState| {
        Some(OperatorAction::Jog {
            axis,
            step_m: sign * ui.jog_step_m,
        })
    };
    match key.code {
        KeyCode::Char('q') => return Some(OperatorAction::Quit),
        KeyCode::Char(' ') => return Some(OperatorAction::Stop),
        KeyCode::Tab => ui.tab = Tab::ALL[(ui.tab.index() + 1) % n],
        KeyCode::BackTab => ui.tab = Tab::ALL[(ui.tab.index() + n - 1) % n],
        KeyCode::Char(c @ '1'..='6') => ui.tab = Tab::ALL[(c as usize) - ('1' as usize)],
        KeyCode::Char('/') => {
            ui.editing_filter = true;
        }
        KeyCode::Esc => ui.filter.clear(),
        KeyCode::Char('s') => {
            let i = Severity::ALL
                .iter()
                .position(|s| *s == ui.min_severity)
                .unwrap_or(0);
            ui.min_severity = Severity::ALL[(i + Severity::ALL.len() - 1) % Severity::ALL.len()];
        }
        KeyCode::Char('c') => {
            let i = ChartKind::ALL
                .iter()
                .position(|c| *c == ui.chart)
                .unwrap_or(0);
            ui.chart = ChartKind::ALL[(i + 1) % ChartKind::ALL.len()];
        }
        KeyCode::Char('+') => ui.chart_window_s = (ui.chart_window_s / 2.0).max(1.0),
        KeyCode::Char('-') => ui.chart_window_s = (ui.chart_window_s * 2.0).min(3600.0),
        KeyCode::Up if teleop => return jog(JogAxis::Y, 1.0, ui),
        KeyCode::Down if teleop => return jog(JogAxis::Y, -1.0, ui),
        KeyCode::Right if teleop => return jog(JogAxis::X, 1.0, ui),
        KeyCode::Left if teleop => return jog(JogAxis::X, -1.0, ui),
        KeyCode::PageUp if teleop => return jog(JogAxis::Z, 1.0, ui),
        KeyCode::PageDown if teleop => return jog(JogAxis::Z, -1.0, ui),
        KeyCode::Char('[') | KeyCode::Char(']') if teleop => {
            let i = JOG_STEPS_M
                .iter()
                .position(|s| (*s - ui.jog_step_m).abs() < 1e-12)
                .unwrap_or(2);
            let j = if key.code == KeyCode::Char('[') {
                i.saturating_sub(1)
            } else {
                (i + 1).min(JOG_STEPS_M.len() - 1)
            };
            ui.jog_step_m = JOG_STEPS_M[j];
        }
        KeyCode::Up => ui.scroll = ui.scroll.saturating_sub(1),
        KeyCode::Down => ui.scroll = ui.scroll.saturating_add(1),
        KeyCode::PageUp => ui.scroll = ui.scroll.saturating_sub(10),
        KeyCode::PageDown => ui.scroll = ui.scroll.saturating_add(10),
        KeyCode::Home => ui.scroll = 0,
        _ => {}
    }
    if ui.tab != before {
        // A new screen starts at the top.
        ui.scroll = 0;
    }
    None
}

/// The screen as text: `state` drawn into a `width` x `height` buffer, one string per
/// row (for snapshots, logs and tests; no terminal needed).
pub fn render_lines(state: &GroundState, ui: &UiState, width: u16, height: u16) -> Vec<String> {
    let mut t = match ratatui::Terminal::new(ratatui::backend::TestBackend::new(width, height)) {
        Ok(t) => t,
        Err(_) => return Vec::new(),
    };
    if t.draw(|f| draw(f, state, ui)).is_err() {
        return Vec::new();
    }
    let buf = t.backend().buffer();
    (0..buf.area.height)
        .map(|y| {
            (0..buf.area.width)
                .map(|x| buf[(x, y)].symbol())
                .collect::<String>()
        })
        .collect()
}

/// The link under the monitor: it feeds the state and carries out the operator's
/// actions.
pub trait MonitorLink {
    /// Receives what arrived (waiting at most `wait`) into `state`, and advances its
    /// ground clock.
    fn poll(&mut self, state: &mut GroundState, wait: Duration);
    /// Carries out one action (not [`OperatorAction::Quit`]); returns a message for the
    /// operator.
    fn act(&mut self, action: OperatorAction, state: &mut GroundState) -> String;
}

/// The monitor on a real terminal, a frame at a time (for a caller with its own loop:
/// the demo's live view). Restores the terminal when dropped.
pub struct LiveScreen {
    terminal: ratatui::DefaultTerminal,
    /// The UI's state (screen, filter, message).
    pub ui: UiState,
    next_draw: std::time::Instant,
}

impl std::fmt::Debug for LiveScreen {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveScreen")
            .field("ui", &self.ui)
            .finish_non_exhaustive()
    }
}

/// The screen's redraw period.
pub const FRAME_PERIOD: Duration = Duration::from_millis(100);

impl LiveScreen {
    /// Takes the terminal over (raw mode, alternate screen).
    pub fn start() -> std::io::Result<Self> {
        Ok(Self {
            terminal: ratatui::try_init()?,
            ui: UiState::default(),
            next_draw: std::time::Instant::now(),
        })
    }

    /// Draws `state` when a frame is due (or a key came), reads the keys waiting: the
    /// operator's actions, in order (`Quit` included).
    pub fn frame(&mut self, state: &GroundState) -> std::io::Result<Vec<OperatorAction>> {
        use crossterm::event::{self, Event};
        let mut actions = Vec::new();
        while event::poll(Duration::ZERO)? {
            if let Event::Key(k) = event::read()? {
                if let Some(a) = handle_key(&mut self.ui, k) {
                    actions.push(a);
                }
                self.next_draw = std::time::Instant::now();
            }
        }
        if std::time::Instant::now() >= self.next_draw {
            let ui = &self.ui;
            self.terminal.draw(|f| draw(f, state, ui))?;
            self.next_draw = std::time::Instant::now() + FRAME_PERIOD;
        }
        Ok(actions)
    }

    /// Draws at the next frame whatever the period (after an action's message).
    pub fn redraw_soon(&mut self) {
        self.next_draw = std::time::Instant::now();
    }
}

impl Drop for LiveScreen {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// The monitor's event loop on a real terminal: polls `link`, draws, reads keys, until
/// the operator quits (or `seconds` pass). Restores the terminal on the way out.
pub fn run(
    link: &mut dyn MonitorLink,
    state: &mut GroundState,
    seconds: f64,
) -> std::io::Result<()> {
    let mut screen = LiveScreen::start()?;
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        link.poll(state, Duration::from_millis(10));
        for a in screen.frame(state)? {
            if a == OperatorAction::Quit {
                return Ok(());
            }
            screen.ui.message = link.act(a, state);
            screen.redraw_soon();
        }
    }
    Ok(())
}

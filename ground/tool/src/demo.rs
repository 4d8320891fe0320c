//! `ground demo`: the whole system in one process. The flight software runs on the test
//! bed's simulated robot (`testbed::run::FlightRun`, its link over LCM's memq provider,
//! nothing loaded on board), a delay line each way between it and this tool (in simulated
//! time: [`SimWire`]), and the tool commands the paper's correction experiment
//! (`sim/scenarios/correction_14.toml`) from the ground: the start-up sequence uplinked to
//! the on-board sequencer and followed, the operator's motion (the scenario's operator)
//! sent up as time-tagged segments ahead of their time, telemetry monitored, a progress
//! bar of simulated time on stderr, every frame recorded in an LCM event log and exported
//! to CSV at the end, and a summary (the JSON of [`DemoSummary::json`] is the last line).
//!
//! The truth (the plate's true misalignment) comes from the test bed, never through the
//! flight software.

use crate::delay::{DelayConfig, DelayLine};
use crate::dict::Dictionary;
use crate::session::{SeqSource, Session, Wire};
use crate::teleop::{PlanItem, TeleopModel};
use serde_json::{Value as Json, json};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use testbed::run::{FlightRun, LinkOptions, Options};

/// Makes the figures of a run from its log (its frames authenticated with `key`) into a
/// folder; returns their paths. The demo calls it at the end ([`plot_figures`] by
/// default).
pub type FigureHook =
    fn(log: &Path, key: &link::LinkKey, dir: &Path) -> Result<Vec<PathBuf>, String>;

/// The figure hook that makes none.
pub fn no_figures(_log: &Path, _key: &link::LinkKey, _dir: &Path) -> Result<Vec<PathBuf>, String> {
    Ok(Vec::new())
}

/// The default figure hook: the figures of [`crate::plot`] from the log (its downlink
/// frames authenticated, the test bed's truth from [`crate::plot::TRUTH_CHANNEL`]),
/// SVG and PNG, into `dir`.
pub fn plot_figures(log: &Path, key: &link::LinkKey, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let state = crate::plot::state_from_log(log, Some(key), crate::transport::DOWNLINK)
        .map_err(|e| e.to_string())?;
    crate::plot::figures(&state.series, dir).map_err(|e| e.to_string())
}

/// What [`SimWire`] calls every 100 ms of simulated time.
pub type TickHook = Box<dyn FnMut(&FlightRun)>;

/// The flight software on the simulator behind a delay line each way, as a [`Wire`] in
/// simulated time: waiting steps the simulation.
pub struct SimWire {
    /// The flight software and the simulated robot.
    pub run: FlightRun,
    bus: lcm::Lcm,
    up: lcm::Publisher,
    upl: DelayLine,
    downl: DelayLine,
    base: Instant,
    inbox: Vec<Vec<u8>>,
    realtime: Option<(Instant, f64)>,
    /// Called every 100 ms of simulated time with the run (progress, sampling truth).
    pub on_tick: Option<TickHook>,
    next_tick_us: u64,
    /// Every downlink frame that reaches the ground is also published here (on
    /// `FSW_DOWNLINK`): a monitor in another process watches the demo.
    pub mirror: Option<lcm::Publisher>,
    /// When set, stop holding simulated time to the wall clock (the live view was left).
    pub release_realtime: Option<Arc<AtomicBool>>,
    /// Sample the test bed's truth this often (µs of simulated time; `None`: never):
    /// each sample goes to the ground beside the link ([`Wire::side`]) on
    /// [`crate::plot::TRUTH_CHANNEL`], at once (the test bed is not behind the delay).
    pub truth_period_us: Option<u64>,
    next_truth_us: u64,
    side: Vec<Vec<u8>>,
}

impl std::fmt::Debug for SimWire {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimWire")
            .field("time_s", &self.run.time_s())
            .finish_non_exhaustive()
    }
}

impl SimWire {
    /// The flight software for `options` (its link forced to memq with `key`, no embedded
    /// operator) behind delay lines of `up` and `down`.
    pub fn new(
        mut options: Options,
        key: &Path,
        up: DelayConfig,
        down: DelayConfig,
    ) -> Result<Self, String> {
        options.link = Some(LinkOptions::new("memq://", key));
        let mut run = FlightRun::new(options)?;
        let mut bus = lcm::Lcm::new("memq://").map_err(|e| e.to_string())?;
        bus.subscribe(crate::transport::DOWNLINK)
            .map_err(|e| e.to_string())?;
        run.set_downlink_publisher(bus.publisher().map_err(|e| e.to_string())?);
        let up_pub = run.uplink_publisher().ok_or("the flight run has no link")?;
        Ok(Self {
            run,
            bus,
            up: up_pub,
            upl: DelayLine::new(up),
            downl: DelayLine::new(down),
            base: Instant::now(),
            inbox: Vec::new(),
            realtime: None,
            on_tick: None,
            next_tick_us: 0,
            mirror: None,
            release_realtime: None,
            truth_period_us: None,
            next_truth_us: 0,
            side: Vec::new(),
        })
    }

    /// Holds simulated time to the wall clock from now on.
    pub fn set_realtime(&mut self) {
        self.realtime = Some((Instant::now(), self.run.time_s()));
    }

    fn at(&self) -> Instant {
        self.base + Duration::from_secs_f64(self.run.time_s())
    }

    /// One 1 ms step of flight and link.
    pub fn step(&mut self) {
        let now = self.at();
        let up = &mut self.up;
        self.upl.pop_due(now, &mut |b| {
            let _ = up.publish(crate::transport::UPLINK, b);
        });
        self.run.step();
        let now = self.at();
        while let Ok(Some(m)) = self.bus.recv_timeout(Some(Duration::ZERO)) {
            self.downl.push(now, &m.data);
        }
        let (inbox, mirror) = (&mut self.inbox, &mut self.mirror);
        self.downl.pop_due(now, &mut |b| {
            if let Some(m) = mirror.as_mut() {
                let _ = m.publish(crate::transport::DOWNLINK, b);
            }
            inbox.push(b.to_vec());
        });
        let us = (self.run.time_s() * 1e6).round() as u64;
        if let Some(p) = self.truth_period_us {
            if us >= self.next_truth_us {
                self.next_truth_us = us + p.max(1000);
                let t = self.run.truth();
                if self.side.len() < 4096 {
                    self.side.push(crate::plot::truth_message(
                        self.run.time_s(),
                        &[
                            ("testbed.TRUE_ALPHA_DEG", t.alpha_deg),
                            ("testbed.TRUE_BETA_DEG", t.beta_deg),
                            ("testbed.TRUE_NORMAL_N", t.normal_force_n),
                        ],
                    ));
                }
            }
        }
        if us >= self.next_tick_us {
            self.next_tick_us = us + 100_000;
            if let Some(f) = &mut self.on_tick {
                f(&self.run);
            }
        }
        if self
            .release_realtime
            .as_ref()
            .is_some_and(|r| r.load(Ordering::Relaxed))
        {
            self.realtime = None;
        }
        if let Some((w0, s0)) = self.realtime {
            let ahead = (self.run.time_s() - s0) - w0.elapsed().as_secs_f64();
            if ahead > 0.002 {
                std::thread::sleep(Duration::from_secs_f64(ahead));
            }
        }
    }
}

impl Wire for SimWire {
    fn send(&mut self, frame: &[u8]) {
        let t = self.at();
        self.upl.push(t, frame);
    }

    fn recv(&mut self, wait: Duration, f: &mut dyn FnMut(&[u8])) {
        let end = self.run.time_s() + wait.as_secs_f64().max(0.001) - 1e-9;
        // Never past the run's end: the demo simulates what it was asked to, no more.
        while self.inbox.is_empty() && self.run.time_s() < end && !self.run.done() {
            self.step();
        }
        for b in self.inbox.drain(..) {
            f(&b);
        }
    }

    fn now_us(&mut self) -> u64 {
        self.run.link_utc_us()
    }

    fn side(&mut self, f: &mut dyn FnMut(&str, &[u8])) {
        for b in self.side.drain(..) {
            f(crate::plot::TRUTH_CHANNEL, &b);
        }
    }
}

/// How the demo runs.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// The scenario (default: `sim/scenarios/correction_14.toml`).
    pub scenario: PathBuf,
    /// Simulated seconds (default: the scenario's duration).
    pub seconds: Option<f64>,
    /// One-way delay of the link, each way (s).
    pub delay_s: f64,
    /// Hold simulated time to the wall clock.
    pub realtime: bool,
    /// Where the log, the CSV, the summary and the figures go.
    pub out: PathBuf,
    /// Length of one operator segment (s).
    pub segment_s: f64,
    /// Print the progress bar and the progress lines on stderr.
    pub verbose: bool,
    /// Show the live monitor (the terminal UI of `ground monitor`) while the demo runs,
    /// instead of the progress bar (with `realtime`, on a terminal); `q` leaves it and
    /// lets the demo run on to its end at full speed.
    pub live: bool,
    /// Makes the figures at the end.
    pub figures: FigureHook,
    /// The dictionary to command with (default: the built-in one).
    pub dictionary: Option<Dictionary>,
    /// Go on when the flight's dictionary differs from it.
    pub force: bool,
    /// Publish the downlink as it reaches the ground on this LCM bus too (a monitor in
    /// another process, with the demo's key `OUT/demo-link.key`, watches it; with
    /// `realtime` its frames are fresh).
    pub mirror: Option<String>,
}

/// Why the demo did not run.
#[derive(Clone, Debug, PartialEq)]
pub enum DemoError {
    /// The flight software's dictionary differs from the one given.
    Dictionary(String),
    /// Anything else.
    Other(String),
}

impl std::fmt::Display for DemoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Dictionary(e) | Self::Other(e) => f.write_str(e),
        }
    }
}

impl From<String> for DemoError {
    fn from(e: String) -> Self {
        Self::Other(e)
    }
}

impl DemoOptions {
    /// The defaults: the correction experiment, its whole duration, 2.5 s each way, as
    /// fast as it goes, into `demo-out/`.
    pub fn new() -> Self {
        Self {
            scenario: testbed::run::scenario_dir().join("correction_14.toml"),
            seconds: None,
            delay_s: 2.5,
            realtime: false,
            out: PathBuf::from("demo-out"),
            segment_s: 0.1,
            verbose: true,
            live: false,
            figures: plot_figures,
            dictionary: None,
            force: false,
            mirror: None,
        }
    }
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self::new()
    }
}

/// What the demo did.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoSummary {
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// The link's one-way delay (s).
    pub delay_s: f64,
    /// Commands the ground sent (its own and the sequence's steps).
    pub commands_sent: usize,
    /// Of those, answered OK.
    pub commands_ok: usize,
    /// Median round trip of the ground's own commands (s).
    pub round_trip_s_median: Option<f64>,
    /// Telemetry packets received.
    pub telemetry_frames: u64,
    /// Events received.
    pub events: u64,
    /// Downlink frames refused.
    pub frames_rejected: u64,
    /// The last misalignment estimate downlinked (deg).
    pub final_alpha_e_deg: Option<f64>,
    /// The largest true misalignment over the last 10 s (deg; the test bed's truth).
    pub max_abs_true_misalignment_last_10s_deg: f64,
    /// The figures written.
    pub figures: Vec<PathBuf>,
    /// The test bed's own summary of the run (truth, estimates, cut distance).
    pub run: Json,
    /// How the start-up sequence ended.
    pub sequence: String,
    /// Operator segments sent.
    pub segments_sent: usize,
    /// The log of the link.
    pub log: PathBuf,
    /// Warnings raised on the ground (dictionary mismatch, ...).
    pub warnings: Vec<String>,
}

impl DemoSummary {
    /// The summary as JSON (the keys of the demo's last line).
    pub fn json(&self) -> Json {
        json!({
            "sim_seconds": self.sim_seconds,
            "wall_seconds": self.wall_seconds,
            "delay_s": self.delay_s,
            "commands_sent": self.commands_sent,
            "commands_ok": self.commands_ok,
            "round_trip_s_median": self.round_trip_s_median,
            "telemetry_frames": self.telemetry_frames,
            "events": self.events,
            "frames_rejected": self.frames_rejected,
            "final_alpha_e_deg": self.final_alpha_e_deg,
            "max_abs_true_misalignment_last_10s_deg": self.max_abs_true_misalignment_last_10s_deg,
            "figures": self.figures,
            "estimates": self.run["estimates"],
            "cut_distance_m": self.run["cut_distance_m"],
            "final_true_misalignment_deg": self.run["final_true_misalignment_deg"],
            "sequence": self.sequence,
            "segments_sent": self.segments_sent,
            "log": self.log,
        })
    }

    /// A readable summary (several lines).
    pub fn text(&self) -> String {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
        let r = |k: &str| f(self.run[k].as_f64());
        format!(
            "ground demo: the correction experiment commanded from the ground\n\
             \x20 simulated {:.1} s in {:.1} s of wall time; link delay {:.2} s each way\n\
             \x20 start-up sequence: {}\n\
             \x20 commands: {} sent, {} OK, median round trip {} s; {} operator segments\n\
             \x20 downlink: {} telemetry packets, {} events, {} frames refused\n\
             \x20 misalignment: estimated {} deg (downlinked), true {} deg at the end; largest true over the last 10 s {:.3} deg\n\
             \x20 registration: {} estimates; cut {} m\n\
             \x20 log: {}{}",
            self.sim_seconds,
            self.wall_seconds,
            self.delay_s,
            self.sequence,
            self.commands_sent,
            self.commands_ok,
            f(self.round_trip_s_median),
            self.segments_sent,
            self.telemetry_frames,
            self.events,
            self.frames_rejected,
            f(self.final_alpha_e_deg),
            r("final_true_misalignment_deg"),
            self.max_abs_true_misalignment_last_10s_deg,
            self.run["estimates"],
            r("cut_distance_m"),
            self.log.display(),
            if self.warnings.is_empty() {
                String::new()
            } else {
                format!("\n  warnings: {}", self.warnings.join("; "))
            }
        )
    }
}

/// The scenario's operator as segments of `seg_s` (the mean motion over each), in the
/// scenario's time, shifted by `shift_us`; only those ending by `end_us`.
pub fn operator_plan(sc: &sim::Scenario, seg_s: f64, shift_us: u64, end_us: u64) -> Vec<PlanItem> {
    let mut op = sim::driver::OperatorModel::new(sc);
    let total: f64 = sc.operator.segment.iter().map(|s| s.duration_s).sum();
    let start_us = (sc.operator.start_s * 1e6).round() as u64;
    let stop_us = ((sc.operator.start_s + total) * 1e6).round() as u64;
    let seg_us = ((seg_s * 1e3).round().max(1.0) as u64) * 1000;
    let mut out = Vec::new();
    let mut t_us = 0u64;
    while t_us < start_us {
        op.update(t_us as f64 * 1e-6);
        t_us += 1000;
    }
    let mut t0 = start_us;
    while t0 < stop_us && t0 + seg_us + shift_us <= end_us {
        let mut acc = [0.0; 3];
        let mut n = 0.0;
        while t_us < t0 + seg_us {
            let (v, yaw) = op.update(t_us as f64 * 1e-6);
            acc[0] += v[0];
            acc[1] += v[1];
            acc[2] += yaw;
            n += 1.0;
            t_us += 1000;
        }
        out.push(teleop::Segment {
            t_start_us: t0 + shift_us,
            duration_us: seg_us,
            vx: acc[0] / n,
            vy: acc[1] / n,
            yaw_rate: acc[2] / n,
            last: false,
        });
        t0 += seg_us;
    }
    if let Some(teleop::Segment { last, .. }) = out.last_mut() {
        *last = true;
    }
    out.into_iter().map(PlanItem::Segment).collect()
}

/// The live view as a [`Session::on_pump`] hook: the session's journal feeds a
/// [`GroundState`](crate::state::GroundState) drawn on `screen`; the operator's jog and
/// stop go up through the session; `q` leaves the view (and sets `released`); once
/// `finished` is set the hook shows the final state until `q`.
fn live_view(
    screen: crate::monitor::LiveScreen,
    delay_s: f64,
    released: Arc<AtomicBool>,
    finished: Arc<AtomicBool>,
    s: &mut Session,
) -> crate::session::PumpHook {
    use crate::monitor::OperatorAction;
    let mut state = crate::state::GroundState::new();
    state.set_uplink_delay(Some(delay_s));
    let mut mon = crate::monitor::SessionMonitor::new(s);
    let mut screen = Some(screen);
    Box::new(move |s: &mut Session, w: &mut dyn Wire| {
        let now = w.now_us();
        mon.feed(s, &mut state, now);
        let Some(sc) = screen.as_mut() else {
            return;
        };
        let done = finished.load(Ordering::Relaxed);
        if done {
            sc.ui.message = "the demo has ended: q shows its summary".into();
            sc.redraw_soon();
        }
        loop {
            let actions = sc
                .frame(&state)
                .unwrap_or_else(|_| vec![OperatorAction::Quit]);
            for a in actions {
                if a == OperatorAction::Quit {
                    screen = None;
                    released.store(true, Ordering::Relaxed);
                    s.set_journal(false);
                    return;
                }
                if !done {
                    sc.ui.message = mon.act(s, w, &mut state, a);
                    sc.redraw_soon();
                }
            }
            if !done {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    })
}

/// Runs the demo; `progress` gets the progress lines (the bar goes to stderr when
/// `verbose`).
pub fn run(o: &DemoOptions) -> Result<DemoSummary, DemoError> {
    let wall = Instant::now();
    let sc =
        sim::Scenario::load(&o.scenario).map_err(|e| format!("{}: {e}", o.scenario.display()))?;
    let seconds = o.seconds.unwrap_or(sc.run.duration_s);
    std::fs::create_dir_all(&o.out).map_err(|e| format!("{}: {e}", o.out.display()))?;
    let key = o.out.join("demo-link.key");
    let _ = std::fs::remove_file(&key);
    let _ = std::fs::remove_file(crate::keyfile::beside(&key, "flight-rx"));
    crate::keyfile::keygen(&key)?;
    let link_key = crate::keyfile::load(&key)?;
    let mut topts = Options::new(&o.scenario);
    topts.seconds = Some(seconds);
    topts.startup_on_board = false;
    let startup = testbed::run::startup_sequence(&sc, &topts);
    let mut wire = SimWire::new(
        topts,
        &key,
        DelayConfig::delay(o.delay_s),
        DelayConfig::delay(o.delay_s),
    )?;
    wire.truth_period_us = Some(20_000);
    if o.realtime {
        wire.set_realtime();
    }
    if let Some(url) = &o.mirror {
        let bus = lcm::Lcm::new(url).map_err(|e| format!("{url}: {e}"))?;
        wire.mirror = Some(bus.publisher().map_err(|e| e.to_string())?);
    }
    // The live view takes the terminal: no progress bar or lines then.
    let screen = if o.live {
        match crate::monitor::LiveScreen::start() {
            Ok(sc) => Some(sc),
            Err(e) => {
                if o.verbose {
                    eprintln!("ground demo: no live view ({e}): the progress bar instead");
                }
                None
            }
        }
    } else {
        None
    };
    let verbose = o.verbose && screen.is_none();
    let released = Arc::new(AtomicBool::new(false));
    let finished = Arc::new(AtomicBool::new(false));
    if verbose {
        use std::io::IsTerminal;
        // On a terminal, redrawn at each percent; otherwise a line at each tenth.
        let tty = std::io::stderr().is_terminal();
        let every = if tty { 1 } else { 10 };
        let mut last = -1i64;
        wire.on_tick = Some(Box::new(move |r: &FlightRun| {
            let t = r.time_s();
            let pct = ((t / seconds.max(1e-9)) * 100.0).clamp(0.0, 100.0);
            if pct as i64 / every != last {
                last = pct as i64 / every;
                let w = 30usize;
                let filled = ((pct / 100.0) * w as f64) as usize;
                let bar = format!(
                    "[{}{}] {t:6.1} / {seconds:.1} s simulated ({pct:3.0} %)",
                    "#".repeat(filled),
                    ".".repeat(w - filled)
                );
                if tty {
                    eprint!("\r{bar}");
                } else {
                    eprintln!("{bar}");
                }
            }
        }));
    }
    let first = wire.run.link_utc_us();
    let dict = o.dictionary.clone().unwrap_or_else(Dictionary::builtin);
    let mut s = Session::new(link_key, dict, SeqSource::Counter(first));
    s.print_warnings = verbose;
    if let Some(sc) = screen {
        wire.release_realtime = Some(released.clone());
        s.on_pump = Some(live_view(
            sc,
            o.delay_s,
            released.clone(),
            finished.clone(),
            &mut s,
        ));
    }
    let log = o.out.join("demo.lcmlog");
    s.record(&log)?;
    let say = |m: &str| {
        if verbose {
            eprintln!("\r\x1b[2K{m}");
        }
    };
    if !s.await_link(&mut wire, 10.0) {
        return Err("demo: no downlink from the flight software"
            .to_string()
            .into());
    }
    s.await_hash(&mut wire, 3.0);
    if let Err(e) = s.check_dictionary() {
        if !o.force {
            return Err(DemoError::Dictionary(e));
        }
    }
    say(&format!(
        "link up: one-way delay measured {:.3} s",
        s.one_way_delay_s()
    ));
    // The start-up sequence, uplinked and followed.
    let steps = crate::seq::check(&startup, &s.dict)?;
    let outcome = crate::seq::run(&mut s, &mut wire, &steps, &mut |m| say(m));
    say(&format!("start-up: {outcome}"));
    // Commands from the ground while the motion goes (their responses come back during
    // it): a no-op, and the correction speed the start-up sequence set, set again.
    let vel = startup
        .lines()
        .find(|l| l.contains("reg.VEL_MAX_DEG_S_PRM_SET"))
        .and_then(|l| l.split_whitespace().nth(2))
        .unwrap_or("0.05")
        .to_string();
    for (name, args) in [
        ("cmd_disp.NOOP", vec![]),
        ("reg.VEL_MAX_DEG_S_PRM_SET", vec![vel]),
    ] {
        match s.send_command(&mut wire, name, &args) {
            Ok(c) => say(&format!(
                "{name}: sent; reaches the robot at on-board {:.3} s",
                s.on_board_us(c.expected_on_board_us).unwrap_or(0) as f64 * 1e-6
            )),
            Err(e) => say(&format!("{name}: {e}")),
        }
    }
    // The operator's motion, shifted so that its first segment can reach the robot.
    let delay_us = s.one_way_delay_us().unwrap_or(0);
    let now_ob = s.on_board_us(wire.now_us()).unwrap_or(0);
    let earliest = now_ob + delay_us + (crate::teleop::LEAD_S * 1e6) as u64;
    let start_us = (sc.operator.start_s * 1e6).round() as u64;
    let shift = earliest.saturating_sub(start_us).div_ceil(1000) * 1000;
    // Segments end early enough for telemetry to confirm them before the end.
    let end_us = ((seconds - 2.0 * o.delay_s - 0.5).max(0.0) * 1e6).round() as u64;
    let plan = operator_plan(&sc, o.segment_s, shift, end_us);
    let mut segments_sent = 0;
    if !plan.is_empty() {
        say(&format!(
            "operator: {} segments of {} s from on-board {:.3} s",
            plan.len(),
            o.segment_s,
            (start_us + shift) as f64 * 1e-6
        ));
        let mut model = TeleopModel::new();
        let rep = crate::teleop::run_plan(&mut s, &mut wire, &plan, &mut model, 5.0, &mut |_| {})?;
        segments_sent = rep.segments.len();
        say(&format!(
            "operator: {} segments sent; the player started at on-board {} s",
            segments_sent,
            rep.stream_started_s
                .map_or("-".into(), |t| format!("{t:.3}"))
        ));
    }
    // Monitor to the end.
    while !wire.run.done() {
        s.pump(&mut wire, Duration::from_millis(50));
    }
    if verbose {
        eprintln!();
    }
    // The live view stays on the final state until the operator leaves it.
    if let Some(mut hook) = s.on_pump.take() {
        finished.store(true, Ordering::Relaxed);
        hook(&mut s, &mut wire);
    }
    s.flush_log()?;
    let mut extra_warnings = Vec::new();
    let mut run_summary = wire.run.summary();
    let csv = crate::log::export_csv(&log, &o.out, &crate::keyfile::load(&key)?, &s.dict)?;
    run_summary["csv"] = json!(csv.files);
    let figures = match (o.figures)(&log, &s.key().clone(), &o.out.join("figures")) {
        Ok(f) => f,
        Err(e) => {
            let w = format!("figures: {e}");
            say(&w);
            extra_warnings.push(w);
            Vec::new()
        }
    };
    // Commands: the ground's own, and the sequence's steps (their responses carry the
    // on-board sequencer's numbers).
    let seq_base = kernel::svc::sequencer::SEQ_BASE;
    let onboard_ok = match &outcome {
        crate::seq::Outcome::Completed => steps.len(),
        crate::seq::Outcome::Failed { index, .. } | crate::seq::Outcome::TimedOut { index, .. } => {
            *index
        }
        _ => 0,
    }
    .max(
        s.responses
            .iter()
            .filter(|r| r.1 >= seq_base && r.3 == kernel::CmdStatus::Ok)
            .count()
            .min(steps.len()),
    );
    let ground_ok = s
        .history
        .iter()
        .filter(|c| c.response.is_some_and(|r| r.0 == kernel::CmdStatus::Ok))
        .count();
    let median = s.round_trip_median_s();
    let summary = DemoSummary {
        sim_seconds: wire.run.time_s(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        delay_s: o.delay_s,
        commands_sent: s.history.len() + steps.len(),
        commands_ok: ground_ok + onboard_ok,
        round_trip_s_median: median,
        telemetry_frames: s.stats.telemetry_packets,
        events: s.stats.events,
        frames_rejected: s.stats.rejected_total(),
        final_alpha_e_deg: s
            .value("reg.ALPHA_E_DEG")
            .and_then(|(_, v)| v.first().copied()),
        max_abs_true_misalignment_last_10s_deg:
            run_summary["max_abs_true_misalignment_last_10s_deg"]
                .as_f64()
                .unwrap_or(f64::NAN),
        figures,
        run: run_summary,
        sequence: outcome.to_string(),
        segments_sent,
        log,
        warnings: {
            let mut w = s.take_warnings();
            w.extend(extra_warnings);
            w
        },
    };
    let _ = std::fs::write(
        o.out.join("summary.json"),
        serde_json::to_string_pretty(&summary.json()).unwrap_or_default(),
    );
    Ok(summary)
}

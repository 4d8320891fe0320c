//! Running the flight deployment closed loop on the simulated hardware: builds the
//! deployment for a scenario from a [`FlightConfig`], starts it with a start-up sequence
//! (enable, tare, force profile, correction, start cut) run by the on-board sequencer,
//! sends the scenario's operator motion up the link as time-tagged segments sent ahead of
//! time (each an uplink data product through the deframer to the teleop player, as over
//! the real link), steps it in simulated time (or in real time), writes every telemetry
//! channel and the test bed's truth to a CSV, and summarises the run. Faults are injected
//! into the simulated hardware through [`FlightRun::inject_fault`], and the truth is read
//! from the test bed, never through flight channels.

use crate::SimFlight;
use crate::hardware::{FaultKind, SimHardware, TRUTH_CHANNELS};
use kernel::packet::{Body, CommandPacket, Packet};
use kernel::rt::Phase;
use kernel::svc::sequencer;
use kernel::time::{Clock, SimClock};
use kernel::{TlmValue, Value};
use serde_json::json;
use sim::Scenario;
use sim::driver::OperatorModel;
use std::io::Write;
use std::path::{Path, PathBuf};
use teleop::Segment;
use topology::flight::{
    FlightConfig, FlightGroup0, FlightGroup1, FlightHooks, LinkConfig, MOTION_DATA_PORT,
};

/// The most uplink packets the in-process link delivers per 1 ms cycle (the rest waits).
pub const MAX_UPLINK_PER_TICK: usize = 8;

/// The in-process ground's heartbeat period (microseconds).
pub const HEARTBEAT_US: u64 = 1_000_000;

/// How a run is set up.
#[derive(Clone, Debug)]
pub struct Options {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Simulated seconds to run (default: the scenario's duration).
    pub seconds: Option<f64>,
    /// Write every telemetry channel here.
    pub telemetry_csv: Option<PathBuf>,
    /// Rows per second of the telemetry CSV.
    pub csv_rate_hz: f64,
    /// Hold the 1 kHz rate against the wall clock instead of running as fast as possible.
    pub realtime: bool,
    /// How the wall-clock run uses threads (each rate group its own, by default).
    pub rt: RealtimeOptions,
    /// Let the controller apply the registration's correction.
    pub correction: bool,
    /// Registration's stiffness compensation (eq. 1 of the paper).
    pub compensation: bool,
    /// Registration's correction speed (deg/s); default: the scenario's
    /// `driver.oracle_correction.vel_max_deg_s` if it has one, else Table I's 0.05.
    pub vel_max_deg_s: Option<f64>,
    /// How far ahead of their time the operator's segments reach the robot (s).
    pub link_lead_s: f64,
    /// Length of one motion segment (s).
    pub segment_s: f64,
    /// The ground link over LCM; `None`: the closed loop's in-process link.
    pub link: Option<LinkOptions>,
    /// Sequence lines run before the generated start-up (e.g. `R0 ctrl.FORCE_LIMIT_PRM_SET
    /// 45`), one a line; empty by default.
    pub prelude: String,
    /// The F Prime GDS to connect to (`HOST:PORT`, `flight --gds`), beside the other link.
    pub gds: Option<String>,
    /// Load the scenario's start-up sequence on board and run it at start (`seq.RUN` at
    /// time 0); off: nothing is loaded and the ground uplinks it (`ground demo`).
    pub startup_on_board: bool,
}

/// The ground link of a run over LCM (`flight --link URL [--key FILE]`).
#[derive(Clone, Debug)]
pub struct LinkOptions {
    /// The LCM provider URL.
    pub url: String,
    /// The key file (mode 0600); the highest accepted uplink sequence number is kept
    /// beside it (`KEY.flight-rx`).
    pub key: PathBuf,
    /// The uplink channel.
    pub uplink: String,
    /// The downlink channel.
    pub downlink: String,
    /// Let the scenario's operator motion also run in process (as in the closed loop,
    /// beside what the ground sends).
    pub embedded_operator: bool,
}

impl LinkOptions {
    /// Options for `url` and `key` with the standard channels, no embedded operator.
    pub fn new(url: &str, key: impl Into<PathBuf>) -> Self {
        Self {
            url: url.to_string(),
            key: key.into(),
            uplink: ground::transport::UPLINK.to_string(),
            downlink: ground::transport::DOWNLINK.to_string(),
            embedded_operator: false,
        }
    }
}

/// The most uplink frames taken from the transport per 1 ms cycle.
pub const MAX_RX_PER_TICK: usize = 16;

/// The link's transport as the runner sees it.
struct Transport {
    end: ground::transport::LcmEnd,
    persist: PathBuf,
    persisted: u64,
}

impl Options {
    /// The defaults for a scenario file.
    pub fn new(scenario: impl Into<PathBuf>) -> Self {
        Self {
            scenario: scenario.into(),
            seconds: None,
            telemetry_csv: None,
            csv_rate_hz: 100.0,
            realtime: false,
            rt: RealtimeOptions::default(),
            correction: true,
            compensation: true,
            vel_max_deg_s: None,
            link_lead_s: 0.2,
            segment_s: 0.02,
            link: None,
            prelude: String::new(),
            gds: None,
            startup_on_board: true,
        }
    }
}

/// How a wall-clock run uses the machine (`flight --realtime`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RealtimeOptions {
    /// All rate groups on one thread, in lockstep (the comparison: a slow member delays
    /// the 1 kHz group); also what a telemetry CSV needs (it reads every group each tick).
    pub one_thread: bool,
    /// The threads' scheduling: SCHED_FIFO priority of the 1 kHz group (each slower group
    /// one less), CPU pinning and memory locking (see `kernel::rt::RtConfig`).
    pub threads: kernel::rt::RtConfig,
}

/// What a wall-clock run achieved: the 1 kHz group's driver, and with a thread per group,
/// every group's.
pub struct RealtimeRun {
    /// The 1 kHz group's driver (the whole deployment's, on one thread).
    pub fast: kernel::svc::driver::DriverStats,
    /// Each group's thread, with a thread per group.
    pub groups: Option<kernel::rt::RtReport>,
    /// Each group's cycle record (longest cycle, cycles over their period).
    pub cycles: Vec<kernel::svc::GroupStats>,
}

/// The operator's side of the link, in process: turns the scenario's operator model into
/// time-tagged segments and sends each up the link `lead` ahead of its time.
struct Feeder {
    op: OperatorModel,
    t_us: u64,
    start_us: u64,
    end_us: u64,
    lead_us: u64,
    seg_us: u64,
    acc: [f64; 3],
    n: u32,
    seg_start_us: u64,
    pending: Option<Segment>,
    stopped: bool,
    ground: InProcessGround,
    next_beat_us: u64,
    /// The path the operator commands along x_c up to `run_end_us` (m).
    path_m: f64,
    run_end_us: u64,
}

impl Feeder {
    fn new(sc: &Scenario, lead_s: f64, seg_s: f64, link: &LinkConfig) -> Self {
        let total: f64 = sc.operator.segment.iter().map(|s| s.duration_s).sum();
        let start_us = (sc.operator.start_s * 1e6).round() as u64;
        Self {
            op: OperatorModel::new(sc),
            t_us: 0,
            start_us,
            end_us: ((sc.operator.start_s + total) * 1e6).round() as u64 + 500_000,
            lead_us: (lead_s * 1e6).round() as u64,
            seg_us: ((seg_s * 1e3).round().max(1.0) as u64) * 1000,
            acc: [0.0; 3],
            n: 0,
            seg_start_us: start_us,
            pending: None,
            stopped: false,
            ground: InProcessGround::new(link),
            next_beat_us: 0,
            path_m: 0.0,
            run_end_us: u64::MAX,
        }
    }

    /// Sends what is due by `now_us` (the operator works `lead` ahead of the robot), at
    /// most [`MAX_UPLINK_PER_TICK`] segments (the rest goes at the next cycle).
    fn feed(&mut self, now_us: u64, topo: &mut impl UplinkSink) {
        let mut sent = 0;
        if now_us >= self.next_beat_us {
            // The ground's heartbeat: keeps the link up while no motion flows.
            self.next_beat_us = now_us + HEARTBEAT_US;
            let _ = uplink_packet(topo, &mut self.ground, None);
        }
        if let Some(s) = self.pending.take() {
            uplink_segment(topo, &mut self.ground, &s);
            sent += 1;
        }
        while !self.stopped && self.t_us < now_us + self.lead_us {
            let (v, yaw) = self.op.update(self.t_us as f64 * 1e-6);
            self.t_us += 1000;
            if self.t_us <= self.start_us {
                continue;
            }
            if self.t_us <= self.run_end_us {
                self.path_m += v[0].abs() * 1e-3;
            }
            self.acc[0] += v[0];
            self.acc[1] += v[1];
            self.acc[2] += yaw;
            self.n += 1;
            if u64::from(self.n) * 1000 >= self.seg_us {
                let k = f64::from(self.n);
                let last = self.seg_start_us + self.seg_us >= self.end_us;
                let s = Segment {
                    t_start_us: self.seg_start_us,
                    duration_us: self.seg_us,
                    vx: self.acc[0] / k,
                    vy: self.acc[1] / k,
                    yaw_rate: self.acc[2] / k,
                    last,
                };
                self.seg_start_us += self.seg_us;
                self.acc = [0.0; 3];
                self.n = 0;
                if sent >= MAX_UPLINK_PER_TICK {
                    self.pending = Some(s);
                    return;
                }
                uplink_segment(topo, &mut self.ground, &s);
                sent += 1;
            }
            if self.seg_start_us >= self.end_us {
                self.stopped = true;
            }
        }
    }

    /// Stops the motion stream (the link goes quiet).
    fn stop(&mut self) {
        self.stopped = true;
        self.pending = None;
    }
}

/// The in-process ground's sender: seals packets in authenticated uplink frames with the
/// in-process link's key ([`LinkConfig::in_process`]), a sequence number counting from 1
/// and the flight clock's time tag, as a ground station does.
struct InProcessGround {
    key: link::LinkKey,
    seq: u64,
    utc_offset_us: u64,
    frame: link::FrameBuf,
}

impl InProcessGround {
    /// The ground of the link `l`: its key, sequence numbers above the flight's floor,
    /// time tags on the flight clock in Unix time.
    fn new(l: &LinkConfig) -> Self {
        Self {
            key: l.key.clone(),
            seq: l.uplink_floor.max(l.utc_offset_us),
            utc_offset_us: l.utc_offset_us,
            frame: link::FrameBuf::new(),
        }
    }
}

/// Hands one received frame to the secure uplink and routes everything that follows.
pub fn uplink_frame(topo: &mut SimFlight, bytes: &[u8]) {
    let (c, mut ctx) = topo.uplink.split(&mut topo.bus);
    c.on_frame(&mut ctx, 0, bytes);
    topo.propagate();
}

/// Where the in-process ground's frames go in: the whole deployment (lockstep), or the
/// view of the uplink's rate group (on its thread, in real time).
trait UplinkSink {
    /// The on-board time now.
    fn now(&self) -> kernel::Time;
    /// Hands one frame to the secure uplink and routes what follows.
    fn frame(&mut self, bytes: &[u8]);
}

impl UplinkSink for SimFlight {
    fn now(&self) -> kernel::Time {
        self.bus.now
    }
    fn frame(&mut self, bytes: &[u8]) {
        uplink_frame(self, bytes);
    }
}

impl UplinkSink for FlightGroup1<'_, SimHardware> {
    fn now(&self) -> kernel::Time {
        self.bus.now
    }
    fn frame(&mut self, bytes: &[u8]) {
        let (c, mut ctx) = self.uplink.split(&mut *self.bus);
        c.on_frame(&mut ctx, 0, bytes);
        self.propagate();
    }
}

/// Sends one packet (or, with `None`, a heartbeat) up the in-process link: encoded
/// (header, postcard, CRC32) as the ground does, sealed in an authenticated frame, handed
/// to the secure uplink, and everything that follows routed.
fn uplink_packet(
    topo: &mut impl UplinkSink,
    g: &mut InProcessGround,
    body: Option<Body>,
) -> Result<(), String> {
    let mut buf = [0u8; kernel::packet::MAX_PACKET];
    let n = match body {
        Some(body) => Packet::new(0, topo.now(), body)
            .encode(&mut buf)
            .map_err(|e| e.to_string())?,
        None => 0,
    };
    let t = topo.now().as_micros().saturating_add(g.utc_offset_us);
    g.seq += 1;
    let payload = buf.get(..n).unwrap_or_default();
    link::frame::seal(&g.key, link::Direction::Up, g.seq, t, payload, &mut g.frame)
        .ok_or("packet too long for a frame")?;
    topo.frame(&g.frame);
    Ok(())
}

/// One operator segment up the link: an uplink data product for the deframer's motion port
/// (no command, so no response comes back down for it).
fn uplink_segment(topo: &mut impl UplinkSink, g: &mut InProcessGround, s: &Segment) {
    if let Some(d) = teleop::encode_segment(MOTION_DATA_PORT, s) {
        let _ = uplink_packet(topo, g, Some(Body::Data(d)));
    }
}

/// Running figures kept while stepping (no allocation per tick): the 1 kHz group's
/// against the truth, and the registration's estimate (apart: in real time each is
/// sampled on its own group's thread).
#[derive(Clone, Debug, Default)]
struct Stats {
    control: ControlStats,
    est: EstimateStats,
}

/// The 1 kHz group's figures, sampled every 10 ms.
#[derive(Clone, Debug, Default)]
struct ControlStats {
    force_sq: f64,
    true_force_sq: f64,
    force_n: u64,
    /// |true alpha| at each 10 ms, for the last-10-s maximum.
    alpha_abs: Vec<f32>,
    /// |true beta| at each 10 ms, for the sides' maxima.
    beta_abs: Vec<f32>,
    /// The controller's cut distance at each 10 ms (m).
    cut: Vec<f64>,
}

impl ControlStats {
    /// One sample: the truth, and the controller's cut distance, mode, force error and
    /// desired force.
    fn sample(
        &mut self,
        truth: &sim::Truth,
        cut: Option<Value>,
        mode: Option<Value>,
        ferr: Option<Value>,
        desired: Option<Value>,
    ) {
        self.alpha_abs.push(truth.alpha_deg.abs() as f32);
        self.beta_abs.push(truth.beta_deg.abs() as f32);
        self.cut.push(cut.map_or(0.0, |v| v.as_f64()));
        if mode == Some(Value::U8(controller::Mode::Cutting as u8)) {
            if let (Some(e), Some(d)) = (ferr, desired) {
                self.force_sq += e.as_f64().powi(2);
                self.true_force_sq += (truth.normal_force_n - d.as_f64()).powi(2);
                self.force_n += 1;
            }
        }
    }
}

/// Sum, sum of squares and count of the estimate at each 10 ms once it exists.
#[derive(Clone, Copy, Debug, Default)]
struct EstimateStats(f64, f64, u64);

impl EstimateStats {
    /// One sample of the estimate, if there is one.
    fn add(&mut self, alpha_deg: Option<Value>) {
        if let Some(a) = alpha_deg {
            let a = a.as_f64();
            self.0 += a;
            self.1 += a * a;
            self.2 += 1;
        }
    }
}

/// A closed-loop run of the flight deployment on the simulated hardware.
pub struct FlightRun {
    /// The deployment.
    pub topo: Box<SimFlight>,
    gds: Option<crate::gds::GdsLink>,
    clock: SimClock,
    feeder: Feeder,
    stats: Stats,
    end_us: u64,
    csv: Option<(std::io::BufWriter<std::fs::File>, u64)>,
    wall: std::time::Instant,
    wall_s: f64,
    scenario: Scenario,
    options: Options,
    transport: Option<Transport>,
    link_utc_offset_us: u64,
    mode_slot: usize,
    ferr_slot: usize,
    desired_slot: usize,
    alpha_slot: usize,
    cut_slot: usize,
}

/// The global id of a telemetry channel by dictionary name (`ctrl.MODE`).
fn channel_id(name: &str) -> Option<u32> {
    let (inst, chan) = name.split_once('.')?;
    let i = SimFlight::INSTANCES.iter().find(|i| i.name == inst)?;
    let c = i
        .channels
        .iter()
        .find(|c| kernel::dictionary::screaming(c.name) == chan)?;
    Some(i.base + c.local)
}

fn slot_index(name: &str) -> Result<usize, String> {
    let names = channel_names();
    names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| format!("no telemetry channel {name}"))
}

/// The CSV columns of every telemetry slot, in the deployment's order: structured
/// channels flattened (`arm.Q[0]` .. `arm.Q[6]`, `arm.TIP_POSE.p.x` ..), see
/// [`kernel::dictionary::columns`].
pub fn column_names() -> Vec<String> {
    kernel::dictionary::columns(SimFlight::INSTANCES)
}

/// The dictionary names of every telemetry slot, in the deployment's order.
pub fn channel_names() -> Vec<String> {
    let mut v = Vec::new();
    for i in SimFlight::INSTANCES {
        for c in i.channels {
            v.push(format!(
                "{}.{}",
                i.name,
                kernel::dictionary::screaming(c.name)
            ));
        }
    }
    v
}

/// The start-up sequence: enable, tare, force profile, correction, cut (following the
/// operator).
pub fn startup_sequence(sc: &Scenario, o: &Options) -> String {
    let f = &sc.force;
    let (amp, period) = if f.profile == "sinusoid" {
        (f.amplitude_n, f.period_s)
    } else {
        (0.0, 1.0)
    };
    let vel = o
        .vel_max_deg_s
        .or_else(|| {
            sc.driver
                .oracle_correction
                .as_ref()
                .map(|c| c.vel_max_deg_s)
        })
        .unwrap_or(0.05);
    // The scenario's Algorithm 2 thresholds, if it gives them (else Table I's, the defaults).
    let thresholds = sc
        .driver
        .oracle_correction
        .as_ref()
        .map_or(String::new(), |c| {
            format!(
                "R0 reg.ALPHA_UPPER_DEG_PRM_SET {}\nR0 reg.ALPHA_LOWER_DEG_PRM_SET {}\n",
                c.upper_deg, c.lower_deg
            )
        });
    let mut prelude = o.prelude.trim_end().to_string();
    if !prelude.is_empty() {
        prelude.push('\n');
    }
    format!(
        "# start-up: generated from the scenario\n\
         {prelude}{thresholds}\
         R0 reg.VEL_MAX_DEG_S_PRM_SET {vel}\n\
         R0 reg.COMPENSATION_PRM_SET {}\n\
         R0 arm.ENABLE\n\
         R0.05 ft.TARE\n\
         R0 ctrl.SET_FORCE_PROFILE {} {amp} {period}\n\
         R0 ctrl.SET_CORRECTION {}\n\
         R0 ctrl.START_CUT 0 0\n",
        o.compensation, f.mean_n, o.correction
    )
}

impl FlightRun {
    /// Builds and starts the deployment for the options' scenario.
    pub fn new(options: Options) -> Result<Self, String> {
        let sc = Scenario::load(&options.scenario)
            .map_err(|e| format!("{}: {e}", options.scenario.display()))?;
        Self::with_scenario(sc, options)
    }

    /// Builds and starts the deployment for a scenario already loaded.
    pub fn with_scenario(sc: Scenario, options: Options) -> Result<Self, String> {
        let hw = SimHardware::new(&sc).map_err(|e| e.to_string())?;
        let model = *hw.sim().nominal_model();
        let scaling = *hw.sim().scaling();
        let tool = *hw.sim().tool_mass();
        let mut transport = None;
        let mut link = LinkConfig::in_process();
        let mut link_utc_offset_us = 0;
        if let Some(l) = &options.link {
            let key = ground::keyfile::load(&l.key)?;
            let persist = ground::keyfile::beside(&l.key, "flight-rx");
            let floor = ground::keyfile::read_counter(&persist);
            let now = ground::keyfile::unix_us();
            link = LinkConfig {
                key,
                uplink_floor: floor,
                downlink_first_seq: now,
                utc_offset_us: now,
            };
            link_utc_offset_us = now;
            let end = ground::transport::LcmEnd::new(&l.url, &l.uplink, &l.downlink)?;
            transport = Some(Transport {
                end,
                persist,
                persisted: floor,
            });
        }
        let feeder_link = link.clone();
        let config = FlightConfig {
            tip_m: sc.sensor.tip_m,
            startup_sequence: if options.startup_on_board {
                startup_sequence(&sc, &options)
            } else {
                String::new()
            },
            link,
            ..FlightConfig::new(hw, model, scaling, tool)
        };
        let mut topo = Box::new(SimFlight::build(config)?);
        let gds = match &options.gds {
            Some(addr) => {
                topo.fp_framer.comp.attach();
                Some(crate::gds::GdsLink::start(addr)?)
            }
            None => None,
        };
        topo.start();
        if options.startup_on_board {
            let run_op = topo.seq.base
                + kernel::CommandSet::local(&kernel::svc::sequencer::SequencerCmd::Run {});
            topo.command(
                1,
                CommandPacket {
                    opcode: run_op,
                    seq: 1,
                    args: heapless::Vec::new(),
                },
            );
        }
        let seconds = options.seconds.unwrap_or(sc.run.duration_s).max(0.0);
        let end_us = (seconds * 1e6).round() as u64;
        let csv = match &options.telemetry_csv {
            Some(p) => {
                let f = std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()))?;
                let mut w = std::io::BufWriter::new(f);
                let header = column_names().join(",");
                let truth: Vec<String> = TRUTH_CHANNELS
                    .iter()
                    .map(|c| format!("testbed.{}", c.name))
                    .collect();
                writeln!(w, "t_s,{header},{}", truth.join(",")).map_err(|e| e.to_string())?;
                let every = (1e6 / options.csv_rate_hz.clamp(0.1, 1000.0)).round() as u64;
                Some((w, every.max(1000)))
            }
            None => None,
        };
        let n_rec = (seconds * 100.0) as usize + 2;
        let stats = Stats {
            control: ControlStats {
                alpha_abs: Vec::with_capacity(n_rec),
                beta_abs: Vec::with_capacity(n_rec),
                cut: Vec::with_capacity(n_rec),
                ..ControlStats::default()
            },
            est: EstimateStats::default(),
        };
        let mut feeder = Feeder::new(&sc, options.link_lead_s, options.segment_s, &feeder_link);
        feeder.run_end_us = end_us;
        if options.link.as_ref().is_some_and(|l| !l.embedded_operator) {
            feeder.stop();
            feeder.next_beat_us = u64::MAX;
        }
        Ok(Self {
            link_utc_offset_us,
            transport,
            gds,
            feeder,
            topo,
            clock: SimClock::new(),
            stats,
            end_us,
            csv,
            wall: std::time::Instant::now(),
            wall_s: 0.0,
            scenario: sc,
            options,
            mode_slot: slot_index("ctrl.MODE")?,
            ferr_slot: slot_index("ctrl.FORCE_ERROR")?,
            desired_slot: slot_index("ctrl.DESIRED_FORCE")?,
            alpha_slot: slot_index("reg.ALPHA_E_DEG")?,
            cut_slot: slot_index("ctrl.CUT_DISTANCE")?,
        })
    }

    /// Simulated time now (s).
    pub fn time_s(&self) -> f64 {
        self.clock.now().as_secs_f64()
    }

    /// True when the run reached its end.
    pub fn done(&self) -> bool {
        self.clock.now().as_micros() >= self.end_us
    }

    /// One 1 ms cycle: the operator's link, the deployment's tick, the bookkeeping.
    pub fn step(&mut self) {
        let now = self.clock.now();
        let us = now.as_micros();
        self.feeder.feed(us, &mut *self.topo);
        self.topo.bus.now = now;
        if let Some(t) = &mut self.transport {
            let topo = &mut self.topo;
            t.end
                .recv(std::time::Duration::ZERO, MAX_RX_PER_TICK, &mut |b| {
                    uplink_frame(topo, b)
                });
        }
        if let Some(g) = &mut self.gds {
            for _ in 0..MAX_RX_PER_TICK {
                let Some((chunk, n)) = g.recv() else { break };
                let topo = &mut self.topo;
                let (c, mut ctx) = topo.fp_deframer.split(&mut topo.bus);
                c.on_bytes(&mut ctx, 0, chunk.get(..n).unwrap_or_default());
                topo.propagate();
            }
        }
        self.topo.tick(now);
        while let Some(f) = self.topo.fp_framer.comp.pop_frame() {
            if let Some(g) = &mut self.gds {
                g.send(f);
            }
        }
        while let Some(f) = self.topo.downlink.comp.pop() {
            if let Some(t) = &mut self.transport {
                t.end.send(&f);
            }
        }
        if let Some(t) = &mut self.transport {
            // Persist the highest accepted uplink number as soon as it moves.
            let h = self.topo.uplink.comp.highest();
            if h != t.persisted && ground::keyfile::write_counter(&t.persist, h).is_ok() {
                t.persisted = h;
            }
        }
        if us % 10_000 == 0 {
            self.record(us);
        }
        self.clock.step(SimFlight::BASE_PERIOD_US);
    }

    fn slot(&self, i: usize) -> Option<Value> {
        self.slot_value(i).and_then(|v| v.as_scalar())
    }

    fn slot_value(&self, i: usize) -> Option<TlmValue> {
        self.topo
            .telemetry()
            .nth(i)
            .filter(|s| s.valid)
            .map(|s| s.value)
    }

    fn record(&mut self, us: u64) {
        let truth = self.truth();
        let (cut, mode) = (self.slot(self.cut_slot), self.slot(self.mode_slot));
        let (ferr, desired) = (self.slot(self.ferr_slot), self.slot(self.desired_slot));
        self.stats.control.sample(&truth, cut, mode, ferr, desired);
        self.stats.est.add(self.slot(self.alpha_slot));
        if let Some((w, every)) = &mut self.csv {
            if us % *every == 0 {
                let _ = write!(w, "{}", us as f64 * 1e-6);
                let defs = SimFlight::INSTANCES.iter().flat_map(|i| i.channels);
                for (s, def) in self.topo.telemetry().zip(defs) {
                    for k in 0..def.ty.scalars() {
                        let v = s.value.get(k).filter(|_| s.valid);
                        let _ = write!(w, ",{}", v.map_or(f64::NAN, |v| v.as_f64()));
                    }
                }
                for c in TRUTH_CHANNELS {
                    let _ = write!(w, ",{}", (c.value)(&truth));
                }
                let _ = writeln!(w);
            }
        }
    }

    /// Runs in simulated time (as fast as it goes) until `t_s`.
    pub fn run_until(&mut self, t_s: f64) {
        let end = ((t_s * 1e6).round() as u64).min(self.end_us);
        let t0 = std::time::Instant::now();
        while self.clock.now().as_micros() < end {
            self.step();
        }
        self.wall_s += t0.elapsed().as_secs_f64();
    }

    /// Runs to the end: in simulated time, or holding 1 kHz against the wall clock (each
    /// rate group on its own thread unless `rt.one_thread`, or a telemetry CSV is written).
    pub fn run(&mut self) -> Option<RealtimeRun> {
        self.wall = std::time::Instant::now();
        if !(self.options.realtime || self.options.link.is_some() || self.options.gds.is_some()) {
            self.run_until(f64::INFINITY);
            return None;
        }
        self.topo.timer = kernel::svc::driver::monotonic_ns;
        let remaining = self.end_us.saturating_sub(self.clock.now().as_micros()) / 1000;
        let t0 = std::time::Instant::now();
        let run = if self.options.rt.one_thread || self.csv.is_some() {
            let cfg = kernel::svc::driver::DriverConfig::new(std::time::Duration::from_millis(1));
            let fast = kernel::svc::driver::run(cfg, remaining, |_| self.step());
            RealtimeRun {
                fast,
                groups: None,
                cycles: self.topo.group_stats().to_vec(),
            }
        } else {
            self.run_threaded(remaining)
        };
        self.wall_s += t0.elapsed().as_secs_f64();
        Some(run)
    }

    /// The wall-clock run with a thread per rate group: the test bed's own work goes into
    /// hooks on the groups' threads (the operator's frames and the links' receive before
    /// the links' group, their transmit after it; the run's figures after the 1 kHz group
    /// and the registration's).
    fn run_threaded(&mut self, ticks: u64) -> RealtimeRun {
        let start = self.clock.now();
        let period = SimFlight::BASE_PERIOD_US;
        let ids = |name: &str| channel_id(name).unwrap_or(u32::MAX);
        let (mode_id, ferr_id, desired_id, cut_id, alpha_id) = (
            ids("ctrl.MODE"),
            ids("ctrl.FORCE_ERROR"),
            ids("ctrl.DESIRED_FORCE"),
            ids("ctrl.CUT_DISTANCE"),
            ids("reg.ALPHA_E_DEG"),
        );
        let scalar = |slots: &[kernel::TlmSlot], id: u32| {
            slots
                .iter()
                .find(|s| s.id == id && s.valid)
                .and_then(|s| s.value.as_scalar())
        };
        // The ground link's two ends are used by two groups' threads.
        let io = std::sync::Mutex::new((self.transport.take(), self.gds.take()));
        let lock = || io.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let Self { feeder, stats, .. } = self;
        let Stats { control, est } = stats;
        let mut g0 = |v: &mut FlightGroup0<'_, SimHardware>, phase: Phase, k: u64| {
            if phase != Phase::After || k % 10 != 0 {
                return;
            }
            let truth = v.hw.comp.hardware().truth();
            let slots = v.ctrl.telemetry();
            control.sample(
                &truth,
                scalar(slots, cut_id),
                scalar(slots, mode_id),
                scalar(slots, ferr_id),
                scalar(slots, desired_id),
            );
        };
        let mut g1 = |v: &mut FlightGroup1<'_, SimHardware>, phase: Phase, k: u64| {
            let now = start.add_micros(k.saturating_mul(period));
            match phase {
                Phase::Before => {
                    v.bus.now = now;
                    feeder.feed(now.as_micros(), v);
                    let mut io = lock();
                    let (transport, gds) = &mut *io;
                    if let Some(t) = transport {
                        t.end
                            .recv(std::time::Duration::ZERO, MAX_RX_PER_TICK, &mut |b| {
                                v.frame(b);
                            });
                    }
                    if let Some(g) = gds {
                        for _ in 0..MAX_RX_PER_TICK {
                            let Some((chunk, n)) = g.recv() else { break };
                            let (c, mut ctx) = v.fp_deframer.split(&mut *v.bus);
                            c.on_bytes(&mut ctx, 0, chunk.get(..n).unwrap_or_default());
                            v.propagate();
                        }
                    }
                }
                Phase::After => {
                    est.add(scalar(v.reg.telemetry(), alpha_id));
                    let mut io = lock();
                    let (transport, gds) = &mut *io;
                    while let Some(f) = v.fp_framer.comp.pop_frame() {
                        if let Some(g) = gds.as_mut() {
                            g.send(f);
                        }
                    }
                    while let Some(f) = v.downlink.comp.pop() {
                        if let Some(t) = transport.as_mut() {
                            t.end.send(&f);
                        }
                    }
                    if let Some(t) = transport {
                        // Persist the highest accepted uplink number as soon as it moves.
                        let h = v.uplink.comp.highest();
                        if h != t.persisted && ground::keyfile::write_counter(&t.persist, h).is_ok()
                        {
                            t.persisted = h;
                        }
                    }
                }
            }
        };
        let mut hooks = FlightHooks {
            g0: Some(&mut g0),
            g1: Some(&mut g1),
            g2: None,
        };
        let report = self
            .topo
            .run_threaded(&self.options.rt.threads, start, ticks, &mut hooks);
        let (transport, gds) = io
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        self.transport = transport;
        self.gds = gds;
        self.clock.set_micros(start.as_micros() + ticks * period);
        let fast = report
            .groups
            .first()
            .map(|g| g.driver.clone())
            .unwrap_or_default();
        RealtimeRun {
            fast,
            cycles: self.topo.group_stats().to_vec(),
            groups: Some(report),
        }
    }

    /// Sends a ground command (one sequence line's command part, e.g. `ctrl.STOP`) up the
    /// link: framed, deframed, dispatched.
    pub fn uplink(&mut self, command: &str) -> Result<(), String> {
        let seq = sequencer::parse(&format!("R0 {command}\n"), SimFlight::INSTANCES)
            .map_err(|e| format!("{e:?}"))?;
        let step = seq.first().ok_or("no command")?;
        self.topo.bus.now = self.clock.now();
        uplink_packet(
            &mut *self.topo,
            &mut self.feeder.ground,
            Some(Body::Command(step.cmd.clone())),
        )
    }

    /// The flight clock in Unix time (microseconds): the time tag a ground's frame should
    /// carry now.
    pub fn link_utc_us(&self) -> u64 {
        self.link_utc_offset_us
            .saturating_add(self.clock.now().as_micros())
    }

    /// A publisher into the flight's LCM bus (link mode), for an in-process ground.
    pub fn uplink_publisher(&self) -> Option<lcm::Publisher> {
        self.transport.as_ref().and_then(|t| t.end.publisher().ok())
    }

    /// Sends the downlink through `p` (link mode; in process: the ground's memq bus).
    pub fn set_downlink_publisher(&mut self, p: lcm::Publisher) {
        if let Some(t) = &mut self.transport {
            t.end.set_publisher(p);
        }
    }

    /// The simulated hardware (the test bed's: its truth, its faults).
    pub fn hardware(&self) -> &SimHardware {
        self.topo.hw.comp.hardware()
    }

    /// The truth now (from the test bed, not through flight channels).
    pub fn truth(&self) -> sim::Truth {
        self.hardware().truth()
    }

    /// Injects a fault into the simulated hardware for `duration_s` of simulated time.
    pub fn inject_fault(&mut self, kind: FaultKind, duration_s: f64) -> Result<(), String> {
        self.topo.hw.comp.hardware_mut().inject(kind, duration_s)
    }

    /// Clears every fault injected into the simulated hardware.
    pub fn clear_faults(&mut self) {
        self.topo.hw.comp.hardware_mut().clear_faults();
    }

    /// The operator stops sending motion (the link goes quiet).
    pub fn stop_motion_stream(&mut self) {
        self.feeder.stop();
    }

    /// The latest value of a scalar telemetry channel by dictionary name (`ctrl.MODE`),
    /// or of one scalar of a structured channel by column name (`arm.Q[2]`,
    /// `arm.TIP_POSE.p.z`, see [`column_names`]).
    pub fn tlm(&self, name: &str) -> Option<Value> {
        if let Ok(i) = slot_index(name) {
            return self.slot(i);
        }
        let names = channel_names();
        let defs = SimFlight::INSTANCES.iter().flat_map(|i| i.channels);
        names.iter().zip(defs).enumerate().find_map(|(i, (n, d))| {
            let k = d.ty.column_index(n, name)?;
            self.slot_value(i)?.get(k)
        })
    }

    /// The latest value of a telemetry channel of any shape, by dictionary name
    /// (`arm.TIP_POSE`), flattened.
    pub fn tlm_value(&self, name: &str) -> Option<TlmValue> {
        slot_index(name).ok().and_then(|i| self.slot_value(i))
    }

    /// The latest value of a telemetry channel as `T` (e.g. `[f64; 7]` for `arm.Q`,
    /// `kernel::Pose` for `arm.TIP_POSE`); None if never written or of another shape.
    pub fn tlm_as<T: kernel::TlmData>(&self, name: &str) -> Option<T> {
        self.tlm_value(name)?.to::<T>()
    }

    /// The names of the fault events (WARNING_HI and FATAL) that went down, with counts.
    pub fn faults(&self) -> Vec<(String, u32)> {
        self.topo
            .downlink
            .comp
            .faults
            .iter()
            .map(|&(id, n)| (SimFlight::event_name(id), n))
            .collect()
    }

    /// Flushes the telemetry CSV.
    pub fn flush(&mut self) -> Result<(), String> {
        if let Some((w, _)) = &mut self.csv {
            w.flush().map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// The path the operator commanded along `x_c` up to the run's end (m), as the
    /// in-process ground sent it (0 when the operator is not in process).
    pub fn commanded_path_m(&self) -> f64 {
        self.feeder.path_m
    }

    /// The straight sides of the run (see [`sides`]), each measured against the truth: its
    /// span, the distance cut over it and the largest true misalignment (about `y_c` or `x_c`)
    /// over it and over its last 3 s.
    pub fn side_reports(&self) -> Vec<SideReport> {
        let at = |t: f64| (t * 100.0).round().max(0.0) as usize;
        let max_over = |a: usize, b: usize| {
            let m = |v: &Vec<f32>| {
                v.iter()
                    .take(b.saturating_add(1))
                    .skip(a)
                    .fold(0.0f64, |m, &x| m.max(f64::from(x)))
            };
            m(&self.stats.control.alpha_abs).max(m(&self.stats.control.beta_abs))
        };
        let cut_at = |i: usize| {
            self.stats
                .control
                .cut
                .get(i.min(self.stats.control.cut.len().saturating_sub(1)))
                .copied()
                .unwrap_or(0.0)
        };
        sides(&self.scenario)
            .into_iter()
            .filter(|&(s, _)| s < self.time_s())
            .map(|(start_s, end_s)| {
                let end_s = end_s.min(self.time_s());
                let (a, b) = (at(start_s), at(end_s));
                SideReport {
                    start_s,
                    end_s,
                    cut_m: cut_at(b) - cut_at(a),
                    max_abs_true_misalignment_deg: max_over(a, b),
                    max_abs_true_misalignment_last_3s_deg: max_over(
                        at((end_s - 3.0).max(start_s)),
                        b,
                    ),
                }
            })
            .collect()
    }

    /// The run's summary.
    pub fn summary(&self) -> serde_json::Value {
        let truth = self.truth();
        let sim_s = self.time_s();
        let last10 = (sim_s - 10.0).max(0.0);
        let from = (last10 * 100.0).round() as usize;
        let max_last10 = self
            .stats
            .control
            .alpha_abs
            .iter()
            .skip(from)
            .fold(0.0f64, |m, &a| m.max(f64::from(a)));
        let rms = |sq: f64| {
            if self.stats.control.force_n > 0 {
                (sq / self.stats.control.force_n as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        let counts = self.topo.evlog.comp.counts();
        let mut sev = serde_json::Map::new();
        for (s, n) in kernel::Severity::ALL.iter().zip(counts) {
            sev.insert(s.name().to_string(), json!(n));
        }
        let faults: Vec<String> = self.faults().into_iter().map(|(n, _)| n).collect();
        let est = self.topo.reg.comp.last_estimate();
        let alpha = self.tlm("reg.ALPHA_E_DEG").map(|v| v.as_f64());
        let wall = self.wall_s.max(1e-9);
        let EstimateStats(sum, sq, n) = self.stats.est;
        let mean = if n > 0 { Some(sum / n as f64) } else { None };
        let std = mean.map(|m| (sq / n as f64 - m * m).max(0.0).sqrt());
        let path = self.commanded_path_m();
        let cut = self.tlm("ctrl.CUT_DISTANCE").map_or(0.0, |v| v.as_f64());
        let cut_fraction = (path > 0.0).then(|| cut / path);
        let sides: Vec<serde_json::Value> = self
            .side_reports()
            .iter()
            .map(|s| {
                json!({
                    "start_s": s.start_s,
                    "end_s": s.end_s,
                    "cut_m": s.cut_m,
                    "max_abs_true_misalignment_deg": s.max_abs_true_misalignment_deg,
                    "max_abs_true_misalignment_last_3s_deg": s.max_abs_true_misalignment_last_3s_deg,
                })
            })
            .collect();
        let plate = self.topo.reg.comp.plate_view();
        json!({
            "scenario": self.scenario.run.name,
            "seed": self.scenario.run.seed,
            "sim_seconds": sim_s,
            "wall_seconds": self.wall_s,
            "real_time_factor": sim_s / wall,
            "correction": self.options.correction,
            "compensation": self.options.compensation,
            "final_alpha_e_deg": alpha,
            "alpha_e_mean_deg": mean,
            "alpha_e_std_deg": std,
            "final_alpha_sigma_deg": est.map(|e| e.alpha_sigma_rad.to_degrees()),
            "final_beta_e_deg": est.and_then(|e| e.beta_rad).map(f64::to_degrees),
            "normal_observable": est.map(|e| e.observability == registration::Observability::Full),
            "final_true_misalignment_deg": truth.alpha_deg,
            "final_true_beta_deg": truth.beta_deg,
            "max_abs_true_misalignment_last_10s_deg": max_last10,
            "force_rms_error_n": rms(self.stats.control.force_sq),
            "true_force_rms_error_n": rms(self.stats.control.true_force_sq),
            "cut_distance_m": self.tlm("ctrl.CUT_DISTANCE").map(|v| v.as_f64()),
            "commanded_path_m": self.commanded_path_m(),
            "cut_fraction": cut_fraction,
            "contact_losses": self.tlm("ctrl.CONTACT_LOSSES").map_or(0, |v| v.as_f64() as u64),
            "sides": sides,
            "final_plate_alpha_deg": plate.map(|v| v.alpha_rad.to_degrees()),
            "final_plate_beta_deg": plate.map(|v| v.beta_rad.to_degrees()),
            "final_plate_alpha_sigma_deg": plate.map(|v| v.alpha_sigma_rad.to_degrees()),
            "final_plate_beta_sigma_deg": plate.map(|v| v.beta_sigma_rad.to_degrees()),
            "estimates": self.topo.reg.comp.estimator().counters().estimates,
            "faults": faults,
            "events": sev,
            "dropped": self.topo.total_dropped(),
            "frames_down": self.topo.downlink.comp.frames,
            "bytes_down": self.topo.downlink.comp.bytes,
        })
    }
}

/// One straight side of a run, measured against the truth (see [`FlightRun::side_reports`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideReport {
    /// Start of the side's motion (s).
    pub start_s: f64,
    /// End of the side's motion (s).
    pub end_s: f64,
    /// Distance cut over the side (m).
    pub cut_m: f64,
    /// Largest true misalignment about `y_c` or `x_c` over the side (deg).
    pub max_abs_true_misalignment_deg: f64,
    /// The same over the side's last 3 s (deg).
    pub max_abs_true_misalignment_last_3s_deg: f64,
}

/// The straight sides of a scenario's operator profile `(start_s, end_s)`: the segments
/// between turns (a segment with a yaw rate), each from the start of its first segment with
/// motion along `x_c` to the end of its last one.
pub fn sides(sc: &Scenario) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut t = sc.operator.start_s;
    let mut cur: Option<(f64, f64)> = None;
    for seg in &sc.operator.segment {
        let (t0, t1) = (t, t + seg.duration_s);
        t = t1;
        if seg.yaw_rate_deg_s != 0.0 {
            out.extend(cur.take());
        } else if seg.vx_mps != 0.0 {
            cur = Some(cur.map_or((t0, t1), |(s, _)| (s, t1)));
        }
    }
    out.extend(cur);
    out
}

/// Runs a scenario to its end and returns the summary (and writes the CSV if asked).
pub fn run(options: Options) -> Result<serde_json::Value, String> {
    let mut r = FlightRun::new(options)?;
    let rt = r.run();
    r.flush()?;
    let mut s = r.summary();
    if let Some(g) = &r.gds {
        s["gds"] = g.summary();
    }
    if let Some(rt) = rt {
        s["realtime"] = realtime_json(&rt);
    }
    Ok(s)
}

/// The `realtime` part of the run summary: the 1 kHz group's figures (the keys of the
/// one-thread driver, kept), and with a thread per group, each group's.
pub fn realtime_json(rt: &RealtimeRun) -> serde_json::Value {
    let st = &rt.fast;
    let mut j = json!({
        "threads": if rt.groups.is_some() { "per_group" } else { "one" },
        "achieved_hz": st.achieved_hz(),
        "slips": st.slips,
        "late_p50_us": st.late_percentile_us(0.5),
        "late_p99_us": st.late_percentile_us(0.99),
        "late_max_us": st.max_late_ns / 1000,
    });
    let cycle = |i: usize| rt.cycles.get(i).copied().unwrap_or_default();
    if let Some(r) = &rt.groups {
        j["memory_locked"] = match r.memory_locked {
            Ok(b) => json!(b),
            Err(e) => json!(format!("refused (OS error {e})")),
        };
        j["groups"] = r
            .groups
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let d = &g.driver;
                json!({
                    "hz": 1e6 / (SimFlight::BASE_PERIOD_US * g.divisor) as f64,
                    "achieved_hz": d.achieved_hz(),
                    "slips": d.slips,
                    "late_p50_us": d.late_percentile_us(0.5),
                    "late_p99_us": d.late_percentile_us(0.99),
                    "late_max_us": d.max_late_ns / 1000,
                    "max_cycle_us": cycle(i).max_ns / 1000,
                    "cycles_over_period": cycle(i).slips,
                    "fifo_priority": g.priority,
                    "priority_refused": g.priority_error,
                    "cpu": g.cpu,
                })
            })
            .collect();
    } else {
        j["max_cycle_us"] = json!(
            rt.cycles
                .iter()
                .map(|c| c.max_ns / 1000)
                .collect::<Vec<_>>()
        );
    }
    j
}

/// The scenario directory of the repository.
pub fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios")
}

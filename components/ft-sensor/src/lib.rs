//! The F/T sensor: the JR3 wrist force/torque sensor as a passive flight component.
//!
//! Raw counts come in (`on_counts`, from the JR3's driver or the simulator) with the arm state
//! (`on_arm_state`, for the sensor's orientation). Each cycle ([`Component::schedule`], 1 kHz)
//! the component
//! 1. checks the data: a NaN, infinite or out-of-range (beyond +-16384) count is bad data; a
//!    saturation flag (or a count at full scale) is saturation; a sample counter that has not
//!    advanced for `STALE_CYCLES` cycles is stale; an invalid, non-finite or missing arm
//!    state leaves the tool's weight unknown. Each is a fault with its event; the wrench is
//!    then sent with `valid = false` (the last good value, never NaN); `Recovered` when all
//!    are gone;
//! 2. converts counts to N and N m in the right-handed sensor frame through the
//!    [`Jr3Scaling`] (which undoes the raw frame's flipped `Fz`, `Mz`);
//! 3. removes the tool's weight for the current sensor orientation
//!    ([`ToolMass::gravity_wrench`](model::ToolMass::gravity_wrench)) and the bias (`TARE`);
//! 4. moves the wrench to the cutter tip (moment about the tip: `m - p x f`, `p` the tip in
//!    the sensor frame) and into the cutter frame (a pi turn about `x_s`:
//!    [`ToolTransform::r_sensor_cutter`](model::ToolTransform::r_sensor_cutter)), so that
//!    pressing into the surface gives `f.z > 0`;
//! 5. low-pass filters it ([`filter`]: first or second order, selectable cutoff) and sends it
//!    on ports 0 and 1.
//!
//! Nothing here allocates, panics or loops without bound.

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::{CmdStatus, Component, ComponentKind};
use nalgebra::{Matrix3, Vector3};
use wam::{ArmState, FtCounts, Wrench, all_finite};

pub mod filter;

pub mod model {
    //! The JR3 scaling, the tool's mass and the sensor-to-cutter rotation, imported in this
    //! one place (they move from `sim` to `wam`).
    pub use wam::jr3::{COUNTS_FULL_SCALE, Jr3Scaling, ToolMass};
    pub use wam::kinematics::ToolTransform;
}

use filter::{LowPass, N_CH, Order};
use model::{COUNTS_FULL_SCALE, Jr3Scaling, ToolMass, ToolTransform};

/// The component's cycle (s): it runs in the 1 kHz rate group.
pub const CYCLE_S: f64 = 1e-3;

kernel::commands! {
    /// Commands of the F/T sensor.
    pub enum FtSensorCmd {
        /// Averages the next `TARE_CYCLES` good cycles' weight-compensated readings into the
        /// bias; answers OK when done (the reading is then zero), EXECUTION_ERROR if the data
        /// are bad now or go bad meanwhile, BUSY if a tare is under way. Tare in free air.
        Tare = 0x00 {},
        /// Sets the tool's mass and its centre of mass along the sensor z, for the weight
        /// compensation.
        SetTool = 0x02 { mass_kg: f64 [0.0, 5.0, "kg"], com_m: f64 [-0.5, 0.5, "m"] },
    }
}

kernel::events! {
    /// Events of the F/T sensor.
    pub enum FtSensorEvent {
        /// A tare finished: the new bias (sensor frame, N and N m).
        Tared = 0x00 { fx: f64, fy: f64, fz: f64, mx: f64, my: f64, mz: f64 } ActivityHi "tared: bias {} {} {} N, {} {} {} N m",
        /// A tare was aborted by bad data; the bias is unchanged.
        TareAborted = 0x01 {} WarningLo "tare aborted: bad data",
        /// The filter changed.
        FilterSet = 0x02 { cutoff_hz: f64, order: u8 } ActivityHi "filter set: {} Hz, order {}",
        /// The tool's mass properties changed.
        ToolSet = 0x03 { mass_kg: f64, com_m: f64 } ActivityHi "tool set: {} kg, centre of mass {} m",
        /// A channel (0 Fx .. 5 Mz) saturated: the wrench is invalid.
        Saturated = 0x04 { channel: u8 } WarningHi "F/T channel {} saturated" throttle 20,
        /// The sensor's counter stopped advancing for this many cycles: the wrench is invalid.
        Stale = 0x05 { cycles: u32 } WarningHi "F/T data stale for {} cycles" throttle 20,
        /// A count was NaN, infinite or beyond +-16384 (channel, value): the wrench is invalid.
        BadData = 0x06 { channel: u8, value: f64 } WarningHi "F/T channel {} bad count {}" throttle 20,
        /// The arm state is invalid, non-finite or missing: the weight cannot be compensated.
        ArmInvalid = 0x07 {} WarningHi "arm state invalid: wrench invalid" throttle 20,
        /// Every fault cleared: the wrench is valid again.
        Recovered = 0x08 {} ActivityHi "F/T data good again" throttle 20,
    }
}

/// The F/T sensor's telemetry types.
pub mod tlm {
    use kernel::Vec3;

    kernel::tlm_struct! {
        /// A wrench as telemetry: force and moment.
        #[derive(Default)]
        pub struct Wrench {
            /// Force (N).
            pub f: Vec3,
            /// Moment (N m).
            pub m: Vec3,
        }
    }
}

use kernel::Vec3;
use tlm::Wrench as WrenchTlm;

kernel::telemetry! {
    /// Telemetry of the F/T sensor.
    pub enum FtSensorTlm {
        /// The wrench at the tip in the cutter frame (filtered): force `f` (N; `f.z` the
        /// normal force, positive pressing into the surface) and moment `m` (N m).
        Wrench = 0x00: WrenchTlm in "N, N m",
        /// A channel is saturated.
        Saturated = 0x06: bool [on_change],
        /// Some fault is present (the wrench is invalid).
        Faulted = 0x07: bool [on_change],
        /// Cycles whose counts repeated the previous sample counter.
        StaleCount = 0x08: u32 [on_change],
        /// The bias of the sensor's Fz channel (right-handed sensor frame).
        BiasFz = 0x09: f64 in "N" [on_change],
        /// Faults raised since start.
        FaultCount = 0x0A: u32 [on_change],
        /// The filter's cutoff.
        CutoffHz = 0x0B: f64 in "Hz" [on_change],
    }
}

kernel::params! {
    /// Parameters of the F/T sensor.
    pub enum FtSensorParam {
        /// The low-pass cutoff (FILTER_CUTOFF_HZ_PRM_SET changes it at run time).
        FilterCutoffHz = 0x00: f64 = 30.0, range(0.1, 200.0) in "Hz",
        /// The low-pass order: 1 (first order) or 2 (second-order Butterworth).
        FilterOrder = 0x01: u8 = 1, range(1, 2),
        /// The data are stale when the counter has not advanced for this many cycles (and
        /// the arm state is stale when none came for this many).
        StaleCycles = 0x02: u32 = 5, range(1, 1000),
        /// Cycles a TARE averages.
        TareCycles = 0x03: u32 = 500, range(1, 60000),
    }
}

kernel::ports! {
    impl FtSensor {
        sched [schedule],
        inputs {
            /// The raw JR3 counts (hardware side).
            sync on_counts: FtCounts [1],
            /// The arm state (for the sensor's orientation and the tool's weight).
            sync on_arm_state: ArmState [1],
        }
        /// Output ports of the F/T sensor.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs FtSensorOut {
            /// The wrench at the tip in the cutter frame, every cycle: 0 controller, 1 registration.
            Wrench: Wrench [2],
        }
    }
}

/// Number of `Wrench` output ports.
pub const N_WRENCH_PORTS: usize = 2;

/// Fault bits.
const BAD: u8 = 1;
const SAT: u8 = 2;
const STALE: u8 = 4;
const ARM: u8 = 8;

/// An ongoing `TARE`.
#[derive(Clone, Copy, Debug)]
struct Tare {
    token: CmdToken,
    acc: [f64; N_CH],
    n: u32,
    target: u32,
}

/// The F/T sensor component.
#[derive(Clone, Debug)]
pub struct FtSensor {
    scaling: Jr3Scaling,
    tool: ToolMass,
    tip_m: f64,
    /// Rotation sensor -> cutter (the transpose of `r_sensor_cutter`).
    r_cs: Matrix3<f64>,
    // Parameters.
    stale_limit: u32,
    tare_cycles: u32,
    // Latest inputs.
    counts: FtCounts,
    have_counts: bool,
    sensor_r: Matrix3<f64>,
    arm_valid: bool,
    have_arm: bool,
    arm_fresh: bool,
    arm_age: u32,
    // Health.
    last_seq: u64,
    seq_seen: bool,
    stale_cycles: u32,
    cond: u8,
    good_last: bool,
    // Processing.
    bias: [f64; N_CH],
    filter: LowPass,
    primed: bool,
    out: Wrench,
    tare: Option<Tare>,
    // Counters.
    fault_count: u32,
    stale_count: u32,
}

impl FtSensor {
    /// A sensor with this count scaling, tool (mass and centre of mass along the sensor z)
    /// and tip distance along the sensor z (m), zero bias, the parameters' defaults.
    pub fn new(scaling: Jr3Scaling, tool: ToolMass, tip_m: f64) -> Self {
        let d = FtSensorParams::DEFAULTS;
        let order = Self::order_of(d.filter_order).unwrap_or(Order::First);
        let filter = LowPass::new(order, d.filter_cutoff_hz, CYCLE_S)
            .unwrap_or_else(|| LowPass::passthrough(CYCLE_S));
        Self {
            scaling,
            tool,
            tip_m,
            r_cs: ToolTransform::r_sensor_cutter().transpose(),
            stale_limit: d.stale_cycles,
            tare_cycles: d.tare_cycles,
            counts: FtCounts {
                counts: [0.0; N_CH],
                saturated: [false; N_CH],
                seq: 0,
            },
            have_counts: false,
            sensor_r: Matrix3::identity(),
            arm_valid: false,
            have_arm: false,
            arm_fresh: false,
            arm_age: 0,
            last_seq: 0,
            seq_seen: false,
            stale_cycles: 0,
            cond: 0,
            good_last: false,
            bias: [0.0; N_CH],
            filter,
            primed: false,
            out: Wrench::default(),
            tare: None,
            fault_count: 0,
            stale_count: 0,
        }
    }

    /// The bias (right-handed sensor frame, N and N m).
    pub fn bias(&self) -> &[f64; N_CH] {
        &self.bias
    }

    /// The tool's mass properties.
    pub fn tool(&self) -> &ToolMass {
        &self.tool
    }

    /// The filter.
    pub fn filter(&self) -> &LowPass {
        &self.filter
    }

    /// The last wrench sent.
    pub fn wrench(&self) -> &Wrench {
        &self.out
    }

    /// Input port: the latest raw reading. Only stored; checked in [`Component::schedule`].
    pub fn on_counts(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, c: &FtCounts) {
        self.counts = *c;
        self.have_counts = true;
    }

    /// Input port: the arm state (only the sensor orientation and validity are kept).
    pub fn on_arm_state(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, s: &ArmState) {
        self.sensor_r = s.sensor_r;
        self.arm_valid = s.valid;
        self.have_arm = true;
        self.arm_fresh = true;
    }

    /// Counts to N and N m in the right-handed sensor frame.
    fn to_sensor(&self, c: &[f64; N_CH]) -> [f64; N_CH] {
        let mut w = [0.0; N_CH];
        for (((w, c), lsb), sign) in w
            .iter_mut()
            .zip(c)
            .zip(self.scaling.lsbs())
            .zip(&self.scaling.sign)
        {
            *w = c * lsb * sign;
        }
        w
    }

    /// A sensor-frame wrench (moment about the sensor origin) at the tip, in the cutter frame.
    fn to_tip(&self, w: &[f64; N_CH]) -> [f64; N_CH] {
        let f = Vector3::new(w[0], w[1], w[2]);
        let m = Vector3::new(w[3], w[4], w[5]);
        let p = Vector3::new(0.0, 0.0, self.tip_m);
        let m_tip = m - p.cross(&f);
        let fc = self.r_cs * f;
        let mc = self.r_cs * m_tip;
        [fc.x, fc.y, fc.z, mc.x, mc.y, mc.z]
    }

    /// The fault bits of the current inputs, with the first bad and saturated channels.
    fn check(&mut self) -> (u8, Option<(u8, f64)>, Option<u8>) {
        let full = f64::from(COUNTS_FULL_SCALE);
        let mut bad = None;
        let mut sat = None;
        // The channel numbers as the events carry them (six channels: no overflow of `0u8..`).
        for ((c, s), i) in self
            .counts
            .counts
            .iter()
            .zip(self.counts.saturated.iter())
            .zip(0u8..)
        {
            if !(c.is_finite() && c.abs() <= full) {
                bad = bad.or(Some((i, *c)));
            } else if *s || c.abs() >= full {
                sat = sat.or(Some(i));
            }
        }
        if self.seq_seen && self.counts.seq == self.last_seq {
            self.stale_cycles = self.stale_cycles.saturating_add(1);
            self.stale_count = self.stale_count.saturating_add(1);
        } else {
            self.stale_cycles = 0;
        }
        self.last_seq = self.counts.seq;
        self.seq_seen = true;
        let arm_bad = !self.arm_valid
            || self.arm_age >= self.stale_limit
            || !all_finite(self.sensor_r.as_slice());
        let mut cond = 0;
        if bad.is_some() {
            cond |= BAD;
        }
        if sat.is_some() {
            cond |= SAT;
        }
        if self.stale_cycles >= self.stale_limit {
            cond |= STALE;
        }
        if arm_bad {
            cond |= ARM;
        }
        (cond, bad, sat)
    }

    fn report(
        &mut self,
        ctx: &mut Ctx<'_, Self>,
        cond: u8,
        bad: Option<(u8, f64)>,
        sat: Option<u8>,
    ) {
        let rising = cond & !self.cond;
        if rising & BAD != 0 {
            let (channel, value) = bad.unwrap_or((0, f64::NAN));
            ctx.event(FtSensorEvent::BadData { channel, value });
        }
        if rising & SAT != 0 {
            ctx.event(FtSensorEvent::Saturated {
                channel: sat.unwrap_or(0),
            });
        }
        if rising & STALE != 0 {
            ctx.event(FtSensorEvent::Stale {
                cycles: self.stale_cycles,
            });
        }
        if rising & ARM != 0 {
            ctx.event(FtSensorEvent::ArmInvalid {});
        }
        self.fault_count = self.fault_count.saturating_add(rising.count_ones());
        if cond == 0 && self.cond != 0 {
            ctx.event(FtSensorEvent::Recovered {});
            // Start the filter afresh from the first good sample.
            self.primed = false;
        }
        self.cond = cond;
    }

    /// Adds a weight-compensated sample to an ongoing tare; finishes it when complete.
    fn tare_sample(&mut self, ctx: &mut Ctx<'_, Self>, comp: &[f64; N_CH]) {
        let Some(t) = self.tare.as_mut() else {
            return;
        };
        for (a, c) in t.acc.iter_mut().zip(comp.iter()) {
            *a += c;
        }
        t.n = t.n.saturating_add(1);
        if t.n < t.target {
            return;
        }
        let n = f64::from(t.n);
        let token = t.token;
        let mut new = [0.0; N_CH];
        for (b, a) in new.iter_mut().zip(t.acc.iter()) {
            *b = a / n;
        }
        self.tare = None;
        let mut delta = [0.0; N_CH];
        for ((d, n), b) in delta.iter_mut().zip(&new).zip(&self.bias) {
            *d = n - b;
        }
        self.bias = new;
        if self.primed {
            // The filter's history loses the old bias too: the reading is zero at once.
            let d = self.to_tip(&delta);
            self.filter.shift(&d);
        }
        let b = self.bias;
        ctx.event(FtSensorEvent::Tared {
            fx: b[0],
            fy: b[1],
            fz: b[2],
            mx: b[3],
            my: b[4],
            mz: b[5],
        });
        ctx.respond(token, CmdStatus::Ok);
    }

    fn process(&mut self, ctx: &mut Ctx<'_, Self>) {
        let w = self.to_sensor(&self.counts.counts);
        let g = self.tool.gravity_wrench(&self.sensor_r);
        let mut comp = [0.0; N_CH];
        for ((c, w), g) in comp.iter_mut().zip(&w).zip(&g) {
            *c = w - g;
        }
        self.tare_sample(ctx, &comp);
        let mut c = [0.0; N_CH];
        for ((c, comp), b) in c.iter_mut().zip(&comp).zip(&self.bias) {
            *c = comp - b;
        }
        let x = self.to_tip(&c);
        if !self.primed {
            self.filter.prime(&x);
            self.primed = true;
        }
        let y = self.filter.step(&x);
        if all_finite(&y) {
            self.out = Wrench {
                f: Vector3::new(y[0], y[1], y[2]),
                m: Vector3::new(y[3], y[4], y[5]),
                valid: true,
            };
        } else {
            // Cannot happen with finite, range-checked counts; never send a NaN anyway.
            self.primed = false;
            self.out.valid = false;
        }
    }

    fn telemetry(&self, ctx: &mut Ctx<'_, Self>) {
        let o = &self.out;
        ctx.tlm(FtSensorTlm::Wrench(WrenchTlm {
            f: Vec3::new(o.f.x, o.f.y, o.f.z),
            m: Vec3::new(o.m.x, o.m.y, o.m.z),
        }));
        ctx.tlm(FtSensorTlm::Saturated(self.cond & SAT != 0));
        ctx.tlm(FtSensorTlm::Faulted(self.cond != 0));
        ctx.tlm(FtSensorTlm::StaleCount(self.stale_count));
        ctx.tlm(FtSensorTlm::BiasFz(self.bias[2]));
        ctx.tlm(FtSensorTlm::FaultCount(self.fault_count));
        ctx.tlm(FtSensorTlm::CutoffHz(self.filter.cutoff_hz()));
    }

    fn order_of(v: u8) -> Option<Order> {
        match v {
            1 => Some(Order::First),
            2 => Some(Order::Second),
            _ => None,
        }
    }
}

impl Component for FtSensor {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = FtSensorOut;
    type Cmd = FtSensorCmd;
    type Event = FtSensorEvent;
    type Tlm = FtSensorTlm;
    type Param = FtSensorParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        // Consecutive cycles without a new arm state.
        self.arm_age = if self.arm_fresh {
            0
        } else {
            self.arm_age.saturating_add(1)
        };
        self.arm_fresh = false;
        self.good_last = false;
        if self.have_counts && self.have_arm {
            let (cond, bad, sat) = self.check();
            self.report(ctx, cond, bad, sat);
            if cond == 0 {
                self.process(ctx);
                self.good_last = self.out.valid;
            } else {
                self.out.valid = false;
                if let Some(t) = self.tare.take() {
                    ctx.event(FtSensorEvent::TareAborted {});
                    ctx.respond(t.token, CmdStatus::ExecutionError);
                }
            }
        }
        for port in 0..N_WRENCH_PORTS {
            ctx.send(FtSensorOut::Wrench(port, self.out));
        }
        self.telemetry(ctx);
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: FtSensorCmd, token: CmdToken) -> CmdReply {
        match cmd {
            FtSensorCmd::Tare {} => {
                if self.tare.is_some() {
                    return CmdReply::Done(CmdStatus::Busy);
                }
                if !self.good_last {
                    return CmdReply::Done(CmdStatus::ExecutionError);
                }
                self.tare = Some(Tare {
                    token,
                    acc: [0.0; N_CH],
                    n: 0,
                    target: self.tare_cycles.max(1),
                });
                CmdReply::Pending
            }
            FtSensorCmd::SetTool { mass_kg, com_m } => {
                // The ranges are checked by the generated decoding.
                self.tool = ToolMass { mass_kg, com_m };
                ctx.event(FtSensorEvent::ToolSet { mass_kg, com_m });
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, ctx: &mut Ctx<'_, Self>, p: FtSensorParam) -> Result<(), CmdStatus> {
        match p {
            FtSensorParam::FilterCutoffHz(fc) => {
                let order = self.filter.order();
                let changed = fc.to_bits() != self.filter.cutoff_hz().to_bits();
                if !self.filter.set(order, fc) {
                    return Err(CmdStatus::ValidationError);
                }
                if changed {
                    ctx.event(FtSensorEvent::FilterSet {
                        cutoff_hz: fc,
                        order: order as u8,
                    });
                }
            }
            FtSensorParam::FilterOrder(o) => {
                let order = Self::order_of(o).ok_or(CmdStatus::ValidationError)?;
                let fc = self.filter.cutoff_hz();
                let changed = order != self.filter.order();
                if !self.filter.set(order, fc) {
                    return Err(CmdStatus::ValidationError);
                }
                if changed {
                    ctx.event(FtSensorEvent::FilterSet {
                        cutoff_hz: fc,
                        order: order as u8,
                    });
                }
            }
            FtSensorParam::StaleCycles(n) => self.stale_limit = n,
            FtSensorParam::TareCycles(n) => self.tare_cycles = n,
        }
        Ok(())
    }
}

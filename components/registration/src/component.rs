//! The registration estimator as a framework component: cutter pose (from the arm driver)
//! and contact wrench (from the F/T sensor) in, the correction angular velocity out, at the
//! paper's 100 Hz. Table I is its parameter set (settable by command, validated as a whole);
//! estimate, uncertainty, normal, stiffness, correlation, window fill, observability and
//! correction are telemetry; estimation starting, compensation turning on or off and
//! correction starting or ending are events.

use crate::estimator::{
    Compensation, Estimate, Estimator, Observability, Sample, Update, correction_velocity,
};
use crate::params::{EstimationMethod, Method, ParamError, Params};
use crate::plate::{PlateConfig, PlateFit, PlateView};
use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::{CmdStatus, Component, ComponentKind, Vec3};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use wam::{ArmState, Correction, Wrench};

kernel::commands! {
    /// Commands of the registration component.
    pub enum RegCmd {
        /// Empties the window and starts estimating afresh.
        Reset = 0x00 {},
    }
}

kernel::events! {
    /// Events of the registration component.
    pub enum RegEvent {
        /// The first estimate since start or reset.
        EstimationStarted = 0x00 { alpha_e_deg: f64, samples: u32 } ActivityHi "estimation started: alpha_e {} deg from {} samples",
        /// Stiffness compensation turned on.
        CompensationOn = 0x01 { k_n_per_m: f64 } ActivityLo "stiffness compensation on, k = {} N/m",
        /// Stiffness compensation turned off.
        CompensationOff = 0x02 { reason: u8 } ActivityLo "stiffness compensation off (reason {})",
        /// The correction started.
        CorrectionStarted = 0x03 { alpha_e_deg: f64 } ActivityHi "correction started at alpha_e {} deg",
        /// The correction ended.
        CorrectionEnded = 0x04 { alpha_e_deg: f64 } ActivityHi "correction ended at alpha_e {} deg",
        /// The full plate normal became observable.
        NormalObservable = 0x05 { beta_deg: f64 } ActivityHi "full normal observable: beta {} deg",
        /// Samples were rejected (non-finite or out of range).
        SamplesRejected = 0x06 { total: u32 } WarningLo "{} samples rejected so far" throttle 10,
        /// The window was reset by command.
        WasReset = 0x07 {} ActivityHi "window reset",
        /// An axis of the plate-frame estimate became observable (axis 1: about y_c, 2:
        /// about x_c, 3: both).
        PlateObservable = 0x08 { axes: u8, alpha_deg: f64, beta_deg: f64 } ActivityHi "plate-frame estimate observable (axes {}): alpha {} deg, beta {} deg",
    }
}

kernel::telemetry! {
    /// Channels of the registration component.
    pub enum RegTlm {
        /// Estimated misalignment about y_c.
        AlphaEDeg = 0x00: f64 in "deg",
        /// Its 1-sigma uncertainty.
        AlphaSigmaDeg = 0x01: f64 in "deg",
        /// Estimated misalignment about x_c (0 until observable).
        BetaEDeg = 0x02: f64 in "deg",
        /// Plate normal in the cutter frame (unit vector).
        Normal = 0x03: Vec3,
        /// Fitted stiffness (0 when not applied, as in the paper's Fig. 9).
        StiffnessNPerM = 0x06: f64 in "N/m",
        /// Correlation of (dz, df) over the window.
        Correlation = 0x07: f64,
        /// Window fill (0..1).
        WindowFill = 0x08: f64,
        /// 0 none, 1 about y_c, 2 full normal.
        Observability = 0x09: u8 [on_change],
        /// Correction rate about y_c.
        CorrYDegS = 0x0a: f64 in "deg/s",
        /// Correction rate about x_c.
        CorrXDegS = 0x0b: f64 in "deg/s",
        /// Estimates made.
        Estimates = 0x0c: u32,
        /// Samples rejected.
        Rejected = 0x0d: u32 [on_change],
        /// The plate-frame estimate's misalignment about the current y_c.
        PlateAlphaDeg = 0x0e: f64 in "deg",
        /// The plate-frame estimate's misalignment about the current x_c.
        PlateBetaDeg = 0x0f: f64 in "deg",
        /// 1-sigma of PLATE_ALPHA_DEG.
        PlateAlphaSigmaDeg = 0x10: f64 in "deg",
        /// 1-sigma of PLATE_BETA_DEG.
        PlateBetaSigmaDeg = 0x11: f64 in "deg",
        /// Observable axes of the plate-frame estimate (bit 0: about y_c, bit 1: about x_c).
        PlateObservability = 0x12: u8 [on_change],
        /// The plate-frame estimate's normal in the base frame.
        PlateNormal = 0x13: Vec3,
    }
}

kernel::params! {
    /// Parameters of the registration component (Table I and the correlation test).
    pub enum RegParam {
        /// l_min: minimum distance between accepted samples.
        LMin = 0x00: f64 = 4.2e-4, range(1.0e-6, 0.01) in "m",
        /// N_min: samples in the window.
        NMin = 0x01: u32 = 300, range(8, 1024),
        /// f_nom: the force the samples are shifted to.
        FNom = 0x02: f64 = 0.0, range(-50.0, 50.0) in "N",
        /// alpha_e_upper: above it, full correction speed.
        AlphaUpperDeg = 0x03: f64 = 3.0, range(0.01, 45.0) in "deg",
        /// alpha_e_lower: below it, no correction.
        AlphaLowerDeg = 0x04: f64 = 0.5, range(0.0, 45.0) in "deg",
        /// vel_max: the correction speed.
        VelMaxDegS = 0x05: f64 = 0.05, range(0.0, 5.0) in "deg/s",
        /// Correlation threshold of the stiffness test.
        CorrThreshold = 0x06: f64 = 0.5, range(0.0, 1.0),
        /// Stiffness compensation on.
        Compensation = 0x07: bool = true, range(false, true),
        /// O(1) incremental PCA instead of the SVD of the window.
        Incremental = 0x08: bool = true, range(false, true),
        /// The estimation method: 0 none (no compensation), 1 paper (as printed), 2 best (the
        /// joint fit of tilt and compliance), 3 slope-corrected (the former default).
        Method = 0x09: u32 = 2, range(0, 3),
        /// Correct from the plate-frame estimate (every point since start, both axes, kept
        /// across corners) instead of the window's alone (false: the paper's correction, about
        /// y_c from the window, and about x_c while the window sees the full normal).
        PlateFrame = 0x20: bool = true, range(false, true),
    }
}

kernel::ports! {
    impl RegistrationComponent {
        sched [schedule],
        inputs {
            /// The cutter pose (arm state from the arm driver).
            sync on_arm_state: ArmState [1],
            /// The contact wrench (from the F/T sensor).
            sync on_wrench: Wrench [1],
        }
        /// Output ports of the registration component.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs RegOut {
            /// The correction, every cycle.
            Correction: Correction [1],
        }
    }
}

/// The registration component.
pub struct RegistrationComponent {
    est: Box<Estimator>,
    arm: ArmState,
    wrench: Wrench,
    last: Option<Estimate>,
    last_sample: Option<Sample>,
    started: bool,
    compensating: bool,
    correcting: bool,
    full: bool,
    reported_rejects: u64,
    plate: PlateFit,
    plate_frame: bool,
    plate_view: Option<PlateView>,
    plate_axes: u8,
}

impl RegistrationComponent {
    /// A component with Table I's parameters and the O(1) estimator (start-up: allocates
    /// the window once).
    pub fn new() -> Result<Self, ParamError> {
        Self::with_params(Params {
            method: Method::Incremental,
            ..Params::default()
        })
    }

    /// A component with these estimator parameters.
    pub fn with_params(params: Params) -> Result<Self, ParamError> {
        Ok(Self {
            est: Box::new(Estimator::new(params)?),
            arm: ArmState::default(),
            wrench: Wrench::default(),
            last: None,
            last_sample: None,
            started: false,
            compensating: false,
            correcting: false,
            full: false,
            reported_rejects: 0,
            plate: PlateFit::new(PlateConfig {
                f_nom_n: params.f_nom_n,
                model_error_m: params.model_error_m,
                max_sigma_deg: params.observe_max_sigma_deg,
                ..PlateConfig::default()
            }),
            plate_frame: true,
            plate_view: None,
            plate_axes: 0,
        })
    }

    /// The latest estimate.
    pub fn last_estimate(&self) -> Option<&Estimate> {
        self.last.as_ref()
    }

    /// The last sample pushed into the estimator (what a replay of this run would read).
    pub fn last_sample(&self) -> Option<&Sample> {
        self.last_sample.as_ref()
    }

    /// The plate-frame estimate seen from the current cutter axes (updated every cycle).
    pub fn plate_view(&self) -> Option<&PlateView> {
        self.plate_view.as_ref()
    }

    /// The plate-frame fit.
    pub fn plate(&self) -> &PlateFit {
        &self.plate
    }

    /// The estimator (its counters and parameters).
    pub fn estimator(&self) -> &Estimator {
        &self.est
    }

    /// Input port: the arm state (cutter pose).
    pub fn on_arm_state(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, s: &ArmState) {
        self.arm = *s;
    }

    /// Input port: the contact wrench (normal force).
    pub fn on_wrench(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, w: &Wrench) {
        self.wrench = *w;
    }

    fn report(&mut self, ctx: &mut Ctx<'_, Self>, e: &Estimate) {
        let alpha_deg = e.alpha_e_deg();
        if !self.started {
            self.started = true;
            ctx.event(RegEvent::EstimationStarted {
                alpha_e_deg: alpha_deg,
                samples: u32::try_from(e.window_len).unwrap_or(u32::MAX),
            });
        }
        match e.compensation {
            Compensation::Applied { k_n_per_m } if !self.compensating => {
                self.compensating = true;
                ctx.event(RegEvent::CompensationOn { k_n_per_m });
            }
            Compensation::Applied { .. } => {}
            ref other if self.compensating => {
                self.compensating = false;
                let reason = match other {
                    Compensation::Disabled => 1,
                    Compensation::NoForceVariation => 2,
                    Compensation::LowCorrelation => 3,
                    _ => 4,
                };
                ctx.event(RegEvent::CompensationOff { reason });
            }
            _ => {}
        }
        let correcting = e.corr_y_deg_s != 0.0 || e.corr_x_deg_s != 0.0;
        if correcting != self.correcting {
            self.correcting = correcting;
            if correcting {
                ctx.event(RegEvent::CorrectionStarted {
                    alpha_e_deg: alpha_deg,
                });
            } else {
                ctx.event(RegEvent::CorrectionEnded {
                    alpha_e_deg: alpha_deg,
                });
            }
        }
        let full = e.observability == Observability::Full;
        if full && !self.full {
            ctx.event(RegEvent::NormalObservable {
                beta_deg: e.beta_rad.unwrap_or(0.0).to_degrees(),
            });
        }
        self.full = full;
        ctx.tlm(RegTlm::AlphaEDeg(alpha_deg));
        ctx.tlm(RegTlm::AlphaSigmaDeg(e.alpha_sigma_rad.to_degrees()));
        ctx.tlm(RegTlm::BetaEDeg(e.beta_rad.unwrap_or(0.0).to_degrees()));
        let n = &e.normal_cutter;
        ctx.tlm(RegTlm::Normal(Vec3::new(n[0], n[1], n[2])));
        ctx.tlm(RegTlm::StiffnessNPerM(e.stiffness_n_per_m().unwrap_or(0.0)));
        ctx.tlm(RegTlm::Correlation(e.correlation.unwrap_or(0.0)));
        ctx.tlm(RegTlm::Observability(match e.observability {
            Observability::AboutYc => 1,
            Observability::Full => 2,
        }));
        ctx.tlm(RegTlm::CorrYDegS(e.corr_y_deg_s));
        ctx.tlm(RegTlm::CorrXDegS(e.corr_x_deg_s));
    }

    fn params_with(&self, p: RegParam) -> Params {
        let mut q = *self.est.params();
        match p {
            RegParam::LMin(v) => q.l_min_m = v,
            RegParam::NMin(v) => q.n_min = v as usize,
            RegParam::FNom(v) => q.f_nom_n = v,
            RegParam::AlphaUpperDeg(v) => q.alpha_upper_deg = v,
            RegParam::AlphaLowerDeg(v) => q.alpha_lower_deg = v,
            RegParam::VelMaxDegS(v) => q.vel_max_deg_s = v,
            RegParam::CorrThreshold(v) => q.corr_threshold = v,
            RegParam::Compensation(v) => q.compensation = v,
            RegParam::Incremental(v) => {
                q.method = if v { Method::Incremental } else { Method::Svd }
            }
            RegParam::Method(v) => {
                // The declared range 0..=3 covers every code; an unknown one keeps the method.
                if let Some(m) = EstimationMethod::from_code(v) {
                    q.estimation = m;
                }
            }
            RegParam::PlateFrame(_) => {}
        }
        q
    }
}

/// The columns of a rotation matrix (the cutter's axes in the base frame).
fn axes_of(r: &nalgebra::Matrix3<f64>) -> [[f64; 3]; 3] {
    let c = |i: usize| {
        let v = r.column(i);
        [v.x, v.y, v.z]
    };
    [c(0), c(1), c(2)]
}

impl RegistrationComponent {
    /// The plate-frame estimate seen from the current cutter axes: telemetry and the
    /// observability event.
    fn update_plate(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.plate_view = self.plate.view(&axes_of(&self.arm.tip_r));
        let Some(v) = self.plate_view else {
            return;
        };
        let axes = u8::from(v.alpha_observable) | (u8::from(v.beta_observable) << 1);
        let (a, b) = (v.alpha_rad.to_degrees(), v.beta_rad.to_degrees());
        if axes & !self.plate_axes != 0 {
            ctx.event(RegEvent::PlateObservable {
                axes,
                alpha_deg: a,
                beta_deg: b,
            });
        }
        self.plate_axes |= axes;
        ctx.tlm(RegTlm::PlateAlphaDeg(a));
        ctx.tlm(RegTlm::PlateBetaDeg(b));
        // An axis not determined at all has an infinite sigma: shown as 90 deg.
        ctx.tlm(RegTlm::PlateAlphaSigmaDeg(
            v.alpha_sigma_rad.to_degrees().min(90.0),
        ));
        ctx.tlm(RegTlm::PlateBetaSigmaDeg(
            v.beta_sigma_rad.to_degrees().min(90.0),
        ));
        ctx.tlm(RegTlm::PlateObservability(axes));
        let n = v.normal_base;
        ctx.tlm(RegTlm::PlateNormal(Vec3::new(n[0], n[1], n[2])));
    }

    /// The correction from the plate-frame estimate: Algorithm 2 on each axis that is
    /// observable (the window's alpha_e about y_c until the plate knows it). None until
    /// either exists.
    fn plate_correction(&self) -> Option<Correction> {
        let p = self.est.params();
        let v = self.plate_view?;
        let last = self.last.as_ref();
        // An axis drives the correction once observable, or earlier once its estimate is
        // three sigmas from zero with the points spread along it at least as the window's
        // plane fit needs (OBSERVE_SPREAD: an operator's lateral wander of a millimetre is
        // not a side): Algorithm 2 then turns the right way, at most at vel_max, and the rate
        // falls as the estimate (and its sigma) shrinks.
        let min_spread = p.observe_spread_m;
        let usable = |obs: bool, a: f64, s: f64, l: f64| {
            obs || (s.is_finite() && a.abs() >= 3.0 * s && l >= min_spread)
        };
        let use_a = usable(
            v.alpha_observable,
            v.alpha_rad,
            v.alpha_sigma_rad,
            v.alpha_spread_m,
        );
        let use_b = usable(
            v.beta_observable,
            v.beta_rad,
            v.beta_sigma_rad,
            v.beta_spread_m,
        );
        let (alpha, corr_y, n, n_ok) = if use_a {
            let a = v.alpha_rad;
            (
                a,
                correction_velocity(a.to_degrees(), p),
                v.normal_base,
                true,
            )
        } else if let Some(e) = last {
            (e.alpha_e_rad, e.corr_y_deg_s, e.normal_base, true)
        } else if use_b {
            (v.alpha_rad, 0.0, v.normal_base, false)
        } else {
            return None;
        };
        let corr_x = if use_b {
            correction_velocity(v.beta_rad.to_degrees(), p)
        } else {
            0.0
        };
        Some(Correction {
            omega: Vector3::new(corr_x.to_radians(), corr_y.to_radians(), 0.0),
            alpha_e: alpha,
            valid: true,
            normal_base: Vector3::new(n[0], n[1], n[2]),
            normal_valid: n_ok,
        })
    }
}

/// The unit quaternion `[w, x, y, z]` of a rotation matrix.
fn quaternion(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.w, q.i, q.j, q.k]
}

impl Component for RegistrationComponent {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = RegOut;
    type Cmd = RegCmd;
    type Event = RegEvent;
    type Tlm = RegTlm;
    type Param = RegParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let mut corr = Correction::default();
        if self.arm.valid && self.wrench.valid {
            let sample = Sample {
                t_s: ctx.now().as_secs_f64(),
                p_base: [self.arm.tip_p.x, self.arm.tip_p.y, self.arm.tip_p.z],
                fz_n: self.wrench.f.z,
                q_cutter_to_base: quaternion(&self.arm.tip_r),
            };
            self.last_sample = Some(sample);
            let accepted = match self.est.push(sample) {
                Update::Estimate(e) => {
                    self.report(ctx, &e);
                    self.last = Some(e);
                    true
                }
                Update::NoEstimate(_) => {
                    self.last = None;
                    true
                }
                Update::NotSampled { .. } | Update::Rejected(_) => false,
            };
            if accepted {
                // Every sampled point refines the plate (Algorithm 1's spacing: one per l_min
                // of travel, so the fit weighs the path evenly).
                self.plate
                    .add(sample.p_base, sample.fz_n, &axes_of(&self.arm.tip_r));
            }
        }
        if self.arm.valid {
            self.update_plate(ctx);
        }
        if let Some(e) = &self.last {
            let w = e.correction_rad_s();
            let n = e.normal_base;
            corr = Correction {
                omega: Vector3::new(w[0], w[1], w[2]),
                alpha_e: e.alpha_e_rad,
                valid: true,
                normal_base: Vector3::new(n[0], n[1], n[2]),
                normal_valid: true,
            };
        }
        if self.plate_frame {
            if let Some(c) = self.plate_correction() {
                corr = c;
            }
        }
        ctx.send(RegOut::Correction(0, corr));
        let c = self.est.counters();
        let rejected = c.rejected.total();
        if rejected != self.reported_rejects {
            self.reported_rejects = rejected;
            ctx.event(RegEvent::SamplesRejected {
                total: u32::try_from(rejected).unwrap_or(u32::MAX),
            });
        }
        ctx.tlm(RegTlm::WindowFill(self.est.window_fill()));
        // Counters past u32::MAX (50 years at 1 kHz) show as u32::MAX.
        ctx.tlm(RegTlm::Estimates(
            u32::try_from(c.estimates).unwrap_or(u32::MAX),
        ));
        ctx.tlm(RegTlm::Rejected(
            u32::try_from(rejected).unwrap_or(u32::MAX),
        ));
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: RegCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            RegCmd::Reset {} => {
                self.est.reset();
                self.plate.reset();
                self.plate_view = None;
                self.plate_axes = 0;
                self.last = None;
                self.started = false;
                ctx.event(RegEvent::WasReset {});
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: RegParam) -> Result<(), CmdStatus> {
        if let RegParam::PlateFrame(v) = p {
            self.plate_frame = v;
            return Ok(());
        }
        let q = self.params_with(p);
        self.est
            .set_params(q)
            .map_err(|_| CmdStatus::ValidationError)
    }
}

//! The F/T sensor's specification, through the mocked-port harness. Counts are synthesised
//! the way the hardware makes them: a known contact load at the tip (cutter frame) moved to
//! the sensor, plus the tool's weight for the sensor's orientation
//! (`ToolMass::gravity_wrench`) and a bias, through `Jr3Scaling::wrench_to_counts`.

// Test code: a failed unwrap or panic is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ft_sensor::model::{Jr3Scaling, ToolMass, ToolTransform};
use ft_sensor::{
    FtSensor, FtSensorCmd, FtSensorEvent, FtSensorOut, FtSensorParam, FtSensorTlm, N_WRENCH_PORTS,
};
use kernel::CmdStatus;
use kernel::harness::{Harness, Record};
use nalgebra::{Matrix3, Vector3};
use sim::driver::FlightView;
use sim::kinematics::WamModel;
use sim::sensor::FtRaw;
use wam::{ArmState, FtCounts, N_JOINTS, Wrench};

const TIP_M: f64 = 0.09;
/// A heavy tool, so that a missing or wrong weight compensation is obvious.
const TOOL: ToolMass = ToolMass {
    mass_kg: 1.5,
    com_m: 0.05,
};
/// Two arm poses with very different sensor orientations.
const Q_A: [f64; N_JOINTS] = [0.0, 0.6, 0.0, 1.9, 0.0, 0.6, 0.0];
const Q_B: [f64; N_JOINTS] = [0.4, -0.9, 0.7, 1.2, -1.1, 1.3, 0.5];

fn sensor_r(q: &[f64; N_JOINTS]) -> Matrix3<f64> {
    WamModel::nominal().fk_frames(q).sensor.r
}

/// The raw wrench (right-handed sensor frame) for a contact load `f_c`, `m_c` at the tip in
/// the cutter frame, with the tool's weight and a bias.
fn sensor_wrench(
    f_c: Vector3<f64>,
    m_c: Vector3<f64>,
    r: &Matrix3<f64>,
    tool: &ToolMass,
    bias: &[f64; 6],
) -> [f64; 6] {
    let r_sc = ToolTransform::r_sensor_cutter();
    let f_s = r_sc * f_c;
    let m_s = r_sc * m_c + Vector3::new(0.0, 0.0, TIP_M).cross(&f_s);
    let g = tool.gravity_wrench(r);
    let mut w = [f_s.x, f_s.y, f_s.z, m_s.x, m_s.y, m_s.z];
    for i in 0..6 {
        w[i] += g[i] + bias[i];
    }
    w
}

struct Rig {
    h: Harness<FtSensor>,
    seq: u64,
    r: Matrix3<f64>,
    tool: ToolMass,
    bias: [f64; 6],
}

impl Rig {
    fn new() -> Self {
        Self::with(FtSensor::new(Jr3Scaling::jr3_default(), TOOL, TIP_M))
    }

    fn with(s: FtSensor) -> Self {
        let mut h = Harness::new(s);
        h.load_defaults();
        Self {
            h,
            seq: 0,
            r: sensor_r(&Q_A),
            tool: TOOL,
            bias: [0.0; 6],
        }
    }

    fn arm(&mut self, valid: bool) {
        let s = ArmState {
            sensor_r: self.r,
            valid,
            ..ArmState::default()
        };
        self.h.port(FtSensor::on_arm_state, 0, &s);
    }

    fn raw(&mut self, f_c: Vector3<f64>, m_c: Vector3<f64>) -> FtCounts {
        let w = sensor_wrench(f_c, m_c, &self.r, &self.tool, &self.bias);
        let (c, sat) = Jr3Scaling::jr3_default().wrench_to_counts(&w);
        self.seq += 1;
        FtCounts {
            counts: c.map(f64::from),
            saturated: sat,
            seq: self.seq,
        }
    }

    /// One cycle with these counts (and a valid arm state); returns the wrench of port 0
    /// after checking that port 1 got the same.
    fn cycle_counts(&mut self, c: &FtCounts) -> Wrench {
        let start = self.h.history().len();
        self.arm(true);
        self.h.port(FtSensor::on_counts, 0, c);
        self.h.schedule();
        self.h.advance_us(1000);
        let sent: Vec<(usize, Wrench)> = self.h.history()[start..]
            .iter()
            .filter_map(|r| match r {
                Record::Sent(FtSensorOut::Wrench(p, w)) => Some((*p, *w)),
                _ => None,
            })
            .collect();
        assert_eq!(
            sent.len(),
            N_WRENCH_PORTS,
            "a wrench on each port every cycle"
        );
        assert_eq!(sent[0].0, 0);
        assert_eq!(sent[1].0, 1);
        assert_eq!(sent[0].1, sent[1].1);
        let w = sent[0].1;
        assert!(
            w.f.iter().chain(w.m.iter()).all(|x| x.is_finite()),
            "never NaN"
        );
        w
    }

    fn cycle(&mut self, f_c: Vector3<f64>, m_c: Vector3<f64>) -> Wrench {
        let c = self.raw(f_c, m_c);
        self.cycle_counts(&c)
    }

    fn free(&mut self) -> Wrench {
        self.cycle(Vector3::zeros(), Vector3::zeros())
    }
}

fn assert_wrench(w: &Wrench, f: Vector3<f64>, m: Vector3<f64>) {
    // Quantization: half a count is 3 mN (Fx, Fy), 6 mN (Fz), 0.15 mN m (moments).
    assert!((w.f - f).norm() < 0.01, "force {:?} vs {:?}", w.f, f);
    assert!((w.m - m).norm() < 1e-3, "moment {:?} vs {:?}", w.m, m);
}

// ---------------------------------------------------------------------------------------
// Normal flow
// ---------------------------------------------------------------------------------------

#[test]
fn pressing_gives_positive_fz_at_the_tip_with_the_weight_removed_in_two_orientations() {
    let (ra, rb) = (sensor_r(&Q_A), sensor_r(&Q_B));
    let (ga, gb) = (TOOL.gravity_wrench(&ra), TOOL.gravity_wrench(&rb));
    let dg = (Vector3::new(ga[0], ga[1], ga[2]) - Vector3::new(gb[0], gb[1], gb[2])).norm();
    assert!(
        dg > 5.0,
        "the two orientations see the weight differently ({dg} N)"
    );
    let f_c = Vector3::new(0.8, -0.5, 6.0);
    let m_c = Vector3::new(0.01, -0.02, 0.005);
    for q in [Q_A, Q_B] {
        let mut r = Rig::new();
        r.r = sensor_r(&q);
        let w = r.cycle(f_c, m_c);
        assert!(w.valid);
        assert!(w.f.z > 0.0, "pressing into the surface is +z_c");
        assert_wrench(&w, f_c, m_c);
        // The same counts through the sim's reference view: fz_n = -(compensated Fz_s).
        let c = r.raw(f_c, m_c);
        let view = FlightView::new(WamModel::nominal(), Jr3Scaling::jr3_default(), TOOL);
        let ft = FtRaw {
            counts: c.counts.map(|x| x as i16),
            saturated: c.saturated,
            seq: c.seq,
        };
        let fz_n = view
            .measure_with(&WamModel::nominal().fk_frames(&q), &ft)
            .fz_n;
        let w = r.cycle_counts(&c);
        assert!(
            (w.f.z - fz_n).abs() < 1e-9,
            "{} vs FlightView {fz_n}",
            w.f.z
        );
        // Telemetry carries the tip wrench.
        let t = r.h.tlm_last(FtSensorTlm::Wrench);
        assert_eq!(
            [t.f.x, t.f.y, t.f.z, t.m.x, t.m.y, t.m.z],
            [w.f.x, w.f.y, w.f.z, w.m.x, w.m.y, w.m.z]
        );
        assert_eq!(r.h.tlm(FtSensorTlm::Faulted), Some(false));
    }
}

#[test]
fn a_force_at_the_tip_has_no_moment_about_the_tip() {
    // A pure contact force at the tip makes a moment about the sensor (lever 0.09 m); moved
    // to the tip it vanishes.
    let mut r = Rig::new();
    let w = r.cycle(Vector3::new(3.0, 2.0, 5.0), Vector3::zeros());
    assert_wrench(&w, Vector3::new(3.0, 2.0, 5.0), Vector3::zeros());
}

#[test]
fn in_free_air_the_reading_is_zero_in_any_orientation() {
    let mut r = Rig::new();
    let mut s = 1u64;
    for _ in 0..40 {
        let mut q = [0.0; N_JOINTS];
        for x in q.iter_mut() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *x = ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.0;
        }
        r.r = sensor_r(&q);
        // Prime the filter afresh each time (the orientation jumps).
        r.h.set_param(FtSensorParam::FilterCutoffHz(200.0));
        for _ in 0..20 {
            r.free();
        }
        let w = r.free();
        assert_wrench(&w, Vector3::zeros(), Vector3::zeros());
    }
}

#[test]
fn before_any_data_the_wrench_is_invalid_and_nothing_is_raised() {
    let mut r = Rig::new();
    r.h.schedule();
    let sent = r.h.sent();
    assert_eq!(sent.len(), 2);
    for o in sent {
        let FtSensorOut::Wrench(_, w) = o;
        assert!(!w.valid);
    }
    assert!(r.h.events().is_empty());
}

// ---------------------------------------------------------------------------------------
// Tare
// ---------------------------------------------------------------------------------------

#[test]
fn tare_pends_then_answers_ok_and_zeroes_the_reading() {
    let mut r = Rig::new();
    r.bias = [2.0, -1.0, 3.0, 0.05, -0.02, 0.01];
    assert_eq!(r.h.set_param(FtSensorParam::TareCycles(50)), CmdStatus::Ok);
    let w = r.free();
    assert!(
        w.f.norm() > 1.0,
        "the bias shows before the tare: {:?}",
        w.f
    );
    r.h.clear_history();
    assert_eq!(r.h.command(FtSensorCmd::Tare {}), None, "pending");
    for k in 0..49 {
        // Turning the wrist while taring is fine: the weight is compensated per sample.
        r.r = sensor_r(&if k % 2 == 0 { Q_A } else { Q_B });
        r.free();
    }
    assert!(r.h.responses().is_empty(), "still averaging");
    let w = r.free();
    let resp = r.h.responses();
    assert_eq!(resp.len(), 1);
    assert_eq!(resp[0].status, CmdStatus::Ok);
    let fz = kernel::assert_event!(r.h, FtSensorEvent::Tared { fz, .. } => fz);
    assert!((fz - 3.0).abs() < 0.01);
    assert!((r.h.tlm_last(FtSensorTlm::BiasFz) - 3.0).abs() < 0.01);
    for (b, want) in r.h.comp.bias().iter().zip(r.bias.iter()) {
        assert!((b - want).abs() < 0.01, "{b} vs {want}");
    }
    // Zero at once (the filter's history lost the old bias too), and afterwards.
    assert_wrench(&w, Vector3::zeros(), Vector3::zeros());
    // A load now reads as itself.
    r.r = sensor_r(&Q_B);
    r.h.set_param(FtSensorParam::FilterCutoffHz(200.0));
    let mut w = r.free();
    for _ in 0..20 {
        w = r.cycle(Vector3::new(0.0, 0.0, 5.0), Vector3::zeros());
    }
    assert_wrench(&w, Vector3::new(0.0, 0.0, 5.0), Vector3::zeros());
}

#[test]
fn tare_is_refused_without_good_data_aborted_by_bad_data_and_busy_while_running() {
    let mut r = Rig::new();
    assert_eq!(
        r.h.command(FtSensorCmd::Tare {}),
        Some(CmdStatus::ExecutionError),
        "no data yet"
    );
    r.free();
    assert_eq!(r.h.command(FtSensorCmd::Tare {}), None);
    assert_eq!(r.h.command(FtSensorCmd::Tare {}), Some(CmdStatus::Busy));
    r.free();
    r.h.clear_history();
    let mut c = r.raw(Vector3::zeros(), Vector3::zeros());
    c.counts[1] = f64::NAN;
    r.cycle_counts(&c);
    kernel::assert_event!(r.h, FtSensorEvent::TareAborted { .. });
    assert_eq!(r.h.responses()[0].status, CmdStatus::ExecutionError);
    assert_eq!(r.h.comp.bias(), &[0.0; 6], "bias unchanged");
    // While faulted, a new TARE is refused.
    r.cycle_counts(&c);
    assert_eq!(
        r.h.command(FtSensorCmd::Tare {}),
        Some(CmdStatus::ExecutionError)
    );
}

// ---------------------------------------------------------------------------------------
// Faults
// ---------------------------------------------------------------------------------------

#[test]
fn a_saturated_channel_invalidates_the_wrench_until_it_clears() {
    let mut r = Rig::new();
    let good = r.cycle(Vector3::new(0.0, 0.0, 5.0), Vector3::zeros());
    r.h.clear_history();
    // 250 N along z_c: beyond the 200 N full scale of Fz.
    for _ in 0..10 {
        let w = r.cycle(Vector3::new(0.0, 0.0, 250.0), Vector3::zeros());
        assert!(!w.valid);
        assert_eq!(w.f, good.f, "holds the last good value");
    }
    assert_eq!(
        kernel::count_events!(r.h, FtSensorEvent::Saturated { .. }),
        1,
        "one event per episode"
    );
    kernel::assert_event!(r.h, FtSensorEvent::Saturated { channel: 2 });
    assert_eq!(r.h.tlm(FtSensorTlm::Saturated), Some(true));
    assert_eq!(r.h.tlm(FtSensorTlm::Faulted), Some(true));
    let w = r.cycle(Vector3::new(0.0, 0.0, 7.0), Vector3::zeros());
    kernel::assert_event!(r.h, FtSensorEvent::Recovered { .. });
    assert!(w.valid);
    assert_wrench(&w, Vector3::new(0.0, 0.0, 7.0), Vector3::zeros());
    assert_eq!(r.h.tlm(FtSensorTlm::Saturated), Some(false));
    assert_eq!(r.h.tlm(FtSensorTlm::FaultCount), Some(1));
}

#[test]
fn a_saturation_flag_alone_is_a_saturation() {
    let mut r = Rig::new();
    r.free();
    let mut c = r.raw(Vector3::zeros(), Vector3::zeros());
    c.saturated[4] = true;
    let w = r.cycle_counts(&c);
    assert!(!w.valid);
    assert_eq!(
        kernel::assert_event!(r.h, FtSensorEvent::Saturated { .. }),
        FtSensorEvent::Saturated { channel: 4 }
    );
}

#[test]
fn nan_or_infinite_counts_are_bad_data() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut r = Rig::new();
        r.free();
        let mut c = r.raw(Vector3::zeros(), Vector3::zeros());
        c.counts[4] = bad;
        let w = r.cycle_counts(&c);
        assert!(!w.valid);
        let (channel, value) = kernel::assert_event!(r.h, FtSensorEvent::BadData { channel, value } => (channel, value));
        assert_eq!(channel, 4);
        assert!(value.is_nan() || value == bad);
        // Good again: recovered, and the filter starts afresh (no NaN inside it).
        let w = r.free();
        kernel::assert_event!(r.h, FtSensorEvent::Recovered { .. });
        assert!(w.valid);
        assert_wrench(&w, Vector3::zeros(), Vector3::zeros());
    }
}

#[test]
fn counts_beyond_full_scale_are_bad_data() {
    for bad in [16385.0, -20000.0] {
        let mut r = Rig::new();
        r.free();
        let mut c = r.raw(Vector3::zeros(), Vector3::zeros());
        c.counts[0] = bad;
        assert!(!r.cycle_counts(&c).valid);
        assert_eq!(
            kernel::assert_event!(r.h, FtSensorEvent::BadData { .. }),
            FtSensorEvent::BadData {
                channel: 0,
                value: bad
            }
        );
    }
}

#[test]
fn stale_counts_invalidate_the_wrench_after_stale_cycles() {
    let mut r = Rig::new();
    let c = r.raw(Vector3::zeros(), Vector3::zeros());
    r.cycle_counts(&c);
    // The same sample 4 more times: tolerated.
    for _ in 0..4 {
        assert!(r.cycle_counts(&c).valid);
    }
    kernel::assert_no_event!(r.h, FtSensorEvent::Stale { .. });
    // The 5th repeat trips it.
    assert!(!r.cycle_counts(&c).valid);
    assert_eq!(
        kernel::assert_event!(r.h, FtSensorEvent::Stale { .. }),
        FtSensorEvent::Stale { cycles: 5 }
    );
    assert_eq!(r.h.tlm(FtSensorTlm::StaleCount), Some(5));
    for _ in 0..10 {
        assert!(!r.cycle_counts(&c).valid);
    }
    assert_eq!(kernel::count_events!(r.h, FtSensorEvent::Stale { .. }), 1);
    assert!(r.free().valid);
    kernel::assert_event!(r.h, FtSensorEvent::Recovered { .. });
}

#[test]
fn an_invalid_nonfinite_or_missing_arm_state_invalidates_the_wrench() {
    let mut r = Rig::new();
    r.free();
    // Invalid.
    let c = r.raw(Vector3::zeros(), Vector3::zeros());
    r.arm(false);
    r.h.port(FtSensor::on_counts, 0, &c);
    r.h.schedule();
    kernel::assert_event!(r.h, FtSensorEvent::ArmInvalid { .. });
    assert!(!r.h.comp.wrench().valid);
    assert!(r.free().valid);
    kernel::assert_event!(r.h, FtSensorEvent::Recovered { .. });
    // Non-finite orientation.
    r.h.clear_history();
    r.r[(1, 1)] = f64::NAN;
    let c = FtCounts {
        seq: 1000,
        ..r.raw(Vector3::zeros(), Vector3::zeros())
    };
    assert!(!r.cycle_counts(&c).valid);
    kernel::assert_event!(r.h, FtSensorEvent::ArmInvalid { .. });
    r.r = sensor_r(&Q_A);
    assert!(r.free().valid);
    // Missing: the arm stops sending (counts keep coming).
    r.h.clear_history();
    for k in 0..6 {
        let c = r.raw(Vector3::zeros(), Vector3::zeros());
        r.h.port(FtSensor::on_counts, 0, &c);
        r.h.schedule();
        // Stale after STALE_CYCLES (5) cycles without an arm state.
        assert_eq!(r.h.comp.wrench().valid, k < 4, "cycle {k}");
    }
    kernel::assert_event!(r.h, FtSensorEvent::ArmInvalid { .. });
}

#[test]
fn the_component_keeps_cycling_through_every_kind_of_fault() {
    let mut r = Rig::new();
    let mut faults = 0;
    for k in 0..200u64 {
        let mut c = r.raw(Vector3::new(0.0, 0.0, 4.0), Vector3::zeros());
        match k % 11 {
            3 => c.counts[k as usize % 6] = f64::NAN,
            5 => c.saturated[2] = true,
            7 => c.counts[1] = 1e9,
            _ => {}
        }
        if k % 11 == 9 {
            c.seq -= 1; // repeats the previous counter once (below the stale limit)
        }
        let w = r.cycle_counts(&c);
        if !w.valid {
            faults += 1;
        }
    }
    assert!(faults >= 50, "{faults}");
    // Flapping data cannot flood the event log: every fault and recovery event is throttled.
    for (name, n) in [
        (
            "BAD_DATA",
            kernel::count_events!(r.h, FtSensorEvent::BadData { .. }),
        ),
        (
            "SATURATED",
            kernel::count_events!(r.h, FtSensorEvent::Saturated { .. }),
        ),
        (
            "RECOVERED",
            kernel::count_events!(r.h, FtSensorEvent::Recovered { .. }),
        ),
    ] {
        assert!((10..=20).contains(&n), "{name}: {n}");
    }
    assert!(r.h.bus.drops.throttled > 0);
    let w = r.cycle(Vector3::new(0.0, 0.0, 4.0), Vector3::zeros());
    assert!(w.valid);
    assert_wrench(&w, Vector3::new(0.0, 0.0, 4.0), Vector3::zeros());
}

// ---------------------------------------------------------------------------------------
// Filter
// ---------------------------------------------------------------------------------------

/// Cycles from the step until the normal force reaches 63.2 % of a 10 N step.
fn cycles_to_63_percent(r: &mut Rig) -> (usize, Vec<f64>) {
    for _ in 0..5 {
        r.free();
    }
    let mut ys = Vec::new();
    for _ in 0..2000 {
        ys.push(r.cycle(Vector3::new(0.0, 0.0, 10.0), Vector3::zeros()).f.z);
    }
    let n = ys.iter().position(|y| *y >= 6.32).expect("reaches 63 %");
    (n + 1, ys)
}

#[test]
fn first_order_step_response_reaches_63_percent_at_its_time_constant() {
    let mut r = Rig::new();
    assert_eq!(
        r.h.set_param(FtSensorParam::FilterCutoffHz(10.0)),
        CmdStatus::Ok
    );
    kernel::assert_event!(r.h, FtSensorEvent::FilterSet { .. });
    let tau_cycles = 1.0 / (2.0 * std::f64::consts::PI * 10.0) / 1e-3; // 15.9
    let (n, ys) = cycles_to_63_percent(&mut r);
    assert!((n as f64 - tau_cycles).abs() <= 1.0, "{n} vs {tau_cycles}");
    assert!(ys.iter().all(|y| *y <= 10.0 + 0.01), "no overshoot");
    assert!((ys.last().unwrap() - 10.0).abs() < 0.01, "settles");
}

#[test]
fn second_order_step_response_matches_the_analogue_butterworth() {
    let mut r = Rig::new();
    assert_eq!(r.h.set_param(FtSensorParam::FilterOrder(2)), CmdStatus::Ok);
    assert_eq!(
        r.h.set_param(FtSensorParam::FilterCutoffHz(5.0)),
        CmdStatus::Ok
    );
    assert_eq!(
        kernel::assert_event!(r.h, FtSensorEvent::FilterSet { order, .. } => order),
        2
    );
    // Analogue 2nd-order Butterworth step: zeta = 1/sqrt 2, wn = 2 pi fc.
    let wn = 2.0 * std::f64::consts::PI * 5.0;
    let z = std::f64::consts::FRAC_1_SQRT_2;
    let wd = wn * (1.0 - z * z).sqrt();
    let y = |t: f64| {
        1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
    };
    let t63 = (0..100_000)
        .map(|k| k as f64 * 1e-5)
        .find(|t| y(*t) >= 0.632)
        .unwrap();
    let (n, ys) = cycles_to_63_percent(&mut r);
    assert!(
        (n as f64 - t63 / 1e-3).abs() <= 1.5,
        "{n} cycles vs {} ms",
        t63 * 1e3
    );
    // Its overshoot: 4.3 % for a Butterworth.
    let peak = ys.iter().cloned().fold(0.0, f64::max) / 10.0 - 1.0;
    assert!((peak - 0.0432).abs() < 0.005, "overshoot {peak}");
    assert!((ys.last().unwrap() - 10.0).abs() < 0.01);
}

#[test]
fn the_filter_parameters_and_set_tool_validate_their_values() {
    let mut r = Rig::new();
    for bad in [f64::NAN, 0.0, 0.05, -5.0, 200.5, f64::INFINITY] {
        assert_eq!(
            r.h.set_param(FtSensorParam::FilterCutoffHz(bad)),
            CmdStatus::ValidationError,
            "{bad}"
        );
    }
    assert_eq!(
        r.h.set_param(FtSensorParam::FilterCutoffHz(200.0)),
        CmdStatus::Ok
    );
    r.free();
    assert_eq!(r.h.tlm_last(FtSensorTlm::CutoffHz), 200.0);
    for (m, c) in [
        (f64::NAN, 0.0),
        (1.0, f64::NAN),
        (-0.1, 0.0),
        (5.5, 0.0),
        (1.0, 0.6),
        (1.0, -0.6),
    ] {
        assert_eq!(
            r.h.command(FtSensorCmd::SetTool {
                mass_kg: m,
                com_m: c
            }),
            Some(CmdStatus::ValidationError),
            "{m} {c}"
        );
    }
    assert_eq!(r.h.comp.tool(), &TOOL, "unchanged");
    assert_eq!(
        r.h.set_param(FtSensorParam::FilterOrder(3)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        r.h.set_param(FtSensorParam::FilterCutoffHz(500.0)),
        CmdStatus::ValidationError
    );
}

#[test]
fn set_tool_changes_the_weight_compensation() {
    // The component believes in the light JHU tool; the real one is heavier.
    let light = ToolMass {
        mass_kg: 0.145,
        com_m: 0.03,
    };
    let mut r = Rig::with(FtSensor::new(Jr3Scaling::jr3_default(), light, TIP_M));
    r.h.set_param(FtSensorParam::FilterCutoffHz(200.0));
    r.r = sensor_r(&Q_B);
    let w = r.free();
    assert!(w.f.norm() > 5.0, "wrong tool: the weight shows {:?}", w.f);
    assert_eq!(
        r.h.command(FtSensorCmd::SetTool {
            mass_kg: TOOL.mass_kg,
            com_m: TOOL.com_m
        }),
        Some(CmdStatus::Ok)
    );
    kernel::assert_event!(r.h, FtSensorEvent::ToolSet { .. });
    let mut w = r.free();
    for _ in 0..50 {
        w = r.free();
    }
    assert_wrench(&w, Vector3::zeros(), Vector3::zeros());
}

//! The teleop player, specified through the mocked-port harness.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::CmdStatus;
use kernel::Value;
use kernel::harness::Harness;
use teleop::{Segment, TeleopCmd, TeleopEvent, TeleopOut, TeleopParam, TeleopPlayer, TeleopTlm};

fn player() -> Harness<TeleopPlayer> {
    let mut h = Harness::new(TeleopPlayer::new());
    h.load_defaults();
    h.clear_history();
    h
}

/// Runs the 1 kHz cycle until `t_s` and returns the last setpoint sent.
fn run_until(h: &mut Harness<TeleopPlayer>, t_s: f64) -> wam::MotionSetpoint {
    let end = (t_s * 1e6).round() as u64;
    while h.bus.now.as_micros() < end {
        h.advance_us(1000);
        h.dispatch();
        h.schedule();
    }
    let sent = h.take_sent();
    match sent
        .iter()
        .rev()
        .find(|o| matches!(o, TeleopOut::Motion(..)))
    {
        Some(TeleopOut::Motion(0, sp)) => *sp,
        other => panic!("no motion sent: {other:?}"),
    }
}

fn seg(t0: f64, d: f64, vx: f64) -> TeleopCmd {
    TeleopCmd::QueueSegment {
        t_start_s: t0,
        duration_s: d,
        vx_m_s: vx,
        vy_m_s: 0.0,
        yaw_rate_deg_s: 0.0,
        last: false,
    }
}

#[test]
fn plays_segments_at_their_times_and_holds_before() {
    let mut h = player();
    assert_eq!(h.command(seg(1.0, 2.0, 0.02)), Some(CmdStatus::Ok));
    assert_eq!(h.command(seg(3.0, 1.0, 0.01)), Some(CmdStatus::Ok));
    let sp = run_until(&mut h, 0.5);
    assert!(
        !sp.active && sp.vx == 0.0,
        "before its time the player holds: {sp:?}"
    );
    let sp = run_until(&mut h, 1.5);
    assert!(sp.active && sp.vx == 0.02);
    kernel::assert_event!(h, TeleopEvent::StreamStarted { .. });
    let sp = run_until(&mut h, 3.5);
    assert_eq!(sp.vx, 0.01);
    assert_eq!(h.tlm(TeleopTlm::Buffered), Some(1));
}

#[test]
fn out_of_order_arrival_is_absorbed_by_the_buffer() {
    let mut h = player();
    // The link delivered the later segment first (jitter).
    h.command(seg(2.0, 1.0, 0.03));
    h.command(seg(1.0, 1.0, 0.01));
    assert_eq!(run_until(&mut h, 1.5).vx, 0.01);
    assert_eq!(run_until(&mut h, 2.5).vx, 0.03);
}

#[test]
fn a_short_gap_pauses_and_a_long_one_times_out_into_a_safe_hold() {
    let mut h = player();
    h.command(seg(0.0, 1.0, 0.02));
    h.command(seg(1.5, 1.0, 0.02));
    let sp = run_until(&mut h, 1.2);
    assert!(sp.active && sp.vx == 0.0, "a 0.5 s gap is a pause: {sp:?}");
    kernel::assert_no_event!(h, TeleopEvent::StreamTimeout { .. });
    assert_eq!(run_until(&mut h, 2.0).vx, 0.02);
    // The stream stops after 2.5 s; the timeout is 1 s.
    let sp = run_until(&mut h, 3.4);
    assert!(sp.active, "still within the timeout");
    let sp = run_until(&mut h, 3.6);
    assert!(!sp.active && sp.vx == 0.0);
    kernel::assert_event!(h, TeleopEvent::StreamTimeout { .. });
    assert_eq!(h.tlm(TeleopTlm::Playing), Some(0));
}

#[test]
fn late_too_fast_and_malformed_segments_are_refused_and_lose_nothing_else() {
    let mut h = player();
    h.command(seg(5.0, 1.0, 0.02));
    run_until(&mut h, 2.0);
    assert_eq!(
        h.command(seg(0.5, 1.0, 0.02)),
        Some(CmdStatus::ExecutionError)
    );
    kernel::assert_event!(h, TeleopEvent::SegmentLate { .. });
    assert_eq!(
        h.command(seg(6.0, 1.0, 0.5)),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(
        h.command(seg(6.0, 1.0, f64::NAN)),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(
        h.command(seg(f64::INFINITY, 1.0, 0.01)),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(
        kernel::count_events!(h, TeleopEvent::SegmentRefused { .. }),
        2
    );
    run_until(&mut h, 2.01);
    assert_eq!(h.tlm(TeleopTlm::Dropped), Some(3));
    // The good segment still plays.
    assert_eq!(run_until(&mut h, 5.5).vx, 0.02);
}

#[test]
fn overflow_is_counted_and_reported() {
    let mut h = player();
    for i in 0..teleop::BUFFER {
        assert_eq!(
            h.command(seg(10.0 + i as f64, 0.5, 0.01)),
            Some(CmdStatus::Ok)
        );
    }
    assert_eq!(h.command(seg(100.0, 0.5, 0.01)), Some(CmdStatus::Busy));
    kernel::assert_event!(h, TeleopEvent::BufferFull { .. });
    assert_eq!(h.comp.buffered(), teleop::BUFFER);
}

#[test]
fn segments_also_arrive_on_the_async_port() {
    let mut h = player();
    let s = Segment {
        t_start_us: 100_000,
        duration_us: 500_000,
        vx: 0.015,
        vy: 0.0,
        yaw_rate: 0.0,
        last: false,
    };
    assert!(h.push(|c| &mut c.seg_in, 0, teleop::encode_segment(0, &s).unwrap()));
    // Bytes that are not a segment are refused with an event, and lose nothing else.
    let junk = kernel::packet::DataPacket::new(0, &[0xff; 3]).unwrap();
    assert!(h.push(|c| &mut c.seg_in, 0, junk));
    assert_eq!(run_until(&mut h, 0.3).vx, 0.015);
    kernel::assert_event!(h, TeleopEvent::SegmentMalformed { .. });
}

#[test]
fn clear_drops_the_buffer_and_timeout_is_a_validated_parameter() {
    let mut h = player();
    h.command(seg(1.0, 1.0, 0.01));
    assert_eq!(h.command(TeleopCmd::Clear {}), Some(CmdStatus::Ok));
    assert_eq!(h.comp.buffered(), 0);
    assert_eq!(
        h.set_param(TeleopParam::TimeoutS(100.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(h.set_param(TeleopParam::TimeoutS(0.2)), CmdStatus::Ok);
    assert_eq!(
        h.set_param_value(TeleopParam::TimeoutS, Value::U32(1)),
        CmdStatus::FormatError
    );
}

#[test]
fn readme_lists_the_current_commands_events_telemetry_and_parameters() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<TeleopPlayer>(&path).unwrap();
}

#[test]
fn answers_health_pings_when_its_queue_is_dispatched() {
    let mut h = player();
    assert!(h.push(|c| &mut c.ping_in, 0, 42));
    h.dispatch();
    assert_eq!(h.sent(), vec![&TeleopOut::Pong(0, 42)]);
}

#[test]
fn the_last_segment_ends_the_stream_normally_without_a_timeout() {
    let mut h = player();
    h.command(TeleopCmd::QueueSegment {
        t_start_s: 0.1,
        duration_s: 0.5,
        vx_m_s: 0.01,
        vy_m_s: 0.0,
        yaw_rate_deg_s: 0.0,
        last: true,
    });
    assert!(run_until(&mut h, 0.3).active);
    let sp = run_until(&mut h, 3.0);
    assert!(!sp.active && sp.vx == 0.0);
    kernel::assert_event!(h, TeleopEvent::StreamEnded { .. });
    kernel::assert_no_event!(h, TeleopEvent::StreamTimeout { .. });
}

#[test]
fn a_segment_decodes_from_its_data_product_and_garbage_does_not() {
    let s = teleop::Segment {
        t_start_us: 1_234_000,
        duration_us: 500_000,
        vx: 0.01,
        vy: -0.002,
        yaw_rate: 0.1,
        last: true,
    };
    let d = teleop::encode_segment(3, &s).unwrap();
    assert_eq!(teleop::decode_segment(&d), Some(s));
    let bad = kernel::packet::DataPacket::new(3, &[0xff; 3]).unwrap();
    assert_eq!(teleop::decode_segment(&bad), None);
}

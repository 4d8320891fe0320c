//! After start-up, the run path allocates nothing: a counting global allocator watches
//! 10 000 rate-group ticks of the test deployment while commands come up the link
//! (through the deframer), and components emit events and telemetry that the framer
//! encodes into packets for the ground. It also runs a sequence. Its own test binary, so
//! the allocator sees only this test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use kernel::svc::sequencer::Sequencer;
use testkit::count_allocations;

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

#[test]
fn the_counter_sees_an_allocation() {
    testkit::assert_counting_works();
}

#[test]
fn ten_thousand_ticks_with_commands_events_telemetry_and_packets_allocate_nothing() {
    // Start-up: may allocate (sequence parsing, boxes, frames encoded for the uplink).
    let seq = Sequencer::from_text(
        "R0 toy.SET 1\nR0.1 toy.GAIN_PRM_SET 3.5\nR0.1 toy.SET 2\n",
        TestDeployment::INSTANCES,
    );
    let mut d = deployment(seq, None);
    d.timer = kernel::svc::driver::monotonic_ns;
    d.start();
    let set: Vec<Vec<u8>> = (0..100u32)
        .map(|i| frame(TOY_SET, i, &postcard::to_allocvec(&(i % 100,)).unwrap()))
        .collect();
    let mut bad = frame(TOY_SET, 7, &[5]);
    bad[2] ^= 0x01; // a corrupt packet
    let malformed = frame(TOY_SET, 8, &[0xff, 0xff, 0xff]); // FORMAT_ERROR
    let run = frame(SEQ_RUN, 1000, &[]);
    let unknown = frame(0x0009_0000, 1001, &[]);
    d.run(100);
    let frames_before = d.ground.comp.frames;
    let sets_before = d.toy.comp.sets;

    let ((), allocations) = count_allocations(|| {
        for k in 0..10_000usize {
            if k % 10 == 0 {
                // A command up the link: decoded, dispatched, run, answered, framed.
                d.uplink(&set[(k / 10) % set.len()]);
            }
            if k % 1000 == 0 {
                d.uplink(&bad);
                d.uplink(&malformed);
                d.uplink(&unknown);
                d.uplink(&run);
            }
            d.run(1);
        }
    });

    // It did the work it claims...
    assert_eq!(d.toy.comp.sets - sets_before, 1000 + 2 * 10);
    assert_eq!(d.toy.comp.gain, 3.5, "the sequence ran");
    assert!(
        d.ground.comp.tlm_packets >= 100,
        "telemetry was packed and framed"
    );
    assert!(
        d.ground.comp.frames - frames_before > 3000,
        "events and responses went down"
    );
    assert!(d.ground_events_named("toy.VALUE_SET").len() > 10);
    d.run(100); // one more packing of the telemetry, outside the count
    assert_eq!(
        d.ground_tlm("deframer.REFUSED"),
        Some(kernel::Value::U32(10))
    );
    assert_eq!(d.ground_tlm("seq.COMPLETED"), Some(kernel::Value::U32(10)));
    assert_eq!(d.ground.comp.bad, 0);
    assert_eq!(
        d.bus.total_dropped(),
        0,
        "nothing was dropped either: {:?}, event bus {}, slips {:?}",
        d.bus.drops,
        d.bus.events.dropped(),
        d.rg.comp.slips()
    );
    // ...without a single allocation.
    assert_eq!(allocations, 0);
}

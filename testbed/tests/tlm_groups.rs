//! The flight's telemetry groups for the downlink scheduler, checked by name against the
//! deployment's dictionary: the control channels are in group 0, every service's in
//! group 2 (housekeeping), the rest in group 1.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use testbed::SimFlight as Flight;
use topology::flight::flight_tlm_groups;

const FAST: [&str; 4] = ["arm.Q", "arm.TIP_POSE", "ft.WRENCH", "reg.ALPHA_E_DEG"];
const SERVICES: [&str; 13] = [
    "cmd_disp",
    "seq",
    "evlog",
    "tlm_chan",
    "prm_db",
    "rg",
    "health",
    "framer",
    "uplink",
    "deframer",
    "downlink",
    "fp_framer",
    "fp_deframer",
];

#[test]
fn every_flight_channel_is_in_its_group() {
    let d = Flight::dictionary();
    let g = flight_tlm_groups();
    let channels = d["channels"].as_array().unwrap();
    let mut per_group = [0usize; link::downlink::GROUPS];
    for c in channels {
        let name = c["name"].as_str().unwrap();
        let comp = c["component"].as_str().unwrap();
        let id = u32::try_from(c["id"].as_u64().unwrap()).unwrap();
        let want = if comp == "ctrl" || FAST.contains(&name) {
            0
        } else if SERVICES.contains(&comp) {
            2
        } else {
            1
        };
        assert_eq!(g.group_of(id), want, "{name} ({id:#x})");
        per_group[want] += 1;
    }
    // Each group has channels (the map is not empty by accident).
    assert!(per_group.iter().all(|&n| n > 0), "{per_group:?}");
    for name in FAST {
        assert!(channels.iter().any(|c| c["name"] == name), "no {name}");
    }
}

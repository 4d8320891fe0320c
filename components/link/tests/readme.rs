//! The README tables of the two components are current (`UPDATE_README=1` rewrites them).

#![allow(clippy::unwrap_used)]

#[test]
fn readmes_list_the_current_commands_events_telemetry_and_parameters() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    kernel::docs::check_readme::<link::SecureUplink>(&dir.join("README.md")).unwrap();
    kernel::docs::check_readme::<link::SecureDownlink>(&dir.join("DOWNLINK.md")).unwrap();
}

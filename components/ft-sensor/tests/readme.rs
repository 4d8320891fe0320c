//! The README's tables of commands, events, telemetry and parameters are generated from
//! the component's descriptors (`kernel::docs`); this test fails when they drift apart.
//! Regenerate with `UPDATE_README=1 cargo test -p ft-sensor --test readme`.

#![allow(clippy::unwrap_used)]

#[test]
fn readme_lists_match_the_descriptors() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<ft_sensor::FtSensor>(&path).unwrap();
}

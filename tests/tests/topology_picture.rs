//! The rendered picture of the flight deployment (`docs/flight-topology.svg`, drawn by
//! Graphviz from `flight topology --dot`) is kept in the repository; this test fails when
//! it is stale. `UPDATE_TOPOLOGY=1 cargo test -p tests --test topology_picture` rewrites
//! the `.dot` and, where Graphviz is installed, renders the SVG again.

use std::path::PathBuf;
use testbed::SimFlight as Flight;

fn docs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs")
}

/// FNV-1a, 64 bits: the source hash the SVG carries.
fn fnv1a64(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn render(dot: &str) -> Option<String> {
    use std::io::Write;
    let mut child = std::process::Command::new("dot")
        .arg("-Tsvg")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .ok()?;
    child.stdin.take()?.write_all(dot.as_bytes()).ok()?;
    let out = child.wait_with_output().ok()?;
    let svg = String::from_utf8(out.stdout).ok()?;
    // The hash of the source goes in as a comment after the XML declaration.
    let line = format!(
        "<!-- rendered from flight-topology.dot, fnv1a64={:016x} -->",
        fnv1a64(dot)
    );
    let (head, rest) = svg.split_once('\n')?;
    Some(format!("{head}\n{line}\n{rest}"))
}

#[test]
fn the_committed_topology_picture_is_current() {
    let dot = Flight::topology_dot();
    let (dot_path, svg_path) = (
        docs().join("flight-topology.dot"),
        docs().join("flight-topology.svg"),
    );
    if std::env::var_os("UPDATE_TOPOLOGY").is_some() {
        std::fs::write(&dot_path, &dot).expect("write the .dot");
        if let Some(svg) = render(&dot) {
            std::fs::write(&svg_path, svg).expect("write the .svg");
        }
    }
    let committed = std::fs::read_to_string(&dot_path).unwrap_or_default();
    assert_eq!(
        committed, dot,
        "docs/flight-topology.dot is stale: run UPDATE_TOPOLOGY=1 cargo test -p tests --test topology_picture (with Graphviz installed)"
    );
    let svg = std::fs::read_to_string(&svg_path).unwrap_or_default();
    let mark = format!("fnv1a64={:016x}", fnv1a64(&dot));
    assert!(
        svg.contains(&mark),
        "docs/flight-topology.svg was not rendered from the current .dot: run UPDATE_TOPOLOGY=1 cargo test -p tests --test topology_picture (with Graphviz installed)"
    );
    // The picture shows every instance and every connection's ports.
    for inst in Flight::INSTANCES {
        assert!(
            svg.contains(&format!(">{}</text>", inst.name)),
            "{} missing from the SVG",
            inst.name
        );
    }
    for c in Flight::CONNECTIONS {
        assert!(
            svg.contains(&format!("{}[{}]", c.from.port, c.from.index)),
            "{:?} missing",
            c.from
        );
    }
}

#[test]
fn the_dot_draws_every_connection_with_its_kind() {
    let dot = Flight::topology_dot();
    assert_eq!(
        dot.matches(" -> ").count() - dot.matches("] -> ").count(),
        Flight::CONNECTIONS.len(),
        "one edge per connection"
    );
    let feedback = Flight::CONNECTIONS.iter().filter(|c| c.feedback).count();
    assert!(feedback > 0);
    assert_eq!(dot.matches("(feedback)").count(), feedback);
    let queued = Flight::CONNECTIONS
        .iter()
        .filter(|c| c.queued && c.cross.is_empty())
        .count();
    assert_eq!(dot.matches("style=dashed]").count(), queued);
    // Between rate groups: drawn bold, labelled with how they are queued.
    let cross = Flight::CONNECTIONS
        .iter()
        .filter(|c| !c.cross.is_empty())
        .count();
    assert!(cross > 0);
    assert_eq!(dot.matches(", across groups)").count(), cross);
    let latest = Flight::CONNECTIONS
        .iter()
        .filter(|c| c.cross == "latest")
        .count();
    assert_eq!(
        latest, 3,
        "arm state and wrench to registration, its correction back"
    );
    assert_eq!(dot.matches("(latest, across groups)").count(), latest);
}

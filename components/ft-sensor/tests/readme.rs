//! The README's lists of commands, events, telemetry and parameters are generated from the
//! component's descriptors; this test fails when they drift apart. Regenerate with
//! `UPDATE_README=1 cargo test -p ft-sensor --test readme`.

// Test code: a failed unwrap or panic is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::dictionary::screaming;
use kernel::{ChannelSet, CommandSet, EventSet, ParamSet};

const BEGIN: &str = "<!-- BEGIN GENERATED: do not edit, see tests/readme.rs -->";
const END: &str = "<!-- END GENERATED -->";

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn tables<C: CommandSet, E: EventSet, T: ChannelSet, P: ParamSet>() -> String {
    let mut s = String::new();
    s.push_str(
        "### Commands\n\n| Command | Local opcode | Arguments | Description |\n|---|---|---|---|\n",
    );
    for c in C::DEFS {
        let args: Vec<String> = c
            .args
            .iter()
            .map(|a| format!("`{}: {}`", a.name, a.ty))
            .collect();
        s.push_str(&format!(
            "| `{}` | 0x{:02X} | {} | {} |\n",
            screaming(c.name),
            c.local,
            if args.is_empty() {
                "none".to_string()
            } else {
                args.join(", ")
            },
            one_line(c.doc)
        ));
    }
    s.push_str(
        "\nEvery parameter also has its `<NAME>_PRM_SET` command (local opcode 0x0E00 + index).\n",
    );
    s.push_str("\n### Events\n\n| Event | Local id | Severity | Arguments | Text | Throttle | Description |\n|---|---|---|---|---|---|---|\n");
    for e in E::DEFS {
        let args: Vec<String> = e
            .args
            .iter()
            .map(|a| format!("`{}: {}`", a.name, a.ty))
            .collect();
        s.push_str(&format!(
            "| `{}` | 0x{:02X} | {} | {} | \"{}\" | {} | {} |\n",
            screaming(e.name),
            e.local,
            e.severity.name(),
            if args.is_empty() {
                "none".to_string()
            } else {
                args.join(", ")
            },
            e.format,
            if e.throttle == 0 {
                "-".to_string()
            } else {
                e.throttle.to_string()
            },
            one_line(e.doc)
        ));
    }
    s.push_str("\n### Telemetry\n\n| Channel | Local id | Type | Unit | Update | Description |\n|---|---|---|---|---|---|\n");
    for t in T::DEFS {
        s.push_str(&format!(
            "| `{}` | 0x{:02X} | {} | {} | {} | {} |\n",
            screaming(t.name),
            t.local,
            t.ty.name(),
            if t.unit.is_empty() { "-" } else { t.unit },
            if t.on_change {
                "on change"
            } else {
                "every cycle"
            },
            one_line(t.doc)
        ));
    }
    s.push_str("\n### Parameters\n\n| Parameter | Local id | Type | Default | Range | Unit | Description |\n|---|---|---|---|---|---|---|\n");
    for p in P::DEFS {
        s.push_str(&format!(
            "| `{}` | 0x{:02X} | {} | {} | {} ..= {} | {} | {} |\n",
            screaming(p.name),
            p.local,
            p.ty.name(),
            p.default,
            p.min,
            p.max,
            if p.unit.is_empty() { "-" } else { p.unit },
            one_line(p.doc)
        ));
    }
    s
}

fn check(generated: &str) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/README.md");
    let readme = std::fs::read_to_string(path).expect("README.md");
    let (Some(b), Some(e)) = (readme.find(BEGIN), readme.find(END)) else {
        panic!("README.md lacks the generated-block markers");
    };
    let current = &readme[b + BEGIN.len()..e];
    let want = format!("\n{generated}");
    if current != want {
        if std::env::var_os("UPDATE_README").is_some() {
            let new = format!("{}{BEGIN}{want}{}", &readme[..b], &readme[e..]);
            std::fs::write(path, new).expect("write README.md");
        } else {
            panic!(
                "README.md's generated lists are out of date: run UPDATE_README=1 cargo test --test readme\n{want}"
            );
        }
    }
}

#[test]
fn readme_lists_match_the_descriptors() {
    use ft_sensor::{FtSensorCmd, FtSensorEvent, FtSensorParam, FtSensorTlm};
    check(&tables::<
        FtSensorCmd,
        FtSensorEvent,
        FtSensorTlm,
        FtSensorParam,
    >());
}

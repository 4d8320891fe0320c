//! The dictionary: a JSON document generated from a topology's static descriptors
//! (never kept by hand) listing every command, event, telemetry channel and parameter of
//! the deployment with its id, types and description, every instance with its ports,
//! every connection and the rate groups; the deployment drawn as a Graphviz graph; and the
//! text form of events.

use crate::defs::{INSTANCE_SPAN, PRM_SET_BASE, THROTTLE_CLEAR};
use crate::ports::{ConnectionDef, PortRef};
use crate::topology::{DeploymentDef, InstanceDef};
use crate::value::Value;
use serde_json::{Value as Json, json};

/// F Prime's own names that the dictionaries keep verbatim: the command dispatcher's events
/// that the F Prime GDS's test API waits for by name (`<commander>.OpCodeDispatched`, ...).
pub const FPRIME_NAMES: [&str; 3] = ["OpCodeDispatched", "OpCodeCompleted", "OpCodeError"];

/// A declared name in the dictionary's form: `SetGain` -> `SET_GAIN`, `AlphaEDeg` ->
/// `ALPHA_E_DEG`, `MaxTimeUs0` -> `MAX_TIME_US0`; F Prime's own names ([`FPRIME_NAMES`])
/// unchanged.
pub fn screaming(name: &str) -> String {
    if FPRIME_NAMES.contains(&name) {
        return name.to_string();
    }
    let chars: Vec<char> = name.chars().collect();
    let mut out = String::with_capacity(name.len() + 4);
    for (i, &ch) in chars.iter().enumerate() {
        if i > 0 && ch.is_uppercase() {
            let prev = chars[i - 1];
            let next_lower = chars.get(i + 1).is_some_and(|c| c.is_lowercase());
            if prev.is_lowercase() || prev.is_ascii_digit() || (prev.is_uppercase() && next_lower) {
                out.push('_');
            }
        }
        out.extend(ch.to_uppercase());
    }
    out
}

/// Fills an event's format string with its arguments, one `{}` each.
pub fn format_event(format: &str, args: &[Value]) -> String {
    let mut out = String::new();
    let mut it = args.iter();
    let mut rest = format;
    while let Some(i) = rest.find("{}") {
        out.push_str(&rest[..i]);
        match it.next() {
            Some(v) => out.push_str(&v.to_string()),
            None => out.push_str("{}"),
        }
        rest = &rest[i + 2..];
    }
    out.push_str(rest);
    out
}

/// The dictionary's hash: CRC-32 (ISO-HDLC) of its compact JSON text. The flight
/// software downlinks it (`downlink.DICTIONARY_HASH`); the ground computes it of the
/// dictionary it uses (built in, or the file `flight dictionary` wrote: parsing and
/// re-serializing gives the same text) and warns when the two differ.
pub fn hash(dictionary: &Json) -> u32 {
    let text = serde_json::to_string(dictionary).unwrap_or_default();
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(text.as_bytes())
}

/// `inst.port[n]`, as the dictionary writes one end of a connection.
pub fn port_ref(p: &PortRef) -> String {
    format!("{}.{}[{}]", p.instance, p.port, p.index)
}

/// The dictionary of a whole deployment, as JSON: [`to_json`] plus each instance's ports,
/// the connections and the rate groups.
pub fn deployment_json(d: &DeploymentDef) -> Json {
    let mut j = to_json(d.name, d.instances);
    if let Some(insts) = j.get_mut("instances").and_then(Json::as_array_mut) {
        for (ij, inst) in insts.iter_mut().zip(d.instances) {
            ij["inputs"] = inst
                .inputs
                .iter()
                .map(|p| {
                    json!({
                        "name": p.name, "kind": p.kind.name(), "type": p.ty, "size": p.size,
                        "sources": p.sources.name(), "queue_depth": p.depth,
                        "description": p.doc.trim(),
                    })
                })
                .collect();
            ij["outputs"] = inst
                .outputs
                .iter()
                .map(|p| json!({"name": p.name, "type": p.ty, "size": p.size, "description": p.doc.trim()}))
                .collect();
            ij["sched"] = json!(inst.sched);
        }
    }
    j["connections"] = d
        .connections
        .iter()
        .map(|c: &ConnectionDef| {
            json!({
                "from": port_ref(&c.from),
                "to": port_ref(&c.to),
                "kind": if c.queued { "async" } else { "sync" },
                "feedback": c.feedback,
                "cross": c.cross,
            })
        })
        .collect();
    j["base_period_us"] = json!(d.base_period_us);
    j["rate_groups"] = d
        .rate_groups
        .iter()
        .enumerate()
        .map(|(gi, g)| {
            let hz = 1e6 / (d.base_period_us as f64 * g.divisor as f64);
            json!({
                "divisor": g.divisor,
                "rate_hz": hz,
                "instances": d.instances.iter().zip(d.instance_groups)
                    .filter(|(_, x)| **x == gi).map(|(i, _)| i.name).collect::<Vec<_>>(),
                "members": g.members.iter().map(|m| {
                    if m.entry == "schedule" { m.instance.to_string() } else { format!("{}.{}", m.instance, m.entry) }
                }).collect::<Vec<_>>(),
            })
        })
        .collect();
    j
}

/// The deployment drawn as a Graphviz `dot` graph: one box per instance (its type and
/// kind), grouped by rate group; one arrow per connection labelled with its ports (solid:
/// sync call, dashed: async queue, red and dotted: feedback, delivered next cycle).
pub fn to_dot(d: &DeploymentDef) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "digraph {} {{", d.name);
    let _ = writeln!(
        s,
        "  rankdir=LR; fontname=\"Helvetica\"; labelloc=t; label=\"{} deployment: instances by rate group, connections by port\";",
        d.name
    );
    let _ = writeln!(
        s,
        "  node [shape=box, style=\"rounded,filled\", fillcolor=\"#f4f4f4\", fontname=\"Helvetica\", fontsize=11];"
    );
    let _ = writeln!(s, "  edge [fontname=\"Helvetica\", fontsize=9];");
    let node = |s: &mut String, inst: &InstanceDef| {
        let fill = match inst.kind {
            crate::ComponentKind::Passive => "#f4f4f4",
            crate::ComponentKind::Queued => "#e3eefc",
            crate::ComponentKind::Active => "#fde9cf",
        };
        let _ = writeln!(
            s,
            "    {} [label=\"{}\\n{} ({})\", fillcolor=\"{fill}\"];",
            inst.name,
            inst.name,
            inst.ty.replace('"', "'"),
            inst.kind.name()
        );
    };
    let mut placed: Vec<&str> = Vec::new();
    for (g, group) in d.rate_groups.iter().enumerate() {
        let hz = 1e6 / (d.base_period_us as f64 * group.divisor as f64);
        let _ = writeln!(s, "  subgraph cluster_{g} {{");
        let _ = writeln!(
            s,
            "    label=\"rate group {g}: {hz} Hz (a thread in real time)\"; style=dashed; color=\"#888888\";"
        );
        for m in group.members {
            if placed.contains(&m.instance) {
                continue;
            }
            if let Some(inst) = d.instances.iter().find(|i| i.name == m.instance) {
                node(&mut s, inst);
                placed.push(inst.name);
            }
        }
        // Instances outside every group's schedule run in the group of their callers (or
        // the dispatcher's): drawn there, dotted.
        for (i, inst) in d.instances.iter().enumerate() {
            if !placed.contains(&inst.name) && d.instance_groups.get(i) == Some(&g) {
                let _ = writeln!(
                    s,
                    "    {} [label=\"{}\\n{} (called, not scheduled)\", style=\"rounded,dotted\"];",
                    inst.name,
                    inst.name,
                    inst.ty.replace('"', "'"),
                );
                placed.push(inst.name);
            }
        }
        let _ = writeln!(s, "  }}");
    }
    for c in d.connections {
        let style = if c.feedback {
            ", style=dotted, color=\"#c0392b\", fontcolor=\"#c0392b\""
        } else if !c.cross.is_empty() {
            ", style=bold, color=\"#1f6fb2\", fontcolor=\"#1f6fb2\""
        } else if c.queued {
            ", style=dashed"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "  {} -> {} [label=\"{}[{}] {} {}[{}]{}{}\"{style}];",
            c.from.instance,
            c.to.instance,
            c.from.port,
            c.from.index,
            if c.queued { "=>" } else { "->" },
            c.to.port,
            c.to.index,
            if c.feedback { " (feedback)" } else { "" },
            if c.cross.is_empty() {
                String::new()
            } else {
                format!(" ({}, across groups)", c.cross)
            },
        );
    }
    let _ = writeln!(s, "}}");
    s
}

/// The dictionary of a deployment named `name` with these instances, as JSON (commands,
/// events, channels, parameters; [`deployment_json`] adds ports, connections and the
/// schedule).
pub fn to_json(name: &str, instances: &[InstanceDef]) -> Json {
    let mut commands = Vec::new();
    let mut events = Vec::new();
    let mut channels = Vec::new();
    let mut params = Vec::new();
    let mut insts = Vec::new();
    for inst in instances {
        insts.push(json!({
            "name": inst.name, "type": inst.ty, "base_id": inst.base, "kind": inst.kind.name(),
            "id_span": INSTANCE_SPAN,
        }));
        for c in inst.commands {
            commands.push(json!({
                "name": format!("{}.{}", inst.name, screaming(c.name)),
                "opcode": inst.base + c.local,
                "component": inst.name,
                "args": c.args.iter().map(|a| {
                    let mut j = json!({"name": a.name, "type": a.ty});
                    if let Some((lo, hi)) = a.range {
                        j["min"] = json!(lo.as_f64());
                        j["max"] = json!(hi.as_f64());
                    }
                    if !a.unit.is_empty() {
                        j["unit"] = json!(a.unit);
                    }
                    j
                }).collect::<Vec<_>>(),
                "description": c.doc.trim(),
            }));
        }
        for (i, p) in inst.params.iter().enumerate() {
            commands.push(json!({
                "name": format!("{}.{}_PRM_SET", inst.name, screaming(p.name)),
                "opcode": inst.base + PRM_SET_BASE + i as u32,
                "component": inst.name,
                "args": [{"name": "value", "type": p.ty.name()}],
                "description": format!("Sets parameter {} (range {} ..= {}).", screaming(p.name), p.min, p.max),
            }));
            params.push(json!({
                "name": format!("{}.{}", inst.name, screaming(p.name)),
                "id": inst.base + p.local,
                "component": inst.name,
                "type": p.ty.name(),
                "default": p.default.as_f64(),
                "min": p.min.as_f64(),
                "max": p.max.as_f64(),
                "unit": p.unit,
                "set_opcode": inst.base + PRM_SET_BASE + i as u32,
                "description": p.doc.trim(),
            }));
        }
        if !inst.events.is_empty() {
            commands.push(json!({
                "name": format!("{}.EVENT_THROTTLE_CLEAR", inst.name),
                "opcode": inst.base + THROTTLE_CLEAR,
                "component": inst.name,
                "args": [],
                "description": "Clears the throttles of this instance's events.",
            }));
        }
        for e in inst.all_events() {
            events.push(json!({
                "name": format!("{}.{}", inst.name, screaming(e.name)),
                "id": inst.base + e.local,
                "component": inst.name,
                "severity": e.severity.name(),
                "format": e.format,
                "args": e.args.iter().map(|a| json!({"name": a.name, "type": a.ty})).collect::<Vec<_>>(),
                "throttle": e.throttle,
                "description": e.doc.trim(),
            }));
        }
        for c in inst.channels {
            channels.push(json!({
                "name": format!("{}.{}", inst.name, screaming(c.name)),
                "id": inst.base + c.local,
                "component": inst.name,
                "type": c.ty.to_json(),
                "unit": c.unit,
                "update": if c.on_change { "on_change" } else { "always" },
                "description": c.doc.trim(),
            }));
        }
    }
    json!({
        "deployment": name,
        "framework": concat!("kernel ", env!("CARGO_PKG_VERSION")),
        "instances": insts,
        "commands": commands,
        "events": events,
        "channels": channels,
        "parameters": params,
    })
}

/// The flattened column names of every telemetry channel of these instances, in slot
/// order (see [`TlmType::columns`](crate::tlm::TlmType::columns)): `arm.MODE`,
/// `arm.Q[0]`, `arm.TIP_POSE.p.x`, ...
pub fn columns(instances: &[InstanceDef]) -> Vec<String> {
    instances
        .iter()
        .flat_map(|i| {
            i.channels
                .iter()
                .flat_map(move |c| c.ty.columns(&format!("{}.{}", i.name, screaming(c.name))))
        })
        .collect()
}

/// The dictionary name of channel `id`, if it is one of these instances'.
pub fn channel_name(instances: &[InstanceDef], id: u32) -> Option<String> {
    instances.iter().find_map(|i| {
        i.channels
            .iter()
            .find(|c| i.base + c.local == id)
            .map(|c| format!("{}.{}", i.name, screaming(c.name)))
    })
}

/// The dictionary name, severity and text of an event of these instances.
pub fn event_text(instances: &[InstanceDef], e: &crate::bus::EventRecord) -> String {
    for i in instances {
        if let Some(d) = e.id.checked_sub(i.base).and_then(|l| i.event(l)) {
            return format!(
                "{} {} {}.{}: {}",
                e.time.as_secs_f64(),
                d.severity.name(),
                i.name,
                screaming(d.name),
                format_event(d.format, &e.args)
            );
        }
    }
    format!("{} unknown event {:#x}", e.time.as_secs_f64(), e.id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn screaming_case() {
        assert_eq!(screaming("SetGain"), "SET_GAIN");
        assert_eq!(screaming("MaxTimeUs0"), "MAX_TIME_US0");
        assert_eq!(screaming("Noop"), "NOOP");
        assert_eq!(screaming("AlphaEDeg"), "ALPHA_E_DEG");
        assert_eq!(screaming("FNom"), "F_NOM");
        assert_eq!(screaming("IkError"), "IK_ERROR");
        assert_eq!(screaming("OpCodeDispatched"), "OpCodeDispatched");
    }

    #[test]
    fn format_fills_args_in_order() {
        assert_eq!(
            format_event("a {} b {}", &[Value::U8(1), Value::F64(2.5)]),
            "a 1 b 2.5"
        );
        assert_eq!(format_event("missing {}", &[]), "missing {}");
    }
}

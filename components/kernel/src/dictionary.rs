//! The dictionary: a JSON document generated from a topology's static descriptors
//! (never kept by hand) listing every command, event, telemetry channel and parameter of
//! the deployment with its id, types and description; and the text form of events.

use crate::defs::{INSTANCE_SPAN, PRM_SET_BASE, THROTTLE_CLEAR};
use crate::topology::InstanceDef;
use crate::value::Value;
use serde_json::{Value as Json, json};

/// `SetGain` -> `SET_GAIN`, `AlphaEDeg` -> `ALPHA_E_DEG`, `MaxTimeUs0` -> `MAX_TIME_US0`.
pub fn screaming(name: &str) -> String {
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

/// The dictionary of a deployment named `name` with these instances, as JSON.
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
                "args": c.args.iter().map(|a| json!({"name": a.name, "type": a.ty})).collect::<Vec<_>>(),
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
        for e in inst.events {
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
        if let Some(d) = i.events.iter().find(|d| i.base + d.local == e.id) {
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

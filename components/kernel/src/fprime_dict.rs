//! The deployment's dictionary as an F Prime JSON dictionary (the `fpp-to-dict` schema,
//! spec version 1.0.0), generated from the same static descriptors as the native one
//! ([`crate::dictionary`]): every command (with the kernel's `PRM_SET` and
//! `EVENT_THROTTLE_CLEAR`), event, telemetry channel and parameter, with the names of the
//! native dictionary (`inst.NAME`, dotted as the GDS wants them), and the types the GDS
//! needs to decode the F Prime link ([`crate::svc::fprime`]): the `Fw*` width aliases,
//! `ComCfg.Apid`, `TimeBase`, and an array or struct type for each structured channel.

use crate::defs::{PRM_SET_BASE, THROTTLE_CLEAR};
use crate::dictionary::screaming;
use crate::svc::fprime::apid;
use crate::tlm::TlmType;
use crate::topology::DeploymentDef;
use crate::value::ValueType;
use serde_json::{Map, Value as Json, json};

/// The F Prime type of a scalar: `{"name":"U32","kind":"integer","size":32,"signed":false}`.
pub fn scalar_type(t: ValueType) -> Json {
    let (name, kind, size, signed) = match t {
        ValueType::Bool => return json!({"name": "bool", "kind": "bool", "size": 8}),
        ValueType::U8 => ("U8", "integer", 8, Some(false)),
        ValueType::U16 => ("U16", "integer", 16, Some(false)),
        ValueType::U32 => ("U32", "integer", 32, Some(false)),
        ValueType::U64 => ("U64", "integer", 64, Some(false)),
        ValueType::I8 => ("I8", "integer", 8, Some(true)),
        ValueType::I16 => ("I16", "integer", 16, Some(true)),
        ValueType::I32 => ("I32", "integer", 32, Some(true)),
        ValueType::I64 => ("I64", "integer", 64, Some(true)),
        ValueType::F32 => ("F32", "float", 32, None),
        ValueType::F64 => ("F64", "float", 64, None),
    };
    let mut j = json!({"name": name, "kind": kind, "size": size});
    if let Some(s) = signed {
        j["signed"] = json!(s);
    }
    j
}

fn scalar_default(t: ValueType) -> Json {
    match t {
        ValueType::Bool => json!(false),
        ValueType::F32 | ValueType::F64 => json!(0.0),
        _ => json!(0),
    }
}

/// The F Prime name of a structured type: `Flight.F64Array7`, `Flight.Pose`.
fn type_name(deployment: &str, t: &TlmType) -> Option<String> {
    match t {
        TlmType::Scalar(_) => None,
        TlmType::Array { elem, len } => Some(format!(
            "{deployment}.{}Array{len}",
            scalar_type(*elem)["name"].as_str().unwrap_or("X")
        )),
        TlmType::Struct { name, .. } => Some(format!("{deployment}.{name}")),
    }
}

/// Collects the type definitions a channel type needs; returns the type reference.
fn channel_type(deployment: &str, t: &TlmType, defs: &mut Vec<Json>) -> (Json, Json) {
    let Some(name) = type_name(deployment, t) else {
        let TlmType::Scalar(s) = t else {
            return (json!(null), json!(null));
        };
        return (scalar_type(*s), scalar_default(*s));
    };
    let reference = json!({"name": name, "kind": "qualifiedIdentifier"});
    let known = defs.iter().find(|d| d["qualifiedName"] == json!(name));
    if let Some(d) = known {
        return (reference, d["default"].clone());
    }
    let def = match t {
        TlmType::Array { elem, len } => json!({
            "kind": "array",
            "qualifiedName": name,
            "size": len,
            "elementType": scalar_type(*elem),
            "default": vec![scalar_default(*elem); *len],
        }),
        TlmType::Struct { fields, .. } => {
            let mut members = Map::new();
            let mut default = Map::new();
            for (i, f) in fields.iter().enumerate() {
                let (ty, d) = channel_type(deployment, f.ty, defs);
                members.insert(f.name.to_string(), json!({"type": ty, "index": i}));
                default.insert(f.name.to_string(), d);
            }
            json!({"kind": "struct", "qualifiedName": name, "members": members, "default": default})
        }
        TlmType::Scalar(_) => json!(null),
    };
    let default = def["default"].clone();
    defs.push(def);
    (reference, default)
}

fn alias(name: &str, t: ValueType) -> Json {
    json!({"kind": "alias", "qualifiedName": name, "type": scalar_type(t), "underlyingType": scalar_type(t)})
}

/// A command or event argument's type (every one is a scalar; anything else is written
/// as its Rust name, which the GDS refuses: a deployment that needs it must add it here).
fn arg_type(ty: &str) -> Json {
    ValueType::from_name(ty).map_or_else(
        || json!({"name": ty, "kind": "qualifiedIdentifier"}),
        scalar_type,
    )
}

/// The deployment's F Prime JSON dictionary. `project_version` is the deployment's own
/// version (`metadata.projectVersion`).
pub fn to_json(d: &DeploymentDef, project_version: &str) -> Json {
    let mut types = vec![
        alias("FwPacketDescriptorType", ValueType::U16),
        alias("FwOpcodeType", ValueType::U32),
        alias("FwChanIdType", ValueType::U32),
        alias("FwEventIdType", ValueType::U32),
        alias("FwPrmIdType", ValueType::U32),
        alias("FwTlmPacketizeIdType", ValueType::U16),
        alias("FwSizeStoreType", ValueType::U16),
        alias("FwTimeBaseStoreType", ValueType::U16),
        alias("FwTimeContextStoreType", ValueType::U8),
        json!({
            "kind": "enum",
            "qualifiedName": "ComCfg.Apid",
            "representationType": scalar_type(ValueType::U16),
            "enumeratedConstants": apid::ALL.iter().map(|(n, v)| json!({"name": n, "value": v})).collect::<Vec<_>>(),
            "default": "ComCfg.Apid.FW_PACKET_UNKNOWN",
        }),
        // The kernel's time bases, by number (`crate::time::TimeBase`).
        json!({
            "kind": "enum",
            "qualifiedName": "TimeBase",
            "representationType": scalar_type(ValueType::U16),
            "enumeratedConstants": [
                {"name": "TB_NONE", "value": 0},
                {"name": "TB_PROC_TIME", "value": 1},
                {"name": "TB_WORKSTATION_TIME", "value": 2},
                {"name": "TB_DONT_CARE", "value": 0xFFFF},
            ],
            "default": "TimeBase.TB_NONE",
        }),
    ];
    let (mut commands, mut events, mut channels, mut params) = (vec![], vec![], vec![], vec![]);
    for inst in d.instances {
        let name = |n: &str| format!("{}.{}", inst.name, screaming(n));
        for c in inst.commands {
            commands.push(json!({
                "name": name(c.name),
                "commandKind": "async",
                "opcode": inst.base + c.local,
                "formalParams": c.args.iter().map(|a| json!({"name": a.name, "type": arg_type(a.ty), "ref": false})).collect::<Vec<_>>(),
                "annotation": c.doc.trim(),
            }));
        }
        for (i, p) in inst.params.iter().enumerate() {
            let set = inst.base + PRM_SET_BASE + i as u32;
            commands.push(json!({
                "name": format!("{}_PRM_SET", name(p.name)),
                "commandKind": "set",
                "opcode": set,
                "formalParams": [{"name": "value", "type": scalar_type(p.ty), "ref": false}],
                "annotation": format!("Sets parameter {} (range {} ..= {}).", screaming(p.name), p.min, p.max),
            }));
            params.push(json!({
                "name": name(p.name),
                "type": scalar_type(p.ty),
                "id": inst.base + p.local,
                "default": p.default.as_f64(),
                "annotation": p.doc.trim(),
            }));
        }
        if !inst.events.is_empty() {
            commands.push(json!({
                "name": format!("{}.EVENT_THROTTLE_CLEAR", inst.name),
                "commandKind": "async",
                "opcode": inst.base + THROTTLE_CLEAR,
                "formalParams": [],
                "annotation": "Clears the throttles of this instance's events.",
            }));
        }
        for e in inst.all_events() {
            let mut j = json!({
                "name": name(e.name),
                "severity": e.severity.name(),
                "formalParams": e.args.iter().map(|a| json!({"name": a.name, "type": arg_type(a.ty), "ref": false})).collect::<Vec<_>>(),
                "id": inst.base + e.local,
                "format": e.format,
                "annotation": e.doc.trim(),
            });
            if e.throttle > 0 {
                j["throttle"] = json!(e.throttle);
            }
            events.push(j);
        }
        for c in inst.channels {
            let (ty, _) = channel_type(d.name, &c.ty, &mut types);
            let mut j = json!({
                "name": name(c.name),
                "type": ty,
                "id": inst.base + c.local,
                "telemetryUpdate": if c.on_change { "on change" } else { "always" },
                "annotation": c.doc.trim(),
            });
            if !c.unit.is_empty() {
                j["annotation"] = json!(format!("{} ({})", c.doc.trim(), c.unit));
            }
            channels.push(j);
        }
    }
    json!({
        "metadata": {
            "deploymentName": d.name,
            "projectVersion": project_version,
            "frameworkVersion": concat!("kernel ", env!("CARGO_PKG_VERSION")),
            "libraryVersions": [],
            "dictionarySpecVersion": "1.0.0",
        },
        "typeDefinitions": types,
        "constants": [],
        "commands": commands,
        "parameters": params,
        "events": events,
        "telemetryChannels": channels,
        "records": [],
        "containers": [],
        "telemetryPacketSets": [],
    })
}

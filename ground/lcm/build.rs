//! Computes the fingerprints of the types in lcmtypes/*.lcm with the crate's own schema
//! code (src/schema.rs) and writes them as constants for src/types.rs.

#[allow(dead_code, missing_docs)]
#[path = "src/schema.rs"]
mod schema;

use std::fmt::Write as _;

fn main() {
    println!("cargo:rerun-if-changed=lcmtypes");
    println!("cargo:rerun-if-changed=src/schema.rs");
    let s = match schema::Schema::parse(schema::GROUND_LCM) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("lcmtypes/ground.lcm: {e}");
            std::process::exit(1);
        }
    };
    let mut out = String::new();
    for st in s.structs() {
        let full = st.full_name();
        let fp = s.fingerprint(&full).unwrap_or(0);
        let konst = full.replace('.', "_").to_uppercase();
        let _ = writeln!(
            out,
            "/// Fingerprint of `{full}`, computed from lcmtypes/ground.lcm."
        );
        let _ = writeln!(out, "pub const {konst}: u64 = {fp:#018x};");
    }
    let dir = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into());
    if let Err(e) = std::fs::write(format!("{dir}/fingerprints.rs"), out) {
        eprintln!("writing fingerprints.rs: {e}");
        std::process::exit(1);
    }
}

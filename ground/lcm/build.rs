//! The LCM code generator: reads every `lcmtypes/*.lcm` file with the crate's own schema
//! code (src/schema.rs, which computes lcm-gen's fingerprints) and writes Rust types for
//! them into `$OUT_DIR/lcmtypes.rs`, which `src/types.rs` includes. The reference lcm-gen
//! has no Rust back end; this is ours.
//!
//! For each struct `pkg.foo_bar_t` it emits `pub struct FooBarT` with:
//! - a field per member, except integer members that only size arrays at their outermost
//!   dimension (`int32_t len; byte data[len];`): those are written from the array's length
//!   on encode (and every array they size must have that length) and checked on decode;
//! - fixed dimensions as Rust arrays (`[f64; 7]`), variable ones as `Vec`, `string` as
//!   `String`, nested structs by their Rust name;
//! - the struct's `const`s as associated constants, `FINGERPRINT` and an `LcmType` impl.
//!
//! Decoding is straight-line code: each run of fixed-size members is bounds-checked once
//! (`Decoder::take_array`) and read at constant offsets with `from_be_bytes`; arrays of
//! fixed-size elements are read with `chunks_exact` into a `Vec` of exact capacity.
//!
//! Generated locals are prefixed (`m_name`) so member names cannot clash with the
//! generator's own (`d`, `b`, `n`, ...); Rust keywords become raw identifiers.
//!
//! Doc comments come from the `.lcm` file: the `//` comment lines just above a struct and the
//! trailing `//` comment of a member's line.

#[allow(dead_code, missing_docs)]
#[path = "src/schema.rs"]
mod schema;

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use schema::{Dim, Schema, Struct};

fn fail(msg: String) -> ! {
    eprintln!("lcm code generator: {msg}");
    std::process::exit(1)
}

fn main() {
    println!("cargo:rerun-if-changed=lcmtypes");
    println!("cargo:rerun-if-changed=src/schema.rs");
    let mut files: Vec<_> = std::fs::read_dir("lcmtypes")
        .unwrap_or_else(|e| fail(format!("lcmtypes: {e}")))
        .flatten()
        .map(|d| d.path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    files.sort();
    let mut schema = Schema::default();
    let mut docs = Docs::default();
    let mut sources = Vec::new();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        let src = std::fs::read_to_string(f).unwrap_or_else(|e| fail(format!("{f:?}: {e}")));
        schema
            .add(&src)
            .unwrap_or_else(|e| fail(format!("{}: {e}", f.display())));
        docs.scan(&src);
        sources.push(f.display().to_string());
    }
    let dir = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into());
    let out = generate(&schema, &docs, &sources).unwrap_or_else(|e| fail(e));
    if let Err(e) = std::fs::write(format!("{dir}/lcmtypes.rs"), out) {
        fail(format!("writing lcmtypes.rs: {e}"));
    }
    // The test-only schema that exercises every feature (multi-dimensional and variable
    // arrays, explicit length members, strings in arrays, recursion): its types are
    // included by the unit tests in src/types.rs and by tests/interop.rs.
    let cov = "tests/data/coverage.lcm";
    println!("cargo:rerun-if-changed={cov}");
    let src = std::fs::read_to_string(cov).unwrap_or_else(|e| fail(format!("{cov}: {e}")));
    let schema = Schema::parse(&src).unwrap_or_else(|e| fail(format!("{cov}: {e}")));
    let mut docs = Docs::default();
    docs.scan(&src);
    let out = generate(&schema, &docs, &[cov.to_string()]).unwrap_or_else(|e| fail(e));
    if let Err(e) = std::fs::write(format!("{dir}/coverage_types.rs"), out) {
        fail(format!("writing coverage_types.rs: {e}"));
    }
}

/// Comments harvested from the sources, by struct short name and (struct, member).
#[derive(Default)]
struct Docs {
    structs: BTreeMap<String, String>,
    members: BTreeMap<(String, String), String>,
}

impl Docs {
    fn scan(&mut self, src: &str) {
        let mut pending: Vec<String> = Vec::new();
        let mut current = String::new();
        for line in src.lines() {
            let (code, comment) = match line.find("//") {
                Some(i) => (&line[..i], Some(line[i + 2..].trim())),
                None => (line, None),
            };
            let code = code.trim();
            if code.is_empty() {
                match comment {
                    Some(c) => pending.push(c.to_string()),
                    None => pending.clear(),
                }
                continue;
            }
            let words: Vec<&str> = code.split_whitespace().collect();
            if words.first() == Some(&"struct") {
                if let Some(name) = words.get(1) {
                    current = name.trim_end_matches('{').to_string();
                    if !pending.is_empty() {
                        self.structs.insert(current.clone(), pending.join(" "));
                    }
                }
            } else if let Some(c) = comment {
                // `type name[dims];` or `type a, b;`: the comment documents each name.
                if words.first() != Some(&"const") && code.ends_with(';') {
                    let body = code.trim_end_matches(';');
                    let names = body.split_once(char::is_whitespace).map_or("", |x| x.1);
                    for n in names.split(',') {
                        let n = n.split('[').next().unwrap_or("").trim();
                        if !n.is_empty() {
                            self.members
                                .insert((current.clone(), n.to_string()), c.to_string());
                        }
                    }
                }
            }
            pending.clear();
        }
    }
}

fn camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

const KEYWORDS: [&str; 38] = [
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while",
];

fn ident(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

/// The Rust type and the encoded size of an LCM primitive (`None` size for `string`).
fn prim(t: &str) -> Option<(&'static str, Option<usize>)> {
    Some(match t {
        "int8_t" => ("i8", Some(1)),
        "byte" => ("u8", Some(1)),
        "boolean" => ("bool", Some(1)),
        "int16_t" => ("i16", Some(2)),
        "int32_t" => ("i32", Some(4)),
        "float" => ("f32", Some(4)),
        "int64_t" => ("i64", Some(8)),
        "double" => ("f64", Some(8)),
        "string" => ("String", None),
        _ => return None,
    })
}

struct Gen<'a> {
    schema: &'a Schema,
    names: BTreeMap<String, String>,
}

impl Gen<'_> {
    fn resolve(&self, from: &Struct, t: &str) -> Result<&Struct, String> {
        let full = if t.contains('.') || from.package.is_empty() {
            t.to_string()
        } else {
            format!("{}.{t}", from.package)
        };
        self.schema
            .get(&full)
            .ok_or_else(|| format!("{}: unknown type {t}", from.full_name()))
    }

    fn rust_name(&self, st: &Struct) -> &str {
        self.names.get(&st.full_name()).map_or("", String::as_str)
    }

    /// The encoded size of a scalar of type `t` if it is fixed.
    fn scalar_fixed(&self, from: &Struct, t: &str, depth: usize) -> Result<Option<usize>, String> {
        if let Some((_, n)) = prim(t) {
            return Ok(n);
        }
        if depth > 32 {
            return Ok(None); // a recursive type is never fixed-size
        }
        let st = self.resolve(from, t)?;
        self.struct_fixed(st, depth + 1)
    }

    /// The encoded size of a struct if it is fixed (no strings, no variable dimensions).
    fn struct_fixed(&self, st: &Struct, depth: usize) -> Result<Option<usize>, String> {
        let mut total = 0;
        for m in &st.members {
            match self.member_fixed(st, &m.type_name, &m.dims, depth)? {
                Some(n) => total += n,
                None => return Ok(None),
            }
        }
        Ok(Some(total))
    }

    fn member_fixed(
        &self,
        st: &Struct,
        t: &str,
        dims: &[Dim],
        depth: usize,
    ) -> Result<Option<usize>, String> {
        let mut count = 1usize;
        for d in dims {
            match d {
                Dim::Const(n) => count *= const_dim(n)?,
                Dim::Var(_) => return Ok(None),
            }
        }
        Ok(self.scalar_fixed(st, t, depth)?.map(|n| n * count))
    }

    /// The minimum encoded size of a struct (variable dimensions 0, strings empty).
    fn min_size(&self, st: &Struct, depth: usize) -> Result<usize, String> {
        let mut total = 0;
        for m in &st.members {
            let mut count = 1usize;
            for d in &m.dims {
                match d {
                    Dim::Const(n) => count *= const_dim(n)?,
                    Dim::Var(_) => count = 0,
                }
            }
            let elem = match prim(&m.type_name) {
                Some((_, Some(n))) => n,
                Some((_, None)) => 5,
                None if count == 0 || depth > 32 => 0,
                None => self.min_size(self.resolve(st, &m.type_name)?, depth + 1)?,
            };
            total += count * elem;
        }
        Ok(total)
    }

    fn scalar_type(&self, st: &Struct, t: &str) -> Result<String, String> {
        if let Some((r, _)) = prim(t) {
            return Ok(r.to_string());
        }
        Ok(self.rust_name(self.resolve(st, t)?).to_string())
    }

    fn field_type(&self, st: &Struct, t: &str, dims: &[Dim]) -> Result<String, String> {
        let mut ty = self.scalar_type(st, t)?;
        for d in dims.iter().rev() {
            ty = match d {
                Dim::Const(n) => format!("[{ty}; {}]", const_dim(n)?),
                Dim::Var(_) => format!("Vec<{ty}>"),
            };
        }
        Ok(ty)
    }

    /// An expression reading a fixed-size value of type `t`/`dims` from slice `b` at `off`
    /// (a Rust expression); the caller guarantees the bytes are there.
    fn read_fixed(&self, st: &Struct, t: &str, dims: &[Dim], b: &str, off: &str) -> String {
        if let Some((first, rest)) = dims.split_first() {
            let _ = first;
            let elem = self
                .member_fixed(st, t, rest, 0)
                .ok()
                .flatten()
                .unwrap_or(0);
            let var = format!("i{}", dims.len());
            let idx = if elem == 1 {
                var.clone()
            } else {
                format!("{var} * {elem}")
            };
            let inner = self.read_fixed(st, t, rest, b, &add(off, &idx));
            return format!("std::array::from_fn(|{var}| {inner})");
        }
        match prim(t) {
            Some(("bool", _)) => format!("rd::<1>({b}, {off})[0] != 0"),
            Some((r, Some(n))) => format!("{r}::from_be_bytes(rd::<{n}>({b}, {off}))"),
            _ => {
                let name = self.resolve(st, t).map(|s| self.rust_name(s)).unwrap_or("");
                format!("{name}::read_fixed({b}, {off})")
            }
        }
    }

    /// Statements writing the fixed-size value `v` (a place at depth 0, else a reference)
    /// into the byte buffer expression `b` at `off`.
    #[allow(clippy::too_many_arguments)]
    fn write_fixed(
        &self,
        st: &Struct,
        t: &str,
        dims: &[Dim],
        v: &str,
        depth: usize,
        b: &str,
        off: &str,
        out: &mut String,
    ) {
        if let Some((_, rest)) = dims.split_first() {
            let elem = self
                .member_fixed(st, t, rest, 0)
                .ok()
                .flatten()
                .unwrap_or(0);
            let (i, x) = (format!("i{depth}"), format!("x{depth}"));
            let idx = if elem == 1 {
                i.clone()
            } else {
                format!("{i} * {elem}")
            };
            let _ = writeln!(out, "for ({i}, {x}) in {v}.iter().enumerate() {{");
            self.write_fixed(st, t, rest, &x, depth + 1, b, &add(off, &idx), out);
            let _ = writeln!(out, "}}");
            return;
        }
        let star = if depth == 0 { "" } else { "*" };
        match prim(t) {
            Some(("bool", _)) => {
                let _ = writeln!(out, "wr({b}, {off}, [u8::from({star}{v})]);");
            }
            Some(_) => {
                let _ = writeln!(out, "wr({b}, {off}, {v}.to_be_bytes());");
            }
            None => {
                let _ = writeln!(out, "{v}.write_fixed({b}, {off});");
            }
        }
    }

    /// Statements decoding a value of `t`/`dims` from `d` into `let {var}`, for members that
    /// are not (entirely) fixed-size. `field` names the member in errors.
    fn decode_general(
        &self,
        st: &Struct,
        t: &str,
        dims: &[Dim],
        field: &str,
        lens: &BTreeMap<String, String>,
        depth: usize,
    ) -> Result<String, String> {
        if let Some(n) = self.member_fixed(st, t, dims, 0)? {
            let read = self.read_fixed(st, t, dims, "b", "0");
            return Ok(format!("{{ let b = d.take_array::<{n}>()?; {read} }}"));
        }
        let Some((first, rest)) = dims.split_first() else {
            if prim(t).is_some() {
                return Ok(format!("d.string(\"{field}\")?"));
            }
            let name = self.rust_name(self.resolve(st, t)?);
            return Ok(format!("{name}::decode_one(d)?"));
        };
        let v = format!("v{depth}");
        match first {
            Dim::Var(len) => {
                let lenx = lens.get(len).cloned().unwrap_or_else(|| format!("m_{len}"));
                let elem_fixed = self.member_fixed(st, t, rest, 0)?;
                let elem_min = match elem_fixed {
                    Some(n) => n,
                    None => self.elem_min(st, t, rest)?,
                };
                let mut s = format!(
                    "{{ let n = d.check_len(\"{field}\", i64::from({lenx}), {elem_min})?; "
                );
                match elem_fixed {
                    Some(1) if rest.is_empty() && t == "byte" => {
                        s += "d.take(n)?.to_vec() }";
                    }
                    Some(e) => {
                        let read = self.read_fixed(st, t, rest, "c", "0");
                        let _ = write!(
                            s,
                            "d.take(n * {e})?.chunks_exact({e}).map(|c| {read}).collect::<Vec<_>>() }}"
                        );
                    }
                    None => {
                        let inner = self.decode_general(st, t, rest, field, lens, depth + 1)?;
                        let _ = write!(
                            s,
                            "let mut {v} = Vec::with_capacity(n); for _ in 0..n {{ {v}.push({inner}); }} {v} }}"
                        );
                    }
                }
                Ok(s)
            }
            Dim::Const(n) => {
                let n = const_dim(n)?;
                let inner = self.decode_general(st, t, rest, field, lens, depth + 1)?;
                Ok(format!(
                    "{{ let mut {v} = Vec::with_capacity({n}); for _ in 0..{n} {{ {v}.push({inner}); }} \
                     <[_; {n}]>::try_from({v}).map_err(|_| DecodeError::BadLength {{ field: \"{field}\", value: {n} }})? }}"
                ))
            }
        }
    }

    fn elem_min(&self, st: &Struct, t: &str, rest: &[Dim]) -> Result<usize, String> {
        let mut count = 1usize;
        for d in rest {
            match d {
                Dim::Const(n) => count *= const_dim(n)?,
                Dim::Var(_) => count = 0,
            }
        }
        let one = match prim(t) {
            Some((_, Some(n))) => n,
            Some((_, None)) => 5,
            None => self.min_size(self.resolve(st, t)?, 1)?,
        };
        Ok(count * one)
    }

    /// Statements encoding `v` (an expression of a place, e.g. `self.x` or `x1`).
    #[allow(clippy::too_many_arguments)]
    fn encode(
        &self,
        st: &Struct,
        t: &str,
        dims: &[Dim],
        v: &str,
        field: &str,
        lens: &BTreeMap<String, String>,
        depth: usize,
        out: &mut String,
    ) -> Result<(), String> {
        // At depth 0 `v` is a place (`self.x`), below it a reference (`x0`).
        let (amp, star) = if depth == 0 { ("&", "") } else { ("", "*") };
        let Some((first, rest)) = dims.split_first() else {
            match prim(t) {
                Some(("String", _)) => {
                    let _ = writeln!(out, "e.string(\"{field}\", {amp}{v})?;");
                }
                Some((r, _)) => {
                    let _ = writeln!(out, "e.{r}({star}{v});");
                }
                None => {
                    let _ = writeln!(out, "{v}.encode_one(e)?;");
                }
            }
            return Ok(());
        };
        if depth > 0 {
            if let Dim::Var(len) = first {
                let lenx = lens
                    .get(len)
                    .cloned()
                    .unwrap_or_else(|| format!("self.{}", ident(len)));
                let _ = writeln!(
                    out,
                    "if usize::try_from({lenx}).ok() != Some({v}.len()) {{ return Err(EncodeError::LengthMismatch {{ field: \"{field}\", len: {v}.len() }}); }}"
                );
            }
        }
        if rest.is_empty() && t == "byte" {
            let _ = writeln!(out, "e.bytes({amp}{v});");
            return Ok(());
        }
        let x = format!("x{depth}");
        if let Some(n) = self.member_fixed(st, t, rest, 0)? {
            let mut w = String::new();
            self.write_fixed(st, t, rest, &x, depth + 1, "&mut b", "0", &mut w);
            let _ = writeln!(
                out,
                "for {x} in {v}.iter() {{\nlet mut b = [0u8; {n}];\n{w}e.bytes(&b);\n}}"
            );
            return Ok(());
        }
        let _ = writeln!(out, "for {x} in {v}.iter() {{");
        self.encode(st, t, rest, &x, field, lens, depth + 1, out)?;
        let _ = writeln!(out, "}}");
        Ok(())
    }

    fn gen_default(
        &self,
        name: &str,
        fields: &[&schema::Member],
        types: &[String],
        out: &mut String,
    ) {
        let _ = self;
        let _ = writeln!(
            out,
            "impl Default for {name} {{\n    fn default() -> Self {{\n        {name} {{"
        );
        for (m, ty) in fields.iter().zip(types) {
            let v = if ty.starts_with('[') {
                "std::array::from_fn(|_| Default::default())"
            } else {
                "Default::default()"
            };
            let _ = writeln!(out, "            {}: {v},", ident(&m.name));
        }
        let _ = writeln!(out, "        }}\n    }}\n}}\n");
    }

    fn gen_struct(&self, st: &Struct, docs: &Docs, out: &mut String) -> Result<(), String> {
        let full = st.full_name();
        let name = self.rust_name(st).to_string();
        let fp = self
            .schema
            .fingerprint(&full)
            .ok_or_else(|| format!("no fingerprint for {full}"))?;
        // Length members that size some array at its outermost dimension only.
        let mut outer_uses: BTreeMap<String, Vec<&str>> = BTreeMap::new();
        let mut inner_uses: BTreeSet<String> = BTreeSet::new();
        for m in &st.members {
            for (i, d) in m.dims.iter().enumerate() {
                if let Dim::Var(l) = d {
                    if i == 0 {
                        outer_uses.entry(l.clone()).or_default().push(&m.name);
                    } else {
                        inner_uses.insert(l.clone());
                    }
                }
            }
        }
        let derived: BTreeMap<String, Vec<&str>> = outer_uses
            .into_iter()
            .filter(|(l, _)| !inner_uses.contains(l))
            .collect();
        let fields: Vec<_> = st
            .members
            .iter()
            .filter(|m| !derived.contains_key(&m.name))
            .collect();

        let doc = docs
            .structs
            .get(&st.name)
            .cloned()
            .unwrap_or_else(|| "An LCM message type.".into());
        let _ = writeln!(
            out,
            "/// `{full}`: {doc}\n///\n/// Generated from the `.lcm` schema; fingerprint `{fp:#018x}`."
        );
        let mut copy = true;
        let mut field_types = Vec::new();
        for m in &fields {
            let ty = self.field_type(st, &m.type_name, &m.dims)?;
            if ty.contains("Vec<")
                || ty.contains("String")
                || self.member_fixed(st, &m.type_name, &m.dims, 0)?.is_none()
            {
                copy = false;
            }
            field_types.push(ty);
        }
        // `Default` is derived unless an array is longer than 32 (no std impl), then written.
        let big_array = fields.iter().any(|m| {
            m.dims
                .iter()
                .any(|d| const_dim(d.size()).is_ok_and(|n| n > 32))
        });
        let mut derives = String::from("Debug, Clone, ");
        if copy {
            derives += "Copy, ";
        }
        derives += "PartialEq";
        if !big_array {
            derives += ", Default";
        }
        let _ = writeln!(out, "#[derive({derives})]\npub struct {name} {{");
        for (m, ty) in fields.iter().zip(&field_types) {
            let mut d = docs
                .members
                .get(&(st.name.clone(), m.name.clone()))
                .cloned()
                .unwrap_or_else(|| format!("`{}`.", m.name));
            for dim in &m.dims {
                if let Dim::Var(l) = dim {
                    if derived.contains_key(l) {
                        let _ = write!(d, " (`{l}` on the wire is its length)");
                    }
                }
            }
            let _ = writeln!(out, "    /// {d}\n    pub {}: {ty},", ident(&m.name));
        }
        let _ = writeln!(out, "}}\n");

        if big_array {
            self.gen_default(&name, &fields, &field_types, out);
        }
        let _ = writeln!(out, "impl {name} {{");
        let _ = writeln!(
            out,
            "    /// The fingerprint of `{full}`, as lcm-gen computes it.\n    pub const FINGERPRINT: u64 = {fp:#018x};"
        );
        for c in &st.constants {
            let (r, _) = prim(&c.type_name).ok_or_else(|| format!("{full}: bad const type"))?;
            let _ = writeln!(
                out,
                "    /// `{}` of the schema.\n    pub const {}: {r} = {}_{r};",
                c.name, c.name, c.value
            );
        }
        let fixed = self.struct_fixed(st, 0)?;
        if let Some(size) = fixed {
            let _ = writeln!(
                out,
                "    /// The encoded size of the members (fixed for this type).\n    pub const ENCODED_SIZE: usize = {size};"
            );
            let _ = writeln!(
                out,
                "    #[inline]\n    fn read_fixed(b: &[u8], off: usize) -> Self {{"
            );
            if st.members.is_empty() {
                let _ = writeln!(out, "        let _ = (b, off);");
            }
            let mut o = 0;
            for m in &st.members {
                let n = self
                    .member_fixed(st, &m.type_name, &m.dims, 0)?
                    .unwrap_or(0);
                let r =
                    self.read_fixed(st, &m.type_name, &m.dims, "b", &add("off", &o.to_string()));
                let _ = writeln!(out, "        let m_{} = {r};", m.name);
                o += n;
            }
            let list: Vec<String> = fields
                .iter()
                .map(|m| format!("{}: m_{}", ident(&m.name), m.name))
                .collect();
            let _ = writeln!(out, "        {name} {{ {} }}\n    }}", list.join(", "));
            let _ = writeln!(
                out,
                "    #[inline]\n    fn write_fixed(&self, b: &mut [u8], off: usize) {{"
            );
            if st.members.is_empty() {
                let _ = writeln!(out, "        let _ = (b, off);");
            }
            let mut o = 0;
            let mut w = String::new();
            for m in &st.members {
                let v = format!("self.{}", ident(&m.name));
                self.write_fixed(
                    st,
                    &m.type_name,
                    &m.dims,
                    &v,
                    0,
                    "b",
                    &add("off", &o.to_string()),
                    &mut w,
                );
                o += self
                    .member_fixed(st, &m.type_name, &m.dims, 0)?
                    .unwrap_or(0);
            }
            for line in w.lines() {
                let _ = writeln!(out, "        {line}");
            }
            let _ = writeln!(out, "    }}");
        }
        let _ = writeln!(out, "}}\n");

        // LcmType.
        let min = self.min_size(st, 0)?;
        let _ = writeln!(
            out,
            "impl LcmType for {name} {{\n    const MIN_SIZE: usize = {min};"
        );
        let _ = writeln!(
            out,
            "    fn fingerprint() -> u64 {{\n        Self::FINGERPRINT\n    }}"
        );

        // encode_one
        let _ = writeln!(
            out,
            "    fn encode_one(&self, e: &mut Encoder) -> Result<(), EncodeError> {{"
        );
        let mut lens: BTreeMap<String, String> = BTreeMap::new();
        let mut body = String::new();
        for (l, users) in &derived {
            let lm = st
                .members
                .iter()
                .find(|m| &m.name == l)
                .ok_or("length member")?;
            let (lt, _) = prim(&lm.type_name).ok_or("length type")?;
            let first = ident(users[0]);
            let local = format!("len_{l}");
            let _ = writeln!(
                body,
                "let {local} = {lt}::try_from(self.{first}.len()).map_err(|_| EncodeError::LengthMismatch {{ field: \"{}\", len: self.{first}.len() }})?;",
                users[0]
            );
            for u in &users[1..] {
                let u_id = ident(u);
                let _ = writeln!(
                    body,
                    "if self.{u_id}.len() != self.{first}.len() {{ return Err(EncodeError::LengthMismatch {{ field: \"{u}\", len: self.{u_id}.len() }}); }}"
                );
            }
            lens.insert(l.clone(), local);
        }
        // Explicit length members used at the outermost dimension: check them up front.
        for m in &st.members {
            if let Some(Dim::Var(l)) = m.dims.first() {
                if !derived.contains_key(l) {
                    let _ = writeln!(
                        body,
                        "if usize::try_from(self.{}).ok() != Some(self.{}.len()) {{ return Err(EncodeError::LengthMismatch {{ field: \"{}\", len: self.{}.len() }}); }}",
                        ident(l),
                        ident(&m.name),
                        m.name,
                        ident(&m.name)
                    );
                }
            }
        }
        if fixed.is_some() {
            let _ = writeln!(
                body,
                "let mut b = [0u8; Self::ENCODED_SIZE];\nself.write_fixed(&mut b, 0);\ne.bytes(&b);"
            );
        }
        let mut i = 0;
        while fixed.is_none() && i < st.members.len() {
            // A run of fixed-size members: written into a stack array, appended at once.
            let mut run = String::new();
            let mut size = 0;
            while let Some(m) = st.members.get(i) {
                let Some(n) = self.member_fixed(st, &m.type_name, &m.dims, 0)? else {
                    break;
                };
                let v = match lens.get(&m.name) {
                    Some(local) => local.clone(),
                    None => format!("self.{}", ident(&m.name)),
                };
                self.write_fixed(
                    st,
                    &m.type_name,
                    &m.dims,
                    &v,
                    0,
                    "&mut b",
                    &size.to_string(),
                    &mut run,
                );
                size += n;
                i += 1;
            }
            if size > 0 {
                let _ = writeln!(
                    body,
                    "{{\nlet mut b = [0u8; {size}];\n{run}e.bytes(&b);\n}}"
                );
                continue;
            }
            let m = &st.members[i];
            let v = format!("self.{}", ident(&m.name));
            self.encode(st, &m.type_name, &m.dims, &v, &m.name, &lens, 0, &mut body)?;
            i += 1;
        }
        let _ = writeln!(body, "Ok(())");
        for line in body.lines() {
            let _ = writeln!(out, "        {line}");
        }
        let _ = writeln!(out, "    }}");

        // decode_one
        let _ = writeln!(
            out,
            "    fn decode_one(d: &mut Decoder<'_>) -> Result<Self, DecodeError> {{"
        );
        if let Some(size) = fixed {
            let _ = writeln!(
                out,
                "        let b = d.take_array::<{size}>()?;\n        Ok(Self::read_fixed(b, 0))\n    }}\n}}\n"
            );
            return Ok(());
        }
        let dlens = BTreeMap::new();
        let mut i = 0;
        while i < st.members.len() {
            // A run of fixed-size members: one bounds check, constant offsets.
            let mut j = i;
            let mut run = Vec::new();
            let mut size = 0;
            while let Some(m) = st.members.get(j) {
                match self.member_fixed(st, &m.type_name, &m.dims, 0)? {
                    Some(n) => {
                        run.push((m, size));
                        size += n;
                        j += 1;
                    }
                    None => break,
                }
            }
            if !run.is_empty() {
                let _ = writeln!(out, "        let b = d.take_array::<{size}>()?;");
                for (m, o) in run {
                    let r = self.read_fixed(st, &m.type_name, &m.dims, "b", &o.to_string());
                    let _ = writeln!(out, "        let m_{} = {r};", m.name);
                }
                i = j;
                continue;
            }
            let m = &st.members[i];
            let r = self.decode_general(st, &m.type_name, &m.dims, &m.name, &dlens, 0)?;
            let _ = writeln!(out, "        let m_{} = {r};", m.name);
            i += 1;
        }
        let list: Vec<String> = fields
            .iter()
            .map(|m| format!("{}: m_{}", ident(&m.name), m.name))
            .collect();
        let _ = writeln!(
            out,
            "        Ok({name} {{ {} }})\n    }}\n}}\n",
            list.join(", ")
        );
        Ok(())
    }
}

/// `off + n` as Rust source, without `+ 0` or `0 +`.
fn add(off: &str, n: &str) -> String {
    match (off, n) {
        (_, "0") => off.to_string(),
        ("0", _) => n.to_string(),
        _ => format!("{off} + {n}"),
    }
}

fn const_dim(n: &str) -> Result<usize, String> {
    n.parse::<usize>().map_err(|_| format!("bad dimension {n}"))
}

fn generate(schema: &Schema, docs: &Docs, sources: &[String]) -> Result<String, String> {
    let mut names = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for st in schema.structs() {
        let n = camel(&st.name);
        if !seen.insert(n.clone()) {
            return Err(format!("two structs map to the Rust name {n}"));
        }
        names.insert(st.full_name(), n);
    }
    let g = Gen { schema, names };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "// Generated by ground/lcm/build.rs from {}. Do not edit.\n",
        sources.join(", ")
    );
    let _ = writeln!(
        out,
        "/// Bytes `off..off + N` of `b` as an array; callers have bounds-checked `b` already,\n\
         /// so the fallback is never taken (and the optimizer removes it).\n\
         #[inline(always)]\n\
         fn rd<const N: usize>(b: &[u8], off: usize) -> [u8; N] {{\n\
         \x20   b.get(off..off + N).and_then(|s| s.try_into().ok()).unwrap_or([0; N])\n\
         }}\n"
    );
    let _ = writeln!(
        out,
        "/// Writes `v` at `off..off + N` of `b`; callers size `b` so that it always fits.\n\
         #[inline(always)]\n\
         fn wr<const N: usize>(b: &mut [u8], off: usize, v: [u8; N]) {{\n\
         \x20   if let Some(s) = b.get_mut(off..off + N) {{\n\
         \x20       s.copy_from_slice(&v);\n\
         \x20   }}\n\
         }}\n"
    );
    let _ = writeln!(
        out,
        "/// Fingerprint constants, one per type, named after the full LCM name.\npub mod fingerprints {{"
    );
    for st in schema.structs() {
        let full = st.full_name();
        let fp = schema.fingerprint(&full).unwrap_or(0);
        let konst = full.replace('.', "_").to_uppercase();
        let _ = writeln!(
            out,
            "    /// Fingerprint of `{full}`.\n    pub const {konst}: u64 = {fp:#018x};"
        );
    }
    let _ = writeln!(out, "}}\n");
    for st in schema.structs() {
        g.gen_struct(st, docs, &mut out)?;
    }
    Ok(out)
}

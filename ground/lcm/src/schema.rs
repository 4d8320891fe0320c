//! `.lcm` schema files: a parser for LCM's type language and the fingerprint computation
//! lcm-gen performs on it.
//!
//! The fingerprint of a struct is computed from its structure exactly as lcm-gen does:
//! a base hash over member names, primitive type names and dimensions (the struct's own
//! name is not included), then a recursive step that adds the fingerprints of compound
//! members and rotates the sum left by one bit. [`Schema::fingerprint`] returns the value
//! that starts every encoded message of that type.
//!
//! Supported: `package`, `struct` with primitive, nested-struct and array members (fixed
//! or variable dimensions, any number), `const` declarations, `//` and `/* */` comments.
//! Not supported: `enum` (deprecated in LCM).

use std::collections::BTreeMap;

/// The LCM primitive type names.
pub const PRIMITIVES: [&str; 9] = [
    "int8_t", "int16_t", "int32_t", "int64_t", "byte", "float", "double", "string", "boolean",
];

/// True if `name` is an LCM primitive type.
pub fn is_primitive(name: &str) -> bool {
    PRIMITIVES.contains(&name)
}

/// One array dimension of a member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// A fixed size, as written (`double q[7]`).
    Const(String),
    /// A size given by an earlier integer member of the struct (`byte data[len]`).
    Var(String),
}

impl Dim {
    /// The text of the dimension (the number or the member name).
    pub fn size(&self) -> &str {
        match self {
            Dim::Const(s) | Dim::Var(s) => s,
        }
    }
    /// lcm-gen's dimension mode: 0 for constant, 1 for variable.
    pub fn mode(&self) -> u8 {
        match self {
            Dim::Const(_) => 0,
            Dim::Var(_) => 1,
        }
    }
}

/// One member of a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// The member's name.
    pub name: String,
    /// Its type: a primitive name or a struct name (as written, maybe package-qualified).
    pub type_name: String,
    /// Its dimensions, outermost first; empty for a scalar.
    pub dims: Vec<Dim>,
}

/// A `const` declaration in a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Its type (a primitive).
    pub type_name: String,
    /// Its name.
    pub name: String,
    /// Its value, as written.
    pub value: String,
}

/// One struct of a schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Struct {
    /// The package (maybe empty).
    pub package: String,
    /// The struct's short name.
    pub name: String,
    /// Its members in declaration order.
    pub members: Vec<Member>,
    /// Its constants.
    pub constants: Vec<Constant>,
}

impl Struct {
    /// The package-qualified name (`package.name`, or `name` without a package).
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }

    /// lcm-gen's base hash of this struct (before the recursive step).
    pub fn base_hash(&self) -> u64 {
        let mut v: i64 = 0x1234_5678;
        for m in &self.members {
            v = hash_string(v, &m.name);
            if is_primitive(&m.type_name) {
                v = hash_string(v, &m.type_name);
            }
            v = hash_update(v, m.dims.len() as u8);
            for d in &m.dims {
                v = hash_update(v, d.mode());
                v = hash_string(v, d.size());
            }
        }
        v as u64
    }
}

// lcm-gen's `hash_update`: v = ((v << 8) ^ (v >> 55)) + c on a signed 64-bit value
// (so the right shift is arithmetic) with a signed `char` c.
fn hash_update(v: i64, c: u8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c as i8))
}

fn hash_string(mut v: i64, s: &str) -> i64 {
    // lcm-gen passes strlen(s) through a `char`: the length is truncated to 8 bits.
    v = hash_update(v, s.len() as u8);
    for &b in s.as_bytes() {
        v = hash_update(v, b);
    }
    v
}

/// A parse or resolution error, with the 1-based line where it was found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("schema line {line}: {msg}")]
pub struct SchemaError {
    /// The line (1-based; 0 when not tied to a line).
    pub line: usize,
    /// What is wrong.
    pub msg: String,
}

/// A parsed `.lcm` file (or several): its structs by full name.
#[derive(Debug, Clone, Default)]
pub struct Schema {
    structs: BTreeMap<String, Struct>,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Sym(char),
}

fn tokenize(src: &str) -> Result<Vec<(Tok, usize)>, SchemaError> {
    let b = src.as_bytes();
    let mut i = 0;
    let mut line = 1;
    let mut out = Vec::new();
    while i < b.len() {
        let c = b[i];
        if c == b'\n' {
            line += 1;
            i += 1;
        } else if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            loop {
                if i + 1 >= b.len() {
                    return Err(SchemaError {
                        line,
                        msg: "unterminated comment".into(),
                    });
                }
                if b[i] == b'*' && b[i + 1] == b'/' {
                    i += 2;
                    break;
                }
                if b[i] == b'\n' {
                    line += 1;
                }
                i += 1;
            }
        } else if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' || c == b'-' || c == b'+' {
            let start = i;
            while i < b.len()
                && (b[i].is_ascii_alphanumeric()
                    || b[i] == b'_'
                    || b[i] == b'.'
                    || ((b[i] == b'-' || b[i] == b'+') && i == start))
            {
                i += 1;
            }
            out.push((Tok::Ident(src[start..i].to_string()), line));
        } else if matches!(c, b'{' | b'}' | b'[' | b']' | b';' | b'=' | b',') {
            out.push((Tok::Sym(c as char), line));
            i += 1;
        } else {
            return Err(SchemaError {
                line,
                msg: format!("unexpected character {:?}", c as char),
            });
        }
    }
    Ok(out)
}

struct Parser {
    toks: Vec<(Tok, usize)>,
    pos: usize,
}

impl Parser {
    fn line(&self) -> usize {
        self.toks
            .get(self.pos)
            .or(self.toks.last())
            .map_or(0, |t| t.1)
    }
    fn err<T>(&self, msg: impl Into<String>) -> Result<T, SchemaError> {
        Err(SchemaError {
            line: self.line(),
            msg: msg.into(),
        })
    }
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|t| &t.0)
    }
    fn ident(&mut self) -> Result<String, SchemaError> {
        match self.peek() {
            Some(Tok::Ident(s)) => {
                let s = s.clone();
                self.pos += 1;
                Ok(s)
            }
            other => self.err(format!("expected a name, found {other:?}")),
        }
    }
    fn sym(&mut self, c: char) -> Result<(), SchemaError> {
        match self.peek() {
            Some(Tok::Sym(s)) if *s == c => {
                self.pos += 1;
                Ok(())
            }
            other => self.err(format!("expected '{c}', found {other:?}")),
        }
    }
    fn is_sym(&self, c: char) -> bool {
        matches!(self.peek(), Some(Tok::Sym(s)) if *s == c)
    }
}

fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl Schema {
    /// Parses one `.lcm` source text. Structs are checked: names valid and unique,
    /// variable dimensions refer to an earlier integer member, member types known
    /// (primitive or a struct of this schema).
    pub fn parse(src: &str) -> Result<Schema, SchemaError> {
        let mut s = Schema::default();
        s.add(src)?;
        Ok(s)
    }

    /// Adds the structs of another `.lcm` source text to this schema.
    pub fn add(&mut self, src: &str) -> Result<(), SchemaError> {
        let mut p = Parser {
            toks: tokenize(src)?,
            pos: 0,
        };
        let mut package = String::new();
        let mut added = Vec::new();
        while p.peek().is_some() {
            let kw = p.ident()?;
            match kw.as_str() {
                "package" => {
                    package = p.ident()?;
                    if !package.split('.').all(valid_name) {
                        return p.err(format!("bad package name {package}"));
                    }
                    p.sym(';')?;
                }
                "struct" => {
                    let st = parse_struct(&mut p, &package)?;
                    let full = st.full_name();
                    if self.structs.contains_key(&full) {
                        return p.err(format!("struct {full} defined twice"));
                    }
                    added.push(full.clone());
                    self.structs.insert(full, st);
                }
                "enum" => return p.err("enums are not supported"),
                other => return p.err(format!("expected 'package' or 'struct', found {other}")),
            }
        }
        for name in &added {
            if let Some(st) = self.structs.get(name) {
                for m in &st.members {
                    if !is_primitive(&m.type_name) && self.resolve(st, &m.type_name).is_none() {
                        return Err(SchemaError {
                            line: 0,
                            msg: format!("{name}.{}: unknown type {}", m.name, m.type_name),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The struct with this full name (`package.name`), if any.
    pub fn get(&self, full_name: &str) -> Option<&Struct> {
        self.structs.get(full_name)
    }

    /// All structs, by full name.
    pub fn structs(&self) -> impl Iterator<Item = &Struct> {
        self.structs.values()
    }

    fn resolve(&self, from: &Struct, type_name: &str) -> Option<&Struct> {
        if type_name.contains('.') || from.package.is_empty() {
            self.structs.get(type_name)
        } else {
            self.structs.get(&format!("{}.{}", from.package, type_name))
        }
    }

    /// The fingerprint lcm-gen gives the struct `full_name`: the 64-bit value that starts
    /// every encoded message of that type. `None` if there is no such struct.
    pub fn fingerprint(&self, full_name: &str) -> Option<u64> {
        let st = self.structs.get(full_name)?;
        let mut parents = Vec::new();
        Some(self.hash_recursive(st, &mut parents))
    }

    fn hash_recursive<'a>(&'a self, st: &'a Struct, parents: &mut Vec<&'a str>) -> u64 {
        let full = st.full_name();
        if parents.iter().any(|p| *p == full) {
            return 0;
        }
        // `parents` holds borrowed names; keep the owned one alive via the struct map key.
        let key = match self.structs.get_key_value(&full) {
            Some((k, _)) => k.as_str(),
            None => return 0,
        };
        parents.push(key);
        let mut hash = st.base_hash();
        for m in &st.members {
            if !is_primitive(&m.type_name) {
                if let Some(child) = self.resolve(st, &m.type_name) {
                    hash = hash.wrapping_add(self.hash_recursive(child, parents));
                }
            }
        }
        parents.pop();
        hash.rotate_left(1)
    }
}

fn parse_struct(p: &mut Parser, package: &str) -> Result<Struct, SchemaError> {
    let name = p.ident()?;
    if !valid_name(&name) {
        return p.err(format!("bad struct name {name}"));
    }
    p.sym('{')?;
    let mut members: Vec<Member> = Vec::new();
    let mut constants = Vec::new();
    while !p.is_sym('}') {
        let first = p.ident()?;
        if first == "const" {
            let type_name = p.ident()?;
            if !is_primitive(&type_name) || type_name == "string" || type_name == "boolean" {
                return p.err(format!("bad constant type {type_name}"));
            }
            loop {
                let cname = p.ident()?;
                p.sym('=')?;
                let value = p.ident()?;
                constants.push(Constant {
                    type_name: type_name.clone(),
                    name: cname,
                    value,
                });
                if p.is_sym(',') {
                    p.sym(',')?;
                } else {
                    break;
                }
            }
            p.sym(';')?;
            continue;
        }
        let type_name = first;
        loop {
            let mname = p.ident()?;
            if !valid_name(&mname) {
                return p.err(format!("bad member name {mname}"));
            }
            if members.iter().any(|m| m.name == mname) {
                return p.err(format!("member {mname} declared twice"));
            }
            let mut dims = Vec::new();
            while p.is_sym('[') {
                p.sym('[')?;
                let size = p.ident()?;
                p.sym(']')?;
                if size.bytes().all(|c| c.is_ascii_digit()) {
                    dims.push(Dim::Const(size));
                } else {
                    let ok = members.iter().any(|m| {
                        m.name == size
                            && m.dims.is_empty()
                            && matches!(
                                m.type_name.as_str(),
                                "int8_t" | "int16_t" | "int32_t" | "int64_t" | "byte"
                            )
                    });
                    if !ok {
                        return p.err(format!(
                            "dimension {size} of {mname} is not an earlier integer member"
                        ));
                    }
                    dims.push(Dim::Var(size));
                }
            }
            members.push(Member {
                name: mname,
                type_name: type_name.clone(),
                dims,
            });
            if p.is_sym(',') {
                p.sym(',')?;
            } else {
                break;
            }
        }
        p.sym(';')?;
    }
    p.sym('}')?;
    Ok(Struct {
        package: package.to_string(),
        name,
        members,
        constants,
    })
}

/// The schema of the ground link's types (`lcmtypes/ground.lcm`), embedded at build time.
pub const GROUND_LCM: &str = include_str!("../lcmtypes/ground.lcm");

#[cfg(test)]
mod tests {
    use super::*;

    // Values printed by the reference lcm-gen 1.5.3 for lcmtypes/ground.lcm:
    // `lcm-gen -d ground.lcm` gives the base hashes, and the Python classes generated by
    // `lcm-gen --python` give the fingerprints (`_get_packed_fingerprint()`). The interop
    // test `fingerprint_matches_reference_lcm_gen` recomputes them with the real tool.
    const REF: [(&str, u64, u64); 3] = [
        (
            "ground.packet_t",
            0xe91a_aea1_bbc7_0a0f,
            0xd235_5d43_778e_141f,
        ),
        (
            "ground.vec3_t",
            0x573f_2fdd_2f76_508f,
            0xae7e_5fba_5eec_a11e,
        ),
        (
            "ground.telemetry_t",
            0xfc16_7417_1f5e_863a,
            0x0f23_268c_7848_d328,
        ),
    ];

    #[test]
    fn ground_fingerprints_equal_lcm_gen() {
        let s = Schema::parse(GROUND_LCM).unwrap();
        for (name, base, fp) in REF {
            assert_eq!(s.get(name).unwrap().base_hash(), base, "{name} base hash");
            assert_eq!(s.fingerprint(name), Some(fp), "{name} fingerprint");
        }
    }

    #[test]
    fn struct_name_does_not_change_fingerprint_but_member_names_do() {
        let a = Schema::parse("struct a { int32_t x; }").unwrap();
        let b = Schema::parse("struct b { int32_t x; }").unwrap();
        let c = Schema::parse("struct a { int32_t y; }").unwrap();
        let d = Schema::parse("struct a { int64_t x; }").unwrap();
        assert_eq!(a.fingerprint("a"), b.fingerprint("b"));
        assert_ne!(a.fingerprint("a"), c.fingerprint("a"));
        assert_ne!(a.fingerprint("a"), d.fingerprint("a"));
    }

    #[test]
    fn recursive_type_terminates() {
        // A struct may not contain itself by value, but the hash recursion guard must
        // still stop on cycles; a variable-length array of itself is legal LCM.
        let s = Schema::parse("struct n { int32_t k; n kids[k]; }").unwrap();
        assert!(s.fingerprint("n").is_some());
    }

    #[test]
    fn errors_name_the_line() {
        let e = Schema::parse("struct a {\n int32_t x;\n double q[len];\n}").unwrap_err();
        assert_eq!(e.line, 3);
        let e = Schema::parse("struct a { foo_t x; }").unwrap_err();
        assert!(e.msg.contains("unknown type"), "{e}");
        assert!(Schema::parse("struct a { int32_t x; ").is_err());
        assert!(Schema::parse("/* open").is_err());
    }

    #[test]
    fn constants_and_multi_declarations_parse() {
        let s = Schema::parse(
            "package p; struct s { const int32_t A = 1, B = -2; double x, y; int8_t m[2][3]; }",
        )
        .unwrap();
        let st = s.get("p.s").unwrap();
        assert_eq!(st.constants.len(), 2);
        assert_eq!(st.constants[1].value, "-2");
        assert_eq!(st.members.len(), 3);
        assert_eq!(
            st.members[2].dims,
            vec![Dim::Const("2".into()), Dim::Const("3".into())]
        );
    }
}

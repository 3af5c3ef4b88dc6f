//! Generates the Rust message types from ROS 2 `.msg` files.
//!
//! Sources:
//! * `../../msgs/msg/*.msg`: our interface package `granular_msgs`, the single
//!   source of truth shared with the colcon/rosidl build used by rclpy;
//!   generated into module `msg`.
//! * `../../msgs/srv/*.srv`: its services, generated into module `srv`: for
//!   `X.srv` the structs `XRequest` and `XResponse` and a marker `X`
//!   implementing `crate::RosService`.
//! * `vendor/<package>/msg/*.msg`: standard ROS 2 messages copied verbatim from
//!   the ROS 2 Kilted wheels (builtin_interfaces, std_msgs, rosgraph_msgs,
//!   diagnostic_msgs); each generated into a module named after its package.
//!
//! Each message becomes a `#[derive(Serialize, Deserialize)]` struct whose
//! fields are in `.msg` order (serde's struct serialization is then exactly the
//! CDR layout rosidl uses), with the `.msg` comments as rustdoc, constants as
//! associated consts, and impls of `ros2_client::Message` and
//! `crate::RosMessage` (ROS package and type name, `.msg` text).
//!
//! Supported subset of the ROS 2 message IDL: all primitive types but
//! `wstring`; `string<=N`; unbounded (`T[]`), bounded (`T[<=N]`) and fixed
//! (`T[N]`, N <= 32, serde's limit) arrays; nested types `pkg/Type` or `Type`
//! (same package); constants of primitive and string types. Field default
//! values are rejected (the generated `Default` would ignore them).
//! Anything unsupported fails the build with the file and line.
//!
//! Why not an existing crate: `roslibrust_codegen` (the maintained pure-Rust
//! .msg code generator) generates types for roslibrust's own traits and time
//! types, is meant to be used through `roslibrust`, and pulls in a
//! syn/quote/proc-macro stack; mapping its output onto ros2-client would need a
//! wrapper per type anyway. The subset above is small enough to parse here.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

/// A ROS package whose `msg/` directory is generated into one Rust module.
struct Package {
    name: String,
    module: String,
    dir: PathBuf,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Prim {
    Bool,
    Byte,
    Char,
    F32,
    F64,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
}

impl Prim {
    fn parse(s: &str) -> Option<Prim> {
        Some(match s {
            "bool" => Prim::Bool,
            "byte" => Prim::Byte,
            "char" => Prim::Char,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            "int8" => Prim::I8,
            "uint8" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            _ => return None,
        })
    }

    fn rust(self) -> &'static str {
        match self {
            Prim::Bool => "bool",
            Prim::Byte | Prim::Char | Prim::U8 => "u8",
            Prim::F32 => "f32",
            Prim::F64 => "f64",
            Prim::I8 => "i8",
            Prim::I16 => "i16",
            Prim::U16 => "u16",
            Prim::I32 => "i32",
            Prim::U32 => "u32",
            Prim::I64 => "i64",
            Prim::U64 => "u64",
        }
    }
}

#[derive(Clone, Debug)]
enum Base {
    Prim(Prim),
    /// `string` or `string<=N` (the bound is not enforced on the Rust side).
    Str,
    /// A nested message: (package, type).
    Named(String, String),
}

#[derive(Clone, Copy, Debug)]
enum Array {
    None,
    /// `T[]`
    Unbounded,
    /// `T[<=N]`: same wire format as `T[]`; the bound is not enforced.
    Bounded(usize),
    /// `T[N]`: no length on the wire.
    Fixed(usize),
}

struct Field {
    name: String,
    base: Base,
    array: Array,
    ros_type: String,
    doc: Vec<String>,
}

struct Constant {
    name: String,
    base: Base,
    value: String,
    doc: Vec<String>,
}

struct Message {
    package: String,
    name: String,
    doc: Vec<String>,
    fields: Vec<Field>,
    constants: Vec<Constant>,
    text: String,
}

/// A ROS 2 service: its request and response messages.
struct Service {
    package: String,
    name: String,
    request: Message,
    response: Message,
    text: String,
}

type Result<T> = std::result::Result<T, String>;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let msgs_dir = manifest.join("../../msgs/msg");
    let srv_dir = manifest.join("../../msgs/srv");
    let vendor = manifest.join("vendor");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={}", msgs_dir.display());
    println!("cargo:rerun-if-changed={}", srv_dir.display());
    println!("cargo:rerun-if-changed={}", vendor.display());

    let mut packages = vec![Package {
        name: "granular_msgs".into(),
        module: "msg".into(),
        dir: msgs_dir,
    }];
    for name in [
        "builtin_interfaces",
        "std_msgs",
        "rosgraph_msgs",
        "diagnostic_msgs",
    ] {
        packages.push(Package {
            name: name.into(),
            module: name.into(),
            dir: vendor.join(name).join("msg"),
        });
    }

    match generate(&packages, &srv_dir) {
        Ok(code) => {
            let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("generated.rs");
            fs::write(&out, code).unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
        }
        Err(e) => {
            // A readable error instead of a panic backtrace.
            eprintln!("granular-msgs build.rs: {e}");
            std::process::exit(1);
        }
    }
}

fn generate(packages: &[Package], srv_dir: &Path) -> Result<String> {
    // Parse everything first so that nested types can be checked.
    let mut parsed: Vec<(&Package, Vec<Message>)> = Vec::new();
    let mut known: BTreeMap<(String, String), String> = BTreeMap::new();
    for pkg in packages {
        let mut files: Vec<PathBuf> = fs::read_dir(&pkg.dir)
            .map_err(|e| format!("reading {}: {e}", pkg.dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "msg"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(format!("no .msg files in {}", pkg.dir.display()));
        }
        let mut msgs = Vec::new();
        for f in &files {
            let m = parse_file(&pkg.name, f)?;
            known.insert(
                (m.package.clone(), m.name.clone()),
                format!("crate::{}::{}", pkg.module, m.name),
            );
            msgs.push(m);
        }
        parsed.push((pkg, msgs));
    }

    let by_name: BTreeMap<(String, String), &Message> = parsed
        .iter()
        .flat_map(|(_, msgs)| msgs.iter())
        .map(|m| ((m.package.clone(), m.name.clone()), m))
        .collect();

    let mut out = String::new();
    writeln!(
        out,
        "// @generated by nodes/granular_msgs/build.rs. Do not edit."
    )
    .unwrap();
    for (pkg, msgs) in &parsed {
        writeln!(out, "\n/// Messages of the ROS 2 package `{}`.", pkg.name).unwrap();
        writeln!(out, "pub mod {} {{", pkg.module).unwrap();
        writeln!(
            out,
            "    /// ROS names (`package/msg/Type`) of all messages in this module.\n    \
             pub const TYPE_NAMES: &[&str] = &[{}];",
            msgs.iter()
                .map(|m| format!("{:?}", format!("{}/msg/{}", m.package, m.name)))
                .collect::<Vec<_>>()
                .join(", ")
        )
        .unwrap();
        for m in msgs {
            let full = full_definition(m, &by_name)?;
            emit_message(&mut out, m, &known, is_copy(m, &by_name), Some(&full))?;
        }
        writeln!(out, "}}").unwrap();
    }

    // Services of granular_msgs (msgs/srv/*.srv), module `srv`.
    let mut files: Vec<PathBuf> = fs::read_dir(srv_dir)
        .map_err(|e| format!("reading {}: {e}", srv_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "srv"))
        .collect();
    files.sort();
    let services = files
        .iter()
        .map(|f| parse_service("granular_msgs", f))
        .collect::<Result<Vec<_>>>()?;
    writeln!(out, "\n/// Services of the ROS 2 package `granular_msgs`.").unwrap();
    writeln!(out, "pub mod srv {{").unwrap();
    writeln!(
        out,
        "    /// ROS names (`package/srv/Type`) of all services in this module.\n    \
         pub const TYPE_NAMES: &[&str] = &[{}];",
        services
            .iter()
            .map(|s| format!("{:?}", format!("{}/srv/{}", s.package, s.name)))
            .collect::<Vec<_>>()
            .join(", ")
    )
    .unwrap();
    for s in &services {
        emit_service(&mut out, s, &known, &by_name)?;
    }
    writeln!(out, "}}").unwrap();
    Ok(out)
}

/// A service's request and response structs and a marker type implementing
/// `crate::RosService`.
fn emit_service(
    out: &mut String,
    s: &Service,
    known: &BTreeMap<(String, String), String>,
    by_name: &BTreeMap<(String, String), &Message>,
) -> Result<()> {
    for m in [&s.request, &s.response] {
        emit_message(out, m, known, is_copy(m, by_name), None)?;
    }
    writeln!(out).unwrap();
    doc_lines(out, "    ", &s.request.doc);
    if !s.request.doc.is_empty() {
        writeln!(out, "    ///").unwrap();
    }
    writeln!(
        out,
        "    /// ROS 2 service `{}/srv/{}`: [`{}`] answered by [`{}`].",
        s.package, s.name, s.request.name, s.response.name
    )
    .unwrap();
    writeln!(out, "    #[derive(Debug, Clone, Copy, PartialEq, Default)]").unwrap();
    writeln!(out, "    pub struct {};", s.name).unwrap();
    writeln!(out, "\n    impl crate::RosService for {} {{", s.name).unwrap();
    writeln!(out, "        type Request = {};", s.request.name).unwrap();
    writeln!(out, "        type Response = {};", s.response.name).unwrap();
    writeln!(
        out,
        "        const PACKAGE: &'static str = {:?};",
        s.package
    )
    .unwrap();
    writeln!(out, "        const NAME: &'static str = {:?};", s.name).unwrap();
    writeln!(
        out,
        "        const DEFINITION: &'static str = {:?};",
        s.text
    )
    .unwrap();
    writeln!(out, "    }}").unwrap();
    Ok(())
}

fn parse_file(package: &str, path: &Path) -> Result<Message> {
    let name = interface_name(path)?;
    let text = fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    parse_text(package, name, &text, path, 0)
}

/// The CamelCase type name of an interface file (its stem).
fn interface_name(path: &Path) -> Result<String> {
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| format!("bad file name {}", path.display()))?
        .to_string();
    if !name.chars().next().is_some_and(|c| c.is_ascii_uppercase())
        || !name.chars().all(|c| c.is_ascii_alphanumeric())
    {
        return Err(format!(
            "{}: interface names must be CamelCase",
            path.display()
        ));
    }
    Ok(name)
}

/// A `.srv` file: request and response, separated by a line `---`, each
/// parsed as a message (`NameRequest`, `NameResponse`).
fn parse_service(package: &str, path: &Path) -> Result<Service> {
    let name = interface_name(path)?;
    let text = fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    let lines: Vec<&str> = text.lines().collect();
    let sep = lines
        .iter()
        .position(|l| l.trim() == "---")
        .ok_or_else(|| {
            format!(
                "{}: no `---` line between request and response",
                path.display()
            )
        })?;
    let request = lines[..sep].join("\n") + "\n";
    let response = lines[sep + 1..].join("\n") + "\n";
    Ok(Service {
        request: parse_text(package, format!("{name}Request"), &request, path, 0)?,
        response: parse_text(package, format!("{name}Response"), &response, path, sep + 1)?,
        name,
        package: package.to_string(),
        text,
    })
}

/// Parses message text; `first_line` is the 0-based line of `text` in `path`
/// (for error locations).
fn parse_text(
    package: &str,
    name: String,
    text: &str,
    path: &Path,
    first_line: usize,
) -> Result<Message> {
    let mut msg = Message {
        package: package.to_string(),
        name,
        doc: Vec::new(),
        fields: Vec::new(),
        constants: Vec::new(),
        text: text.to_string(),
    };
    // Comments before the first blank line at the top of the file document the
    // message; later comment blocks document the field or constant below them.
    let mut in_header = true;
    let mut pending: Vec<String> = Vec::new();
    for (lineno, raw) in text.lines().enumerate() {
        let at = || format!("{}:{}", path.display(), first_line + lineno + 1);
        let line = raw.trim();
        if line.is_empty() {
            if in_header && !pending.is_empty() {
                msg.doc.append(&mut pending);
                in_header = false;
            }
            pending.clear();
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            pending.push(c.strip_prefix(' ').unwrap_or(c).trim_end().to_string());
            continue;
        }
        in_header = false;
        let (ty, rest) = split_first_token(line);
        let rest = rest.trim_start();
        let (base, array) = parse_type(package, ty).map_err(|e| format!("{}: {e}", at()))?;
        let mut doc = std::mem::take(&mut pending);
        // A constant is `TYPE NAME=VALUE`; '=' must come before any comment.
        let eq = rest.find('=');
        let hash = rest.find('#');
        if let Some(eq) = eq.filter(|&eq| hash.is_none_or(|h| eq < h)) {
            let cname = rest[..eq].trim().to_string();
            let mut value = rest[eq + 1..].trim().to_string();
            if !matches!(array, Array::None) || matches!(base, Base::Named(..)) {
                return Err(format!("{}: constants must have a primitive type", at()));
            }
            if !matches!(base, Base::Str) {
                // Only string constants run to the end of the line.
                if let Some(h) = value.find('#') {
                    doc.push(value[h + 1..].trim().to_string());
                    value = value[..h].trim().to_string();
                }
            }
            if !is_constant_name(&cname) {
                return Err(format!("{}: bad constant name {cname:?}", at()));
            }
            msg.constants.push(Constant {
                name: cname,
                base,
                value,
                doc,
            });
        } else {
            let (body, trailing) = match hash {
                Some(h) => (&rest[..h], Some(rest[h + 1..].trim())),
                None => (rest, None),
            };
            let mut parts = body.split_whitespace();
            let fname = parts
                .next()
                .ok_or_else(|| format!("{}: missing field name", at()))?
                .to_string();
            if parts.next().is_some() {
                return Err(format!(
                    "{}: field default values are not supported by granular-msgs",
                    at()
                ));
            }
            if !is_field_name(&fname) {
                return Err(format!("{}: bad field name {fname:?}", at()));
            }
            if let Some(t) = trailing.filter(|t| !t.is_empty()) {
                doc.push(t.to_string());
            }
            msg.fields.push(Field {
                name: fname,
                base,
                array,
                ros_type: ty.to_string(),
                doc,
            });
        }
    }
    if in_header && !pending.is_empty() {
        msg.doc.append(&mut pending);
    }
    Ok(msg)
}

fn split_first_token(s: &str) -> (&str, &str) {
    match s.find(char::is_whitespace) {
        Some(i) => (&s[..i], &s[i..]),
        None => (s, ""),
    }
}

fn is_field_name(s: &str) -> bool {
    // rosidl: ^(?!.*__)(?!.*_$)[a-z][a-z0-9_]*$
    s.starts_with(|c: char| c.is_ascii_lowercase())
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.contains("__")
        && !s.ends_with('_')
}

fn is_constant_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_uppercase())
        && s.chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
        && !s.contains("__")
        && !s.ends_with('_')
}

fn parse_type(package: &str, ty: &str) -> Result<(Base, Array)> {
    let (base_str, array) = match ty.strip_suffix(']') {
        Some(t) => {
            let open = t
                .rfind('[')
                .ok_or_else(|| format!("bad array type {ty:?}"))?;
            let inner = &t[open + 1..];
            let array = if inner.is_empty() {
                Array::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                Array::Bounded(n.parse().map_err(|_| format!("bad bound in {ty:?}"))?)
            } else {
                let n: usize = inner.parse().map_err(|_| format!("bad size in {ty:?}"))?;
                if n == 0 || n > 32 {
                    return Err(format!(
                        "fixed array size {n} in {ty:?}: only 1..=32 are supported (serde)"
                    ));
                }
                Array::Fixed(n)
            };
            (&t[..open], array)
        }
        None => (ty, Array::None),
    };
    let base = if let Some(p) = Prim::parse(base_str) {
        Base::Prim(p)
    } else if base_str == "string" || base_str.starts_with("string<=") {
        Base::Str
    } else if base_str.starts_with("wstring") {
        return Err("wstring is not supported by granular-msgs".into());
    } else if let Some((p, t)) = base_str.split_once('/') {
        Base::Named(p.to_string(), t.to_string())
    } else if base_str.starts_with(|c: char| c.is_ascii_uppercase()) {
        Base::Named(package.to_string(), base_str.to_string())
    } else {
        return Err(format!("unknown type {base_str:?}"));
    };
    Ok((base, array))
}

const RUST_KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

fn rust_ident(name: &str) -> String {
    if RUST_KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

fn rust_base(base: &Base, known: &BTreeMap<(String, String), String>) -> Result<String> {
    Ok(match base {
        Base::Prim(p) => p.rust().to_string(),
        Base::Str => "::std::string::String".to_string(),
        Base::Named(p, t) => known
            .get(&(p.clone(), t.clone()))
            .cloned()
            .ok_or_else(|| format!("unknown message type {p}/{t} (not generated by this crate)"))?,
    })
}

fn doc_lines(out: &mut String, indent: &str, doc: &[String]) {
    for l in doc {
        if l.is_empty() {
            writeln!(out, "{indent}///").unwrap();
        } else {
            // Comments are plain text, not markdown: keep "[L]" from becoming a
            // link and "n*dim ... k*dim" from becoming emphasis.
            let l = l
                .replace('\\', "\\\\")
                .replace('[', "\\[")
                .replace(']', "\\]")
                .replace('*', "\\*");
            writeln!(out, "{indent}/// {}", autolink(&l)).unwrap();
        }
    }
}

/// Wraps bare URLs in `<...>` so that rustdoc renders them as links.
fn autolink(line: &str) -> String {
    line.split(' ')
        .map(|w| {
            if w.starts_with("http://") || w.starts_with("https://") {
                let url = w.trim_end_matches(['.', ',', ';', ')']);
                format!("<{url}>{}", &w[url.len()..])
            } else {
                w.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

fn constant_value(c: &Constant) -> Result<(String, String)> {
    let v = c.value.as_str();
    let bad = || format!("constant {}: bad value {v:?}", c.name);
    Ok(match &c.base {
        Base::Str => {
            let s = if v.len() >= 2
                && ((v.starts_with('"') && v.ends_with('"'))
                    || (v.starts_with('\'') && v.ends_with('\'')))
            {
                &v[1..v.len() - 1]
            } else {
                v
            };
            ("&str".to_string(), format!("{s:?}"))
        }
        Base::Prim(Prim::Bool) => {
            let b = match v.to_ascii_lowercase().as_str() {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return Err(bad()),
            };
            ("bool".to_string(), b.to_string())
        }
        Base::Prim(p @ (Prim::F32 | Prim::F64)) => {
            let f: f64 = v.parse().map_err(|_| bad())?;
            (p.rust().to_string(), format!("{f:?}"))
        }
        Base::Prim(p) => {
            let i: i128 = v.parse().map_err(|_| bad())?;
            let (lo, hi): (i128, i128) = match p {
                Prim::I8 => (i8::MIN.into(), i8::MAX.into()),
                Prim::Byte | Prim::Char | Prim::U8 => (0, u8::MAX.into()),
                Prim::I16 => (i16::MIN.into(), i16::MAX.into()),
                Prim::U16 => (0, u16::MAX.into()),
                Prim::I32 => (i32::MIN.into(), i32::MAX.into()),
                Prim::U32 => (0, u32::MAX.into()),
                Prim::I64 => (i64::MIN.into(), i64::MAX.into()),
                Prim::U64 => (0, u64::MAX.into()),
                _ => unreachable!(),
            };
            if i < lo || i > hi {
                return Err(format!("constant {}: {v} out of range", c.name));
            }
            (p.rust().to_string(), i.to_string())
        }
        Base::Named(..) => return Err(bad()),
    })
}

/// Whether the struct can derive `Copy`: no strings, no sequences, and only
/// `Copy` nested types (e.g. `builtin_interfaces/Time`, `rosgraph_msgs/Clock`).
fn is_copy(m: &Message, by_name: &BTreeMap<(String, String), &Message>) -> bool {
    m.fields.iter().all(|f| {
        matches!(f.array, Array::None | Array::Fixed(_))
            && match &f.base {
                Base::Prim(_) => true,
                Base::Str => false,
                Base::Named(p, t) => by_name
                    .get(&(p.clone(), t.clone()))
                    .is_some_and(|n| is_copy(n, by_name)),
            }
    })
}

/// The `.msg` text of `m` followed by that of every type it depends on,
/// directly or not (depth first, each once), each after a line of 80 `=` and
/// `MSG: package/Type`: the self-contained definition rosbag2 stores as an
/// MCAP schema of encoding `ros2msg`.
fn full_definition(m: &Message, by_name: &BTreeMap<(String, String), &Message>) -> Result<String> {
    fn deps<'a>(
        m: &Message,
        by_name: &BTreeMap<(String, String), &'a Message>,
        seen: &mut Vec<&'a Message>,
    ) -> Result<()> {
        for f in &m.fields {
            if let Base::Named(p, t) = &f.base {
                let d = by_name
                    .get(&(p.clone(), t.clone()))
                    .ok_or_else(|| format!("{}/msg/{}: unknown type {p}/{t}", m.package, m.name))?;
                if !seen.iter().any(|s| std::ptr::eq(*s, *d)) {
                    seen.push(d);
                    deps(d, by_name, seen)?;
                }
            }
        }
        Ok(())
    }
    let mut seen = Vec::new();
    deps(m, by_name, &mut seen)?;
    let mut text = m.text.trim_end().to_string();
    for d in seen {
        write!(
            text,
            "\n{}\nMSG: {}/{}\n{}",
            "=".repeat(80),
            d.package,
            d.name,
            d.text.trim_end()
        )
        .unwrap();
    }
    text.push('\n');
    Ok(text)
}

fn emit_message(
    out: &mut String,
    m: &Message,
    known: &BTreeMap<(String, String), String>,
    copy: bool,
    full_definition: Option<&str>,
) -> Result<()> {
    let ctx = |e: String| format!("{}/{}: {e}", m.package, m.name);
    writeln!(out).unwrap();
    doc_lines(out, "    ", &m.doc);
    if !m.doc.is_empty() {
        writeln!(out, "    ///").unwrap();
    }
    match full_definition {
        Some(_) => writeln!(
            out,
            "    /// ROS 2 type `{}/msg/{}`; fields in `.msg` order (CDR layout).",
            m.package, m.name
        ),
        None => writeln!(
            out,
            "    /// Half of a ROS 2 service (`.srv`); fields in `.srv` order (CDR layout)."
        ),
    }
    .unwrap();
    writeln!(
        out,
        "    #[derive(Debug, Clone, {}PartialEq, Default, ::serde::Serialize, ::serde::Deserialize)]",
        if copy { "Copy, " } else { "" }
    )
    .unwrap();
    writeln!(out, "    pub struct {} {{", m.name).unwrap();
    for f in &m.fields {
        let base = rust_base(&f.base, known).map_err(ctx)?;
        let ty = match f.array {
            Array::None => base,
            Array::Unbounded | Array::Bounded(_) => format!("::std::vec::Vec<{base}>"),
            Array::Fixed(n) => format!("[{base}; {n}]"),
        };
        doc_lines(out, "        ", &f.doc);
        let note = match f.array {
            Array::Bounded(n) => format!(" (at most {n} elements, not checked here)"),
            _ => String::new(),
        };
        if !f.doc.is_empty() {
            writeln!(out, "        ///").unwrap();
        }
        writeln!(out, "        /// ROS type `{}`{note}.", f.ros_type).unwrap();
        writeln!(out, "        pub {}: {ty},", rust_ident(&f.name)).unwrap();
    }
    writeln!(out, "    }}").unwrap();

    if !m.constants.is_empty() {
        writeln!(out, "\n    impl {} {{", m.name).unwrap();
        for c in &m.constants {
            let (ty, val) = constant_value(c).map_err(ctx)?;
            doc_lines(out, "        ", &c.doc);
            writeln!(out, "        pub const {}: {ty} = {val};", c.name).unwrap();
        }
        writeln!(out, "    }}").unwrap();
    }

    writeln!(out, "\n    impl ::ros2_client::Message for {} {{}}", m.name).unwrap();
    // Service halves are not topic types: no RosMessage (ros_type would lie).
    let Some(full_definition) = full_definition else {
        return Ok(());
    };
    writeln!(out, "\n    impl crate::RosMessage for {} {{", m.name).unwrap();
    writeln!(
        out,
        "        const PACKAGE: &'static str = {:?};",
        m.package
    )
    .unwrap();
    writeln!(out, "        const NAME: &'static str = {:?};", m.name).unwrap();
    writeln!(
        out,
        "        const DEFINITION: &'static str = {:?};",
        m.text
    )
    .unwrap();
    writeln!(
        out,
        "        const FULL_DEFINITION: &'static str = {full_definition:?};"
    )
    .unwrap();
    let fields: Vec<String> = m
        .fields
        .iter()
        .map(|f| format!("({:?}, {:?})", f.name, f.ros_type))
        .collect();
    writeln!(
        out,
        "        const FIELDS: &'static [(&'static str, &'static str)] = &[{}];",
        fields.join(", ")
    )
    .unwrap();
    let mut consts = Vec::new();
    for c in &m.constants {
        let (_, val) = constant_value(c).map_err(ctx)?;
        consts.push(format!("({:?}, {:?})", c.name, val));
    }
    writeln!(
        out,
        "        const CONSTANTS: &'static [(&'static str, &'static str)] = &[{}];",
        consts.join(", ")
    )
    .unwrap();
    writeln!(out, "    }}").unwrap();
    Ok(())
}

//! Typed node parameters: declared with a unit, a default and a range, then
//! resolved from defaults, `--params-file` files and `-p` overrides (in that
//! order, later wins). Every problem (unreadable file, bad YAML, unknown key,
//! wrong type, out of range) is a [`ParamError`] naming where the value came
//! from, the key and the reason; nodes exit with status 2 on it before doing
//! anything else.
//!
//! ## Params files
//! ROS 2 YAML: top-level keys select nodes, each holding `ros__parameters:`.
//! Nested maps flatten with dots (`preparation: {t_start: -2}` is
//! `preparation.t_start`). A section applies to this node when its key is
//! - `/**` (every node),
//! - a fully qualified pattern starting with `/`, matched token by token with
//!   `*` (one token) and `**` (any number), e.g. `/testns/simulator`,
//!   `/**/simulator`,
//! - or a bare node name (`simulator`), which matches that name in any
//!   namespace (rcl would match the root namespace only; this lets one file
//!   serve namespaced runs).
//!
//! Sections for other nodes are skipped. In a section that applies, every key
//! must be a declared parameter of this node (`use_sim_time` is accepted and
//! ignored everywhere), so a typo is an error, not a silently unused value.
//! Keep keys shared by several nodes out of `/**` unless all of them declare it.

use serde_json::Value as Json;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A parameter value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Float(f64),
    Int(i64),
    Bool(bool),
    Str(String),
    StrList(Vec<String>),
    /// Unset optional value.
    Null,
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Float(v) => write!(f, "{v:?}"),
            Value::Int(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
            Value::Str(v) => write!(f, "{v:?}"),
            Value::StrList(v) => write!(f, "{v:?}"),
            Value::Null => f.write_str("null"),
        }
    }
}

/// The type of a parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    Float,
    Int,
    Bool,
    Str,
    /// One of the listed strings.
    Choice(Vec<&'static str>),
    StrList,
}

impl Kind {
    fn label(&self) -> String {
        match self {
            Kind::Float => "float".into(),
            Kind::Int => "integer".into(),
            Kind::Bool => "bool".into(),
            Kind::Str => "string".into(),
            Kind::Choice(c) => c.join(" | "),
            Kind::StrList => "string list".into(),
        }
    }
}

/// A declared parameter.
#[derive(Clone, Debug)]
pub struct Spec {
    pub name: String,
    pub kind: Kind,
    pub default: Value,
    /// May be `null` (`~`).
    pub optional: bool,
    /// Unit in model units, e.g. "p L", "L sqrt(rho/p)", "s" (wall clock), "" for none.
    pub unit: &'static str,
    pub doc: String,
    /// Inclusive or exclusive bounds for numbers: (value, inclusive).
    pub min: Option<(f64, bool)>,
    pub max: Option<(f64, bool)>,
}

impl Spec {
    /// Value must be > `v`.
    pub fn greater_than(&mut self, v: f64) -> &mut Self {
        self.min = Some((v, false));
        self
    }
    /// Value must be >= `v`.
    pub fn at_least(&mut self, v: f64) -> &mut Self {
        self.min = Some((v, true));
        self
    }
    /// Value must be < `v`.
    pub fn less_than(&mut self, v: f64) -> &mut Self {
        self.max = Some((v, false));
        self
    }
    /// Value must be <= `v`.
    pub fn at_most(&mut self, v: f64) -> &mut Self {
        self.max = Some((v, true));
        self
    }

    /// The range as text, e.g. "(0, 1]", or "" when unbounded.
    pub fn range_text(&self) -> String {
        if self.min.is_none() && self.max.is_none() {
            return String::new();
        }
        let lo = self.min.map_or("(-inf".to_string(), |(v, inc)| {
            format!("{}{v}", if inc { '[' } else { '(' })
        });
        let hi = self.max.map_or("inf)".to_string(), |(v, inc)| {
            format!("{v}{}", if inc { ']' } else { ')' })
        });
        format!("{lo}, {hi}")
    }

    /// Checks and converts a YAML value to this parameter's type.
    fn convert(&self, y: &serde_yaml::Value) -> Result<Value, String> {
        use serde_yaml::Value as Y;
        let want = || format!("expected {}, got {}", self.kind.label(), yaml_text(y));
        let v = match (&self.kind, y) {
            (_, Y::Null) if self.optional => return Ok(Value::Null),
            (_, Y::Null) => return Err(format!("must be set ({})", self.kind.label())),
            (Kind::Float, Y::Number(n)) => Value::Float(n.as_f64().ok_or_else(want)?),
            (Kind::Int, Y::Number(n)) => Value::Int(n.as_i64().ok_or_else(want)?),
            (Kind::Bool, Y::Bool(b)) => Value::Bool(*b),
            (Kind::Str, Y::String(s)) => Value::Str(s.clone()),
            (Kind::Choice(c), Y::String(s)) => {
                if !c.contains(&s.as_str()) {
                    return Err(format!("{s:?} is not one of {}", self.kind.label()));
                }
                Value::Str(s.clone())
            }
            (Kind::StrList, Y::Sequence(items)) => Value::StrList(
                items
                    .iter()
                    .map(|i| i.as_str().map(String::from).ok_or_else(want))
                    .collect::<Result<_, _>>()?,
            ),
            _ => return Err(want()),
        };
        let x = match v {
            Value::Float(x) => x,
            Value::Int(i) => i as f64,
            _ => return Ok(v),
        };
        if !x.is_finite() {
            return Err(format!("{x} is not finite"));
        }
        let below = self
            .min
            .is_some_and(|(m, inc)| if inc { x < m } else { x <= m });
        let above = self
            .max
            .is_some_and(|(m, inc)| if inc { x > m } else { x >= m });
        if below || above {
            return Err(format!("{x} is outside {}", self.range_text()));
        }
        Ok(v)
    }
}

fn yaml_text(y: &serde_yaml::Value) -> String {
    serde_yaml::to_string(y)
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// A bad parameter: where it came from, which key, why.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// File path, "command line" or "default".
    pub source: String,
    /// Parameter name, or "" for a problem with the whole file.
    pub key: String,
    pub reason: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.source, self.reason)
        } else {
            write!(
                f,
                "{}: parameter `{}`: {}",
                self.source, self.key, self.reason
            )
        }
    }
}

impl std::error::Error for ParamError {}

/// The parameters a node declares.
#[derive(Clone, Debug, Default)]
pub struct Declarations {
    pub specs: Vec<Spec>,
}

/// Accepted in every section and ignored: the nodes do not run on /clock.
const IGNORED: &[&str] = &["use_sim_time"];

impl Declarations {
    pub fn new() -> Self {
        Self::default()
    }

    fn push(
        &mut self,
        name: &str,
        kind: Kind,
        default: Value,
        unit: &'static str,
        doc: &str,
    ) -> &mut Spec {
        assert!(self.get(name).is_none(), "parameter {name} declared twice");
        self.specs.push(Spec {
            name: name.to_string(),
            kind,
            optional: default == Value::Null,
            default,
            unit,
            doc: doc.to_string(),
            min: None,
            max: None,
        });
        self.specs.last_mut().unwrap()
    }

    pub fn float(&mut self, name: &str, default: f64, unit: &'static str, doc: &str) -> &mut Spec {
        self.push(name, Kind::Float, Value::Float(default), unit, doc)
    }
    /// A float that may be `null` (its default).
    pub fn optional_float(&mut self, name: &str, unit: &'static str, doc: &str) -> &mut Spec {
        self.push(name, Kind::Float, Value::Null, unit, doc)
    }
    pub fn int(&mut self, name: &str, default: i64, unit: &'static str, doc: &str) -> &mut Spec {
        self.push(name, Kind::Int, Value::Int(default), unit, doc)
    }
    pub fn boolean(&mut self, name: &str, default: bool, doc: &str) -> &mut Spec {
        self.push(name, Kind::Bool, Value::Bool(default), "", doc)
    }
    pub fn string(&mut self, name: &str, default: &str, doc: &str) -> &mut Spec {
        self.push(name, Kind::Str, Value::Str(default.into()), "", doc)
    }
    pub fn choice(
        &mut self,
        name: &str,
        default: &'static str,
        choices: &[&'static str],
        doc: &str,
    ) -> &mut Spec {
        assert!(choices.contains(&default));
        self.push(
            name,
            Kind::Choice(choices.to_vec()),
            Value::Str(default.into()),
            "",
            doc,
        )
    }
    pub fn string_list(&mut self, name: &str, default: &[&str], doc: &str) -> &mut Spec {
        let d = default.iter().map(|s| s.to_string()).collect();
        self.push(name, Kind::StrList, Value::StrList(d), "", doc)
    }

    pub fn get(&self, name: &str) -> Option<&Spec> {
        self.specs.iter().find(|s| s.name == name)
    }

    /// A Markdown table of the parameters (for `--help` and the README).
    pub fn markdown_table(&self) -> String {
        let mut s = String::from(
            "| parameter | type | unit | default | range | meaning |\n|---|---|---|---|---|---|\n",
        );
        for p in &self.specs {
            s += &format!(
                "| `{}` | {} | {} | {} | {} | {} |\n",
                p.name,
                p.kind.label().replace('|', "\\|"),
                p.unit,
                p.default,
                p.range_text(),
                p.doc
            );
        }
        s
    }

    /// Resolves the values for the node with base name `node` and fully
    /// qualified name `fq_name`: defaults, then each file, then `-p` overrides.
    pub fn resolve<P: AsRef<Path>>(
        &self,
        files: &[P],
        overrides: &[(String, String)],
        node: &str,
        fq_name: &str,
    ) -> Result<Params, ParamError> {
        let mut values: BTreeMap<String, (Value, String)> = self
            .specs
            .iter()
            .map(|s| (s.name.clone(), (s.default.clone(), "default".to_string())))
            .collect();
        for file in files {
            let path = file.as_ref();
            let source = path.display().to_string();
            let text = std::fs::read_to_string(path).map_err(|e| ParamError {
                source: source.clone(),
                key: String::new(),
                reason: format!("cannot read: {e}"),
            })?;
            self.apply_file_text(&mut values, &source, &text, node, fq_name)?;
        }
        for (name, text) in overrides {
            let source = "command line (-p)".to_string();
            let y: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| ParamError {
                source: source.clone(),
                key: name.clone(),
                reason: format!("value {text:?} is not valid YAML: {e}"),
            })?;
            self.set(&mut values, name, &y, &source)?;
        }
        Ok(Params { values })
    }

    /// Applies the text of one params file (`source` names it in errors).
    fn apply_file_text(
        &self,
        values: &mut BTreeMap<String, (Value, String)>,
        source: &str,
        text: &str,
        node: &str,
        fq_name: &str,
    ) -> Result<(), ParamError> {
        let err = |key: &str, reason: String| ParamError {
            source: source.to_string(),
            key: key.into(),
            reason,
        };
        let doc: serde_yaml::Value = serde_yaml::from_str(text)
            .map_err(|e| err("", format!("not valid YAML{}: {e}", near_key(text, &e))))?;
        let sections = match doc {
            serde_yaml::Value::Mapping(m) => m,
            serde_yaml::Value::Null => Default::default(),
            _ => {
                return Err(err(
                    "",
                    "top level must map node names to `ros__parameters`".into(),
                ))
            }
        };
        for (key, section) in sections {
            let key = key
                .as_str()
                .ok_or_else(|| err("", format!("node key {} is not a string", yaml_text(&key))))?;
            if !section_applies(key, node, fq_name) {
                continue;
            }
            let body = section
                .as_mapping()
                .and_then(|m| m.get("ros__parameters"))
                .ok_or_else(|| err("", format!("section `{key}` has no `ros__parameters`")))?;
            if let Some(m) = section.as_mapping() {
                if let Some(other) = m.keys().find(|k| k.as_str() != Some("ros__parameters")) {
                    return Err(err(
                        "",
                        format!("section `{key}`: unexpected key {}", yaml_text(other)),
                    ));
                }
            }
            if !(body.is_mapping() || body.is_null()) {
                return Err(err(
                    "",
                    format!(
                        "section `{key}`: `ros__parameters` must be a map of parameters, not {}",
                        yaml_text(body)
                    ),
                ));
            }
            let mut flat = Vec::new();
            flatten("", body, &mut flat).map_err(|(k, r)| {
                if k.is_empty() {
                    err("", format!("section `{key}`: {r}"))
                } else {
                    err(&k, r)
                }
            })?;
            for (name, y) in flat {
                self.set(values, &name, &y, source)?;
            }
        }
        Ok(())
    }

    fn set(
        &self,
        values: &mut BTreeMap<String, (Value, String)>,
        name: &str,
        y: &serde_yaml::Value,
        source: &str,
    ) -> Result<(), ParamError> {
        if IGNORED.contains(&name) {
            return Ok(());
        }
        let err = |reason: String| ParamError {
            source: source.into(),
            key: name.into(),
            reason,
        };
        let spec = self.get(name).ok_or_else(|| {
            let near: Vec<&str> = self
                .specs
                .iter()
                .filter(|s| {
                    edit_distance(&s.name, name) <= 2
                        || s.name.rsplit('.').next() == name.rsplit('.').next()
                })
                .map(|s| s.name.as_str())
                .collect();
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!(" (did you mean {}?)", near.join(", "))
            };
            err(format!(
                "unknown parameter{hint}; run with --help for the list"
            ))
        })?;
        let v = spec.convert(y).map_err(err)?;
        values.insert(name.to_string(), (v, source.to_string()));
        Ok(())
    }
}

/// For a YAML syntax error: the key on the line it points at, or the nearest
/// key above it, as " near key `NAME` (line L)"; "" without a location.
fn near_key(text: &str, e: &serde_yaml::Error) -> String {
    let Some(loc) = e.location() else {
        return String::new();
    };
    let lines: Vec<&str> = text.lines().collect();
    let last = loc.line().clamp(1, lines.len().max(1)) - 1;
    (0..=last.min(lines.len().saturating_sub(1)))
        .rev()
        .find_map(|i| {
            let l = lines.get(i)?.trim_start().trim_start_matches("- ");
            let (k, _) = l.split_once(':')?;
            let k = k.trim().trim_matches(|c| c == '"' || c == '\'');
            (!k.is_empty() && !k.starts_with('#') && !k.contains(' '))
                .then(|| format!(" near key `{k}` (line {})", i + 1))
        })
        .unwrap_or_default()
}

/// Levenshtein distance, for "did you mean" hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Flattens nested maps into dotted names.
fn flatten(
    prefix: &str,
    y: &serde_yaml::Value,
    out: &mut Vec<(String, serde_yaml::Value)>,
) -> Result<(), (String, String)> {
    let m = match y {
        serde_yaml::Value::Mapping(m) => m,
        serde_yaml::Value::Null if prefix.is_empty() => return Ok(()),
        _ => return Err((prefix.to_string(), "expected a map of parameters".into())),
    };
    for (k, v) in m {
        let k = k.as_str().ok_or_else(|| {
            (
                prefix.to_string(),
                format!("key {} is not a string", yaml_text(k)),
            )
        })?;
        let name = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        if v.is_mapping() {
            flatten(&name, v, out)?;
        } else {
            out.push((name, v.clone()));
        }
    }
    Ok(())
}

/// Whether the params-file section `key` applies to this node (see the module docs).
pub fn section_applies(key: &str, node: &str, fq_name: &str) -> bool {
    let Some(pattern) = key.strip_prefix('/') else {
        return key == node;
    };
    let pat: Vec<&str> = pattern.split('/').filter(|t| !t.is_empty()).collect();
    let name: Vec<&str> = fq_name.split('/').filter(|t| !t.is_empty()).collect();
    fn matches(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => matches(&p[1..], n) || (!n.is_empty() && matches(p, &n[1..])),
            (Some(&"*"), Some(_)) => matches(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => matches(&p[1..], &n[1..]),
            _ => false,
        }
    }
    matches(&pat, &name)
}

/// Resolved parameter values, each with the source it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    values: BTreeMap<String, (Value, String)>,
}

impl Params {
    /// The value of a declared parameter (panics on an undeclared name: a bug).
    pub fn value(&self, name: &str) -> &Value {
        &self
            .values
            .get(name)
            .unwrap_or_else(|| panic!("parameter {name} is not declared"))
            .0
    }

    /// Where the value came from: "default", a file path or "command line (-p)".
    pub fn source(&self, name: &str) -> &str {
        self.values.get(name).map_or("default", |v| v.1.as_str())
    }

    pub fn f64(&self, name: &str) -> f64 {
        match self.value(name) {
            Value::Float(v) => *v,
            Value::Int(v) => *v as f64,
            v => panic!("parameter {name} = {v} is not a number"),
        }
    }
    pub fn opt_f64(&self, name: &str) -> Option<f64> {
        match self.value(name) {
            Value::Null => None,
            _ => Some(self.f64(name)),
        }
    }
    pub fn i64(&self, name: &str) -> i64 {
        match self.value(name) {
            Value::Int(v) => *v,
            v => panic!("parameter {name} = {v} is not an integer"),
        }
    }
    pub fn bool(&self, name: &str) -> bool {
        match self.value(name) {
            Value::Bool(v) => *v,
            v => panic!("parameter {name} = {v} is not a bool"),
        }
    }
    pub fn str(&self, name: &str) -> &str {
        match self.value(name) {
            Value::Str(v) => v,
            v => panic!("parameter {name} = {v} is not a string"),
        }
    }
    pub fn str_list(&self, name: &str) -> &[String] {
        match self.value(name) {
            Value::StrList(v) => v,
            v => panic!("parameter {name} = {v} is not a string list"),
        }
    }

    /// An error about parameter `name`, attributed to its source.
    pub fn error(&self, name: &str, reason: impl Into<String>) -> ParamError {
        ParamError {
            source: self.source(name).to_string(),
            key: name.to_string(),
            reason: reason.into(),
        }
    }

    /// The values as a nested JSON object (dots become levels), e.g. to
    /// deserialize a config struct: `{"preparation": {"t_start": -2.0}}`.
    pub fn nested_json(&self, keep: impl Fn(&str) -> bool) -> Json {
        let mut root = serde_json::Map::new();
        for (name, (v, _)) in self.values.iter().filter(|(k, _)| keep(k)) {
            let mut parts: Vec<&str> = name.split('.').collect();
            let last = parts.pop().unwrap();
            let mut m = &mut root;
            for p in parts {
                m = m
                    .entry(p.to_string())
                    .or_insert_with(|| Json::Object(Default::default()))
                    .as_object_mut()
                    .expect("a parameter name is also a group");
            }
            m.insert(last.to_string(), to_json(v));
        }
        Json::Object(root)
    }

    /// A ROS 2 params file (`node: ros__parameters: ...`) of all values.
    pub fn to_params_yaml(&self, node: &str) -> String {
        let body = self.nested_json(|_| true);
        let doc = serde_json::json!({ node: { "ros__parameters": body } });
        serde_yaml::to_string(&doc).unwrap_or_default()
    }

    /// The values as ros2-client parameters (nulls left out: ROS has no null).
    pub fn ros_parameters(&self) -> Vec<(String, ros2_client::ParameterValue)> {
        use ros2_client::ParameterValue as P;
        self.values
            .iter()
            .filter_map(|(k, (v, _))| {
                let p = match v {
                    Value::Float(x) => P::Double(*x),
                    Value::Int(x) => P::Integer(*x),
                    Value::Bool(x) => P::Boolean(*x),
                    Value::Str(x) => P::String(x.clone()),
                    Value::StrList(x) => P::StringArray(x.clone()),
                    Value::Null => return None,
                };
                Some((k.clone(), p))
            })
            .collect()
    }
}

fn to_json(v: &Value) -> Json {
    match v {
        Value::Float(x) => serde_json::json!(x),
        Value::Int(x) => serde_json::json!(x),
        Value::Bool(x) => Json::Bool(*x),
        Value::Str(x) => Json::String(x.clone()),
        Value::StrList(x) => serde_json::json!(x),
        Value::Null => Json::Null,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decl() -> Declarations {
        let mut d = Declarations::new();
        d.float("kn", 1600.0, "p", "stiffness").greater_than(0.0);
        d.int("n", 16, "", "grains").at_least(2.0);
        d.optional_float("t_end", "L sqrt(rho/p)", "stop time");
        d.float("preparation.t_start", -50.0, "L sqrt(rho/p)", "start")
            .less_than(0.0);
        d.choice("sync_mode", "lockstep", &["lockstep", "free"], "pacing");
        d.string_list("snapshot_topics", &["particles"], "topics");
        d
    }

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let p =
            std::env::temp_dir().join(format!("granular-ros-{}-{name}.yaml", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn layering_and_sources() {
        let f = write(
            "ok",
            "/**:\n  ros__parameters:\n    use_sim_time: false\nsimulator:\n  ros__parameters:\n    n: 256\n    \
             preparation:\n      t_start: -10\n    snapshot_topics: [a, b]\nloader:\n  ros__parameters:\n    bogus: 1\n",
        );
        let over = vec![("kn".to_string(), "160".to_string())];
        let p = decl()
            .resolve(&[&f], &over, "simulator", "/testns/simulator")
            .unwrap();
        assert_eq!(p.i64("n"), 256);
        assert_eq!(p.f64("preparation.t_start"), -10.0);
        assert_eq!(p.f64("kn"), 160.0);
        assert_eq!(p.opt_f64("t_end"), None);
        assert_eq!(p.str_list("snapshot_topics"), ["a", "b"]);
        assert_eq!(p.source("n"), f.display().to_string());
        assert_eq!(p.source("kn"), "command line (-p)");
        assert_eq!(p.source("sync_mode"), "default");
        assert_eq!(
            p.nested_json(|_| true)["preparation"]["t_start"],
            serde_json::json!(-10.0)
        );
        assert!(p.to_params_yaml("simulator").contains("ros__parameters"));
    }

    #[test]
    fn errors_name_file_key_reason() {
        let f = write(
            "bad",
            "simulator:\n  ros__parameters:\n    preparation:\n      t_strat: -2\n",
        );
        let e = decl()
            .resolve(&[&f], &[], "simulator", "/simulator")
            .unwrap_err();
        assert_eq!(e.key, "preparation.t_strat");
        assert!(
            e.source.ends_with("-bad.yaml") && e.reason.contains("unknown"),
            "{e}"
        );
        assert!(e.reason.contains("preparation.t_start"), "hint: {e}");

        let f = write("range", "/**/simulator:\n  ros__parameters:\n    kn: -1\n");
        let e = decl()
            .resolve(&[&f], &[], "simulator", "/a/simulator")
            .unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.reason.contains("outside (0, inf)")),
            ("kn", true),
            "{e}"
        );

        let over = |k: &str, v: &str| {
            decl()
                .resolve::<&str>(
                    &[],
                    &[(k.to_string(), v.to_string())],
                    "simulator",
                    "/simulator",
                )
                .unwrap_err()
        };
        assert!(over("n", "2.5").reason.contains("expected integer"));
        assert!(over("kn", ".nan").reason.contains("not finite"));
        assert!(over("sync_mode", "fast").reason.contains("lockstep | free"));
        assert!(over("n", "~").reason.contains("must be set"));
        assert!(decl()
            .resolve(&["/nonexistent.yaml"], &[], "simulator", "/simulator")
            .unwrap_err()
            .reason
            .contains("cannot read"));
        let f = write("nosection", "simulator:\n  n: 3\n");
        assert!(decl()
            .resolve(&[&f], &[], "simulator", "/simulator")
            .unwrap_err()
            .reason
            .contains("ros__parameters"));
    }

    #[test]
    fn section_patterns() {
        assert!(section_applies("/**", "sim", "/a/b/sim"));
        assert!(section_applies("sim", "sim", "/a/sim"));
        assert!(section_applies("/a/sim", "sim", "/a/sim"));
        assert!(!section_applies("/sim", "sim", "/a/sim"));
        assert!(section_applies("/*/sim", "sim", "/a/sim"));
        assert!(section_applies("/**/sim", "sim", "/sim"));
        assert!(!section_applies("loader", "sim", "/sim"));
    }

    #[test]
    fn syntax_errors_name_the_key_and_bad_sections_their_name() {
        let mut values = BTreeMap::new();
        let e = decl()
            .apply_file_text(
                &mut values,
                "f.yaml",
                "simulator:\n  ros__parameters:\n    n: 16\n    kn: [1, 2\n",
                "simulator",
                "/simulator",
            )
            .unwrap_err();
        assert!(e.reason.contains("not valid YAML near key `kn`"), "{e}");
        let e = decl()
            .apply_file_text(
                &mut values,
                "f.yaml",
                "simulator:\n  ros__parameters: 5\n",
                "simulator",
                "/simulator",
            )
            .unwrap_err();
        assert!(
            e.reason.contains("section `simulator`") && e.reason.contains("map of parameters"),
            "{e}"
        );
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        /// YAML-ish fragments: keys (declared, misspelt, nested), values of every
        /// type and edge, and syntax that breaks documents.
        const TOKENS: &[&str] = &[
            "simulator:",
            "/**:",
            "loader:",
            "ros__parameters:",
            "kn:",
            "n:",
            "t_end:",
            "preparation:",
            "t_start:",
            "sync_mode:",
            "snapshot_topics:",
            "use_sim_time:",
            "kn_:",
            "\n",
            "\n  ",
            "\n    ",
            "\n      ",
            " ",
            "\t",
            "-",
            "- ",
            "[",
            "]",
            "{",
            "}",
            ",",
            ":",
            "'",
            "\"",
            "#",
            "&a",
            "*a",
            "!!str",
            "---",
            "...",
            "0",
            "-1",
            "16",
            "1.5",
            "-2.0",
            "1e400",
            "-1e400",
            ".nan",
            ".inf",
            "~",
            "null",
            "true",
            "lockstep",
            "fast",
            "9223372036854775808",
            "-9223372036854775809",
            "[a, b]",
            "{}",
            "é",
            "\u{0}",
        ];

        fn soup() -> impl Strategy<Value = String> {
            prop::collection::vec(prop::sample::select(TOKENS), 0..40).prop_map(|v| v.concat())
        }

        /// A well-formed file for this node with random keys and values.
        fn section() -> impl Strategy<Value = String> {
            let key = prop::sample::select(
                &[
                    "kn",
                    "n",
                    "t_end",
                    "sync_mode",
                    "snapshot_topics",
                    "use_sim_time",
                    "bogus",
                    "preparation.t_start",
                ][..],
            );
            let value = prop::sample::select(
                &[
                    "0",
                    "-1",
                    "16",
                    "1.5",
                    "-2.0",
                    "1e400",
                    ".nan",
                    ".inf",
                    "~",
                    "true",
                    "lockstep",
                    "free",
                    "fast",
                    "[a, b]",
                    "[1, [2]]",
                    "{x: 1}",
                    "''",
                    "9223372036854775808",
                ][..],
            );
            prop::collection::vec((key, value), 0..6).prop_map(|kv| {
                let mut s = String::from("simulator:\n  ros__parameters:\n");
                for (k, v) in kv {
                    match k.split_once('.') {
                        Some((g, leaf)) => s += &format!("    {g}:\n      {leaf}: {v}\n"),
                        None => s += &format!("    {k}: {v}\n"),
                    }
                }
                s
            })
        }

        fn check(text: &str) {
            let d = decl();
            let mut values = BTreeMap::new();
            match d.apply_file_text(&mut values, "fuzz.yaml", text, "simulator", "/simulator") {
                Ok(()) => {
                    // Everything set is declared, typed and in range.
                    for (k, (v, _)) in &values {
                        let spec = d.get(k).expect("only declared keys are set");
                        let x = match v {
                            Value::Float(x) => *x,
                            Value::Int(i) => *i as f64,
                            _ => continue,
                        };
                        if let Some((m, inc)) = spec.min {
                            assert!(if inc { x >= m } else { x > m }, "{k} = {x}");
                        }
                        if let Some((m, inc)) = spec.max {
                            assert!(if inc { x <= m } else { x < m }, "{k} = {x}");
                        }
                    }
                }
                Err(e) => {
                    assert_eq!(e.source, "fuzz.yaml");
                    assert!(!e.reason.is_empty());
                    assert!(e.to_string().contains("fuzz.yaml"));
                }
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            #[test]
            fn any_text_gives_a_result_not_a_panic(text in soup()) {
                check(&text);
            }

            #[test]
            fn any_bytes_give_a_result_not_a_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
                check(&String::from_utf8_lossy(&bytes));
            }

            #[test]
            fn random_sections_give_a_result_not_a_panic(text in section()) {
                check(&text);
            }
        }
    }
}

//! Command-line arguments in the ROS 2 convention:
//!
//! ```text
//! NODE [--help] [--ros-args [-p NAME:=VALUE]... [--params-file FILE]...
//!      [-r [NODE:]FROM:=TO]... [--log-level LEVEL] [--disable-rosout-logs]
//!      [--disable-stdout-logs] [--]]
//! ```
//!
//! `-r __ns:=/ns` and `-r __node:=name` (also `__name`) rename the node;
//! other remaps rename topics. Long forms `--param` and `--remap` are
//! accepted. Anything outside `--ros-args` other than `-h`/`--help` is an error.

use std::fmt;
use std::path::PathBuf;

/// A topic remap `from:=to`, optionally only for the node named `node`.
#[derive(Clone, Debug, PartialEq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// ROS log severities, in rcl's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    /// rcl_interfaces/Log level byte.
    pub fn ros_byte(self) -> u8 {
        match self {
            LogLevel::Debug => 10,
            LogLevel::Info => 20,
            LogLevel::Warn => 30,
            LogLevel::Error => 40,
            LogLevel::Fatal => 50,
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "debug" => Some(LogLevel::Debug),
            "info" => Some(LogLevel::Info),
            "warn" | "warning" => Some(LogLevel::Warn),
            "error" => Some(LogLevel::Error),
            "fatal" => Some(LogLevel::Fatal),
            _ => None,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
            LogLevel::Fatal => "FATAL",
        }
    }
}

/// The parsed command line.
#[derive(Clone, Debug, PartialEq)]
pub struct RosArgs {
    /// `-p name:=value`, in order (value is YAML text).
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order (later files override earlier ones).
    pub params_files: Vec<PathBuf>,
    /// `-r __ns:=...`.
    pub namespace: Option<String>,
    /// `-r __node:=...`.
    pub node_name: Option<String>,
    /// Topic remaps.
    pub remaps: Vec<Remap>,
    pub log_level: LogLevel,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
    /// `-h` / `--help` was given.
    pub help: bool,
}

impl Default for RosArgs {
    fn default() -> Self {
        RosArgs {
            params: vec![],
            params_files: vec![],
            namespace: None,
            node_name: None,
            remaps: vec![],
            log_level: LogLevel::Info,
            rosout_logs: true,
            stdout_logs: true,
            help: false,
        }
    }
}

/// A malformed command line.
#[derive(Clone, Debug, PartialEq)]
pub struct ArgsError(pub String);

impl fmt::Display for ArgsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "command line: {}", self.0)
    }
}

impl std::error::Error for ArgsError {}

fn split_assign<'a>(flag: &str, s: &'a str) -> Result<(&'a str, &'a str), ArgsError> {
    s.split_once(":=")
        .filter(|(k, _)| !k.is_empty())
        .ok_or_else(|| ArgsError(format!("{flag} expects NAME:=VALUE, got {s:?}")))
}

impl RosArgs {
    /// Parses the arguments after the program name.
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<Self, ArgsError> {
        let mut out = RosArgs::default();
        let mut it = args.into_iter();
        let mut in_ros = false;
        while let Some(a) = it.next() {
            if !in_ros {
                match a.as_str() {
                    "--ros-args" => in_ros = true,
                    "-h" | "--help" => out.help = true,
                    _ => {
                        return Err(ArgsError(format!(
                            "unexpected argument {a:?} (node options go after --ros-args)"
                        )))
                    }
                }
                continue;
            }
            let mut value = |flag: &str| {
                it.next()
                    .ok_or_else(|| ArgsError(format!("{flag} needs a value")))
            };
            match a.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-p" | "--param" => {
                    let v = value(&a)?;
                    let (k, v) = split_assign(&a, &v)?;
                    out.params.push((k.to_string(), v.to_string()));
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&a)?)),
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (lhs, to) = split_assign(&a, &v)?;
                    let (node, from) = match lhs.split_once(':') {
                        Some((n, f)) => (Some(n.to_string()), f),
                        None => (None, lhs),
                    };
                    match from {
                        "__ns" => out.namespace = Some(to.to_string()),
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        _ => out.remaps.push(Remap {
                            node,
                            from: from.to_string(),
                            to: to.to_string(),
                        }),
                    }
                }
                "--log-level" => {
                    let v = value(&a)?;
                    // Either LEVEL or logger:=LEVEL (only one logger here: the node's).
                    let level = v.rsplit_once(":=").map_or(v.as_str(), |(_, l)| l);
                    out.log_level = LogLevel::parse(level).ok_or_else(|| {
                        ArgsError(format!("--log-level: unknown level {level:?}"))
                    })?;
                }
                "--disable-rosout-logs" => out.rosout_logs = false,
                "--disable-stdout-logs" => out.stdout_logs = false,
                "--enable-rosout-logs" => out.rosout_logs = true,
                "--enable-stdout-logs" => out.stdout_logs = true,
                _ => return Err(ArgsError(format!("unknown ROS argument {a:?}"))),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<RosArgs, ArgsError> {
        RosArgs::parse(s.split_whitespace().map(String::from))
    }

    #[test]
    fn full_command_line() {
        let a = parse(
            "--ros-args -p n:=16 --param preparation.t_start:=-2.0 --params-file a.yaml \
             -r __ns:=/testns -r __node:=sim -r walls:=/w -r loader:x:=y --log-level debug",
        )
        .unwrap();
        assert_eq!(
            a.params,
            vec![
                ("n".into(), "16".into()),
                ("preparation.t_start".into(), "-2.0".into())
            ]
        );
        assert_eq!(a.params_files, vec![PathBuf::from("a.yaml")]);
        assert_eq!(a.namespace.as_deref(), Some("/testns"));
        assert_eq!(a.node_name.as_deref(), Some("sim"));
        assert_eq!(
            a.remaps[0],
            Remap {
                node: None,
                from: "walls".into(),
                to: "/w".into()
            }
        );
        assert_eq!(a.remaps[1].node.as_deref(), Some("loader"));
        assert_eq!(a.log_level, LogLevel::Debug);
    }

    #[test]
    fn errors() {
        assert!(parse("-p n:=1").is_err(), "outside --ros-args");
        assert!(parse("--ros-args -p n=1").is_err());
        assert!(parse("--ros-args --params-file").is_err());
        assert!(parse("--ros-args --bogus").is_err());
        assert!(parse("--ros-args -- extra").is_err());
        assert!(parse("--help").unwrap().help);
    }
}

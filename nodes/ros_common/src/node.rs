//! Starting a node: command line and parameters first (exit status 2 on any
//! problem, before DDS is touched), then the ros2-client node with its
//! spinner, /rosout logging, SIGINT/SIGTERM handling and topic helpers.

use crate::args::{LogLevel, RosArgs};
use crate::params::{Declarations, ParamError, Params};
use granular_msgs::{RosMessage, RosService};
use ros2_client::{
    NodeName, NodeOptions, Publisher, QosProfile, RosoutRaw, Server, ServiceMapping, Subscription,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Exit status for a bad command line or parameter.
pub const EXIT_BAD_CONFIG: i32 = 2;

/// The node's identity and parameters, before anything runs.
pub struct Startup {
    pub args: RosArgs,
    /// Namespace and base name after `__ns` / `__node` remapping.
    pub name: NodeName,
    pub params: Params,
}

impl Startup {
    /// Parses `std::env::args()`; prints help and exits 0 on `--help`; on a
    /// bad argument or parameter prints `NODE: error: SOURCE: parameter
    /// `KEY`: REASON` to stderr and exits with status 2.
    pub fn from_env(default_name: &str, about: &str, decl: &Declarations) -> Startup {
        match Self::parse(default_name, decl, std::env::args().skip(1)) {
            Ok(Some(s)) => s,
            Ok(None) => {
                println!("{about}\n\nUsage: {default_name} [--ros-args [-p NAME:=VALUE]... [--params-file FILE]... [-r __ns:=/NS] [-r __node:=NAME] [-r FROM:=TO]... [--log-level LEVEL]]\n\nParameters:\n\n{}", decl.markdown_table());
                std::process::exit(0)
            }
            Err(e) => {
                eprintln!("{default_name}: error: {e}");
                std::process::exit(EXIT_BAD_CONFIG)
            }
        }
    }

    /// The testable core of [`Startup::from_env`]; `None` for `--help`.
    pub fn parse(
        default_name: &str,
        decl: &Declarations,
        args: impl IntoIterator<Item = String>,
    ) -> Result<Option<Startup>, Box<dyn std::error::Error>> {
        let args = RosArgs::parse(args)?;
        if args.help {
            return Ok(None);
        }
        let base = args
            .node_name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let mut ns = args.namespace.clone().unwrap_or_else(|| "/".into());
        if !ns.starts_with('/') {
            ns.insert(0, '/');
        }
        while ns.len() > 1 && ns.ends_with('/') {
            ns.pop();
        }
        let name = NodeName::new(&ns, &base)
            .map_err(|e| format!("bad node name {ns:?} / {base:?}: {e:?}"))?;
        let params = decl.resolve(
            &args.params_files,
            &args.params,
            &base,
            &name.fully_qualified_name(),
        )?;
        Ok(Some(Startup { args, name, params }))
    }

    /// Reports a parameter problem found after resolution (e.g. a
    /// cross-parameter check) and exits with status 2.
    pub fn fail(&self, e: &ParamError) -> ! {
        eprintln!("{}: error: {e}", self.name.base_name());
        std::process::exit(EXIT_BAD_CONFIG)
    }

    /// Creates the DDS node (domain from `ROS_DOMAIN_ID`) with /rosout
    /// logging and read-only parameter services, starts the spinner thread
    /// and installs SIGINT/SIGTERM handlers.
    pub fn start(self) -> Result<RosNode, Box<dyn std::error::Error>> {
        let shutdown = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // A second signal while shutting down ends the process at once.
            signal_hook::flag::register_conditional_shutdown(sig, 130, shutdown.clone())?;
            signal_hook::flag::register(sig, shutdown.clone())?;
        }
        let context = granular_msgs::context_from_env()?;
        let initial = self.params.ros_parameters();
        let mut options = NodeOptions::new()
            .enable_rosout(self.args.rosout_logs)
            .parameter_validator(Box::new(move |name, value| {
                // Declaration passes through the validator too: accept the start-up values only.
                match initial.iter().find(|(k, _)| k == name) {
                    Some((_, v)) if v == value => Ok(()),
                    _ => Err(format!(
                        "{name}: parameters are read-only; set them at start-up"
                    )),
                }
            }));
        for (k, v) in self.params.ros_parameters() {
            options = options.declare_parameter(&k, v);
        }
        let mut node = context.new_node(self.name.clone(), options)?;
        let spinner = node.spinner()?;
        std::thread::Builder::new()
            .name("ros-spinner".into())
            .spawn(move || {
                if let Err(e) = smol::block_on(spinner.spin()) {
                    eprintln!("ros spinner stopped: {e:?}");
                }
            })?;
        let log = Logger {
            handle: Arc::new(node.logging_handle()),
            name: logger_name(&self.name),
            level: self.args.log_level,
            stderr: self.args.stdout_logs,
        };
        Ok(RosNode {
            node,
            name: self.name,
            args: self.args,
            params: self.params,
            log,
            shutdown,
            _context: context,
        })
    }
}

/// rcl's logger name: the fully qualified node name with dots, e.g. "testns.simulator".
fn logger_name(name: &NodeName) -> String {
    name.fully_qualified_name()
        .trim_start_matches('/')
        .replace('/', ".")
}

/// Logs to stderr (`[LEVEL] [unix time] [logger]: message`, as rclcpp) and
/// to /rosout (rcl_interfaces/msg/Log, via ros2-client). Cheap to clone and
/// usable from any thread.
#[derive(Clone)]
pub struct Logger {
    handle: Arc<ros2_client::NodeLoggingHandle>,
    name: String,
    level: LogLevel,
    stderr: bool,
}

impl Logger {
    pub fn log(&self, level: LogLevel, msg: &str) {
        if level < self.level {
            return;
        }
        let now = ros2_client::builtin_interfaces::Time::now();
        if self.stderr {
            let t = now.to_nanos() as f64 * 1e-9;
            eprintln!("[{}] [{t:.6}] [{}]: {msg}", level.label(), self.name);
        }
        let ros_level = match level {
            LogLevel::Debug => ros2_client::ros2::LogLevel::Debug,
            LogLevel::Info => ros2_client::ros2::LogLevel::Info,
            LogLevel::Warn => ros2_client::ros2::LogLevel::Warn,
            LogLevel::Error => ros2_client::ros2::LogLevel::Error,
            LogLevel::Fatal => ros2_client::ros2::LogLevel::Fatal,
        };
        self.handle
            .rosout_raw(now, ros_level, &self.name, msg, file!(), "", line!());
    }
    pub fn debug(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Debug, msg.as_ref())
    }
    pub fn info(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Info, msg.as_ref())
    }
    pub fn warn(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Warn, msg.as_ref())
    }
    pub fn error(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Error, msg.as_ref())
    }
}

/// A running node.
pub struct RosNode {
    pub node: ros2_client::Node,
    pub name: NodeName,
    pub args: RosArgs,
    pub params: Params,
    pub log: Logger,
    shutdown: Arc<AtomicBool>,
    _context: ros2_client::Context,
}

type BoxError = Box<dyn std::error::Error>;

impl RosNode {
    /// True once SIGINT or SIGTERM arrived (or [`RosNode::request_shutdown`]).
    pub fn shutdown_requested(&self) -> bool {
        self.shutdown.load(Ordering::Relaxed)
    }

    pub fn request_shutdown(&self) {
        self.shutdown.store(true, Ordering::Relaxed)
    }

    /// A flag that turns true on shutdown, for other threads.
    pub fn shutdown_flag(&self) -> Arc<AtomicBool> {
        self.shutdown.clone()
    }

    /// The absolute topic name for `name` as ROS resolves it: `/abs` stays,
    /// `~/x` is under the node, `rel` goes under the namespace; then the
    /// first matching `-r FROM:=TO` remap (FROM given as written or resolved).
    pub fn resolve_topic(&self, name: &str) -> String {
        resolve_topic(&self.name, &self.args, name)
    }

    /// A publisher on `name` (resolved by [`RosNode::resolve_topic`]).
    pub fn publisher<M: RosMessage + serde::Serialize>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, BoxError> {
        let full = self.resolve_topic(name);
        let topic = granular_msgs::create_topic::<M>(&self.node, &full, &qos)?;
        Ok(self.node.create_publisher::<M>(&topic, Some(qos))?)
    }

    /// A subscription on `name` with an explicit QoS (ros2-client's default
    /// would be best-effort, depth 1).
    pub fn subscription<M: RosMessage>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, BoxError> {
        let full = self.resolve_topic(name);
        let topic = granular_msgs::create_topic::<M>(&self.node, &full, &qos)?;
        Ok(self.node.create_subscription::<M>(&topic, Some(qos))?)
    }

    /// A server of service `S` on `name` (resolved like a topic, so `~/x` is
    /// under the node). Mapping `Enhanced`: the request/reply correlation of
    /// Fast DDS, rclpy's RMW here (shared/ros2-python.md).
    pub fn server<S: RosService>(
        &mut self,
        name: &str,
    ) -> Result<Server<S::Request, S::Response>, BoxError> {
        let full = granular_msgs::ros_name(&self.resolve_topic(name))?;
        Ok(self.node.create_server::<S::Request, S::Response>(
            ServiceMapping::Enhanced,
            &full,
            &S::type_name(),
            granular_msgs::service_qos(),
            granular_msgs::service_qos(),
        )?)
    }

    /// Waits (polling the match count) until `publisher` has a subscriber,
    /// up to `timeout`; false on timeout or shutdown.
    pub fn wait_for_subscriber<M: serde::Serialize>(
        &self,
        publisher: &Publisher<M>,
        timeout: Duration,
    ) -> bool {
        let start = std::time::Instant::now();
        while publisher.get_subscription_count(&self.node) == 0 {
            if start.elapsed() > timeout || self.shutdown_requested() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        true
    }
}

/// See [`RosNode::resolve_topic`].
pub fn resolve_topic(node: &NodeName, args: &RosArgs, name: &str) -> String {
    let ns = node.namespace().trim_end_matches('/');
    let resolved = if name.starts_with('/') {
        name.to_string()
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{}/{rest}", node.base_name())
    } else {
        format!("{ns}/{name}")
    };
    for r in &args.remaps {
        if r.node.as_deref().is_some_and(|n| n != node.base_name()) {
            continue;
        }
        let from_resolved = resolve_topic(node, &RosArgs::default(), &r.from);
        if r.from == name || from_resolved == resolved {
            return resolve_topic(node, &RosArgs::default(), &r.to);
        }
    }
    resolved
}

/// Forwards every sample of `sub` to a channel from a thread of its own, so
/// that a loop can wait on it with a timeout (`recv_timeout`) and wake up as
/// soon as a sample arrives (no polling delay).
pub fn forward<M>(sub: Subscription<M>) -> std::sync::mpsc::Receiver<M>
where
    M: RosMessage + Send + 'static,
{
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name(format!("sub-{}", M::NAME))
        .spawn(move || {
            smol::block_on(async {
                loop {
                    match sub.async_take().await {
                        Ok((m, _info)) => {
                            if tx.send(m).is_err() {
                                return;
                            }
                        }
                        Err(e) => eprintln!("{}: read error: {e:?}", M::NAME),
                    }
                }
            })
        })
        .expect("spawn subscription thread");
    rx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_resolution_and_remaps() {
        let args = RosArgs::parse(
            "--ros-args -r __ns:=/testns -r walls:=/other/walls -r loader:particles:=p"
                .split_whitespace()
                .map(String::from),
        )
        .unwrap();
        let n = NodeName::new("/testns", "simulator").unwrap();
        assert_eq!(
            resolve_topic(&n, &args, "observables"),
            "/testns/observables"
        );
        assert_eq!(resolve_topic(&n, &args, "/clock"), "/clock");
        assert_eq!(
            resolve_topic(&n, &args, "~/status"),
            "/testns/simulator/status"
        );
        assert_eq!(resolve_topic(&n, &args, "walls"), "/other/walls");
        assert_eq!(
            resolve_topic(&n, &args, "particles"),
            "/testns/particles",
            "remap for another node"
        );
        let root = NodeName::new("/", "loader").unwrap();
        assert_eq!(resolve_topic(&root, &args, "particles"), "/p");
        assert_eq!(resolve_topic(&root, &RosArgs::default(), "walls"), "/walls");
    }

    #[test]
    fn startup_parses_names_and_params() {
        let mut d = Declarations::new();
        d.float("control_period", 0.1, "L sqrt(rho/p)", "period")
            .greater_than(0.0);
        let args = "--ros-args -r __ns:=testns/ -r __node:=sim -p control_period:=0.5";
        let s = Startup::parse("simulator", &d, args.split_whitespace().map(String::from))
            .unwrap()
            .unwrap();
        assert_eq!(s.name.fully_qualified_name(), "/testns/sim");
        assert_eq!(s.params.f64("control_period"), 0.5);
        assert_eq!(logger_name(&s.name), "testns.sim");
        let bad = Startup::parse(
            "simulator",
            &d,
            ["--ros-args", "-p", "control_period:=0"].map(String::from),
        );
        let msg = bad.err().unwrap().to_string();
        assert!(
            msg.contains("control_period") && msg.contains("outside"),
            "{msg}"
        );
        assert!(Startup::parse("simulator", &d, ["--help".to_string()])
            .unwrap()
            .is_none());
    }
}

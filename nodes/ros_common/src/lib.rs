//! Shared wiring of the testbed's ROS 2 nodes (ros2-client over RustDDS):
//!
//! - [`args`]: the ROS 2 command line (`--ros-args -p name:=value
//!   --params-file FILE -r __ns:=/ns -r __node:=name -r from:=to`);
//! - [`params`]: typed parameter declarations with units, defaults and
//!   ranges, resolved from ROS 2 YAML params files and `-p` overrides; any
//!   bad file, key or value is reported (file, key, reason) and the node
//!   exits with status 2 before it does anything;
//! - [`node`]: [`Startup`] (parse, then start), [`RosNode`] (ros2-client node
//!   with its spinner thread, read-only parameter services, SIGINT/SIGTERM
//!   flag, topic name resolution and remapping), [`Logger`] (stderr and
//!   /rosout, rcl_interfaces/msg/Log), [`forward`] (subscription to channel);
//! - [`qos`]: the testbed's QoS profiles (from `granular_msgs::qos`).
//!
//! A node:
//! ```no_run
//! use granular_ros::{Declarations, Startup};
//! let mut decl = Declarations::new();
//! decl.float("control_period", 0.1, "L sqrt(rho/p)", "sim time per command").greater_than(0.0);
//! let startup = Startup::from_env("my_node", "What my node does.", &decl); // exits 2 on bad params
//! let period = startup.params.f64("control_period");
//! let mut node = startup.start().expect("DDS");
//! node.log.info(format!("period {period}"));
//! let walls = node.subscription::<granular_msgs::msg::Walls>("walls", granular_ros::qos::reliable(100)).unwrap();
//! let walls = granular_ros::forward(walls);
//! while !node.shutdown_requested() {
//!     if let Ok(w) = walls.recv_timeout(std::time::Duration::from_millis(100)) { /* ... */ }
//! }
//! ```
//!
//! Topic names given to [`RosNode::publisher`] / [`RosNode::subscription`]
//! are resolved as ROS does: relative names (`"walls"`) go under the node's
//! namespace, so `-r __ns:=/run1` moves them to `/run1/walls`; absolute names
//! (`"/clock"`) stay.

pub mod args;
pub mod node;
pub mod params;

pub use args::{LogLevel, RosArgs};
pub use node::{forward, resolve_topic, Logger, RosNode, Startup, EXIT_BAD_CONFIG};
pub use params::{Declarations, ParamError, Params, Spec, Value};

/// QoS profiles: `reliable(depth)` for commands, walls, observables and
/// alerts; `best_effort(depth)` for heavy snapshots; `latched()` for
/// RunDescription (reliable, transient-local, depth 1).
pub use granular_msgs::qos;

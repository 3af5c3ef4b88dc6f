//! The simulator in 2D: disks in a biaxial test (4 walls). The driver in `driver/` is
//! compiled once per dimension, the way the dimforge crates build 2D and 3D:
//! this module includes it with `dem` = granular-dem2d.

// Each driver file is a module of both dim2 and dim3 on purpose.
#![allow(clippy::duplicate_mod)]

use granular_dem2d as dem;

#[path = "driver/commands.rs"]
mod commands;
#[path = "driver/config.rs"]
mod config;
#[path = "driver/convert.rs"]
mod convert;
#[path = "driver/diagnostics.rs"]
mod diagnostics;
#[path = "driver/node.rs"]
mod node;
#[path = "driver/save_service.rs"]
mod save_service;

pub use node::main;

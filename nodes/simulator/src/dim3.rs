//! The simulator in 3D: spheres in a triaxial test (6 walls, load along z). The driver in `driver/` is
//! compiled once per dimension, the way the dimforge crates build 2D and 3D:
//! this module includes it with `dem` = granular-dem3d.

// Each driver file is a module of both dim2 and dim3 on purpose.
#![allow(clippy::duplicate_mod)]

use granular_dem3d as dem;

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

//! The commands in 2D (disks, biaxial box): `driver/` with `dem` = granular-dem2d.

// Each driver file is a module of both dim2 and dim3 on purpose.
#![allow(clippy::duplicate_mod)]

use granular_dem2d as dem;

#[path = "driver/commands.rs"]
mod commands;

pub use commands::run;

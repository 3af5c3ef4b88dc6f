//! The commands in 3D (spheres, triaxial box): `driver/` with `dem` = granular-dem3d.

// Each driver file is a module of both dim2 and dim3 on purpose.
#![allow(clippy::duplicate_mod)]

use granular_dem3d as dem;

#[path = "driver/commands.rs"]
mod commands;

pub use commands::run;

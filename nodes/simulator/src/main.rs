//! `simulator`: the DEM engine as a ROS 2 node, in 2D (disks,
//! granular-dem2d) or 3D (spheres, granular-dem3d) by the parameter `dim`.
//! One source for both: `driver/` is compiled once per dimension (`dim2`,
//! `dim3`); the parameters are declared once (`params`).
//!
//! Exit status: 0 at t_end, after `stop_after_failure`, or on SIGINT/SIGTERM;
//! 2 on a bad command line or parameter (before anything runs); 3 when
//! lockstep waited `command_timeout_s` without a command; 1 on a ROS error.

mod dim2;
mod dim3;
mod params;

use granular_ros::Startup;

const ABOUT: &str = "simulator: DEM biaxial (dim 2, disks, granular-dem2d) or triaxial (dim 3, spheres, \
granular-dem3d) test as a ROS 2 node. Publishes /clock, run (latched RunDescription), walls, observables, \
particles, contacts; obeys wall_command.";

fn main() {
    let startup = Startup::from_env("simulator", ABOUT, &params::declarations());
    let code = match startup.params.i64("dim") {
        3 => dim3::main(startup),
        _ => dim2::main(startup),
    };
    std::process::exit(code)
}

# The rigid walls and the macroscopic stress and strain at one simulation step
# (topic e.g. /walls).
#
# Units are model units: length L, velocity sqrt(p/rho), force p L (3D: p L^2),
# stress p, time L sqrt(rho/p).
# Per-wall arrays have one entry per wall, in the order of name. With rigid
# walls that is the canonical order x_lo, x_hi, y_lo, y_hi[, z_lo, z_hi]
# (indices WALL_* below, also used by Contacts.j). With the 2D membrane
# boundary only the rigid walls y_lo, y_hi are listed, and L_x comes from the
# membrane (the publisher documents how).

# Canonical wall indices (positions in name when all walls are rigid).
uint8 WALL_X_LO=0
uint8 WALL_X_HI=1
uint8 WALL_Y_LO=2
uint8 WALL_Y_HI=3
uint8 WALL_Z_LO=4
uint8 WALL_Z_HI=5

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# Simulation step number.
uint64 step
# Simulation time of this step [L sqrt(rho/p)].
float64 time
# Spatial dimension: 2 or 3.
uint8 dim
# Wall names: "x_lo", "x_hi", "y_lo", "y_hi"[, "z_lo", "z_hi"].
string[] name
# Position of each wall along its own axis (x for x_lo/x_hi, ...) [L].
float64[] position
# Velocity of each wall along its own axis, + in the axis direction [sqrt(p/rho)].
float64[] velocity
# External force applied to each wall, inward magnitude (what WallCommand sets) [p L; 3D p L^2].
float64[] applied_force
# Total force of the grains on each wall, outward magnitude (equals applied_force in equilibrium) [p L; 3D p L^2].
float64[] contact_force
# Box lengths L_x, L_y[, L_z] from the wall positions (x_hi - x_lo, ...), dim entries [L].
float64[] length
# Normal stresses sigma_x, sigma_y[, sigma_z] from the applied forces: 2D sigma_x = f_x/L_y, sigma_y = f_y/L_x; 3D sigma_x = f_x/(L_y L_z), ...; dim entries [p].
float64[] stress
# Deviatoric stress sigma_d: 2D sigma_y - sigma_x [model.md 6, thesis 5.2]; 3D sigma_z - (sigma_x + sigma_y)/2, z the loading axis [10.9] [p].
float64 deviatoric_stress
# Deviatoric strain eps: 2D (L_x - L_x0)/L_x0 - (L_y - L_y0)/L_y0 with L_x0, L_y0 the lengths at t = 0 [5.1]; 3D the mean lateral strain ((L_x - L_x0)/L_x0 + (L_y - L_y0)/L_y0)/2 minus (L_z - L_z0)/L_z0 [10.11] [dimensionless].
float64 deviatoric_strain

# The rigid walls and the macroscopic stress and strain at one simulation step
# (topic e.g. /walls).
#
# Units are model units: length L, velocity sqrt(p/rho), force p L (3D: p L^2),
# stress p, time L sqrt(rho/p).
# Per-wall arrays have one entry per wall, in the order of name. With rigid
# walls that is the canonical order x_lo, x_hi, y_lo, y_hi[, z_lo, z_hi]
# (indices WALL_* below, also used by Contacts.j). With the 2D membrane
# boundary the side walls x_lo, x_hi stay listed, frozen where they were when
# the membranes came on: their contact_force is 0, their applied_force is the
# inward force of the membrane on that side, and L_x comes from the
# membranes (the publisher documents how); the membranes are described by
# the membrane_* fields at the end.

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
# Membrane boundary only (2D; empty with rigid walls): the grains the left
# and the right membrane touch at this step (their taut, convex part, model.md
# 3), bottom to top, as indices into ParticleStates. Each membrane runs from
# (membrane_anchor_x, position of y_lo) through these grains' centres to
# (membrane_anchor_x, position of y_hi); grain i gets membrane_tension
# (n_{i+1} - n_i), n_i the unit vector from point i-1 to point i.
uint32[] membrane_left
uint32[] membrane_right
# x of the membranes' fixed ends: the vertical line through the box centre [L]; 0 with rigid walls.
float64 membrane_anchor_x
# Membrane tension k_mem (energy k_mem L, L the membrane's length) [p L]; 0 with rigid walls.
float64 membrane_tension

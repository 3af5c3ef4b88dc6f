# All closed and sliding contacts at one simulation step (topic e.g. /contacts).
# Open contacts are not sent.
#
# Units are model units: force p L (3D: p L^2), length L.
# Per-contact arrays have one entry per contact, K entries in all; vector
# arrays (normal, tangential_force) have K*dim entries, row-major: contact k's
# component c is at index k*dim + c.
#
# Particle-particle and wall contacts share these arrays; is_wall tells them
# apart. For a wall contact, i is the grain and j is the wall index in the
# canonical order x_lo=0, x_hi=1, y_lo=2, y_hi=3, z_lo=4, z_hi=5 (the
# constants WALL_* below and in Walls.msg). Walls are frictionless, so wall
# contacts always have status SLIDING and a zero tangential force.
# For particle-particle contacts i < j.
# The force on grain i from contact k is normal_force[k]*normal[k] + tangential_force[k];
# grain (or wall) j feels the opposite force.

# Contact status: closed, not sliding (|F_t| < mu F_n).
uint8 CLOSED=0
# Contact status: sliding (|F_t| = mu F_n within the simulator's tolerance); every wall contact.
uint8 SLIDING=1

# Wall indices used in j for wall contacts (same order as Walls.name).
uint32 WALL_X_LO=0
uint32 WALL_X_HI=1
uint32 WALL_Y_LO=2
uint32 WALL_Y_HI=3
uint32 WALL_Z_LO=4
uint32 WALL_Z_HI=5

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# Simulation step number these contacts belong to.
uint64 step
# Simulation time of this step [L sqrt(rho/p)].
float64 time
# Spatial dimension: 2 or 3.
uint8 dim
# Index of the first grain of each contact, K entries.
uint32[] i
# Index of the second grain (is_wall false) or of the wall (is_wall true), K entries.
uint32[] j
# True where contact k is between grain i and wall j, K entries.
bool[] is_wall
# Status of each contact, CLOSED or SLIDING, K entries.
uint8[] status
# Unit normal pointing from j to i (for a wall: the wall's inward normal), K*dim entries, row-major.
float64[] normal
# Normal force magnitude F_n >= 0, repulsive, acting on i along +normal, K entries [p L; 3D p L^2].
float64[] normal_force
# Tangential force on i from j, perpendicular to normal, K*dim entries, row-major [p L; 3D p L^2].
float64[] tangential_force
# Overlap r_i + r_j - |x_i - x_j| > 0 (= -D_n of model.md); for a wall: r_i minus the centre-wall distance, K entries [L].
float64[] overlap

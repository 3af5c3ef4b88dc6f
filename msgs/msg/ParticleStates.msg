# The state of every grain at one simulation step (topic e.g. /particles).
#
# Units are model units: length L, velocity sqrt(p/rho), angular velocity
# sqrt(p/rho)/L, energy p L^2 (3D: p L^3), time L sqrt(rho/p).
# Per-grain vectors are flattened row-major: grain k's component c is at
# index k*dim + c (x, y[, z]). Grains keep the same index in every sample.

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# Simulation step number (0 at the start of the run).
uint64 step
# Simulation time of this state [L sqrt(rho/p)]; negative during preparation (t < 0).
float64 time
# Spatial dimension: 2 (disks) or 3 (spheres).
uint8 dim
# Number of grains N.
uint32 n
# Radius of each grain, n entries [L].
float64[] radius
# Centre positions, n*dim entries, row-major [L].
float64[] position
# Centre velocities, n*dim entries, row-major [sqrt(p/rho)].
float64[] velocity
# Angular velocities: n entries in 2D (about z, counter-clockwise positive), n*3 row-major in 3D [sqrt(p/rho)/L].
float64[] angular_velocity
# Kinetic energy of each grain, translational plus rotational, n entries [p L^2; 3D p L^3].
float64[] kinetic_energy

# Describes a simulation run. Published once per run, latched (durability
# transient-local, reliable) so that late joiners receive it (topic e.g. /run).

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# The complete run configuration as YAML text, as the simulator parsed it (defaults filled in).
string config_yaml
# Random seed of the packing; the same seed gives the same packing.
uint64 seed
# Number of grains N.
uint32 n
# Spatial dimension: 2 or 3.
uint8 dim
# Boundary type: "walls" (rigid walls) or "membrane" (2D flexible side membranes).
string boundary
# How the simulator is paced against controllers, e.g. "free_running" or "lockstep" (values documented by the simulator).
string sync_mode
# Integration time step [L sqrt(rho/p)].
float64 dt
# Simulation time between control updates (WallCommand / state publication) [L sqrt(rho/p)].
float64 control_period

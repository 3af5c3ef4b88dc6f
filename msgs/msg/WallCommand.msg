# A controller's force command for the rigid walls (topic e.g. /wall_command).
#
# Units are model units: force p L (3D: p L^2), time L sqrt(rho/p).
# The arrays wall, force and force_rate have one entry per commanded wall and
# the same length. Walls not named keep their previous command. The force on a
# named wall at simulation time t >= valid_from is
#     force + force_rate * (t - valid_from)
# until a later command for that wall takes over. A command whose valid_from
# lies more than the simulator's max_command_age behind its simulation time
# (in lockstep by default: before the state it waits for) is rejected; within
# that age (free mode) it applies from the current simulation time on with
# the same formula (history is not rewritten).

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# Sequence number of this command, incremented by one per command sent by a controller.
uint64 sequence
# Simulation time from which this command applies [L sqrt(rho/p)].
float64 valid_from
# Wall names: "x_lo", "x_hi", "y_lo", "y_hi", and in 3D also "z_lo", "z_hi".
string[] wall
# Inward force magnitude on each named wall at valid_from [p L; 3D p L^2]; >= 0 pushes the wall into the box.
float64[] force
# Rate of change df/dt of each named wall's force [p L per L sqrt(rho/p); 3D p L^2 per L sqrt(rho/p)].
float64[] force_rate

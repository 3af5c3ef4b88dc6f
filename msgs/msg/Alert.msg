# A notable event found by a node: a precursor, failure, instability, null mode...
# (topic e.g. /alerts).

# Severity: informational.
uint8 INFO=0
# Severity: warning.
uint8 WARN=1
# Severity: error.
uint8 ERROR=2

# Well-known values of kind (others may be used; document them where published).
string KIND_PRECURSOR="precursor"
string KIND_FAILURE="failure"
string KIND_INSTABILITY="instability"
string KIND_NULL_MODE="null_mode"
# States of the simulator's stream not seen (value: control periods missed).
string KIND_GAP="gap"

# Publication time (ROS time of the publisher: wall clock, or /clock under sim time).
builtin_interfaces/Time stamp
# Simulation step at which the event was detected.
uint64 step
# Simulation time of the event [L sqrt(rho/p)].
float64 time
# What happened, e.g. KIND_PRECURSOR, KIND_FAILURE, KIND_INSTABILITY, KIND_NULL_MODE.
string kind
# INFO, WARN or ERROR.
uint8 severity
# The number that triggered the alert, in the unit named by message (e.g. the relative M_s drop).
float64 value
# Human-readable description, including the unit of value.
string message

# N = 4096, alpha = 1.28e-2 (issue 6): the size for the local-structure
# analysis (model.md 8): ~16 x 16 boxes of 8 r_av per lattice and ~50 grain
# diameters across the band-profile circle, so shear bands and their number
# can show. Not a quick run: preparation plus loading to failure take hours.
#
# Snapshots every 0.5 T of sim time: each becomes one StructureReport (the
# analyzer's structure.period 0.5 T takes every one) and, at or below
# stiffness.max_grains = 4096, one stiffness analysis (worker thread, newest
# wins; the sparse solve at this N takes seconds, so it skips some). At
# most 2 snapshots per wall-clock second: one is ~0.6 MB (N = 16384: 2.4 MB)
# and the structure report of one costs the analyzer's main thread ~15 ms,
# so 2 Hz bounds the DDS traffic (~1.2 MB/s) and the analysis load whatever
# the simulator's speed; when the simulation runs faster than 1 T per second
# the cap thins the reports to >= 0.5 T apart (still below 1 T while the
# speed stays under 2 T per second).
# ROS 2 params file: simulator --ros-args --params-file config/biaxial_4096.yaml
simulator:
  ros__parameters:
    n: 4096
    seed: 1
    threads: 2
    sync_mode: lockstep
    control_period: 0.1
    observables_period: 0.1
    snapshot_period: 0.5
    snapshot_max_rate_hz: 2.0
    preparation_report_period: 5.0
    failure:
      strain_threshold: 0.05
    stop_after_failure: 10.0
    t_end: 2000.0
loader:
  ros__parameters:
    protocol: linear
    f0: 0.8
    alpha: 1.28e-2
analyzer:
  ros__parameters:
    snapshot_topics: [particles, contacts]
    structure:
      period: 0.5

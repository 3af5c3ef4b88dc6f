# N = 4096 under membranes (model.md sec. 3, issue 5): the side walls are
# replaced by membranes of boundary grains, k_mem = 0.67; the top and bottom
# walls stay rigid and loaded. Otherwise as biaxial_4096.yaml (snapshots and
# structure reports every 0.5 T, at most 2 per second; hours to failure).
#
# `boundary`, `k_mem` and `settle` are simulator parameters (README).
# `settle`: time the rigid-box packing relaxes under the membranes
# (friction off) before loading from t = 0; flat sides bulge under a
# membrane first. The analyzer's stiffness matrix includes the
# membranes (Walls.membrane_*: a string of tension k_mem per side).
# sigma_x and sigma_y are the virial of the forces on the grains: the
# membranes confine about equally in x and y (2 k_mem each way), f_y adds
# to y (README, membranes).
# ROS 2 params file: simulator --ros-args --params-file config/membrane_4096.yaml
simulator:
  ros__parameters:
    n: 4096
    seed: 1
    threads: 2
    boundary: membrane
    k_mem: 0.67
    settle: 10.0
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

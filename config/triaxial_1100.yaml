# 3D triaxial test (model.md sec. 3, 6): N = 1100 spheres in six walls, the
# force on the z walls raised at alpha = 1.28e-2 (model.md, N > 100), the
# four side walls at f0.
# ROS 2 params file for the simulator, loader and analyzer nodes:
#   scripts/run.sh config/triaxial_1100.yaml
# Units are model units (shared/model.md sec. 1), in 3D: force p L^2,
# mass rho L^3, time T = L sqrt(rho/p).
# Not run to failure yet. Measured on a shared 2-core machine before the 3D
# AVX2 pair kernel: dt = 2.9e-6, ~2.6e3 steps/s with 2 threads (134 s per T
# at the start of the preparation), so the preparation took ~2 h and the
# loading to failure (~70 T, as at N = 94) ~3 h more; the kernel (session 7)
# makes a 3D step ~1.44x faster on one thread (~3.5 h in all).
simulator:
  ros__parameters:
    dim: 3
    n: 1100
    seed: 1
    threads: 2
    sync_mode: lockstep
    control_period: 0.1
    observables_period: 0.1
    # ~140 KB per 3D snapshot; the stiffness analysis is sparse here
    # (6606 dofs: no kernel, damped least squares).
    snapshot_period: 1.0
    failure:
      strain_threshold: 0.05
    stop_after_failure: 10.0
    t_end: 3000.0
loader:
  ros__parameters:
    protocol: linear
    f0: 0.8
    alpha: 1.28e-2
analyzer:
  ros__parameters:
    snapshot_topics: [particles, contacts]

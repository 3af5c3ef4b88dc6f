# Where failure gathers (model.md section 8, 2D): local sliding over boxes,
# the clustering test, triangles, rolling bands and the Mohr-Coulomb angle of
# one snapshot, published by the analyzer (topic e.g. /structure) for
# snapshots at t >= 0 at its `structure.period`.
#
# Boxes: squares of side 8 r_av, grains assigned once from the first snapshot
# at t >= 0, four lattices offset by half a box; only contacts between two
# grains of the same box count, no wall contacts. The sample of the box
# statistics is every box of the four lattices holding a grain.
# Angles in degrees from +x, counter-clockwise, in [0, 180).
# NaN where a quantity is undefined (said per field).

# Publication time (ROS time of the publisher).
builtin_interfaces/Time stamp
# Simulation step of the snapshot (ParticleStates and Contacts of this step).
uint64 step
# Simulation time of the snapshot [L sqrt(rho/p)].
float64 time
# Load f/f0 of the snapshot's step (NaN if its Observables were not seen).
float64 f_over_f0
# Box side 8 r_av [L] and the number of boxes in the sample (occupied boxes of the four lattices).
float64 box_side
uint32 boxes
# Local sliding contacts M_s per box: mean and (n - 1)-normalized variance over the sample.
float64 sliding_mean
float64 sliding_variance
# Clustering t-test [5.4]: the thesis' t = (sigma^2 - mean) / sqrt(2/(n-1)), and the
# index-of-dispersion form t = (sigma^2/mean - 1) / sqrt(2/(n-1)) (NaN when mean = 0).
# t < 0: sliding contacts spread evenly, t > 0: clustered.
float64 t_thesis
float64 t_dispersion
# Since the previous report (NaN on the first): mean |dM_s| over the sample, and of the
# boxes with M_s >= 2 before, the fraction with M_s = 0 now (NaN if none had M_s >= 2).
float64 mean_abs_sliding_change
float64 emptied_fraction
# Triangles (three grains in mutual contact): all, with no sliding contact, and those
# of each kind whose centroid lies in the band region (the strip of half width
# band_half_width along band_direction through the box centre).
uint32 triangles
uint32 triangles_non_sliding
uint32 triangles_in_band
uint32 triangles_non_sliding_in_band
float64 band_half_width
# Rolling velocity v_r = r_i r_j/(r_i + r_j) |w_i - w_j| [7.2] of the grain-grain contacts in
# the circle at the box centre (radius: half the shorter box side less two grain layers, 4 r_av),
# projected on the line at Theta = 0..179 deg in 140 bins: sigma_r[Theta] is the variance of
# the bin means [sqrt(p/rho)^2]; 180 entries.
float64 circle_radius
uint32 contacts_in_circle
float64[] sigma_r
# Theta of the largest sigma_r (across the band) [deg], and the band direction theta_peak + 90 mod 180 [deg].
float64 theta_peak
float64 band_direction
# nu = (B + D)/(A + C), A..D the sums of sigma_r within 15 deg of 0, 45, 90, 135 deg: > 1 diagonal bands.
float64 nu
# Number of bands across the line at theta_peak from the truncated Fourier series of its
# binned profile with n = 5, 10, 20, 30, 40 terms (in this order) (two zero crossings of the series minus its mean per band).
uint32[5] bands
# Mohr-Coulomb angle alpha_MC = 45 deg - phi/2, sin(phi) = (sigma_2 - sigma_1)/(sigma_2 + sigma_1),
# from the Walls stresses of this step [deg]; NaN without them. The failure planes make this
# angle with the direction of the larger principal stress.
float64 mohr_coulomb_angle
# Pearson correlation over the sample of local M_s and the box's mean rolling velocity [7.8]
# (NaN when either is constant).
float64 rolling_sliding_correlation

//! The local-structure analysis of the snapshots (model.md 8), wired from
//! `granular_analysis::structure`: boxes assigned once from the first
//! snapshot at t >= 0, then per report the local sliding and its change, the
//! clustering test, triangles in and out of the band found by the rolling
//! profile, nu, the number of bands, the Mohr-Coulomb angle and the
//! correlation of local sliding and rolling. It runs on the main thread: for
//! N <= 4096 one report costs a few milliseconds (180 projections of the
//! contacts in the circle), far below the snapshot period.

use granular_analysis::structure::{
    local_fields, mohr_coulomb_angle, pearson, rolling_velocity, triangles, Band, BandProfile,
    BoxLattices, Clustering, LocalSliding, SlidingChange, BINS,
};
use granular_analysis::ContactNetwork2;
use granular_msgs::msg::{StructureReport, Walls};
use serde_json::{json, Value as Json};

/// Fourier terms for the number of bands (model.md 8), the order of
/// `StructureReport.bands`.
pub const BAND_TERMS: [usize; 5] = [5, 10, 20, 30, 40];

/// Settings of the structure analysis.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    /// Sim-time period of the reports; None: every snapshot.
    pub period: Option<f64>,
    /// Half width of the band region for the triangles, in r_av.
    pub band_half_width: f64,
}

/// The profiles kept for structure_profiles.json and the summary.
struct Kept {
    step: u64,
    time: f64,
    f_over_f0: f64,
    theta_peak: usize,
    sigma_r: Vec<f64>,
    across_45: Vec<f64>,
    across_135: Vec<f64>,
    across_band: Vec<f64>,
}

/// The analysis state across snapshots.
pub struct Structure {
    cfg: Config,
    lattices: Option<BoxLattices>,
    occupancy: [Vec<usize>; 4],
    previous: Option<LocalSliding>,
    last_time: Option<f64>,
    reports: Vec<StructureReport>,
    kept: Vec<Kept>,
}

/// Box centre and side lengths from the walls (axis 0: x, 1: y).
fn box_of(net: &ContactNetwork2) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for w in &net.walls {
        lo[w.axis] = lo[w.axis].min(w.position);
        hi[w.axis] = hi[w.axis].max(w.position);
    }
    (
        [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])],
        [hi[0] - lo[0], hi[1] - lo[1]],
    )
}

impl Structure {
    pub fn new(cfg: Config) -> Self {
        Self {
            cfg,
            lattices: None,
            occupancy: Default::default(),
            previous: None,
            last_time: None,
            reports: Vec::new(),
            kept: Vec::new(),
        }
    }

    /// Whether a snapshot at `time` is due for a report.
    pub fn due(&self, time: f64) -> bool {
        time >= 0.0
            && match (self.last_time, self.cfg.period) {
                (Some(last), Some(p)) => time >= last + p - 1e-9,
                (Some(last), None) => time > last,
                (None, _) => true,
            }
    }

    /// The report of one snapshot; `walls` of the same step for the
    /// Mohr-Coulomb angle (principal stresses sigma_x, sigma_y of the walls).
    pub fn report(
        &mut self,
        step: u64,
        net: &ContactNetwork2,
        walls: Option<&Walls>,
        f_over_f0: f64,
    ) -> StructureReport {
        let n = net.grains.len().max(1) as f64;
        let r_av = net.grains.iter().map(|g| g.radius).sum::<f64>() / n;
        let lattices = self.lattices.get_or_insert_with(|| {
            let l = BoxLattices::assign(net);
            self.occupancy = l.occupancy();
            l
        });
        let local = LocalSliding::of(lattices, net);
        let clustering = Clustering::of(local.sample(&self.occupancy));
        let change = self
            .previous
            .as_ref()
            .map(|p| SlidingChange::between(p, &local, &self.occupancy));
        let rolling = rolling_velocity(net);
        let (ms, vr) = local_fields(lattices, &local, &rolling);
        let (centre, side) = box_of(net);
        // Two grain layers (two diameters) to the walls.
        let radius = (0.5 * side[0].min(side[1]) - 4.0 * r_av).max(r_av);
        let profile = BandProfile::of(&rolling, centre, radius, BINS);
        let theta_peak = profile.peak();
        let band_direction = ((theta_peak + 90) % 180) as f64;
        let band = Band {
            centre,
            angle_deg: band_direction,
            half_width: self.cfg.band_half_width * r_av,
        };
        let tri = triangles(net, Some(&band));
        let mohr_coulomb = walls
            .and_then(|w| {
                (w.stress.len() >= 2)
                    .then(|| mohr_coulomb_angle(w.stress[0].abs(), w.stress[1].abs()))
            })
            .unwrap_or(f64::NAN);
        let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
        let msg = StructureReport {
            stamp: granular_msgs::builtin_interfaces::Time::now(),
            step,
            time: net.time,
            f_over_f0,
            box_side: lattices.side,
            boxes: ms.len() as u32,
            sliding_mean: nan(clustering.map(|c| c.mean)),
            sliding_variance: nan(clustering.map(|c| c.variance)),
            t_thesis: nan(clustering.map(|c| c.t_thesis)),
            t_dispersion: nan(clustering.and_then(|c| c.t_dispersion)),
            mean_abs_sliding_change: nan(change.map(|c| c.mean_abs_change)),
            emptied_fraction: nan(change.and_then(|c| c.emptied_fraction)),
            triangles: tri.all as u32,
            triangles_non_sliding: tri.non_sliding as u32,
            triangles_in_band: tri.all_in_band as u32,
            triangles_non_sliding_in_band: tri.non_sliding_in_band as u32,
            band_half_width: band.half_width,
            circle_radius: radius,
            contacts_in_circle: rolling
                .iter()
                .filter(|r| (r.point[0] - centre[0]).hypot(r.point[1] - centre[1]) <= radius)
                .count() as u32,
            sigma_r: profile.sigma_r.clone(),
            theta_peak: theta_peak as f64,
            band_direction,
            nu: profile.nu(),
            bands: BAND_TERMS.map(|t| profile.bands(theta_peak, t) as u32),
            mohr_coulomb_angle: mohr_coulomb,
            rolling_sliding_correlation: nan(pearson(&ms, &vr)),
        };
        self.kept.push(Kept {
            step,
            time: net.time,
            f_over_f0,
            theta_peak,
            sigma_r: profile.sigma_r.clone(),
            across_45: profile.profiles[45].clone(),
            across_135: profile.profiles[135].clone(),
            across_band: profile.profiles[theta_peak].clone(),
        });
        self.previous = Some(local);
        self.last_time = Some(net.time);
        self.reports.push(msg.clone());
        msg
    }

    /// structure_profiles.json: per report sigma_r(Theta) and the binned
    /// mean rolling velocity along the lines at 45 and 135 deg and at
    /// theta_peak (across the band), NaN (empty bins) as null.
    pub fn profiles(&self) -> Json {
        let reports: Vec<Json> = self
            .kept
            .iter()
            .map(|k| {
                json!({
                    "step": k.step, "time": k.time, "f_over_f0": k.f_over_f0,
                    "theta_peak": k.theta_peak, "sigma_r": k.sigma_r,
                    "profile_45": k.across_45, "profile_135": k.across_135,
                    "profile_across_band": k.across_band,
                })
            })
            .collect();
        json!({
            "bins": BINS,
            "theta_deg": "sigma_r[k] at Theta = k deg; profile_X: bin means of v_r along the line at X deg through the box centre, from -circle_radius to +circle_radius",
            "reports": reports,
        })
    }

    /// The summary.json keys: t_max over the loading (the first report,
    /// the prepared state with every contact still sliding at mu = 0, left
    /// out), and the values of the last report at or before `t_fail`.
    pub fn summary(&self, t_fail: Option<f64>) -> Json {
        let loading = self.reports.get(1..).unwrap_or(&[]);
        let finite = |x: f64| x.is_finite().then_some(x);
        let t_max = loading
            .iter()
            .filter_map(|r| finite(r.t_thesis))
            .max_by(f64::total_cmp);
        let at = t_fail.and_then(|t| loading.iter().rev().find(|r| r.time <= t));
        let bands = at.map(|r| {
            BAND_TERMS
                .iter()
                .zip(r.bands)
                .map(|(t, b)| (t.to_string(), json!(b)))
                .collect::<serde_json::Map<_, _>>()
        });
        json!({
            "clustering_t_max": t_max,
            "clustering_t_at_failure": at.and_then(|r| finite(r.t_thesis)),
            "clustering_t_dispersion_at_failure": at.and_then(|r| finite(r.t_dispersion)),
            "band_direction_at_failure": at.map(|r| r.band_direction),
            "bands_at_failure": bands,
            "nu_at_failure": at.and_then(|r| finite(r.nu)),
            "mohr_coulomb_angle_at_failure": at.and_then(|r| finite(r.mohr_coulomb_angle)),
            "rolling_sliding_correlation_at_failure": at.and_then(|r| finite(r.rolling_sliding_correlation)),
            "structure_at_failure_time": at.map(|r| r.time),
            "structure_reports": self.reports.len(),
        })
    }
}

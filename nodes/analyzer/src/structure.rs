//! The local-structure analysis of the snapshots (model.md 8), wired from
//! `granular_analysis::structure`: boxes assigned once from the first
//! snapshot at t >= 0, then per report the local sliding and its change, the
//! clustering test, triangles in and out of the band found by the rolling
//! profile, nu, the number of bands, the Mohr-Coulomb angle and the
//! correlation of local sliding and rolling. It runs on the main thread: one
//! report costs ~15 ms at N = 4096 (60 ms at 16384; `cargo bench -p
//! granular-analysis --bench structure`), mostly the 180 projections of the
//! contacts in the circle, well below the snapshot rate caps.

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

    /// Whether a snapshot at `time` is due for a report. Snapshots come
    /// every whole number of steps, so their spacing falls short of the
    /// period by up to dt/2: a report is due from 0.999 periods after the
    /// last (an exact test skipped every other snapshot, N = 4096).
    pub fn due(&self, time: f64) -> bool {
        time >= 0.0
            && match (self.last_time, self.cfg.period) {
                (Some(last), Some(p)) => time >= last + p * (1.0 - 1e-3),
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

#[cfg(test)]
mod tests {
    use super::*;
    use granular_analysis::{Contact, ContactStatus, Grain, Partner, Wall};

    /// Three touching grains (one triangle) and a fourth touching one of
    /// them, in a box of side 1; `sliding` marks the contact 0-1 sliding.
    fn net(time: f64, sliding: bool) -> ContactNetwork2 {
        let r = 0.05;
        let h = r * 3f64.sqrt();
        let pos = [[0.45, 0.45], [0.55, 0.45], [0.5, 0.45 + h], [0.65, 0.45]];
        let grains = pos
            .iter()
            .enumerate()
            .map(|(k, &position)| Grain {
                position,
                velocity: [0.0; 2],
                angular_velocity: 0.1 * k as f64,
                radius: r,
                mass: 1.0,
                inertia: 0.5 * r * r,
            })
            .collect();
        let walls = [(0, 1.0, 0.0), (0, -1.0, 1.0), (1, 1.0, 0.0), (1, -1.0, 1.0)]
            .map(|(axis, inward_sign, position)| Wall {
                axis,
                inward_sign,
                position,
                velocity: 0.0,
                mass: 1.0,
                external_force_rate: 0.0,
            })
            .to_vec();
        let contact = |i: usize, j: usize, s: bool| {
            let d = [pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]];
            let l = d[0].hypot(d[1]);
            Contact {
                i,
                partner: Partner::Grain(j),
                normal: [d[0] / l, d[1] / l],
                status: if s {
                    ContactStatus::Sliding
                } else {
                    ContactStatus::Closed
                },
                normal_force: 1.0,
                tangential_force: 0.0,
                kn: 1.0,
                kt: 1.0,
                mu: 0.5,
            }
        };
        ContactNetwork2 {
            time,
            grains,
            walls,
            contacts: vec![
                contact(0, 1, sliding),
                contact(1, 2, false),
                contact(0, 2, false),
                contact(1, 3, false),
            ],
            membranes: Vec::new(),
            accelerations: None,
        }
    }

    fn walls(stress: [f64; 2]) -> Walls {
        Walls {
            stress: stress.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn a_report_counts_triangles_and_takes_the_mohr_coulomb_angle_of_the_walls() {
        let mut s = Structure::new(Config {
            period: Some(1.0),
            band_half_width: 3.0,
        });
        assert!(s.due(0.0) && !s.due(-0.1));
        let m = s.report(7, &net(0.0, false), Some(&walls([-1.0, -2.0])), 1.0);
        assert_eq!((m.triangles, m.triangles_non_sliding), (1, 1));
        assert_eq!(m.sigma_r.len(), 180);
        assert_eq!(
            m.band_direction,
            ((m.theta_peak as usize + 90) % 180) as f64
        );
        // sin(phi) = (2 - 1)/(2 + 1).
        let expected = 45.0 - 0.5 * (1.0f64 / 3.0).asin().to_degrees();
        assert!((m.mohr_coulomb_angle - expected).abs() < 1e-12);
        assert!(m.mean_abs_sliding_change.is_nan(), "no previous report");
        assert!(!s.due(0.5) && s.due(1.0), "structure.period");
        assert!(
            s.due(1.0 - 1e-6),
            "a snapshot a step short of the period is due"
        );
        let m = s.report(8, &net(1.0, true), None, 1.1);
        assert_eq!((m.triangles, m.triangles_non_sliding), (1, 0));
        assert!(m.mohr_coulomb_angle.is_nan(), "no Walls of the step");
        assert!(
            m.mean_abs_sliding_change > 0.0,
            "one contact began to slide"
        );
    }

    #[test]
    fn the_summary_leaves_out_the_prepared_state_and_takes_the_report_before_failure() {
        let mut s = Structure::new(Config {
            period: None,
            band_half_width: 3.0,
        });
        let empty = s.summary(Some(1.0));
        assert!(empty["clustering_t_max"].is_null() && empty["bands_at_failure"].is_null());
        for (k, t) in [0.0, 1.0, 2.0, 3.0].into_iter().enumerate() {
            s.report(k as u64, &net(t, k == 0 || k == 3), None, 1.0 + t);
        }
        let all = s.reports.clone();
        let sum = s.summary(Some(2.5));
        let t_max = all[1..].iter().map(|r| r.t_thesis).fold(f64::MIN, f64::max);
        assert_eq!(sum["clustering_t_max"], json!(t_max));
        assert_eq!(sum["structure_at_failure_time"], json!(2.0));
        assert_eq!(sum["clustering_t_at_failure"], json!(all[2].t_thesis));
        assert_eq!(
            sum["bands_at_failure"].as_object().map(|m| m.len()),
            Some(5)
        );
        assert!(s.summary(None)["clustering_t_at_failure"].is_null());
    }
}

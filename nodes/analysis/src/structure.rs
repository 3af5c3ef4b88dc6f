//! Where failure gathers: local sliding, clustering, triangles and rolling
//! bands, model.md section 8 (2D).
//!
//! * [`BoxLattices`]: square boxes of side 8 r_av, grains assigned once (at
//!   t = 0), four lattices offset by half a box in x and y; only contacts
//!   between two grains of the same box count.
//! * [`LocalSliding`]: M and M_s per box; [`SlidingChange`] between two
//!   snapshots (mean |dM_s|, fraction of boxes going from M_s >= 2 to 0);
//!   [`Clustering`]: the t-test of [5.4] in both forms.
//! * [`triangles`]: three grains in mutual contact, all and non-sliding,
//!   inside and outside a band region.
//! * [`rolling_velocity`] [7.2], [`BandProfile`]: the contacts inside the
//!   central circle projected on a line at angle Theta; `sigma_r(Theta)`,
//!   `nu`, the number of bands from truncated Fourier series;
//!   [`mohr_coulomb_angle`]; [`pearson`] for the correlation of local M_s and
//!   rolling [7.8].

use crate::network::{ContactNetwork2, ContactStatus, Partner};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Grain-grain contacts of a snapshot as `(i, j, sliding)`, `i < j`.
fn grain_pairs(net: &ContactNetwork2) -> Vec<(usize, usize, bool)> {
    net.contacts
        .iter()
        .filter_map(|c| match c.partner {
            Partner::Grain(j) => Some((c.i.min(j), c.i.max(j), c.status == ContactStatus::Sliding)),
            Partner::Wall(_) => None,
        })
        .collect()
}

/// Four lattices of square boxes, each grain assigned to one box per lattice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxLattices {
    /// Box side: 8 r_av.
    pub side: f64,
    /// Boxes per lattice along x and y.
    pub shape: [usize; 2],
    /// `assignment[l][g]`: the box of grain g in lattice l (row-major, iy * nx + ix).
    pub assignment: [Vec<usize>; 4],
}

impl BoxLattices {
    /// Boxes over the bounding box of the grains of `net` (the snapshot at
    /// t = 0), lattices offset by (0, 0), (s/2, 0), (0, s/2), (s/2, s/2).
    pub fn assign(net: &ContactNetwork2) -> Self {
        let n = net.grains.len().max(1);
        let r_av = net.grains.iter().map(|g| g.radius).sum::<f64>() / n as f64;
        let side = 8.0 * r_av;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for g in &net.grains {
            for a in 0..2 {
                lo[a] = lo[a].min(g.position[a]);
                hi[a] = hi[a].max(g.position[a]);
            }
        }
        // One extra box per axis holds the half-box offset.
        let shape: [usize; 2] =
            std::array::from_fn(|a| (((hi[a] - lo[a]) / side).floor() as usize) + 2);
        let assignment = std::array::from_fn(|l| {
            let offset = [0.5 * side * (l % 2) as f64, 0.5 * side * (l / 2) as f64];
            net.grains
                .iter()
                .map(|g| {
                    let ix = ((g.position[0] - lo[0] + offset[0]) / side) as usize;
                    let iy = ((g.position[1] - lo[1] + offset[1]) / side) as usize;
                    iy.min(shape[1] - 1) * shape[0] + ix.min(shape[0] - 1)
                })
                .collect()
        });
        BoxLattices {
            side,
            shape,
            assignment,
        }
    }

    /// Boxes per lattice.
    pub fn boxes(&self) -> usize {
        self.shape[0] * self.shape[1]
    }

    /// Per lattice, per box: the number of grains assigned to it.
    pub fn occupancy(&self) -> [Vec<usize>; 4] {
        std::array::from_fn(|l| {
            let mut count = vec![0; self.boxes()];
            self.assignment[l].iter().for_each(|&b| count[b] += 1);
            count
        })
    }
}

/// Contacts `M` and sliding contacts `M_s` per box, same-box grain pairs only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalSliding {
    /// `contacts[l][b]`, `sliding[l][b]` for lattice l, box b.
    pub contacts: [Vec<u32>; 4],
    pub sliding: [Vec<u32>; 4],
}

impl LocalSliding {
    pub fn of(lattices: &BoxLattices, net: &ContactNetwork2) -> Self {
        let pairs = grain_pairs(net);
        let count = |l: usize, only_sliding: bool| {
            let a = &lattices.assignment[l];
            let mut c = vec![0u32; lattices.boxes()];
            for &(i, j, s) in &pairs {
                if a[i] == a[j] && (s || !only_sliding) {
                    c[a[i]] += 1;
                }
            }
            c
        };
        LocalSliding {
            contacts: std::array::from_fn(|l| count(l, false)),
            sliding: std::array::from_fn(|l| count(l, true)),
        }
    }

    /// The boxes of all four lattices that hold at least one grain, in
    /// lattice order: the sample over which the statistics are taken.
    pub fn sample<'a>(&'a self, occupancy: &'a [Vec<usize>; 4]) -> impl Iterator<Item = u32> + 'a {
        (0..4).flat_map(move |l| {
            self.sliding[l]
                .iter()
                .zip(&occupancy[l])
                .filter(|(_, &o)| o > 0)
                .map(|(&s, _)| s)
        })
    }
}

/// How local sliding changed between two snapshots.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlidingChange {
    /// Mean |dM_s| over the occupied boxes of the four lattices.
    pub mean_abs_change: f64,
    /// Of the boxes with M_s >= 2 before, the fraction with M_s = 0 after;
    /// None when no box had M_s >= 2.
    pub emptied_fraction: Option<f64>,
}

impl SlidingChange {
    pub fn between(
        before: &LocalSliding,
        after: &LocalSliding,
        occupancy: &[Vec<usize>; 4],
    ) -> Self {
        let pairs: Vec<(u32, u32)> = before
            .sample(occupancy)
            .zip(after.sample(occupancy))
            .collect();
        let n = pairs.len().max(1) as f64;
        let mean_abs_change = pairs
            .iter()
            .map(|&(a, b)| (a as f64 - b as f64).abs())
            .sum::<f64>()
            / n;
        let busy = pairs.iter().filter(|(a, _)| *a >= 2).count();
        let emptied = pairs.iter().filter(|&&(a, b)| a >= 2 && b == 0).count();
        SlidingChange {
            mean_abs_change,
            emptied_fraction: (busy > 0).then(|| emptied as f64 / busy as f64),
        }
    }
}

/// The clustering test of sliding contacts over boxes [5.4].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clustering {
    /// Number of boxes n.
    pub boxes: usize,
    /// Mean and (n - 1)-normalized variance of M_s per box.
    pub mean: f64,
    pub variance: f64,
    /// The thesis' form: t = (sigma^2 - mean) / sqrt(2 / (n - 1)).
    pub t_thesis: f64,
    /// The index of dispersion D = sigma^2 / mean and its t = (D - 1) / sqrt(2 / (n - 1)).
    pub t_dispersion: Option<f64>,
}

impl Clustering {
    /// None for fewer than two boxes.
    pub fn of(counts: impl IntoIterator<Item = u32>) -> Option<Self> {
        let x: Vec<f64> = counts.into_iter().map(f64::from).collect();
        let n = x.len();
        if n < 2 {
            return None;
        }
        let mean = x.iter().sum::<f64>() / n as f64;
        let variance = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let scale = (2.0 / (n - 1) as f64).sqrt();
        Some(Clustering {
            boxes: n,
            mean,
            variance,
            t_thesis: (variance - mean) / scale,
            t_dispersion: (mean > 0.0).then(|| (variance / mean - 1.0) / scale),
        })
    }
}

/// A straight band: the points within `half_width` of the line through
/// `centre` along the direction `angle_deg` (from +x, counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub centre: [f64; 2],
    pub angle_deg: f64,
    pub half_width: f64,
}

impl Band {
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let a = self.angle_deg.to_radians();
        // Distance to the line: the component along its normal.
        let d = -(p[0] - self.centre[0]) * a.sin() + (p[1] - self.centre[1]) * a.cos();
        d.abs() <= self.half_width
    }
}

/// Triangles of grains in mutual contact.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriangleCounts {
    pub all: usize,
    /// With none of the three contacts sliding.
    pub non_sliding: usize,
    /// Of those, with the centroid inside the band region (0 without a band).
    pub all_in_band: usize,
    pub non_sliding_in_band: usize,
}

/// Counts the triangles of `net`'s grain-grain contacts, each once.
pub fn triangles(net: &ContactNetwork2, band: Option<&Band>) -> TriangleCounts {
    let n = net.grains.len();
    // Upper neighbours of each grain, sorted, with the contact's sliding flag.
    let mut up: Vec<Vec<(usize, bool)>> = vec![Vec::new(); n];
    for (i, j, s) in grain_pairs(net) {
        up[i].push((j, s));
    }
    up.iter_mut().for_each(|v| {
        v.sort_unstable();
        v.dedup_by_key(|e| e.0)
    });
    let mut t = TriangleCounts::default();
    for i in 0..n {
        for (a, &(j, s_ij)) in up[i].iter().enumerate() {
            for &(k, s_ik) in &up[i][a + 1..] {
                // j < k both above i: the triangle needs the contact j-k.
                if let Ok(p) = up[j].binary_search_by_key(&k, |e| e.0) {
                    let quiet = !(s_ij || s_ik || up[j][p].1);
                    let inside = band.is_some_and(|b| {
                        let g = |q: usize| net.grains[q].position;
                        let c = [
                            (g(i)[0] + g(j)[0] + g(k)[0]) / 3.0,
                            (g(i)[1] + g(j)[1] + g(k)[1]) / 3.0,
                        ];
                        b.contains(c)
                    });
                    t.all += 1;
                    t.non_sliding += quiet as usize;
                    t.all_in_band += inside as usize;
                    t.non_sliding_in_band += (quiet && inside) as usize;
                }
            }
        }
    }
    t
}

/// A grain-grain contact's rolling velocity v_r = r_i r_j / (r_i + r_j)
/// |w_i - w_j| [7.2] and the contact point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rolling {
    pub i: usize,
    pub j: usize,
    pub point: [f64; 2],
    pub speed: f64,
}

pub fn rolling_velocity(net: &ContactNetwork2) -> Vec<Rolling> {
    net.contacts
        .iter()
        .filter_map(|c| {
            let Partner::Grain(j) = c.partner else {
                return None;
            };
            let (gi, gj) = (&net.grains[c.i], &net.grains[j]);
            let (ri, rj) = (gi.radius, gj.radius);
            Some(Rolling {
                i: c.i,
                j,
                point: [
                    gi.position[0] + ri * c.normal[0],
                    gi.position[1] + ri * c.normal[1],
                ],
                speed: ri * rj / (ri + rj) * (gi.angular_velocity - gj.angular_velocity).abs(),
            })
        })
        .collect()
}

/// The mean rolling velocity across the sample, binned along lines at
/// every whole degree Theta in [0, 180).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BandProfile {
    /// `sigma_r[theta]`: variance of the bin means along the line at `theta` deg.
    pub sigma_r: Vec<f64>,
    /// Bin means along the line at each Theta (NaN for empty bins).
    pub profiles: Vec<Vec<f64>>,
}

/// Bins along the projection line (model.md: ~140).
pub const BINS: usize = 140;

impl BandProfile {
    /// The contacts within `radius` of `centre`, projected on the line at
    /// each Theta through the centre (coordinate s = (p - centre) . e_Theta),
    /// `bins` equal bins over [-radius, radius]. A band along the direction
    /// phi gives its largest sigma_r at Theta = phi - 90 deg: across it.
    pub fn of(rolling: &[Rolling], centre: [f64; 2], radius: f64, bins: usize) -> Self {
        let inside: Vec<&Rolling> = rolling
            .iter()
            .filter(|r| (r.point[0] - centre[0]).hypot(r.point[1] - centre[1]) <= radius)
            .collect();
        let (mut sigma_r, mut profiles) = (Vec::with_capacity(180), Vec::with_capacity(180));
        for theta in 0..180 {
            let a = (theta as f64).to_radians();
            let (mut sum, mut count) = (vec![0.0; bins], vec![0usize; bins]);
            for r in &inside {
                let s = (r.point[0] - centre[0]) * a.cos() + (r.point[1] - centre[1]) * a.sin();
                let b = (((s + radius) / (2.0 * radius)) * bins as f64) as usize;
                let b = b.min(bins - 1);
                sum[b] += r.speed;
                count[b] += 1;
            }
            let means: Vec<f64> = sum
                .iter()
                .zip(&count)
                .map(|(&s, &c)| if c > 0 { s / c as f64 } else { f64::NAN })
                .collect();
            let filled: Vec<f64> = means.iter().copied().filter(|m| !m.is_nan()).collect();
            let m = filled.iter().sum::<f64>() / filled.len().max(1) as f64;
            let var = filled.iter().map(|x| (x - m).powi(2)).sum::<f64>()
                / filled.len().saturating_sub(1).max(1) as f64;
            sigma_r.push(var);
            profiles.push(means);
        }
        BandProfile { sigma_r, profiles }
    }

    /// Theta (deg) of the largest sigma_r.
    pub fn peak(&self) -> usize {
        (0..self.sigma_r.len())
            .max_by(|&a, &b| self.sigma_r[a].total_cmp(&self.sigma_r[b]))
            .unwrap_or(0)
    }

    /// nu = (B + D) / (A + C), A..D the sums of sigma_r within 15 deg of
    /// 0, 45, 90 and 135 deg: above 1 when diagonal bands dominate.
    pub fn nu(&self) -> f64 {
        let sum_near = |c: i32| -> f64 {
            (-15..=15)
                .map(|d| self.sigma_r[(c + d).rem_euclid(180) as usize])
                .sum()
        };
        (sum_near(45) + sum_near(135)) / (sum_near(0) + sum_near(90))
    }

    /// Bands across the line at `theta` from the profile's truncated Fourier
    /// series with `terms` terms: two zero crossings of (series - mean) per
    /// band. Empty bins take the profile's mean.
    pub fn bands(&self, theta: usize, terms: usize) -> usize {
        let p = &self.profiles[theta];
        let filled: Vec<f64> = p.iter().copied().filter(|x| !x.is_nan()).collect();
        if filled.is_empty() {
            return 0;
        }
        let mean = filled.iter().sum::<f64>() / filled.len() as f64;
        let y: Vec<f64> = p
            .iter()
            .map(|&x| if x.is_nan() { 0.0 } else { x - mean })
            .collect();
        let n = y.len();
        let series = truncated_fourier(&y, terms);
        // Crossings on the open interval (the ends of the window are not edges of a band).
        let crossings = (1..n)
            .filter(|&k| series[k - 1].signum() != series[k].signum() && series[k] != 0.0)
            .count();
        crossings / 2
    }
}

/// The series of sines and cosines of y up to `terms` (periodic on the
/// window), evaluated at the samples; the constant term is left out.
fn truncated_fourier(y: &[f64], terms: usize) -> Vec<f64> {
    let n = y.len();
    let w = 2.0 * PI / n as f64;
    let mut out = vec![0.0; n];
    for m in 1..=terms.min(n / 2) {
        let (mut a, mut b) = (0.0, 0.0);
        for (k, &v) in y.iter().enumerate() {
            a += v * (w * (m * k) as f64).cos();
            b += v * (w * (m * k) as f64).sin();
        }
        let (a, b) = (2.0 * a / n as f64, 2.0 * b / n as f64);
        for (k, o) in out.iter_mut().enumerate() {
            *o += a * (w * (m * k) as f64).cos() + b * (w * (m * k) as f64).sin();
        }
    }
    out
}

/// The Mohr-Coulomb angle alpha_MC = 45 deg - phi/2, sin(phi) = (sigma_2 -
/// sigma_1) / (sigma_2 + sigma_1), sigma_2 the larger principal stress (deg).
pub fn mohr_coulomb_angle(sigma_1: f64, sigma_2: f64) -> f64 {
    let (lo, hi) = (sigma_1.min(sigma_2), sigma_1.max(sigma_2));
    let phi = ((hi - lo) / (hi + lo)).asin().to_degrees();
    45.0 - 0.5 * phi
}

/// Pearson's correlation of two equally long samples; None when either is
/// constant or they are shorter than 2.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len();
    if n != b.len() || n < 2 {
        return None;
    }
    let (ma, mb) = (
        a.iter().sum::<f64>() / n as f64,
        b.iter().sum::<f64>() / n as f64,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// Per box of the four lattices (occupied boxes, lattice order): local M_s
/// and the mean rolling velocity of its same-box contacts (0 without any),
/// the two fields whose correlation is [7.8].
pub fn local_fields(
    lattices: &BoxLattices,
    local: &LocalSliding,
    rolling: &[Rolling],
) -> (Vec<f64>, Vec<f64>) {
    let occupancy = lattices.occupancy();
    let (mut ms, mut vr) = (Vec::new(), Vec::new());
    for (l, (a, occupied)) in lattices.assignment.iter().zip(&occupancy).enumerate() {
        let (mut sum, mut count) = (vec![0.0; lattices.boxes()], vec![0usize; lattices.boxes()]);
        for r in rolling {
            if a[r.i] == a[r.j] {
                sum[a[r.i]] += r.speed;
                count[a[r.i]] += 1;
            }
        }
        for b in 0..lattices.boxes() {
            if occupied[b] > 0 {
                ms.push(local.sliding[l][b] as f64);
                vr.push(if count[b] > 0 {
                    sum[b] / count[b] as f64
                } else {
                    0.0
                });
            }
        }
    }
    (ms, vr)
}

//! Model.md section 8 on synthetic inputs whose answers are known.

use granular_analysis::structure::{
    local_fields, mohr_coulomb_angle, pearson, triangles, Band, BandProfile, BoxLattices,
    Clustering, LocalSliding, Rolling, SlidingChange, BINS,
};
use granular_analysis::{Contact, ContactNetwork2, ContactStatus, Grain, Partner, TwoD};

fn grain(x: f64, y: f64, r: f64, w: f64) -> Grain<TwoD> {
    Grain {
        position: [x, y],
        velocity: [0.0, 0.0],
        angular_velocity: w,
        radius: r,
        mass: 1.0,
        inertia: 0.5 * r * r,
    }
}

fn contact(net: &ContactNetwork2, i: usize, j: usize, sliding: bool) -> Contact<TwoD> {
    let (a, b) = (net.grains[i].position, net.grains[j].position);
    let d = (b[0] - a[0]).hypot(b[1] - a[1]);
    Contact {
        i,
        partner: Partner::Grain(j),
        normal: [(b[0] - a[0]) / d, (b[1] - a[1]) / d],
        status: if sliding {
            ContactStatus::Sliding
        } else {
            ContactStatus::Closed
        },
        normal_force: 1.0,
        tangential_force: if sliding { 0.25 } else { 0.1 },
        kn: 1600.0,
        kt: 400.0,
        mu: 0.25,
    }
}

fn network(grains: Vec<Grain<TwoD>>) -> ContactNetwork2 {
    ContactNetwork2 {
        time: 0.0,
        grains,
        walls: vec![],
        contacts: vec![],
        membranes: Vec::new(),
        accelerations: None,
    }
}

/// A square lattice of `n x n` unit-spaced disks (r = 0.5), contacts with the
/// right and upper neighbours.
fn square(n: usize) -> ContactNetwork2 {
    let mut net = network(
        (0..n * n)
            .map(|k| grain((k % n) as f64, (k / n) as f64, 0.5, 0.0))
            .collect(),
    );
    for k in 0..n * n {
        if k % n + 1 < n {
            net.contacts.push(contact(&net, k, k + 1, false));
        }
        if k / n + 1 < n {
            net.contacts.push(contact(&net, k, k + n, false));
        }
    }
    net
}

/// A triangular lattice patch: rows of `n` disks, alternate rows shifted.
fn triangular(n: usize, rows: usize) -> ContactNetwork2 {
    let h = 3f64.sqrt() / 2.0;
    let at = |i: usize, j: usize| j * n + i;
    let mut net = network(
        (0..n * rows)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                grain(i as f64 + 0.5 * (j % 2) as f64, j as f64 * h, 0.5, 0.0)
            })
            .collect(),
    );
    for j in 0..rows {
        for i in 0..n {
            if i + 1 < n {
                net.contacts
                    .push(contact(&net, at(i, j), at(i + 1, j), false));
            }
            if j + 1 < rows {
                // Up-left and up-right neighbours of a shifted or unshifted row.
                let (l, r) = if j % 2 == 0 {
                    (i.checked_sub(1), Some(i))
                } else {
                    (Some(i), Some(i + 1))
                };
                for k in [l, r].into_iter().flatten().filter(|&k| k < n) {
                    net.contacts
                        .push(contact(&net, at(i, j), at(k, j + 1), false));
                }
            }
        }
    }
    net
}

#[test]
fn triangle_counts_of_small_lattices() {
    // A square lattice has no triangles.
    assert_eq!(triangles(&square(4), None).all, 0);
    // Two adjacent rows of n disks form 2 (n - 1) triangles.
    assert_eq!(triangles(&triangular(3, 2), None).all, 4);
    let patch = triangular(4, 4);
    let t = triangles(&patch, None);
    assert_eq!(t.all, 3 * 6);
    assert_eq!(t.non_sliding, t.all);
    // One sliding contact takes out exactly the triangles it is a side of
    // (an inner contact: two).
    let mut s = patch.clone();
    let inner = s
        .contacts
        .iter()
        .position(|c| c.i == 5 && c.partner == Partner::Grain(6))
        .unwrap();
    s.contacts[inner].status = ContactStatus::Sliding;
    let ts = triangles(&s, None);
    assert_eq!((ts.all, ts.non_sliding), (t.all, t.all - 2));
    // A band through the middle row holds some, not all.
    let band = Band {
        centre: [1.5, 1.3],
        angle_deg: 0.0,
        half_width: 0.5,
    };
    let tb = triangles(&patch, Some(&band));
    assert!(tb.all_in_band > 0 && tb.all_in_band < tb.all, "{tb:?}");
}

#[test]
fn spread_and_clustered_sliding_give_t_of_opposite_sign() {
    // 16 boxes: the same number of sliding contacts in every box (even), or
    // all of them in one (clustered).
    let even = Clustering::of(vec![3u32; 16]).unwrap();
    let mut lumped = vec![0u32; 16];
    lumped[5] = 48;
    let clustered = Clustering::of(lumped).unwrap();
    assert!(even.t_thesis < 0.0 && clustered.t_thesis > 0.0);
    assert!(even.t_dispersion.unwrap() < 0.0 && clustered.t_dispersion.unwrap() > 0.0);
    // Poisson-like counts (variance = mean) give t = 0 in the dispersion form.
    let p = Clustering::of(vec![0u32, 2, 1, 3, 1, 2, 0, 1]).unwrap();
    assert!((p.variance - p.mean).abs() < 1e-12 || p.t_dispersion.unwrap().abs() < 1.0);
}

#[test]
fn boxes_count_only_same_box_contacts_and_track_changes() {
    // 32 x 32 square lattice of unit spacing: r_av = 0.5, box side 4.
    let mut net = square(32);
    let lattices = BoxLattices::assign(&net);
    assert_eq!(lattices.side, 4.0);
    let occupancy = lattices.occupancy();
    // Lattice 0: boxes of 4 x 4 grains, 24 same-box contacts each.
    let local = LocalSliding::of(&lattices, &net);
    let full: Vec<u32> = local.contacts[0]
        .iter()
        .zip(&occupancy[0])
        .filter(|(_, &o)| o == 16)
        .map(|(&c, _)| c)
        .collect();
    assert!(
        !full.is_empty() && full.iter().all(|&c| c == 24),
        "{full:?}"
    );
    // Make every contact in the first box of lattice 0 slide, then stop.
    let first = lattices.assignment[0][0];
    for c in net.contacts.iter_mut() {
        let Partner::Grain(j) = c.partner else {
            unreachable!()
        };
        if lattices.assignment[0][c.i] == first && lattices.assignment[0][j] == first {
            c.status = ContactStatus::Sliding;
        }
    }
    let sliding = LocalSliding::of(&lattices, &net);
    assert_eq!(sliding.sliding[0][first], 24);
    let quiet = LocalSliding::of(&lattices, &square(32));
    let change = SlidingChange::between(&sliding, &quiet, &occupancy);
    assert!(change.mean_abs_change > 0.0);
    // Every box with M_s >= 2 (in any lattice) went to 0.
    assert_eq!(change.emptied_fraction, Some(1.0));
    assert_eq!(
        SlidingChange::between(&quiet, &quiet, &occupancy).emptied_fraction,
        None
    );
}

/// Contacts on a fine grid over the unit disk, rolling fast within a strip
/// (a fifth of the width) along `band_deg` through the centre, slowly elsewhere.
fn banded_rolling(band_deg: f64) -> Vec<Rolling> {
    let band = Band {
        centre: [0.0, 0.0],
        angle_deg: band_deg,
        half_width: 0.2,
    };
    let mut out = vec![];
    let m = 120;
    for a in 0..m {
        for b in 0..m {
            let p = [
                2.0 * a as f64 / m as f64 - 1.0,
                2.0 * b as f64 / m as f64 - 1.0,
            ];
            if p[0].hypot(p[1]) <= 1.0 {
                out.push(Rolling {
                    i: 0,
                    j: 1,
                    point: p,
                    speed: if band.contains(p) { 1.0 } else { 0.05 },
                });
            }
        }
    }
    out
}

#[test]
fn a_rolling_band_at_135_deg_is_found_across_it() {
    let profile = BandProfile::of(&banded_rolling(135.0), [0.0, 0.0], 1.0, BINS);
    // Projected across the band (Theta = 135 - 90 = 45 deg) the bins split
    // into band and rest: the largest variance; along it, none.
    let peak = profile.peak();
    assert!((peak as i32 - 45).abs() <= 2, "peak at {peak}");
    assert!(profile.sigma_r[135] < 0.2 * profile.sigma_r[peak]);
    // Diagonal bands: nu > 1; a band along x: nu < 1.
    assert!(profile.nu() > 1.0);
    let flat = BandProfile::of(&banded_rolling(0.0), [0.0, 0.0], 1.0, BINS);
    assert!(flat.nu() < 1.0 && (flat.peak() as i32 - 90).abs() <= 2);
    for terms in [5, 10, 20, 30, 40] {
        assert_eq!(profile.bands(peak, terms), 1, "{terms} terms");
    }
    // Two parallel bands are two.
    let mut two = banded_rolling(135.0);
    let shifted = Band {
        centre: [0.5, 0.5],
        angle_deg: 135.0,
        half_width: 0.2,
    };
    two.iter_mut()
        .filter(|r| shifted.contains(r.point))
        .for_each(|r| r.speed = 1.0);
    let p2 = BandProfile::of(&two, [0.0, 0.0], 1.0, BINS);
    assert_eq!(p2.bands(p2.peak(), 20), 2);
}

#[test]
fn mohr_coulomb_angle_and_correlation() {
    // Isotropic stress: phi = 0, alpha = 45 deg; sigma_2 = 3 sigma_1: sin phi = 1/2.
    assert!((mohr_coulomb_angle(1.0, 1.0) - 45.0).abs() < 1e-12);
    assert!((mohr_coulomb_angle(1.0, 3.0) - 30.0).abs() < 1e-12);
    let a = [1.0, 4.0, 2.0, 8.0, 5.0];
    assert!((pearson(&a, &a).unwrap() - 1.0).abs() < 1e-12);
    let neg: Vec<f64> = a.iter().map(|x| -2.0 * x + 1.0).collect();
    assert!((pearson(&a, &neg).unwrap() + 1.0).abs() < 1e-12);
    assert_eq!(pearson(&a, &[1.0; 5]), None);
}

#[test]
fn local_sliding_and_rolling_fields_line_up_by_box() {
    // Grains spinning only in the first box of lattice 0, where contacts slide.
    let mut net = square(16);
    let lattices = BoxLattices::assign(&net);
    let first = lattices.assignment[0][0];
    for g in 0..net.grains.len() {
        if lattices.assignment[0][g] == first {
            net.grains[g].angular_velocity = if g % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    for c in net.contacts.iter_mut() {
        let Partner::Grain(j) = c.partner else {
            unreachable!()
        };
        if lattices.assignment[0][c.i] == first && lattices.assignment[0][j] == first {
            c.status = ContactStatus::Sliding;
        }
    }
    let local = LocalSliding::of(&lattices, &net);
    let rolling = granular_analysis::structure::rolling_velocity(&net);
    let (ms, vr) = local_fields(&lattices, &local, &rolling);
    assert_eq!(ms.len(), vr.len());
    // The offset lattices' boxes straddle the edge of the spinning region
    // (contacts there roll without sliding): strongly, not fully, correlated.
    assert!(pearson(&ms, &vr).unwrap() > 0.8);
}

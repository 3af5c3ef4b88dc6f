//! The 2D membrane boundary (model.md sec. 3, `membrane.rs`): the chains it
//! finds, its forces, and runs under it.

use granular_dem2d as dem;

use dem::math::Vector;
use dem::membrane::{anchors, find_chains, STRIPE_FACTOR};
use dem::observables::Observables;
use dem::preparation::{gas, prepare, simulation_of};
use dem::protocol::LoadingProtocol;
use dem::{Boundary, LinearSpringDashpot, SimParams, Simulation, WallId, WallSet};
use rand::{Rng, SeedableRng};

const K_MEM: f64 = Boundary::DEFAULT_K_MEM;
const MEMBRANE: Boundary = Boundary::Membrane { k_mem: K_MEM };

fn v(x: f64, y: f64) -> Vector {
    Vector::new(x, y)
}

fn cross(a: Vector, b: Vector) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Leftmost (side -1) or rightmost (+1) grain of each stripe, by y.
fn candidates(p: &[Vector], r_min: f64, side: f64) -> Vec<usize> {
    let w = STRIPE_FACTOR * r_min;
    let mut best: std::collections::BTreeMap<i64, usize> = Default::default();
    for (i, x) in p.iter().enumerate() {
        let e = best.entry((x.y / w).floor() as i64).or_insert(i);
        if side * (x.x - p[*e].x) > 0.0 {
            *e = i;
        }
    }
    best.into_values().collect()
}

/// The membrane rule by brute force, O(c^3): candidate i is kept iff no
/// chord between two points j, k (candidates or fixed ends) with
/// y_j < y_i < y_k passes on its outer side.
fn brute_force_chain(p: &[Vector], r_min: f64, walls: &WallSet, side: f64) -> Vec<u32> {
    let c = candidates(p, r_min, side);
    let mut points: Vec<Vector> = c.iter().map(|&i| p[i]).collect();
    points.extend(anchors(walls));
    c.iter()
        .filter(|&&i| {
            let xi = p[i];
            points.iter().all(|a| {
                points.iter().all(|b| {
                    if !(a.y < xi.y && xi.y < b.y) {
                        return true;
                    }
                    let chord = a.x + (b.x - a.x) * (xi.y - a.y) / (b.y - a.y);
                    side * (xi.x - chord) >= 0.0
                })
            })
        })
        .map(|&i| i as u32)
        .collect()
}

/// The closed membrane: bottom end, left chain up, top end, right chain down.
fn membrane_polygon(sim: &Simulation) -> Vec<Vector> {
    let m = sim.membrane().expect("membranes");
    let [bottom, top] = anchors(&sim.walls);
    let p = &sim.grains.position;
    let mut ring = vec![bottom];
    ring.extend(m.chains[0].iter().map(|&i| p[i as usize]));
    ring.push(top);
    ring.extend(m.chains[1].iter().rev().map(|&i| p[i as usize]));
    ring
}

/// How far `x` lies outside the closed polygon `ring` (0 inside or on it).
fn distance_outside(ring: &[Vector], x: Vector) -> f64 {
    let mut inside = false;
    let mut nearest = f64::INFINITY;
    for q in 0..ring.len() {
        let (a, b) = (ring[q], ring[(q + 1) % ring.len()]);
        if (a.y > x.y) != (b.y > x.y) && x.x < a.x + (b.x - a.x) * (x.y - a.y) / (b.y - a.y) {
            inside = !inside;
        }
        let t = ((x - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        nearest = nearest.min((a + (b - a) * t - x).norm());
    }
    if inside {
        0.0
    } else {
        nearest
    }
}

/// A simulation of the gas of `params` (unit box) under membranes.
fn gas_under_membranes(params: &SimParams) -> Simulation {
    let (grains, walls, _, _) = gas(params);
    let mut sim = simulation_of(params, grains, walls, params.mu, 0.0);
    sim.set_boundary(MEMBRANE).expect("valid boundary");
    sim
}

/// Every grain's membrane force: each component at most 2 k_mem, zero off
/// the chains, the chains' sums are the side forces, and with the pull of
/// the fixed ends on the walls they sum to zero along y.
fn check_force_bound(sim: &Simulation) {
    let m = sim.membrane().unwrap();
    let on_chain = |i: u32| m.chains.iter().any(|c| c.contains(&i));
    for (i, f) in m.force.iter().enumerate() {
        let i = i as u32;
        assert!(
            !(m.chains[0].contains(&i) && m.chains[1].contains(&i)),
            "grain {i} on both chains"
        );
        assert!(
            f.x.abs() <= 2.0 * K_MEM && f.y.abs() <= 2.0 * K_MEM,
            "grain {i}: membrane force {f}"
        );
        assert!(
            on_chain(i) || *f == Vector::zeros(),
            "grain {i} off the chains: {f}"
        );
    }
    for s in 0..2 {
        let sum: Vector = m.chains[s].iter().map(|&i| m.force[i as usize]).sum();
        assert!((sum - m.side_force[s]).norm() < 1e-12);
    }
    // Newton's third law along y, where the fixed ends hang on the walls:
    // no net force sets the sample and its walls drifting.
    let net_y = m.side_force[0].y + m.side_force[1].y + m.wall_pull[2] - m.wall_pull[3];
    assert!(net_y.abs() < 1e-12, "net vertical membrane force {net_y}");
}

/// A hand-built barrel: five grains down each side, bulging to x = 0.02 and
/// 0.98 at mid-height, rows at the top and bottom, grains inside. The left
/// chain is the five left grains in order; the grain at (0.12, 0.4), the
/// only one of its stripe and so a candidate on both sides, is inside the
/// chord (0.12, 0.3)-(0.02, 0.5) and not taken. The bulge grain gets
/// k_mem (n_out - n_in) = k_mem (2/sqrt 5, 0) by symmetry.
#[test]
fn chain_of_a_hand_built_barrel_is_its_hull_side() {
    let left = [
        (0.3, 0.1),
        (0.12, 0.3),
        (0.02, 0.5),
        (0.12, 0.7),
        (0.3, 0.9),
    ];
    let mut p: Vec<Vector> = Vec::new();
    p.extend(left.iter().map(|&(x, y)| v(x, y)));
    p.extend(left.iter().map(|&(x, y)| v(1.0 - x, y)));
    let inner = [
        (0.5, 0.1),
        (0.5, 0.9),
        (0.12, 0.4),
        (0.5, 0.5),
        (0.3, 0.5),
        (0.7, 0.3),
    ];
    p.extend(inner.iter().map(|&(x, y)| v(x, y)));
    let n = p.len();
    let grains = dem::GrainSet::new(vec![0.05; n], p.clone(), 1.0);
    let walls = WallSet::unit_box(0.01, 0.8);
    let chains = find_chains(&p, 0.05, &walls);
    assert_eq!(chains[0], vec![0, 1, 2, 3, 4]);
    assert_eq!(chains[1], vec![5, 6, 7, 8, 9]);

    let params = SimParams::default();
    let mut sim = simulation_of(&params, grains, walls, 0.25, 0.0);
    sim.set_boundary(MEMBRANE).unwrap();
    let m = sim.membrane().unwrap();
    assert_eq!(m.chains, chains);
    let bulge = m.force[2];
    assert!(
        (bulge - v(2.0 / 5f64.sqrt(), 0.0) * K_MEM).norm() < 1e-12,
        "{bulge}"
    );
    assert!(
        (m.force[7] + bulge).norm() < 1e-12,
        "mirror: {}",
        m.force[7]
    );
    assert_eq!(m.force[12], Vector::zeros());
    check_force_bound(&sim);
    // L_x: polygon area over height, plus a diameter.
    let ring: Vec<Vector> = [0, 1, 2, 3, 4, 9, 8, 7, 6, 5]
        .iter()
        .map(|&i| p[i])
        .collect();
    let area: f64 = (0..10)
        .map(|q| cross(ring[q], ring[(q + 1) % 10]))
        .sum::<f64>()
        / 2.0;
    assert!((sim.box_lengths()[0] - (area.abs() / 0.8 + 0.1)).abs() < 1e-12);
}

/// A jittered triangular lattice clipped to a disk (a sample that bulges):
/// the chains are exactly what the rule gives by brute force, every grain
/// is inside the membrane, and every corner of the grains' convex hull
/// along the sides (where no two share a stripe) is on a chain.
#[test]
fn chains_of_a_disk_are_its_convex_hull_sides() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let r = 0.01;
    let mut p = Vec::new();
    let dy = 2.0 * r * 3f64.sqrt() / 2.0;
    for row in 0..((1.0 / dy) as usize) {
        for col in 0..50 {
            let x = 2.0 * r * (col as f64 + 0.5 * (row % 2) as f64) + r;
            let y = dy * row as f64 + r;
            let c = v(x, y) + v(rng.gen_range(-0.1..0.1), rng.gen_range(-0.1..0.1)) * r;
            if (c - v(0.5, 0.5)).norm() < 0.4 {
                p.push(c);
            }
        }
    }
    let walls = WallSet::unit_box(0.01, 0.8);
    let chains = find_chains(&p, r, &walls);
    for (s, side) in [(0, -1.0), (1, 1.0)] {
        assert_eq!(
            chains[s],
            brute_force_chain(&p, r, &walls, side),
            "side {s}"
        );
        assert!(chains[s].len() >= 10, "{}", chains[s].len());
    }
    let grains = dem::GrainSet::new(vec![r; p.len()], p.clone(), 1.0);
    let mut sim = simulation_of(&SimParams::default(), grains, walls, 0.25, 0.0);
    sim.set_boundary(MEMBRANE).unwrap();
    let ring = membrane_polygon(&sim);
    for (i, x) in p.iter().enumerate() {
        assert!(distance_outside(&ring, *x) < 1e-12, "grain {i} outside");
    }
    // Convex hull corners of all grains (Andrew's monotone chain, by y).
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].y.total_cmp(&p[b].y).then(p[a].x.total_cmp(&p[b].x)));
    let mut hull_corners = Vec::new();
    for side in [-1.0, 1.0] {
        let mut h: Vec<usize> = Vec::new();
        for &c in &order {
            while let [.., a, b] = h[..] {
                if side * cross(p[b] - p[a], p[c] - p[a]) <= 0.0 {
                    h.pop();
                } else {
                    break;
                }
            }
            h.push(c);
        }
        hull_corners.extend(h);
    }
    let mut checked = 0;
    for &i in &hull_corners {
        if (p[i].y - 0.5).abs() < 0.28 {
            checked += 1;
            assert!(
                chains.iter().any(|c| c.contains(&(i as u32))),
                "hull corner {i} at {} not on a chain",
                p[i]
            );
        }
    }
    assert!(checked >= 10, "{checked}");
}

/// The total force of each membrane does not depend on N. Right after the
/// chains are found every vertex is convex, so the sum over a chain
/// telescopes to k_mem (n_top - n_bottom), the end segments' directions:
/// inward 2 k_mem cos(theta) with theta their angle to the walls, which is
/// below (lowest row height)/(half width), ~0.07 at N = 256 (1 - cos < 0.3 %)
/// and smaller for larger N. Tolerance: each side within 1 % of 2 k_mem, the
/// three N within 1 % of each other; the vertical sum within 0.1 k_mem.
#[test]
fn total_membrane_force_does_not_depend_on_n() {
    let mut totals = Vec::new();
    let mut shares: Vec<(f64, f64)> = Vec::new();
    for n in [256, 1024, 4096] {
        let params = SimParams {
            n,
            seed: 2,
            ..Default::default()
        };
        let sim = gas_under_membranes(&params);
        let m = sim.membrane().unwrap();
        let [bottom, top] = anchors(&sim.walls);
        let p = &sim.grains.position;
        for s in 0..2 {
            let c = &m.chains[s];
            let first = (p[c[0] as usize] - bottom).normalize();
            let last = (top - p[*c.last().unwrap() as usize]).normalize();
            let telescoped = (last - first) * K_MEM;
            assert!(
                (m.side_force[s] - telescoped).norm() < 1e-12,
                "N = {n} side {s}: a vertex got no force"
            );
            assert!(m.side_force[s].y.abs() < 0.1 * K_MEM);
        }
        check_force_bound(&sim);
        let f = m.inward_force();
        for side in f {
            assert!((side / (2.0 * K_MEM) - 1.0).abs() < 0.01, "N = {n}: {f:?}");
        }
        // The membranes' stress (virial): sideways their inward push over
        // L_y times (L_x - d)/L_x, the push acting at the chain grains'
        // centres; vertically a load of k_mem per membrane times the share
        // of the height its chain spans (its turns towards the fixed ends
        // press the end grains towards the walls). Both tend to the push
        // 2 k_mem as the grains get smaller: a missing or doubled term, or
        // a sign, fails this.
        let l = sim.box_lengths();
        let s = m.stress(p, &sim.walls, l[0] * l[1]);
        let sideways = s[0] * l[1] / (0.5 * (f[0] + f[1]));
        let vertical = s[1] * l[0] / (2.0 * K_MEM);
        eprintln!("N = {n}: membrane stress {s:?}: sideways {sideways}, vertical {vertical}");
        shares.push((sideways, vertical));
        totals.push(f[0] + f[1]);
        eprintln!(
            "N = {n}: inward force {f:?}, {} chain grains",
            m.grain_count()
        );
    }
    let (lo, hi) = totals
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    assert!(hi - lo < 0.01 * lo, "{totals:?}");
    for w in shares.windows(2) {
        assert!(w[0].0 < w[1].0 && w[0].1 < w[1].1, "{shares:?}");
    }
    let (sideways, vertical) = shares[shares.len() - 1];
    assert!(sideways > 0.97 && sideways <= 1.0, "{shares:?}");
    assert!(vertical > 0.94 && vertical <= 1.0, "{shares:?}");
}

/// A short preparation (a violent gas, many rebuilds), then loading under
/// membranes from t = 0.
fn membrane_run(threads: usize, seed: u64, boundary: Boundary) -> Simulation {
    let mut params = SimParams {
        n: 200,
        seed,
        threads,
        ..Default::default()
    };
    params.preparation.t_start = -0.5;
    params.preparation.t_global_end = -0.25;
    let (mut sim, _) = prepare(&params).expect("valid params");
    sim.set_boundary(boundary).unwrap();
    let cmd = LoadingProtocol::linear(0.8, 1.28e-2).command_at(0.0);
    sim.set_command(WallId(2), cmd);
    sim.set_command(WallId(3), cmd);
    sim
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let g = &sim.grains;
    let mut b: Vec<u64> = Vec::new();
    for i in 0..g.len() {
        b.extend(g.position[i].iter().map(|x| x.to_bits()));
        b.extend(g.velocity[i].iter().map(|x| x.to_bits()));
        b.push(g.angular_velocity[i].to_bits());
    }
    b.extend(sim.walls.position.iter().map(|x| x.to_bits()));
    b
}

/// A membrane run is bitwise the same on one and on two threads, and not
/// the same as the run in the rigid box.
#[test]
fn membrane_runs_are_bitwise_deterministic_across_thread_counts() {
    let run = |threads, boundary| {
        let mut sim = membrane_run(threads, 11, boundary);
        let rebuilds = sim.contacts.rebuilds;
        sim.run(3000);
        if boundary == MEMBRANE {
            assert!(sim.contacts.rebuilds > rebuilds, "chains never renewed");
        }
        (bits(&sim), sim.transitions)
    };
    let one = run(1, MEMBRANE);
    let two = run(2, MEMBRANE);
    assert!(one.0 == two.0, "1 and 2 threads differ");
    assert_eq!(one.1, two.1);
    assert!(run(1, Boundary::RigidWalls).0 != one.0);
}

/// A membrane run saved and resumed from its file (on another thread
/// count) continues exactly as the uninterrupted one, across rebuilds that
/// renew the chains.
#[test]
fn resumed_membrane_run_continues_bit_for_bit() {
    let mut sim = membrane_run(1, 5, MEMBRANE);
    sim.run(2000);
    let path = std::env::temp_dir().join(format!("granular-membrane-{}.bin", std::process::id()));
    sim.save_state(&path).expect("state written");
    let rebuilds = sim.contacts.rebuilds;
    sim.run(2000);
    assert!(
        sim.contacts.rebuilds > rebuilds,
        "no rebuild after the save"
    );
    let uninterrupted = postcard::to_stdvec(&sim.state()).unwrap();
    let mut resumed = Simulation::<LinearSpringDashpot>::load_state(&path, 2).expect("state read");
    std::fs::remove_file(&path).ok();
    assert_eq!(resumed.boundary(), MEMBRANE);
    resumed.run(2000);
    assert!(
        postcard::to_stdvec(&resumed.state()).unwrap() == uninterrupted,
        "resumed run differs from the uninterrupted one"
    );
    assert_eq!(resumed.membrane(), sim.membrane());
}

/// N = 100 with a short preparation (t from -5): a small, quickly prepared
/// packing for the loading tests.
fn small_packing_params() -> SimParams {
    let mut params = SimParams {
        n: 100,
        seed: 5,
        ..Default::default()
    };
    params.preparation.t_start = -5.0;
    params.preparation.t_global_end = -4.0;
    params
}

/// A prepared packing loaded under membranes stays confined: at every
/// observation no grain is more than its radius outside the membrane of the
/// last chain update (between updates a grain moves at most skin/2 = 0.15
/// r_max, so about a skin, 0.3 r_max = 0.43 r_min, is expected), the side walls have no
/// contact and the forces keep their bound throughout. The sides, flat
/// when the walls leave, bulge until the membrane curves (its pressure is
/// k_mem times its curvature): here L_x settles ~10 % wider; 25 % would be
/// a sample coming apart.
#[test]
fn membranes_keep_a_loaded_packing_confined() {
    let params = small_packing_params();
    let (mut sim, _) = prepare(&params).expect("valid params");
    sim.set_boundary(MEMBRANE).unwrap();
    let l0 = sim.origin_box();
    assert!(l0[0] == sim.box_lengths()[0] && (l0[0] - sim.walls.length(0)).abs() < 0.05);
    let protocol = LoadingProtocol::linear(0.8, 1.28e-2);
    let mut worst: f64 = 0.0;
    let rebuilds = sim.contacts.rebuilds;
    for _ in 0..40 {
        let cmd = protocol.command_at(sim.time());
        sim.set_command(WallId(2), cmd);
        sim.set_command(WallId(3), cmd);
        sim.run(1000);
        let ring = membrane_polygon(&sim);
        for (i, x) in sim.grains.position.iter().enumerate() {
            let out = distance_outside(&ring, *x) / sim.grains.radius[i];
            worst = worst.max(out);
            assert!(out <= 1.0, "grain {i} escaped by {out} radii");
        }
        check_force_bound(&sim);
        let o = Observables::measure(&sim, &l0);
        assert!(
            o.length[0] < 1.25 * l0[0],
            "L_x {} from {}",
            o.length[0],
            l0[0]
        );
        assert_eq!(o.contact_force[..2], [0.0, 0.0]);
        assert!(o.stress[0] > 0.0 && o.applied_force[0] > K_MEM);
        // sigma_y holds the membranes' vertical push besides the walls'
        // f_y: up to 2 k_mem, less the share of the height the chains miss.
        let walls_part = 0.5 * (o.applied_force[2] + o.applied_force[3]) / o.length[0];
        let push = (o.stress[1] - walls_part) * o.length[0];
        assert!(push > K_MEM && push <= 2.0 * K_MEM, "vertical push {push}");
    }
    assert!(sim.contacts.rebuilds > rebuilds, "chains never renewed");
    eprintln!("worst escape {worst} radii");
}

/// Membranes exist in 2D with a positive stiffness only.
#[test]
fn bad_membranes_are_rejected() {
    let err = Boundary::from_name("membrane", -1.0).unwrap_err();
    assert_eq!(err.key, "k_mem");
    let err = Boundary::from_name("sponge", 0.67).unwrap_err();
    assert_eq!(err.key, "boundary");
    assert_eq!(Boundary::from_name("membrane", 0.67).unwrap(), MEMBRANE);
}

/// Letting the packing settle under the membranes before t = 0
/// (`preparation::settle`) takes up the bulging of its flat sides: loaded
/// afterwards it strains far less than when switched at t = 0 and loaded
/// at once.
#[test]
fn settling_under_membranes_takes_up_the_initial_bulge() {
    let params = small_packing_params();
    let (prepared, _) = prepare(&params).expect("valid params");
    let strain_after = |settle: f64| {
        let copy = Simulation::from_state(prepared.state(), 1).unwrap();
        let mut sim = dem::preparation::settle(&params, copy, MEMBRANE, settle, 5000, |_| true)
            .unwrap()
            .unwrap();
        assert_eq!(sim.time(), 0.0);
        assert_eq!(sim.mu, params.mu);
        let l0 = sim.origin_box();
        let cmd = LoadingProtocol::linear(0.8, 1.28e-2).command_at(0.0);
        sim.set_command(WallId(2), cmd);
        sim.set_command(WallId(3), cmd);
        sim.run(20_000);
        Observables::measure(&sim, &l0).deviatoric_strain
    };
    let at_once = strain_after(0.0);
    let settled = strain_after(3.0);
    eprintln!("strain at once {at_once}, settled {settled}");
    assert!(at_once > 0.05, "{at_once}");
    assert!(settled.abs() < 0.2 * at_once, "{settled} vs {at_once}");
}

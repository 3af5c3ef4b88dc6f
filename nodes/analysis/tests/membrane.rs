//! Membranes in the stiffness matrix (model.md sections 3 and 7): the
//! membrane segments' blocks are the exact derivative of the membrane forces
//! `k_mem (n_{i+1} - n_i)` and of the ends' pull on the walls, checked
//! against central finite differences of those forces.

use granular_analysis::*;
#[path = "support/walls.rs"]
mod walls;
use walls::wall;

const K_MEM: f64 = 0.67;

fn disk(x: f64, y: f64) -> Grain<TwoD> {
    Grain {
        position: [x, y],
        velocity: [0.0, 0.0],
        angular_velocity: 0.0,
        radius: 0.05,
        mass: 1.0,
        inertia: 0.5 * 0.05 * 0.05,
    }
}

/// A left membrane bulging out between a bottom wall at y = 0 and a top
/// wall at y = 1, its ends on the line x = 0.
fn chain(points: &[[f64; 2]]) -> ContactNetwork2 {
    ContactNetwork2 {
        time: 0.0,
        grains: points.iter().map(|p| disk(p[0], p[1])).collect(),
        walls: vec![wall(1, 1.0, 0.0), wall(1, -1.0, 1.0)],
        contacts: Vec::new(),
        membranes: vec![Membrane {
            start: Anchor {
                wall: 0,
                position: [0.0, 0.0],
            },
            grains: (0..points.len()).collect(),
            end: Anchor {
                wall: 1,
                position: [0.0, 1.0],
            },
            tension: K_MEM,
        }],
        accelerations: None,
    }
}

fn unit(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = (dx * dx + dy * dy).sqrt();
    [dx / l, dy / l]
}

/// Generalized force the dofs exert on the membrane, the gradient of its
/// energy `k_mem L`, in the active layout `(x, y, r w)` per grain, then the
/// inward coordinate of each wall: grain i gives `-k_mem (n_{i+1} - n_i)`;
/// a wall moving inward shortens its end segment by `n_y` (bottom) or
/// `-n_y` (top) per unit, so both give `-k_mem n_y`.
fn forces(grains: &[[f64; 2]], walls: [f64; 2]) -> Vec<f64> {
    let mut points = vec![[0.0, walls[0]]];
    points.extend_from_slice(grains);
    points.push([0.0, walls[1]]);
    let n: Vec<[f64; 2]> = points.windows(2).map(|p| unit(p[0], p[1])).collect();
    let mut f = vec![0.0; 3 * grains.len() + 2];
    for i in 0..grains.len() {
        for k in 0..2 {
            f[3 * i + k] = -K_MEM * (n[i + 1][k] - n[i][k]);
        }
    }
    f[3 * grains.len()] = -K_MEM * n[0][1];
    f[3 * grains.len() + 1] = -K_MEM * n[n.len() - 1][1];
    f
}

#[test]
fn membrane_blocks_are_the_derivative_of_the_membrane_forces() {
    let grains = [[-0.1, 0.2], [-0.18, 0.45], [-0.16, 0.7], [-0.05, 0.9]];
    let walls = [0.0, 1.0];
    let net = chain(&grains);
    let rule = RattlerRule {
        min_contacts: 0,
        force_threshold: 0.0,
    };
    let system = StiffnessSystem::new(&net, rule).unwrap();
    let n = system.dofs();
    assert_eq!(n, 3 * grains.len() + 2);
    let StiffnessMatrix::Dense(k) = system.assemble(usize::MAX) else {
        panic!("dense requested")
    };
    let h = 1e-6;
    let mut max_err: f64 = 0.0;
    let mut max_entry: f64 = 0.0;
    for q in 0..n {
        let (mut gp, mut gm) = (grains, grains);
        let (mut wp, mut wm) = (walls, walls);
        if q < 3 * grains.len() {
            if q % 3 == 2 {
                continue; // spins do not move the membrane
            }
            gp[q / 3][q % 3] += h;
            gm[q / 3][q % 3] -= h;
        } else {
            // Inward displacement u of wall w moves it by inward_sign u.
            let w = q - 3 * grains.len();
            let s = net.walls[w].inward_sign;
            wp[w] += s * h;
            wm[w] -= s * h;
        }
        let (fp, fm) = (forces(&gp, wp), forces(&gm, wm));
        for p in 0..n {
            let fd = (fp[p] - fm[p]) / (2.0 * h);
            max_err = max_err.max((fd - k[(p, q)]).abs());
            max_entry = max_entry.max(k[(p, q)].abs());
        }
    }
    assert!(max_entry > 1.0, "k has no membrane entries: {max_entry}");
    assert!(
        max_err < 1e-6 * max_entry,
        "k differs from the finite differences of the membrane forces by {max_err}"
    );
    // A membrane under tension stiffens transverse motion: k is symmetric
    // and positive semi-definite.
    assert!((&k - k.transpose()).abs().max() < 1e-12 * max_entry);
    let eig = k.clone().symmetric_eigen().eigenvalues;
    assert!(
        eig.min() > -1e-10 * max_entry,
        "negative eigenvalue {}",
        eig.min()
    );
}

#[test]
fn membrane_resists_sideways_motion_but_not_a_vertical_translation() {
    let grains = [[-0.1, 0.25], [-0.15, 0.5], [-0.1, 0.75]];
    let net = chain(&grains);
    let rule = RattlerRule {
        min_contacts: 0,
        force_threshold: 0.0,
    };
    let system = StiffnessSystem::new(&net, rule).unwrap();
    let k = system.assemble(usize::MAX);
    let n = system.dofs();
    // Everything moves up by 1: grains v_y = 1, bottom wall inward +1, top
    // wall inward -1: nothing stretches or turns.
    let mut up = vec![0.0; n];
    for i in 0..grains.len() {
        up[3 * i + 1] = 1.0;
    }
    up[n - 2] = 1.0;
    up[n - 1] = -1.0;
    let ku = k.apply(&up);
    assert!(ku.iter().all(|x| x.abs() < 1e-12), "k up = {ku:?}");
    // The grains move sideways with the ends fixed: the chain turns.
    let mut side = vec![0.0; n];
    for i in 0..grains.len() {
        side[3 * i] = 1.0;
    }
    let vkv = k.quadratic_form(&side);
    assert!(vkv > 0.0, "v.k.v = {vkv}");
    assert!((system.quadratic_form_by_contacts(&side) - vkv).abs() < 1e-12 * vkv);
}

#[test]
fn a_membrane_grain_counts_its_membrane_force_against_rattling() {
    // One contact with a wall plus the membrane: two, not a rattler under
    // the default rule (at least 2).
    let mut net = chain(&[[-0.1, 0.5]]);
    net.walls.push(wall(0, 1.0, -0.15));
    net.contacts.push(Contact {
        i: 0,
        partner: Partner::Wall(2),
        normal: [-1.0, 0.0],
        status: ContactStatus::Wall,
        normal_force: 0.1,
        tangential_force: 0.0,
        kn: 1600.0,
        kt: 1200.0,
        mu: 0.25,
    });
    let system = StiffnessSystem::new(&net, RattlerRule::default()).unwrap();
    assert!(system.rattlers().is_empty());
    // Without the membrane the same grain is a rattler.
    net.membranes.clear();
    let system = StiffnessSystem::new(&net, RattlerRule::default()).unwrap();
    assert_eq!(system.rattlers(), &[0]);
}

#[test]
fn a_membrane_through_a_missing_grain_is_refused() {
    let mut net = chain(&[[-0.1, 0.5]]);
    net.membranes[0].grains.push(7);
    assert_eq!(
        StiffnessSystem::new(&net, RattlerRule::default()).err(),
        Some(NetworkError::Membrane { membrane: 0 })
    );
}

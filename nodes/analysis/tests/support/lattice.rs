//! A synthetic dense 2D contact network for tests and benchmarks: disks on a
//! jittered triangular lattice in a box of four movable walls, with a given
//! fraction of sliding contacts.

use granular_analysis::{Contact, ContactNetwork2, ContactStatus, Grain, Partner, Wall};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const KN: f64 = 1600.0;
const MU: f64 = 0.25;

/// `nx * ny` disks of diameter about 1; contacts between all lattice
/// neighbours, a fraction `sliding` of them sliding; the bottom and top rows
/// touch the bottom and top walls, the outermost disks of the rows the side
/// walls; the top and bottom walls are loaded at rate 1.28e-2.
pub fn jittered_triangular(nx: usize, ny: usize, sliding: f64, seed: u64) -> ContactNetwork2 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let h = 3f64.sqrt() / 2.0;
    let index = |i: usize, j: usize| j * nx + i;
    let mut grains: Vec<Grain<granular_analysis::TwoD>> = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let x = i as f64 + if j % 2 == 1 { 0.5 } else { 0.0 } + rng.gen_range(-0.01..0.01);
            let y = j as f64 * h + rng.gen_range(-0.01..0.01);
            let radius = 0.5 * (1.0 + rng.gen_range(-0.005..0.005));
            let mass = std::f64::consts::PI * radius * radius;
            grains.push(Grain {
                position: [x, y],
                velocity: [rng.gen_range(-1e-3..1e-3), rng.gen_range(-1e-3..1e-3)],
                angular_velocity: rng.gen_range(-1e-3..1e-3),
                radius,
                mass,
                inertia: 0.5 * mass * radius * radius,
            });
        }
    }
    let x_max = nx as f64 - 0.5;
    let y_max = (ny - 1) as f64 * h;
    let walls = vec![
        wall(0, 1.0, -0.5, 0.0, &mut rng),
        wall(0, -1.0, x_max + 0.5, 0.0, &mut rng),
        wall(1, 1.0, -0.5, 1.28e-2, &mut rng),
        wall(1, -1.0, y_max + 0.5, 1.28e-2, &mut rng),
    ];
    let mut contacts = Vec::new();
    let mut particle = |i: usize, j: usize, rng: &mut ChaCha8Rng| {
        let (a, b): ([f64; 2], [f64; 2]) = (grains[i].position, grains[j].position);
        let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let normal_force = rng.gen_range(0.5..1.5);
        let (status, tangential_force) = if rng.gen_bool(sliding) {
            let s = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            (ContactStatus::Sliding, s * MU * normal_force)
        } else {
            (
                ContactStatus::Closed,
                rng.gen_range(-0.9..0.9) * MU * normal_force,
            )
        };
        contacts.push(Contact {
            i,
            partner: Partner::Grain(j),
            normal: [(b[0] - a[0]) / d, (b[1] - a[1]) / d],
            status,
            normal_force,
            tangential_force,
            kn: KN,
            kt: KN,
            mu: MU,
        });
    };
    for j in 0..ny {
        for i in 0..nx {
            if i + 1 < nx {
                particle(index(i, j), index(i + 1, j), &mut rng);
            }
            if j + 1 < ny {
                let (left, right) = if j % 2 == 0 {
                    (i.checked_sub(1), i)
                } else {
                    (Some(i), i + 1)
                };
                if let Some(l) = left {
                    particle(index(i, j), index(l, j + 1), &mut rng);
                }
                if right < nx {
                    particle(index(i, j), index(right, j + 1), &mut rng);
                }
            }
        }
    }
    let mut wall_contact = |i: usize, w: usize, normal: [f64; 2], rng: &mut ChaCha8Rng| {
        contacts.push(Contact {
            i,
            partner: Partner::Wall(w),
            normal,
            status: ContactStatus::Wall,
            normal_force: rng.gen_range(0.5..1.5),
            tangential_force: 0.0,
            kn: KN,
            kt: KN,
            mu: 0.0,
        });
    };
    for j in 0..ny {
        if j % 2 == 0 {
            wall_contact(index(0, j), 0, [-1.0, 0.0], &mut rng);
        } else {
            wall_contact(index(nx - 1, j), 1, [1.0, 0.0], &mut rng);
        }
    }
    for i in 0..nx {
        wall_contact(index(i, 0), 2, [0.0, -1.0], &mut rng);
        wall_contact(index(i, ny - 1), 3, [0.0, 1.0], &mut rng);
    }
    ContactNetwork2 {
        time: 0.0,
        grains,
        walls,
        contacts,
        membranes: Vec::new(),
        accelerations: None,
    }
}

fn wall(
    axis: usize,
    inward_sign: f64,
    position: f64,
    external_force_rate: f64,
    rng: &mut ChaCha8Rng,
) -> Wall {
    Wall {
        axis,
        inward_sign,
        position,
        velocity: rng.gen_range(-1e-3..1e-3),
        mass: 0.01,
        external_force_rate,
    }
}

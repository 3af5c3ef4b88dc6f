//! Contact laws: the force between two touching grains, or a grain and a
//! wall, from their relative kinematics. Kept apart from the pipeline (as
//! LAMMPS keeps pair styles apart from fixes) so that a law can be swapped.

use crate::math::{tangent_norm_squared, tangent_rotate, Tangent, Vector};
use serde::{Deserialize, Serialize};

/// State of a grain-grain contact (model.md sec. 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[repr(u8)]
pub enum ContactStatus {
    /// No overlap; the tangential spring is forgotten.
    #[default]
    Open = 0,
    /// Closed, non-sliding: |F_t| < mu F_n.
    Closed = 1,
    /// Sliding: |F_t| = mu F_n.
    Sliding = 2,
}

impl ContactStatus {
    /// True for a touching contact (closed or sliding).
    #[inline(always)]
    pub fn is_touching(self) -> bool {
        self != ContactStatus::Open
    }
}

/// Relative kinematics of a touching pair `i`, `j` (model.md sec. 2).
#[derive(Clone, Copy, Debug)]
pub struct PairKinematics {
    /// Unit normal from `j` to `i`.
    pub normal: Vector,
    /// D_n = |x_i - x_j| - r_i - r_j (negative when touching).
    pub overlap: f64,
    /// dD_n/dt = (v_i - v_j) . n.
    pub overlap_rate: f64,
    /// dD_t/dt: relative tangential surface velocity of `i` against `j`
    /// [2.4], `(1 + D_n/(r_i + r_j)) (v_i - v_j)_t - (r_i w_i + r_j w_j) x n`.
    pub tangential_rate: Tangent,
}

/// Force on grain `i` of a touching pair.
#[derive(Clone, Copy, Debug)]
pub struct PairForce {
    /// Normal force F_n >= 0 along `normal`.
    pub normal: f64,
    /// Tangential force F_t.
    pub tangential: Tangent,
    /// Closed or sliding.
    pub status: ContactStatus,
}

/// A force law for grain-grain and grain-wall contacts.
pub trait ContactLaw: Send + Sync + Clone {
    /// Force on `i` of a touching pair; advances the tangential spring
    /// `spring` (D_t) over `dt` and keeps it consistent with the Coulomb cap
    /// for friction coefficient `mu`.
    fn pair_force(&self, k: &PairKinematics, spring: &mut Tangent, mu: f64, dt: f64) -> PairForce;

    /// Normal force of a frictionless wall contact with overlap `depth > 0`
    /// growing at `depth_rate`.
    fn wall_force(&self, depth: f64, depth_rate: f64) -> f64;

    /// Elastic energy stored in a grain-grain contact.
    fn pair_energy(&self, overlap: f64, spring: &Tangent) -> f64;

    /// Elastic energy stored in a wall contact.
    fn wall_energy(&self, depth: f64) -> f64;

    /// This law as a [`LinearSpringDashpot`], for which the pipeline has a
    /// specialised (SIMD) kernel; other laws take the generic path.
    fn as_linear_spring_dashpot(&self) -> Option<&LinearSpringDashpot> {
        None
    }
}

/// Linear spring-dashpot with a tangential spring and the Coulomb cap
/// (model.md sec. 2, [2.1-2.6]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearSpringDashpot {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
}

/// Relative tolerance for |F_t| = mu F_n when telling sliding from closed.
pub const SLIDING_TOLERANCE: f64 = 1e-12;

impl ContactLaw for LinearSpringDashpot {
    #[inline(always)]
    fn pair_force(&self, k: &PairKinematics, spring: &mut Tangent, mu: f64, dt: f64) -> PairForce {
        // F_n = -kn D_n - gamma_n dD_n/dt, never attractive.
        let normal = (-self.kn * k.overlap - self.gamma_n * k.overlap_rate).max(0.0);
        // The spring turns with the contact, then stretches.
        *spring = tangent_rotate(*spring, &k.normal) + k.tangential_rate * dt;
        // Trial F_t = -kt D_t - gamma_t dD_t/dt, capped at mu F_n.
        let trial = -(*spring * self.kt + k.tangential_rate * self.gamma_t);
        let trial2 = tangent_norm_squared(trial);
        let cap = mu * normal;
        if trial2 >= cap * cap * (1.0 - SLIDING_TOLERANCE) && trial2 > 0.0 {
            // Sliding: cap the force and shorten the spring to match it.
            let tangential = trial * (cap / trial2.sqrt());
            *spring = -(tangential + k.tangential_rate * self.gamma_t) / self.kt;
            PairForce {
                normal,
                tangential,
                status: ContactStatus::Sliding,
            }
        } else {
            PairForce {
                normal,
                tangential: trial,
                status: if trial2 == 0.0 && cap == 0.0 {
                    ContactStatus::Sliding
                } else {
                    ContactStatus::Closed
                },
            }
        }
    }

    #[inline(always)]
    fn wall_force(&self, depth: f64, depth_rate: f64) -> f64 {
        (self.kn * depth + self.gamma_n * depth_rate).max(0.0)
    }

    fn pair_energy(&self, overlap: f64, spring: &Tangent) -> f64 {
        0.5 * self.kn * overlap * overlap + 0.5 * self.kt * tangent_norm_squared(*spring)
    }

    fn wall_energy(&self, depth: f64) -> f64 {
        0.5 * self.kn * depth * depth
    }

    fn as_linear_spring_dashpot(&self) -> Option<&LinearSpringDashpot> {
        Some(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> LinearSpringDashpot {
        LinearSpringDashpot {
            kn: 1600.0,
            kt: 1600.0,
            gamma_n: 0.0,
            gamma_t: 0.0,
        }
    }

    /// Tangential quantities along the second axis, for either dimension.
    #[cfg(feature = "dim2")]
    fn along_t(a: f64) -> Tangent {
        a
    }
    #[cfg(feature = "dim3")]
    fn along_t(a: f64) -> Tangent {
        Tangent::new(0.0, a, 0.0)
    }

    fn t_component(t: Tangent) -> f64 {
        #[cfg(feature = "dim2")]
        return t;
        #[cfg(feature = "dim3")]
        return t[1];
    }

    fn sheared(rate: f64) -> PairKinematics {
        let mut normal = Vector::zeros();
        normal[0] = 1.0;
        let tangential_rate = along_t(rate);
        PairKinematics {
            normal,
            overlap: -1e-3,
            overlap_rate: 0.0,
            tangential_rate,
        }
    }

    /// A pair at fixed overlap sheared at constant rate: the tangential
    /// force grows as kt D_t until it reaches mu F_n, stays there while
    /// sliding (status S), and on reversal unloads elastically (status C).
    #[test]
    fn tangential_spring_and_coulomb_cap_on_a_sheared_pair() {
        let law = law();
        let (mu, dt, rate) = (0.25, 1e-4, 0.01);
        let fn_expected = 1600.0 * 1e-3;
        let mut spring = crate::math::tangent_zero();
        let mut saw_sliding = false;
        for step in 1..=400 {
            let f = law.pair_force(&sheared(rate), &mut spring, mu, dt);
            assert!((f.normal - fn_expected).abs() < 1e-12);
            let elastic = law.kt * rate * dt * step as f64;
            if elastic < mu * f.normal * (1.0 - 1e-9) {
                assert_eq!(f.status, ContactStatus::Closed, "step {step}");
                assert!((t_component(f.tangential) + elastic).abs() < 1e-9);
            } else if elastic > mu * f.normal * (1.0 + 1e-9) {
                saw_sliding = true;
                assert_eq!(f.status, ContactStatus::Sliding, "step {step}");
                assert!((tangent_norm_squared(f.tangential).sqrt() - mu * f.normal).abs() < 1e-12);
                assert!((t_component(spring) * law.kt - mu * f.normal).abs() < 1e-12);
            }
        }
        assert!(saw_sliding);
        // Reverse: closed again at once, force off the cap by kt dD_t.
        let f = law.pair_force(&sheared(-rate), &mut spring, mu, dt);
        assert_eq!(f.status, ContactStatus::Closed);
        let expected = -(mu * fn_expected) + law.kt * rate * dt;
        assert!((t_component(f.tangential) - expected).abs() < 1e-12);
    }

    /// 3D: the normal turns about z by 2 rad (a sphere rolling round its
    /// partner) while the pair is sheared along the turn and along z: the
    /// spring and the force stay in the turning tangent plane, the force never
    /// exceeds mu F_n, and once sliding it equals mu F_n with status S.
    #[cfg(feature = "dim3")]
    #[test]
    fn coulomb_cap_holds_in_a_rotating_tangent_plane() {
        let law = law();
        let (mu, dt) = (0.25, 1e-4);
        let mut spring = crate::math::tangent_zero();
        let mut slid = 0;
        for step in 0..2000 {
            let th = 1e-3 * step as f64;
            let normal = Vector::new(th.cos(), th.sin(), 0.0);
            let along_turn = Vector::new(-th.sin(), th.cos(), 0.0);
            let k = PairKinematics {
                normal,
                overlap: -1e-3,
                overlap_rate: 0.0,
                tangential_rate: along_turn * 0.004 + Vector::new(0.0, 0.0, 0.006),
            };
            let f = law.pair_force(&k, &mut spring, mu, dt);
            let cap = mu * f.normal;
            assert!(
                spring.dot(&normal).abs() < 1e-15,
                "step {step}: spring off the plane"
            );
            assert!(f.tangential.dot(&normal).abs() < 1e-12, "step {step}");
            assert!(f.tangential.norm() <= cap * (1.0 + 1e-12), "step {step}");
            if f.status == ContactStatus::Sliding {
                slid += 1;
                assert!(
                    (f.tangential.norm() - cap).abs() < 1e-12 * cap,
                    "step {step}"
                );
                assert!((spring.norm() * law.kt - cap).abs() < 1e-12 * cap);
            }
        }
        // kt |rate| dt per step reaches the cap after ~350 steps; it slides on.
        assert!(slid > 1500, "sliding steps: {slid}");
    }

    #[test]
    fn normal_force_is_never_attractive() {
        let mut k = sheared(0.0);
        k.overlap_rate = 10.0; // separating fast: damping would pull
        let mut law = law();
        law.gamma_n = 10.0;
        let mut spring = crate::math::tangent_zero();
        assert_eq!(law.pair_force(&k, &mut spring, 0.25, 1e-4).normal, 0.0);
        assert_eq!(law.wall_force(1e-3, -10.0), 0.0);
    }
}

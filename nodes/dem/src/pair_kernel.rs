//! The pair-force kernel of the linear spring-dashpot law, the hot loop of
//! a step: a portable scalar version per dimension, an AVX2 version (4
//! lanes) with one driver for both dimensions, and in 2D an AVX-512 one (8
//! lanes); all give the same bits.
//!
//! Same bits because all do the same IEEE operations (+, -, *, /, sqrt,
//! all correctly rounded) in the same order on each pair, with no fused
//! multiply-add, and every decision (touching, sliding, the clamp of F_n at
//! zero, the turn of the 3D spring) is the same comparison in all. In 3D
//! that order is the generic path's (`Simulation::generic_pair_forces` with
//! `LinearSpringDashpot::pair_force`, divisions by kt included), so a 3D run
//! keeps its bits whichever path it takes; the 2D kernel has its own order
//! (one division per pair), within rounding of the generic path. The
//! generic path serves every other law.

use crate::contact_law::{ContactStatus, LinearSpringDashpot, SLIDING_TOLERANCE};
use crate::contacts::{PairLoad, Transitions};
use crate::math::{AngVector, Tangent, Vector};

/// The law's coefficients with the step's `mu` and `dt`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Coefficients {
    neg_kn: f64,
    kt: f64,
    gamma_n: f64,
    gamma_t: f64,
    mu: f64,
    dt: f64,
    /// 2D shortens a sliding spring with `* (1/kt)`; 3D divides by kt as the law does.
    #[cfg(feature = "dim2")]
    inv_kt: f64,
    /// `1 - SLIDING_TOLERANCE`: the trial force slides at `|F_t|^2 >= cap^2` times this.
    slide: f64,
}

impl Coefficients {
    pub(crate) fn new(law: &LinearSpringDashpot, mu: f64, dt: f64) -> Self {
        Coefficients {
            neg_kn: -law.kn,
            kt: law.kt,
            gamma_n: law.gamma_n,
            gamma_t: law.gamma_t,
            mu,
            dt,
            #[cfg(feature = "dim2")]
            inv_kt: 1.0 / law.kt,
            slide: 1.0 - SLIDING_TOLERANCE,
        }
    }
}

/// Per-grain inputs of the pair forces.
#[derive(Clone, Copy)]
pub(crate) struct Grains<'a> {
    pub position: &'a [Vector],
    pub velocity: &'a [Vector],
    pub omega: &'a [AngVector],
    pub radius: &'a [f64],
}

/// One thread's range of pairs: indices and the per-pair history and output.
pub(crate) struct Pairs<'a> {
    pub pairs: &'a [[u32; 2]],
    pub spring: &'a mut [Tangent],
    pub status: &'a mut [ContactStatus],
    pub load: &'a mut [PairLoad],
}

/// Whether this CPU runs the AVX2 kernel (checked once, then cached by std).
pub(crate) fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether this CPU runs the AVX-512 kernel (checked once, then cached by std).
#[cfg(feature = "dim2")]
pub(crate) fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx512vl")
            && is_x86_feature_detected!("avx512dq")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Forces of the pairs `p`, with the widest SIMD kernel the CPU has when
/// `simd` (AVX-512, 2D only, or AVX2), else the scalar one; transitions are
/// added to `tr`.
pub(crate) fn pair_forces(c: &Coefficients, g: Grains, p: Pairs, tr: &mut Transitions, simd: bool) {
    let n = p.pairs.len();
    assert!(p.spring.len() == n && p.status.len() == n && p.load.len() == n);
    let ng = g.radius.len();
    assert!(g.position.len() == ng && g.velocity.len() == ng && g.omega.len() == ng);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if simd && ng > 0 {
        done = simd_pair_forces(c, &g, p.pairs, p.spring, p.status, p.load, tr);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = simd;
    for k in done..n {
        let [i, j] = p.pairs[k];
        let (i, j) = (i as usize, j as usize);
        one_pair(
            c,
            g.position[i],
            g.position[j],
            g.velocity[i],
            g.velocity[j],
            g.omega[i],
            g.omega[j],
            g.radius[i],
            g.radius[j],
            &mut p.spring[k],
            &mut p.status[k],
            &mut p.load[k],
            tr,
        );
    }
}

/// The leading pairs done by a SIMD kernel (the caller does the rest):
/// AVX-512 (2D only) where the CPU has it, else AVX2. Slice lengths as
/// checked by [`pair_forces`], at least one grain.
#[cfg(target_arch = "x86_64")]
fn simd_pair_forces(
    c: &Coefficients,
    g: &Grains,
    pairs: &[[u32; 2]],
    spring: &mut [Tangent],
    status: &mut [ContactStatus],
    load: &mut [PairLoad],
    tr: &mut Transitions,
) -> usize {
    #[cfg(feature = "dim2")]
    if g.radius.len() < (i32::MAX / 2) as usize && simd_available() {
        // SAFETY: the CPU has the features (checked above); slice lengths are
        // checked by the caller and indices are clamped inside.
        return unsafe { avx512::pair_forces(c, g, pairs, spring, status, load, tr) };
    }
    if avx2_available() {
        // SAFETY: the CPU has AVX2 (checked above); as above.
        unsafe { avx2::pair_forces(c, g, pairs, spring, status, load, tr) }
    } else {
        0
    }
}

/// The law's decision on a trial tangential force of squared norm `trial2`
/// at the cap `cap = mu F_n`: whether it slides, and the contact's status
/// (sliding also when both are zero: a contact without force is at its cap).
#[inline(always)]
fn decide(c: &Coefficients, trial2: f64, cap: f64) -> (bool, ContactStatus) {
    let sliding = trial2 >= cap * cap * c.slide && trial2 > 0.0;
    let status = if sliding || (trial2 == 0.0 && cap == 0.0) {
        ContactStatus::Sliding
    } else {
        ContactStatus::Closed
    };
    (sliding, status)
}

/// The scalar kernel for one pair: the reference the SIMD ones follow
/// operation by operation.
#[cfg(feature = "dim2")]
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn one_pair(
    c: &Coefficients,
    xi: Vector,
    xj: Vector,
    vi: Vector,
    vj: Vector,
    wi: f64,
    wj: f64,
    ri: f64,
    rj: f64,
    spring: &mut f64,
    status: &mut ContactStatus,
    load: &mut PairLoad,
    tr: &mut Transitions,
) {
    let dx = xi.x - xj.x;
    let dy = xi.y - xj.y;
    let d2 = dx * dx + dy * dy;
    let rsum = ri + rj;
    let old = *status;
    let touching = d2 < rsum * rsum;
    if !touching {
        tr.record(old, ContactStatus::Open);
        *status = ContactStatus::Open;
        *spring = 0.0;
        *load = PairLoad::default();
        return;
    }
    // One square root and one division per pair (the divider is the
    // bottleneck): q = 1/(|d| (r_i + r_j)) gives both 1/|d| and
    // 1 + D_n/(r_i + r_j) = |d|/(r_i + r_j) = |d|^2 q.
    let dist = d2.sqrt();
    let q = 1.0 / (dist * rsum);
    let inv = q * rsum;
    let (nx, ny) = (dx * inv, dy * inv);
    let overlap = dist - rsum;
    let (vx, vy) = (vi.x - vj.x, vi.y - vj.y);
    let overlap_rate = vx * nx + vy * ny;
    let spin = wi * ri + wj * rj;
    // [2.4] along t = (-n_y, n_x).
    let rate = (nx * vy - ny * vx) * (d2 * q) - spin;
    let fn_trial = c.neg_kn * overlap - c.gamma_n * overlap_rate;
    let normal = if fn_trial > 0.0 { fn_trial } else { 0.0 };
    let mut s = *spring + rate * c.dt;
    let trial = -(s * c.kt + rate * c.gamma_t);
    let trial2 = trial * trial;
    let cap = c.mu * normal;
    let (sliding, new) = decide(c, trial2, cap);
    let ft = if sliding {
        // In 2D F_t is a component: capped, it is mu F_n with its sign.
        let ft = cap.copysign(trial);
        s = -(ft + rate * c.gamma_t) * c.inv_kt;
        ft
    } else {
        trial
    };
    tr.record(old, new);
    *status = new;
    *spring = s;
    *load = PairLoad {
        force: Vector::new(nx * normal + -ny * ft, ny * normal + nx * ft),
        moment: ft,
        normal_force: normal,
    };
}

/// The scalar kernel for one pair: the generic path's kinematics and
/// [`LinearSpringDashpot::pair_force`] with the same operations in the
/// same order (nalgebra's: a dot product is `(x x' + y y') + z z'`), as the
/// AVX2 kernel does them lane by lane.
#[cfg(feature = "dim3")]
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn one_pair(
    c: &Coefficients,
    xi: Vector,
    xj: Vector,
    vi: Vector,
    vj: Vector,
    wi: AngVector,
    wj: AngVector,
    ri: f64,
    rj: f64,
    spring: &mut Tangent,
    status: &mut ContactStatus,
    load: &mut PairLoad,
    tr: &mut Transitions,
) {
    let d = xi - xj;
    let d2 = d.norm_squared();
    let rsum = ri + rj;
    let old = *status;
    // (NaN counts as touching, as in the generic path.)
    if d2 >= rsum * rsum {
        tr.record(old, ContactStatus::Open);
        *status = ContactStatus::Open;
        *spring = Tangent::zeros();
        *load = PairLoad::default();
        return;
    }
    let dist = d2.sqrt();
    let n = d * (1.0 / dist);
    let overlap = dist - rsum;
    let v = vi - vj;
    let overlap_rate = v.dot(&n);
    let spin = wi * ri + wj * rj;
    // [2.4]: the tangential part of v, times 1 + D_n/(r_i + r_j), less spin x n.
    let rate = (v - n * overlap_rate) * (1.0 + overlap / rsum) - spin.cross(&n);
    let fn_trial = c.neg_kn * overlap - c.gamma_n * overlap_rate;
    // `f64::max(fn_trial, 0.0)` as the law compiles it (maxsd): NaN and -0 give +0.
    let normal = if fn_trial > 0.0 { fn_trial } else { 0.0 };
    let mut s = crate::math::tangent_rotate(*spring, &n) + rate * c.dt;
    let damp = rate * c.gamma_t;
    let trial = -(s * c.kt + damp);
    let trial2 = trial.norm_squared();
    let cap = c.mu * normal;
    let (sliding, new) = decide(c, trial2, cap);
    let ft = if sliding {
        let ft = trial * (cap / trial2.sqrt());
        s = -(ft + damp) / c.kt;
        ft
    } else {
        trial
    };
    tr.record(old, new);
    *status = new;
    *spring = s;
    *load = PairLoad {
        force: n * normal + ft,
        moment: n.cross(&ft),
        normal_force: normal,
    };
}

#[cfg(feature = "dim2")]
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Coefficients, Grains};
    use crate::contact_law::ContactStatus;
    use crate::contacts::{PairLoad, Transitions};
    use std::arch::x86_64::*;

    const _: () = assert!(std::mem::size_of::<PairLoad>() == 32);
    const _: () = assert!(std::mem::size_of::<ContactStatus>() == 1);

    fn status_of(b: u8) -> ContactStatus {
        match b {
            0 => ContactStatus::Open,
            1 => ContactStatus::Closed,
            _ => ContactStatus::Sliding,
        }
    }

    /// Pairs in groups of 8 lanes; returns how many were done (a multiple
    /// of 8), the caller does the rest.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, BW, VL and DQ; `spring`, `status` and `load`
    /// as long as `pairs`; the grain slices of one length in 1..2^30.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq")]
    pub(super) unsafe fn pair_forces(
        c: &Coefficients,
        g: &Grains,
        pairs: &[[u32; 2]],
        spring: &mut [f64],
        status: &mut [ContactStatus],
        load: &mut [PairLoad],
        tr: &mut Transitions,
    ) -> usize {
        let n = pairs.len() / 8 * 8;
        let last = _mm256_set1_epi32(g.radius.len() as i32 - 1);
        let pos = g.position.as_ptr() as *const f64;
        let vel = g.velocity.as_ptr() as *const f64;
        let (omega, radius) = (g.omega.as_ptr(), g.radius.as_ptr());
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let sign = _mm512_set1_pd(-0.0);
        let neg_kn = _mm512_set1_pd(c.neg_kn);
        let kt = _mm512_set1_pd(c.kt);
        let inv_kt = _mm512_set1_pd(c.inv_kt);
        let gamma_n = _mm512_set1_pd(c.gamma_n);
        let gamma_t = _mm512_set1_pd(c.gamma_t);
        let mu = _mm512_set1_pd(c.mu);
        let dt = _mm512_set1_pd(c.dt);
        let slide = _mm512_set1_pd(c.slide);
        let neg = |a: __m512d| _mm512_xor_pd(a, sign);
        let mut k = 0;
        while k < n {
            // SAFETY (whole block): k + 8 <= n <= the length of every per-pair
            // slice; grain indices are clamped to the grain slices' length, and
            // doubled they stay below 2^31 (gather offsets are signed).
            let pv = _mm512_loadu_si512(pairs.as_ptr().add(k) as *const __m512i);
            let ii = _mm256_min_epu32(_mm512_cvtepi64_epi32(pv), last);
            let jj = _mm256_min_epu32(_mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(pv)), last);
            let (ii2, jj2) = (_mm256_slli_epi32::<1>(ii), _mm256_slli_epi32::<1>(jj));
            let dx = _mm512_sub_pd(
                _mm512_i32gather_pd::<8>(ii2, pos),
                _mm512_i32gather_pd::<8>(jj2, pos),
            );
            let dy = _mm512_sub_pd(
                _mm512_i32gather_pd::<8>(ii2, pos.add(1)),
                _mm512_i32gather_pd::<8>(jj2, pos.add(1)),
            );
            let ri = _mm512_i32gather_pd::<8>(ii, radius);
            let rj = _mm512_i32gather_pd::<8>(jj, radius);
            let d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let rsum = _mm512_add_pd(ri, rj);
            let touching = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d2, _mm512_mul_pd(rsum, rsum));
            let old = _mm_loadl_epi64(status.as_ptr().add(k) as *const __m128i);
            let mut new = _mm_setzero_si128();
            let (mut fx, mut fy, mut ft, mut normal, mut s) = (zero, zero, zero, zero, zero);
            if touching != 0 {
                let dist = _mm512_sqrt_pd(d2);
                let q = _mm512_div_pd(one, _mm512_mul_pd(dist, rsum));
                let inv = _mm512_mul_pd(q, rsum);
                let (nx, ny) = (_mm512_mul_pd(dx, inv), _mm512_mul_pd(dy, inv));
                let overlap = _mm512_sub_pd(dist, rsum);
                let vx = _mm512_sub_pd(
                    _mm512_i32gather_pd::<8>(ii2, vel),
                    _mm512_i32gather_pd::<8>(jj2, vel),
                );
                let vy = _mm512_sub_pd(
                    _mm512_i32gather_pd::<8>(ii2, vel.add(1)),
                    _mm512_i32gather_pd::<8>(jj2, vel.add(1)),
                );
                let wi = _mm512_i32gather_pd::<8>(ii, omega);
                let wj = _mm512_i32gather_pd::<8>(jj, omega);
                let overlap_rate = _mm512_add_pd(_mm512_mul_pd(vx, nx), _mm512_mul_pd(vy, ny));
                let spin = _mm512_add_pd(_mm512_mul_pd(wi, ri), _mm512_mul_pd(wj, rj));
                let tof = _mm512_sub_pd(_mm512_mul_pd(nx, vy), _mm512_mul_pd(ny, vx));
                let rate = _mm512_sub_pd(_mm512_mul_pd(tof, _mm512_mul_pd(d2, q)), spin);
                let fn_trial = _mm512_sub_pd(
                    _mm512_mul_pd(neg_kn, overlap),
                    _mm512_mul_pd(gamma_n, overlap_rate),
                );
                normal =
                    _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(fn_trial, zero), fn_trial);
                s = _mm512_add_pd(
                    _mm512_loadu_pd(spring.as_ptr().add(k)),
                    _mm512_mul_pd(rate, dt),
                );
                let damp = _mm512_mul_pd(rate, gamma_t);
                let trial = neg(_mm512_add_pd(_mm512_mul_pd(s, kt), damp));
                let trial2 = _mm512_mul_pd(trial, trial);
                let cap = _mm512_mul_pd(mu, normal);
                let sliding = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(
                    trial2,
                    _mm512_mul_pd(_mm512_mul_pd(cap, cap), slide),
                ) & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(trial2, zero)
                    & touching;
                ft = trial;
                if sliding != 0 {
                    // copysign(cap, trial); cap >= 0.
                    let capped = _mm512_or_pd(cap, _mm512_and_pd(trial, sign));
                    let shortened = _mm512_mul_pd(neg(_mm512_add_pd(capped, damp)), inv_kt);
                    ft = _mm512_mask_blend_pd(sliding, ft, capped);
                    s = _mm512_mask_blend_pd(sliding, s, shortened);
                }
                let idle = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(trial2, zero)
                    & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(cap, zero);
                let closed_code = _mm_set1_epi8(ContactStatus::Closed as i8);
                let sliding_code = _mm_set1_epi8(ContactStatus::Sliding as i8);
                new = _mm_mask_mov_epi8(new, touching as __mmask16, closed_code);
                new = _mm_mask_mov_epi8(
                    new,
                    ((sliding | idle) & touching) as __mmask16,
                    sliding_code,
                );
                // Open lanes: zero force, spring and normal force.
                ft = _mm512_maskz_mov_pd(touching, ft);
                s = _mm512_maskz_mov_pd(touching, s);
                normal = _mm512_maskz_mov_pd(touching, normal);
                fx = _mm512_add_pd(_mm512_mul_pd(nx, normal), _mm512_mul_pd(neg(ny), ft));
                fy = _mm512_add_pd(_mm512_mul_pd(ny, normal), _mm512_mul_pd(nx, ft));
                fx = _mm512_maskz_mov_pd(touching, fx);
                fy = _mm512_maskz_mov_pd(touching, fy);
            }
            let changed = _mm_cmpneq_epi8_mask(old, new) & 0xff;
            if changed != 0 {
                let mut codes = [0u8; 16];
                _mm_storeu_si128(codes.as_mut_ptr() as *mut __m128i, new);
                let mut bits = changed;
                while bits != 0 {
                    let l = bits.trailing_zeros() as usize;
                    tr.record(status[k + l], status_of(codes[l]));
                    bits &= bits - 1;
                }
            }
            // Only codes 0, 1, 2 are written: valid `ContactStatus` values.
            _mm_storel_epi64(status.as_mut_ptr().add(k) as *mut __m128i, new);
            _mm512_storeu_pd(spring.as_mut_ptr().add(k), s);
            // Transpose (fx, fy, ft, normal) x 8 lanes into 8 `PairLoad`s.
            let a = _mm512_unpacklo_pd(fx, fy);
            let b = _mm512_unpackhi_pd(fx, fy);
            let cc = _mm512_unpacklo_pd(ft, normal);
            let d = _mm512_unpackhi_pd(ft, normal);
            let ac_lo = _mm512_shuffle_f64x2::<0x44>(a, cc);
            let ac_hi = _mm512_shuffle_f64x2::<0xee>(a, cc);
            let bd_lo = _mm512_shuffle_f64x2::<0x44>(b, d);
            let bd_hi = _mm512_shuffle_f64x2::<0xee>(b, d);
            let out = load.as_mut_ptr().add(k) as *mut f64;
            _mm512_storeu_pd(out, _mm512_shuffle_f64x2::<0x88>(ac_lo, bd_lo));
            _mm512_storeu_pd(out.add(8), _mm512_shuffle_f64x2::<0xdd>(ac_lo, bd_lo));
            _mm512_storeu_pd(out.add(16), _mm512_shuffle_f64x2::<0x88>(ac_hi, bd_hi));
            _mm512_storeu_pd(out.add(24), _mm512_shuffle_f64x2::<0xdd>(ac_hi, bd_hi));
            k += 8;
        }
        n
    }
}

/// The AVX2 kernel: one driver (batches, status codes, transitions) over
/// each dimension's lane-wise passes (2D: geometry, forces; 3D: geometry,
/// the spring's turn, the trial force, the Coulomb cap).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Coefficients, Grains};
    use crate::contact_law::ContactStatus;
    use crate::contacts::{PairLoad, Transitions};
    use crate::math::Tangent;
    use std::arch::x86_64::*;

    const _: () = assert!(std::mem::size_of::<ContactStatus>() == 1);

    /// Byte `l` set to 1 for each bit `l` of a 4-lane mask: the status
    /// codes of 4 pairs as one little-endian `u32`.
    const SPREAD: [u32; 16] = {
        let mut t = [0u32; 16];
        let mut m = 0;
        while m < 16 {
            let mut l = 0;
            while l < 4 {
                if m & (1 << l) != 0 {
                    t[m] |= 1 << (8 * l);
                }
                l += 1;
            }
            m += 1;
        }
        t
    };

    fn status_of(b: u8) -> ContactStatus {
        match b {
            0 => ContactStatus::Open,
            1 => ContactStatus::Closed,
            _ => ContactStatus::Sliding,
        }
    }

    /// `base[i[l]]` in lane `l`.
    #[inline(always)]
    unsafe fn lanes(base: *const f64, i: [usize; 4]) -> __m256d {
        _mm256_set_pd(
            *base.add(i[3]),
            *base.add(i[2]),
            *base.add(i[1]),
            *base.add(i[0]),
        )
    }

    /// The grain indices of the 4 pairs from `p`, clamped to `last`.
    #[inline(always)]
    unsafe fn indices(p: *const [u32; 2], last: usize) -> ([usize; 4], [usize; 4]) {
        let i = std::array::from_fn(|l| ((*p.add(l))[0] as usize).min(last));
        let j = std::array::from_fn(|l| ((*p.add(l))[1] as usize).min(last));
        (i, j)
    }

    /// The coefficients in every lane.
    #[derive(Clone, Copy)]
    struct Splat {
        zero: __m256d,
        one: __m256d,
        sign: __m256d,
        neg_kn: __m256d,
        kt: __m256d,
        #[cfg(feature = "dim2")]
        inv_kt: __m256d,
        gamma_n: __m256d,
        gamma_t: __m256d,
        mu: __m256d,
        dt: __m256d,
        slide: __m256d,
    }

    impl Splat {
        #[inline(always)]
        unsafe fn new(c: &Coefficients) -> Self {
            Splat {
                zero: _mm256_setzero_pd(),
                one: _mm256_set1_pd(1.0),
                sign: _mm256_set1_pd(-0.0),
                neg_kn: _mm256_set1_pd(c.neg_kn),
                kt: _mm256_set1_pd(c.kt),
                #[cfg(feature = "dim2")]
                inv_kt: _mm256_set1_pd(c.inv_kt),
                gamma_n: _mm256_set1_pd(c.gamma_n),
                gamma_t: _mm256_set1_pd(c.gamma_t),
                mu: _mm256_set1_pd(c.mu),
                dt: _mm256_set1_pd(c.dt),
                slide: _mm256_set1_pd(c.slide),
            }
        }

        /// -a (exact).
        #[inline(always)]
        unsafe fn neg(&self, a: __m256d) -> __m256d {
            _mm256_xor_pd(a, self.sign)
        }

        /// F_n = `fn_trial` where positive, else +0 (NaN too): as `one_pair`.
        #[inline(always)]
        unsafe fn clamp(&self, fn_trial: __m256d) -> __m256d {
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(fn_trial, self.zero), fn_trial)
        }

        /// `super::decide` on the lanes: the sliding lanes as a mask (only
        /// touching ones), and the status codes of the 4 pairs, Closed = 1
        /// where touching, Sliding = 2 where also sliding or idle.
        #[inline(always)]
        unsafe fn decide(
            &self,
            trial2: __m256d,
            cap: __m256d,
            touching: __m256d,
        ) -> (__m256d, u32) {
            let sliding = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(
                        trial2,
                        _mm256_mul_pd(_mm256_mul_pd(cap, cap), self.slide),
                    ),
                    _mm256_cmp_pd::<_CMP_GT_OQ>(trial2, self.zero),
                ),
                touching,
            );
            let idle = _mm256_movemask_pd(_mm256_and_pd(
                _mm256_cmp_pd::<_CMP_EQ_OQ>(trial2, self.zero),
                _mm256_cmp_pd::<_CMP_EQ_OQ>(cap, self.zero),
            )) as usize;
            let touching = _mm256_movemask_pd(touching) as usize;
            let slides = _mm256_movemask_pd(sliding) as usize;
            let codes = SPREAD[touching] + SPREAD[(slides | idle) & touching];
            (sliding, codes)
        }
    }

    /// Pairs in groups of 4 lanes; returns how many were done (a multiple
    /// of 4), the caller does the rest. The same operations, in the same
    /// order, as `one_pair` (no fused multiply-add).
    ///
    /// A batch of groups goes through the dimension's passes, each over the
    /// whole batch, positions, the square root and the divisions first: the
    /// divider's long latency is then overlapped between independent groups
    /// (a group's work from positions to forces is one long chain, more than
    /// the CPU's window holds). Then the statuses and outputs are written.
    ///
    /// # Safety
    /// The CPU must have AVX2; `spring`, `status` and `load` as long as
    /// `pairs`; the grain slices of one length, at least 1.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pair_forces(
        c: &Coefficients,
        g: &Grains,
        pairs: &[[u32; 2]],
        spring: &mut [Tangent],
        status: &mut [ContactStatus],
        load: &mut [PairLoad],
        tr: &mut Transitions,
    ) -> usize {
        let n = pairs.len() / 4 * 4;
        let last = g.radius.len() - 1;
        let k = Splat::new(c);
        let mut batch = [Group::zero(&k); BATCH];
        let mut k0 = 0;
        while k0 < n {
            let groups = ((n - k0) / 4).min(BATCH);
            let batch = &mut batch[..groups];
            // SAFETY (whole batch): k0 + 4 groups <= n <= the length of every
            // per-pair slice; grain indices are clamped to the grain slices.
            for (b, group) in batch.iter_mut().enumerate() {
                (group.i, group.j) = indices(pairs.as_ptr().add(k0 + 4 * b), last);
            }
            passes(&k, g, batch, spring.as_ptr().add(k0));
            for (b, group) in batch.iter().enumerate() {
                let p = k0 + 4 * b;
                let old = (status.as_ptr().add(p) as *const u32).read_unaligned();
                let new = group.codes;
                if new != old {
                    for l in 0..4 {
                        let (a, b) = ((old >> (8 * l)) as u8, (new >> (8 * l)) as u8);
                        if a != b {
                            tr.record(status_of(a), status_of(b));
                        }
                    }
                }
                // Only codes 0, 1, 2 are written: valid `ContactStatus` values.
                (status.as_mut_ptr().add(p) as *mut u32).write_unaligned(new);
                group.store(spring.as_mut_ptr().add(p), load.as_mut_ptr().add(p));
            }
            k0 += 4 * groups;
        }
        n
    }

    #[cfg(feature = "dim2")]
    use dim2::{passes, Group, BATCH};
    #[cfg(feature = "dim3")]
    use dim3::{passes, Group, BATCH};

    /// Disks: a tangential quantity is its component along t = (-n_y, n_x).
    #[cfg(feature = "dim2")]
    mod dim2 {
        use super::{lanes, Grains, Splat};
        use crate::contacts::PairLoad;
        use std::arch::x86_64::*;

        const _: () = assert!(std::mem::size_of::<PairLoad>() == 32);

        /// Groups of 4 pairs per batch.
        pub(super) const BATCH: usize = 32;

        /// `a_i - a_j` for the (x, y) of 4 pairs, as x and y vectors of 4 lanes.
        #[inline(always)]
        unsafe fn differences(
            base: *const f64,
            i: [usize; 4],
            j: [usize; 4],
        ) -> (__m256d, __m256d) {
            let d = |l: usize| {
                _mm_sub_pd(
                    _mm_loadu_pd(base.add(2 * i[l])),
                    _mm_loadu_pd(base.add(2 * j[l])),
                )
            };
            // a = (d0, d2), b = (d1, d3) as 128-bit halves; unpack per half.
            let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(d(0)), d(2));
            let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(d(1)), d(3));
            (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b))
        }

        /// A group of 4 pairs through the passes of a batch.
        #[derive(Clone, Copy)]
        pub(super) struct Group {
            pub(super) i: [usize; 4],
            pub(super) j: [usize; 4],
            nx: __m256d,
            ny: __m256d,
            overlap: __m256d,
            /// |d|^2 q = |d|/(r_i + r_j), the overlap factor of [2.4].
            d2q: __m256d,
            ri: __m256d,
            rj: __m256d,
            touching: __m256d,
            /// The outputs: status codes, forces, springs.
            pub(super) codes: u32,
            fx: __m256d,
            fy: __m256d,
            ft: __m256d,
            normal: __m256d,
            s: __m256d,
        }

        /// The first pass (positions, the square root and the division),
        /// then the second (velocities, springs, forces). Grain indices in
        /// range, springs of the batch at `spring`.
        #[inline(always)]
        pub(super) unsafe fn passes(
            k: &Splat,
            g: &Grains,
            batch: &mut [Group],
            spring: *const f64,
        ) {
            for group in batch.iter_mut() {
                group.geometry(k, g);
            }
            for (b, group) in batch.iter_mut().enumerate() {
                if _mm256_movemask_pd(group.touching) != 0 {
                    group.forces(k, g, spring.add(4 * b));
                } else {
                    group.clear(k);
                }
            }
        }

        impl Group {
            #[inline(always)]
            pub(super) unsafe fn zero(k: &Splat) -> Self {
                let z = k.zero;
                Group {
                    i: [0; 4],
                    j: [0; 4],
                    nx: z,
                    ny: z,
                    overlap: z,
                    d2q: z,
                    ri: z,
                    rj: z,
                    touching: z,
                    codes: 0,
                    fx: z,
                    fy: z,
                    ft: z,
                    normal: z,
                    s: z,
                }
            }

            #[inline(always)]
            unsafe fn geometry(&mut self, k: &Splat, g: &Grains) {
                let (i, j) = (self.i, self.j);
                let (dx, dy) = differences(g.position.as_ptr() as *const f64, i, j);
                let ri = lanes(g.radius.as_ptr(), i);
                let rj = lanes(g.radius.as_ptr(), j);
                let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let rsum = _mm256_add_pd(ri, rj);
                self.touching = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, _mm256_mul_pd(rsum, rsum));
                let dist = _mm256_sqrt_pd(d2);
                let q = _mm256_div_pd(k.one, _mm256_mul_pd(dist, rsum));
                let inv = _mm256_mul_pd(q, rsum);
                self.nx = _mm256_mul_pd(dx, inv);
                self.ny = _mm256_mul_pd(dy, inv);
                self.overlap = _mm256_sub_pd(dist, rsum);
                self.d2q = _mm256_mul_pd(d2, q);
                self.ri = ri;
                self.rj = rj;
            }

            /// Open lanes: zero force, spring and normal force.
            #[inline(always)]
            unsafe fn clear(&mut self, k: &Splat) {
                self.codes = 0;
                (self.fx, self.fy, self.ft, self.normal, self.s) =
                    (k.zero, k.zero, k.zero, k.zero, k.zero);
            }

            /// With the springs at `spring`.
            #[inline(always)]
            unsafe fn forces(&mut self, k: &Splat, g: &Grains, spring: *const f64) {
                let touching = self.touching;
                let (nx, ny) = (self.nx, self.ny);
                let (vx, vy) = differences(g.velocity.as_ptr() as *const f64, self.i, self.j);
                let wi = lanes(g.omega.as_ptr(), self.i);
                let wj = lanes(g.omega.as_ptr(), self.j);
                let overlap_rate = _mm256_add_pd(_mm256_mul_pd(vx, nx), _mm256_mul_pd(vy, ny));
                let spin = _mm256_add_pd(_mm256_mul_pd(wi, self.ri), _mm256_mul_pd(wj, self.rj));
                let tof = _mm256_sub_pd(_mm256_mul_pd(nx, vy), _mm256_mul_pd(ny, vx));
                let rate = _mm256_sub_pd(_mm256_mul_pd(tof, self.d2q), spin);
                let fn_trial = _mm256_sub_pd(
                    _mm256_mul_pd(k.neg_kn, self.overlap),
                    _mm256_mul_pd(k.gamma_n, overlap_rate),
                );
                let normal = k.clamp(fn_trial);
                let s = _mm256_add_pd(_mm256_loadu_pd(spring), _mm256_mul_pd(rate, k.dt));
                let damp = _mm256_mul_pd(rate, k.gamma_t);
                let trial = k.neg(_mm256_add_pd(_mm256_mul_pd(s, k.kt), damp));
                let trial2 = _mm256_mul_pd(trial, trial);
                let cap = _mm256_mul_pd(k.mu, normal);
                let sliding;
                (sliding, self.codes) = k.decide(trial2, cap, touching);
                // Capped lanes, blended in without a branch (the lanes that
                // slide change from group to group): copysign(cap, trial),
                // cap >= 0, and the spring shortened to match.
                let capped = _mm256_or_pd(cap, _mm256_and_pd(trial, k.sign));
                let shortened = _mm256_mul_pd(k.neg(_mm256_add_pd(capped, damp)), k.inv_kt);
                let ft = _mm256_blendv_pd(trial, capped, sliding);
                let s = _mm256_blendv_pd(s, shortened, sliding);
                // Open lanes: zero force, spring and normal force.
                let ft = _mm256_and_pd(touching, ft);
                let normal = _mm256_and_pd(touching, normal);
                let fx = _mm256_add_pd(_mm256_mul_pd(nx, normal), _mm256_mul_pd(k.neg(ny), ft));
                let fy = _mm256_add_pd(_mm256_mul_pd(ny, normal), _mm256_mul_pd(nx, ft));
                self.fx = _mm256_and_pd(touching, fx);
                self.fy = _mm256_and_pd(touching, fy);
                self.ft = ft;
                self.normal = normal;
                self.s = _mm256_and_pd(touching, s);
            }

            /// Store the 4 springs at `spring` and the 4 loads at `load`.
            #[inline(always)]
            pub(super) unsafe fn store(&self, spring: *mut f64, load: *mut PairLoad) {
                _mm256_storeu_pd(spring, self.s);
                // Transpose (fx, fy, ft, normal) x 4 lanes into 4 `PairLoad`s.
                let t0 = _mm256_unpacklo_pd(self.fx, self.fy);
                let t1 = _mm256_unpackhi_pd(self.fx, self.fy);
                let t2 = _mm256_unpacklo_pd(self.ft, self.normal);
                let t3 = _mm256_unpackhi_pd(self.ft, self.normal);
                let out = load as *mut f64;
                _mm256_storeu_pd(out, _mm256_permute2f128_pd::<0x20>(t0, t2));
                _mm256_storeu_pd(out.add(4), _mm256_permute2f128_pd::<0x20>(t1, t3));
                _mm256_storeu_pd(out.add(8), _mm256_permute2f128_pd::<0x31>(t0, t2));
                _mm256_storeu_pd(out.add(12), _mm256_permute2f128_pd::<0x31>(t1, t3));
            }
        }
    }

    /// Spheres: a tangential quantity is a vector; per pair 3 components,
    /// each the same expression as the scalar kernel's.
    #[cfg(feature = "dim3")]
    mod dim3 {
        use super::{lanes, Grains, Splat};
        use crate::contacts::PairLoad;
        use crate::math::Tangent;
        use std::arch::x86_64::*;

        const _: () = assert!(std::mem::size_of::<PairLoad>() == 64);
        const _: () = assert!(std::mem::size_of::<Tangent>() == 24);

        /// Groups of 4 pairs per batch (a group's state is 1 KB: the batch
        /// stays in the L1 cache).
        pub(super) const BATCH: usize = 16;

        /// A (x, y, z) triple of lanes.
        type V3 = [__m256d; 3];

        /// The first 3 of 4 lanes: one (x, y, z), in bounds.
        #[inline(always)]
        unsafe fn xyz() -> __m256i {
            _mm256_set_epi64x(0, -1, -1, -1)
        }

        /// The 4x4 transpose: rows to columns and back.
        #[inline(always)]
        unsafe fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
            let t0 = _mm256_unpacklo_pd(r[0], r[1]);
            let t1 = _mm256_unpackhi_pd(r[0], r[1]);
            let t2 = _mm256_unpacklo_pd(r[2], r[3]);
            let t3 = _mm256_unpackhi_pd(r[2], r[3]);
            [
                _mm256_permute2f128_pd::<0x20>(t0, t2),
                _mm256_permute2f128_pd::<0x20>(t1, t3),
                _mm256_permute2f128_pd::<0x31>(t0, t2),
                _mm256_permute2f128_pd::<0x31>(t1, t3),
            ]
        }

        /// `base[3 i[l] + a]` in lane `l` of component `a`.
        #[inline(always)]
        unsafe fn gather(base: *const f64, i: [usize; 4]) -> V3 {
            let row = |l: usize| _mm256_maskload_pd(base.add(3 * i[l]), xyz());
            let [x, y, z, _] = transpose([row(0), row(1), row(2), row(3)]);
            [x, y, z]
        }

        /// `a_i - a_j` for the (x, y, z) of 4 pairs (subtracted as rows).
        #[inline(always)]
        unsafe fn differences(base: *const f64, i: [usize; 4], j: [usize; 4]) -> V3 {
            let row = |l: usize| {
                _mm256_sub_pd(
                    _mm256_maskload_pd(base.add(3 * i[l]), xyz()),
                    _mm256_maskload_pd(base.add(3 * j[l]), xyz()),
                )
            };
            let [x, y, z, _] = transpose([row(0), row(1), row(2), row(3)]);
            [x, y, z]
        }

        /// `(a_x b_x + a_y b_y) + a_z b_z`, nalgebra's order.
        #[inline(always)]
        unsafe fn dot(a: V3, b: V3) -> __m256d {
            _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])),
                _mm256_mul_pd(a[2], b[2]),
            )
        }

        /// `a x b`, nalgebra's expressions.
        #[inline(always)]
        unsafe fn cross(a: V3, b: V3) -> V3 {
            let m = |p: usize, q: usize| _mm256_mul_pd(a[p], b[q]);
            [
                _mm256_sub_pd(m(1, 2), m(2, 1)),
                _mm256_sub_pd(m(2, 0), m(0, 2)),
                _mm256_sub_pd(m(0, 1), m(1, 0)),
            ]
        }

        /// Component-wise `f(a, b)` and `f(a, s)` for a lane scalar `s`.
        #[inline(always)]
        unsafe fn map2(a: V3, b: V3, f: impl Fn(__m256d, __m256d) -> __m256d) -> V3 {
            [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
        }
        #[inline(always)]
        unsafe fn map(a: V3, s: __m256d, f: impl Fn(__m256d, __m256d) -> __m256d) -> V3 {
            map2(a, [s; 3], f)
        }

        /// A group of 4 pairs through the passes of a batch.
        #[derive(Clone, Copy)]
        pub(super) struct Group {
            pub(super) i: [usize; 4],
            pub(super) j: [usize; 4],
            n: V3,
            overlap: __m256d,
            /// 1 + D_n/(r_i + r_j), the overlap factor of [2.4].
            factor: __m256d,
            ri: __m256d,
            rj: __m256d,
            touching: __m256d,
            /// The spring: turned into the tangent plane, then stretched
            /// (and shortened if sliding).
            s: V3,
            /// Trial force, gamma_t dD_t/dt, |trial|^2, mu F_n, F_n.
            trial: V3,
            damp: V3,
            trial2: __m256d,
            cap: __m256d,
            normal: __m256d,
            sliding: __m256d,
            /// The outputs: status codes and forces (and `s`, `normal`).
            pub(super) codes: u32,
            force: V3,
            moment: V3,
        }

        /// The passes: geometry (the square root and two divisions), the
        /// spring's turn (a division and a square root), the trial force,
        /// the Coulomb cap (a square root and four divisions). Each has one
        /// short chain through the divider. Grain indices in range, springs
        /// of the batch at `spring`.
        #[inline(always)]
        pub(super) unsafe fn passes(
            k: &Splat,
            g: &Grains,
            batch: &mut [Group],
            spring: *const Tangent,
        ) {
            for group in batch.iter_mut() {
                group.geometry(k, g);
            }
            let touching = |group: &Group| _mm256_movemask_pd(group.touching) != 0;
            for (b, group) in batch.iter_mut().enumerate() {
                if touching(group) {
                    group.turn(k, spring.add(4 * b));
                }
            }
            for group in batch.iter_mut() {
                if touching(group) {
                    group.trial(k, g);
                } else {
                    group.clear(k);
                }
            }
            for group in batch.iter_mut() {
                if touching(group) {
                    group.cap(k);
                }
            }
        }

        impl Group {
            #[inline(always)]
            pub(super) unsafe fn zero(k: &Splat) -> Self {
                let z = k.zero;
                Group {
                    i: [0; 4],
                    j: [0; 4],
                    n: [z; 3],
                    overlap: z,
                    factor: z,
                    ri: z,
                    rj: z,
                    touching: z,
                    s: [z; 3],
                    trial: [z; 3],
                    damp: [z; 3],
                    trial2: z,
                    cap: z,
                    normal: z,
                    sliding: z,
                    codes: 0,
                    force: [z; 3],
                    moment: [z; 3],
                }
            }

            #[inline(always)]
            unsafe fn geometry(&mut self, k: &Splat, g: &Grains) {
                let d = differences(g.position.as_ptr() as *const f64, self.i, self.j);
                let ri = lanes(g.radius.as_ptr(), self.i);
                let rj = lanes(g.radius.as_ptr(), self.j);
                let d2 = dot(d, d);
                let rsum = _mm256_add_pd(ri, rj);
                // Open at d2 >= rsum^2 (NaN counts as touching, as in `one_pair`).
                self.touching = _mm256_cmp_pd::<_CMP_NGE_UQ>(d2, _mm256_mul_pd(rsum, rsum));
                let dist = _mm256_sqrt_pd(d2);
                let overlap = _mm256_sub_pd(dist, rsum);
                self.n = map(d, _mm256_div_pd(k.one, dist), |a, b| _mm256_mul_pd(a, b));
                self.overlap = overlap;
                self.factor = _mm256_add_pd(k.one, _mm256_div_pd(overlap, rsum));
                self.ri = ri;
                self.rj = rj;
            }

            /// `tangent_rotate` of the springs at `spring`: each projected on
            /// the tangent plane and scaled back to its length; kept if of
            /// length 0, zero if along the normal.
            #[inline(always)]
            unsafe fn turn(&mut self, k: &Splat, spring: *const Tangent) {
                let (n, mul) = (self.n, |a, b| _mm256_mul_pd(a, b));
                let s = gather(spring as *const f64, [0, 1, 2, 3]);
                let len2 = dot(s, s);
                let p = map2(s, map(n, dot(n, s), mul), |a, b| _mm256_sub_pd(a, b));
                let p2 = dot(p, p);
                let scaled = map(p, _mm256_sqrt_pd(_mm256_div_pd(len2, p2)), mul);
                let keep = _mm256_cmp_pd::<_CMP_EQ_OQ>(len2, k.zero);
                let flat = _mm256_cmp_pd::<_CMP_GT_OQ>(p2, k.zero);
                self.s = map2(map(scaled, flat, |a, m| _mm256_and_pd(m, a)), s, |a, b| {
                    _mm256_blendv_pd(a, b, keep)
                });
            }

            /// Open lanes: zero force, spring and normal force.
            #[inline(always)]
            unsafe fn clear(&mut self, k: &Splat) {
                let z = [k.zero; 3];
                (self.codes, self.normal) = (0, k.zero);
                (self.force, self.moment, self.s) = (z, z, z);
            }

            /// Velocities, F_n and the trial F_t; the law's decisions.
            #[inline(always)]
            unsafe fn trial(&mut self, k: &Splat, g: &Grains) {
                let add = |a, b| _mm256_add_pd(a, b);
                let sub = |a, b| _mm256_sub_pd(a, b);
                let mul = |a, b| _mm256_mul_pd(a, b);
                let n = self.n;
                let v = differences(g.velocity.as_ptr() as *const f64, self.i, self.j);
                let omega = g.omega.as_ptr() as *const f64;
                let spin = map2(
                    map(gather(omega, self.i), self.ri, mul),
                    map(gather(omega, self.j), self.rj, mul),
                    add,
                );
                let overlap_rate = dot(v, n);
                // [2.4]: (v - n (v . n)) (1 + D_n/(r_i + r_j)) - spin x n.
                let rate = map2(
                    map(map2(v, map(n, overlap_rate, mul), sub), self.factor, mul),
                    cross(spin, n),
                    sub,
                );
                let fn_trial = sub(mul(k.neg_kn, self.overlap), mul(k.gamma_n, overlap_rate));
                self.normal = k.clamp(fn_trial);
                self.s = map2(self.s, map(rate, k.dt, mul), add);
                self.damp = map(rate, k.gamma_t, mul);
                self.trial = map2(map(self.s, k.kt, mul), self.damp, |a, b| k.neg(add(a, b)));
                self.trial2 = dot(self.trial, self.trial);
                self.cap = mul(k.mu, self.normal);
                (self.sliding, self.codes) = k.decide(self.trial2, self.cap, self.touching);
            }

            /// Capped lanes, blended in without a branch (the lanes that
            /// slide change from group to group): the trial force scaled to
            /// the cap, and the spring shortened to match. Then the loads.
            #[inline(always)]
            unsafe fn cap(&mut self, k: &Splat) {
                let (n, touching, sliding) = (self.n, self.touching, self.sliding);
                let mul = |a, b| _mm256_mul_pd(a, b);
                let ratio = _mm256_div_pd(self.cap, _mm256_sqrt_pd(self.trial2));
                let capped = map(self.trial, ratio, mul);
                let shortened = map2(capped, self.damp, |a, b| {
                    _mm256_div_pd(k.neg(_mm256_add_pd(a, b)), k.kt)
                });
                let blend = |a, b| _mm256_blendv_pd(a, b, sliding);
                let ft = map2(self.trial, capped, blend);
                // Open lanes: zero force, spring and normal force.
                let open = |a: V3| map(a, touching, |a, m| _mm256_and_pd(m, a));
                self.s = open(map2(self.s, shortened, blend));
                self.normal = _mm256_and_pd(touching, self.normal);
                self.force = open(map2(map(n, self.normal, mul), ft, |a, b| {
                    _mm256_add_pd(a, b)
                }));
                self.moment = open(cross(n, ft));
            }

            /// Store the 4 springs at `spring` and the 4 loads at `load`.
            #[inline(always)]
            pub(super) unsafe fn store(&self, spring: *mut Tangent, load: *mut PairLoad) {
                let z = _mm256_setzero_pd();
                // Rows of 3 springs, each stored whole with a lane to spare
                // that the next row overwrites; the last row in two parts (a
                // masked store is slow on AMD).
                let s = transpose([self.s[0], self.s[1], self.s[2], z]);
                let out = spring as *mut f64;
                for (l, row) in s.iter().enumerate().take(3) {
                    _mm256_storeu_pd(out.add(3 * l), *row);
                }
                _mm_storeu_pd(out.add(9), _mm256_castpd256_pd128(s[3]));
                _mm_store_sd(out.add(11), _mm256_extractf128_pd::<1>(s[3]));
                // A 3D `PairLoad` is (force, moment, normal force, padding):
                // two rows of 4 per pair, 32-byte aligned.
                let [f, m] = [self.force, self.moment];
                let a = transpose([f[0], f[1], f[2], m[0]]);
                let b = transpose([m[1], m[2], self.normal, z]);
                let out = load as *mut f64;
                for l in 0..4 {
                    _mm256_store_pd(out.add(8 * l), a[l]);
                    _mm256_store_pd(out.add(8 * l + 4), b[l]);
                }
            }
        }
    }
}

//! The 2D pair-force kernel of the linear spring-dashpot law, the hot loop
//! of a step: a portable scalar version, and AVX-512 (8 lanes) and AVX2
//! (4 lanes) versions that give the same bits.
//!
//! Same bits because both do the same IEEE operations (+, -, *, /, sqrt,
//! all correctly rounded) in the same order on each pair, with no fused
//! multiply-add, and every decision (touching, sliding, the clamp of F_n at
//! zero) is the same comparison in both. The generic path of
//! `Simulation::pair_forces` serves every other law, and 3D.
#![cfg(feature = "dim2")]

use crate::contact_law::{ContactStatus, LinearSpringDashpot, SLIDING_TOLERANCE};
use crate::contacts::{PairLoad, Transitions};
use crate::math::Vector;

/// The law's coefficients with the step's `mu` and `dt`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Coefficients {
    neg_kn: f64,
    kt: f64,
    gamma_n: f64,
    gamma_t: f64,
    mu: f64,
    dt: f64,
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
    pub omega: &'a [f64],
    pub radius: &'a [f64],
}

/// One thread's range of pairs: indices and the per-pair history and output.
pub(crate) struct Pairs<'a> {
    pub pairs: &'a [[u32; 2]],
    pub spring: &'a mut [f64],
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

/// Forces of the pairs `p`, with the AVX-512 kernel when `simd` and the
/// CPU has it, else the AVX2 one when it has that, else the scalar one;
/// transitions are added to `tr`.
pub(crate) fn pair_forces(c: &Coefficients, g: Grains, p: Pairs, tr: &mut Transitions, simd: bool) {
    let n = p.pairs.len();
    assert!(p.spring.len() == n && p.status.len() == n && p.load.len() == n);
    let ng = g.radius.len();
    assert!(g.position.len() == ng && g.velocity.len() == ng && g.omega.len() == ng);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if simd && ng > 0 && ng < (i32::MAX / 2) as usize && simd_available() {
        // SAFETY: the CPU has the features (checked above); slice lengths are
        // checked above and indices are clamped inside.
        done = unsafe { avx512::pair_forces(c, &g, p.pairs, p.spring, p.status, p.load, tr) };
    } else if simd && ng > 0 && avx2_available() {
        // SAFETY: the CPU has AVX2 (checked above); slice lengths are checked
        // above and indices are clamped inside.
        done = unsafe { avx2::pair_forces(c, &g, p.pairs, p.spring, p.status, p.load, tr) };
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

/// The scalar kernel for one pair: the reference the SIMD one follows
/// operation by operation.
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
    let sliding = trial2 >= cap * cap * c.slide && trial2 > 0.0;
    let ft = if sliding {
        // In 2D F_t is a component: capped, it is mu F_n with its sign.
        let ft = cap.copysign(trial);
        s = -(ft + rate * c.gamma_t) * c.inv_kt;
        ft
    } else {
        trial
    };
    let new = if sliding || (trial2 == 0.0 && cap == 0.0) {
        ContactStatus::Sliding
    } else {
        ContactStatus::Closed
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

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Coefficients, Grains};
    use crate::contact_law::ContactStatus;
    use crate::contacts::{PairLoad, Transitions};
    use std::arch::x86_64::*;

    const _: () = assert!(std::mem::size_of::<PairLoad>() == 32);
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

    /// `a_i - a_j` for the (x, y) of 4 pairs, as x and y vectors of 4 lanes.
    #[inline(always)]
    unsafe fn differences(base: *const f64, i: [usize; 4], j: [usize; 4]) -> (__m256d, __m256d) {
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

    #[inline(always)]
    unsafe fn lanes(base: *const f64, i: [usize; 4]) -> __m256d {
        _mm256_set_pd(
            *base.add(i[3]),
            *base.add(i[2]),
            *base.add(i[1]),
            *base.add(i[0]),
        )
    }

    /// Geometry of a group of 4 pairs, from the first pass of a batch.
    #[derive(Clone, Copy)]
    struct Geometry {
        nx: __m256d,
        ny: __m256d,
        overlap: __m256d,
        /// |d|^2 q = |d|/(r_i + r_j), the overlap factor of [2.4].
        d2q: __m256d,
        ri: __m256d,
        rj: __m256d,
        touching: __m256d,
    }

    /// Groups of 4 pairs per batch: the first pass (positions, the square
    /// root and the division) runs over the whole batch before the second
    /// (velocities, springs, forces), so that the long latency of the
    /// divider is overlapped between independent groups.
    const BATCH: usize = 32;

    /// The grain indices of the 4 pairs from `p`, clamped to `last`.
    #[inline(always)]
    unsafe fn indices(p: *const [u32; 2], last: usize) -> ([usize; 4], [usize; 4]) {
        let i = std::array::from_fn(|l| ((*p.add(l))[0] as usize).min(last));
        let j = std::array::from_fn(|l| ((*p.add(l))[1] as usize).min(last));
        (i, j)
    }

    /// Pairs in groups of 4 lanes; returns how many were done (a multiple
    /// of 4), the caller does the rest. The same operations, in the same
    /// order, as `one_pair` (no fused multiply-add).
    ///
    /// # Safety
    /// The CPU must have AVX2; `spring`, `status` and `load` as long as
    /// `pairs`; the grain slices of one length, at least 1.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pair_forces(
        c: &Coefficients,
        g: &Grains,
        pairs: &[[u32; 2]],
        spring: &mut [f64],
        status: &mut [ContactStatus],
        load: &mut [PairLoad],
        tr: &mut Transitions,
    ) -> usize {
        let n = pairs.len() / 4 * 4;
        let last = g.radius.len() - 1;
        let pos = g.position.as_ptr() as *const f64;
        let vel = g.velocity.as_ptr() as *const f64;
        let (omega, radius) = (g.omega.as_ptr(), g.radius.as_ptr());
        let zero = _mm256_setzero_pd();
        let one = _mm256_set1_pd(1.0);
        let sign = _mm256_set1_pd(-0.0);
        let neg_kn = _mm256_set1_pd(c.neg_kn);
        let kt = _mm256_set1_pd(c.kt);
        let inv_kt = _mm256_set1_pd(c.inv_kt);
        let gamma_n = _mm256_set1_pd(c.gamma_n);
        let gamma_t = _mm256_set1_pd(c.gamma_t);
        let mu = _mm256_set1_pd(c.mu);
        let dt = _mm256_set1_pd(c.dt);
        let slide = _mm256_set1_pd(c.slide);
        let neg = |a: __m256d| _mm256_xor_pd(a, sign);
        let mut geometry = [Geometry {
            nx: zero,
            ny: zero,
            overlap: zero,
            d2q: zero,
            ri: zero,
            rj: zero,
            touching: zero,
        }; BATCH];
        let mut k0 = 0;
        while k0 < n {
            let groups = ((n - k0) / 4).min(BATCH);
            // SAFETY (both passes): k0 + 4 groups <= n <= the length of every
            // per-pair slice; grain indices are clamped to the grain slices.
            for (b, geo) in geometry[..groups].iter_mut().enumerate() {
                let (i, j) = indices(pairs.as_ptr().add(k0 + 4 * b), last);
                let (dx, dy) = differences(pos, i, j);
                let ri = lanes(radius, i);
                let rj = lanes(radius, j);
                let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let rsum = _mm256_add_pd(ri, rj);
                let touching = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, _mm256_mul_pd(rsum, rsum));
                let dist = _mm256_sqrt_pd(d2);
                let q = _mm256_div_pd(one, _mm256_mul_pd(dist, rsum));
                let inv = _mm256_mul_pd(q, rsum);
                *geo = Geometry {
                    nx: _mm256_mul_pd(dx, inv),
                    ny: _mm256_mul_pd(dy, inv),
                    overlap: _mm256_sub_pd(dist, rsum),
                    d2q: _mm256_mul_pd(d2, q),
                    ri,
                    rj,
                    touching,
                };
            }
            for (b, geo) in geometry[..groups].iter().enumerate() {
                let k = k0 + 4 * b;
                let touching_v = geo.touching;
                let touching = _mm256_movemask_pd(touching_v) as usize;
                let old = (status.as_ptr().add(k) as *const u32).read_unaligned();
                let mut new = 0u32;
                let (mut fx, mut fy, mut ft, mut normal, mut s) = (zero, zero, zero, zero, zero);
                if touching != 0 {
                    let (nx, ny) = (geo.nx, geo.ny);
                    let (i, j) = indices(pairs.as_ptr().add(k), last);
                    let (vx, vy) = differences(vel, i, j);
                    let wi = lanes(omega, i);
                    let wj = lanes(omega, j);
                    let overlap_rate = _mm256_add_pd(_mm256_mul_pd(vx, nx), _mm256_mul_pd(vy, ny));
                    let spin = _mm256_add_pd(_mm256_mul_pd(wi, geo.ri), _mm256_mul_pd(wj, geo.rj));
                    let tof = _mm256_sub_pd(_mm256_mul_pd(nx, vy), _mm256_mul_pd(ny, vx));
                    let rate = _mm256_sub_pd(_mm256_mul_pd(tof, geo.d2q), spin);
                    let fn_trial = _mm256_sub_pd(
                        _mm256_mul_pd(neg_kn, geo.overlap),
                        _mm256_mul_pd(gamma_n, overlap_rate),
                    );
                    normal = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(fn_trial, zero), fn_trial);
                    s = _mm256_add_pd(
                        _mm256_loadu_pd(spring.as_ptr().add(k)),
                        _mm256_mul_pd(rate, dt),
                    );
                    let damp = _mm256_mul_pd(rate, gamma_t);
                    let trial = neg(_mm256_add_pd(_mm256_mul_pd(s, kt), damp));
                    let trial2 = _mm256_mul_pd(trial, trial);
                    let cap = _mm256_mul_pd(mu, normal);
                    let sliding_v = _mm256_and_pd(
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(
                                trial2,
                                _mm256_mul_pd(_mm256_mul_pd(cap, cap), slide),
                            ),
                            _mm256_cmp_pd::<_CMP_GT_OQ>(trial2, zero),
                        ),
                        touching_v,
                    );
                    let sliding = _mm256_movemask_pd(sliding_v) as usize;
                    // Capped lanes, blended in without a branch (the lanes that
                    // slide change from group to group): copysign(cap, trial),
                    // cap >= 0, and the spring shortened to match.
                    let capped = _mm256_or_pd(cap, _mm256_and_pd(trial, sign));
                    let shortened = _mm256_mul_pd(neg(_mm256_add_pd(capped, damp)), inv_kt);
                    ft = _mm256_blendv_pd(trial, capped, sliding_v);
                    s = _mm256_blendv_pd(s, shortened, sliding_v);
                    let idle = _mm256_movemask_pd(_mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_EQ_OQ>(trial2, zero),
                        _mm256_cmp_pd::<_CMP_EQ_OQ>(cap, zero),
                    )) as usize;
                    // Closed = 1 where touching, Sliding = 2 where also sliding or idle.
                    new = SPREAD[touching] + SPREAD[(sliding | idle) & touching];
                    // Open lanes: zero force, spring and normal force.
                    ft = _mm256_and_pd(touching_v, ft);
                    s = _mm256_and_pd(touching_v, s);
                    normal = _mm256_and_pd(touching_v, normal);
                    fx = _mm256_add_pd(_mm256_mul_pd(nx, normal), _mm256_mul_pd(neg(ny), ft));
                    fy = _mm256_add_pd(_mm256_mul_pd(ny, normal), _mm256_mul_pd(nx, ft));
                    fx = _mm256_and_pd(touching_v, fx);
                    fy = _mm256_and_pd(touching_v, fy);
                }
                if new != old {
                    for l in 0..4 {
                        let (a, b) = ((old >> (8 * l)) as u8, (new >> (8 * l)) as u8);
                        if a != b {
                            tr.record(status_of(a), status_of(b));
                        }
                    }
                }
                // Only codes 0, 1, 2 are written: valid `ContactStatus` values.
                (status.as_mut_ptr().add(k) as *mut u32).write_unaligned(new);
                _mm256_storeu_pd(spring.as_mut_ptr().add(k), s);
                // Transpose (fx, fy, ft, normal) x 4 lanes into 4 `PairLoad`s.
                let t0 = _mm256_unpacklo_pd(fx, fy);
                let t1 = _mm256_unpackhi_pd(fx, fy);
                let t2 = _mm256_unpacklo_pd(ft, normal);
                let t3 = _mm256_unpackhi_pd(ft, normal);
                let out = load.as_mut_ptr().add(k) as *mut f64;
                _mm256_storeu_pd(out, _mm256_permute2f128_pd::<0x20>(t0, t2));
                _mm256_storeu_pd(out.add(4), _mm256_permute2f128_pd::<0x20>(t1, t3));
                _mm256_storeu_pd(out.add(8), _mm256_permute2f128_pd::<0x31>(t0, t2));
                _mm256_storeu_pd(out.add(12), _mm256_permute2f128_pd::<0x31>(t1, t3));
            }
            k0 += 4 * groups;
        }
        n
    }
}

//! How the threads share a step, and the seams between their shares.
//!
//! Each thread gathers whole blocks of grains (the blocks fix the order of
//! the wall-force sums) and computes a contiguous range of pairs. A pair
//! computed by one thread and gathered by another, or a grain moved by one
//! thread and read by another's pairs, crosses a seam: its cache line moves
//! between the cores every step. At N = 1024 these are few (2 x 30 lines),
//! but on these VMs a line takes 40-230 ns to move (a ping-pong between the
//! two cores took 80-105 ns a round trip in quiet spells, ~460 ns in busy
//! ones: `cargo run --release --example core_pingpong`) and the kernels meet
//! them one after another. So each
//! thread asks for all its seam lines at the start of a phase ([`prefetch`]),
//! and they arrive together: at N = 1024 on two threads that took the step
//! from ~17.4 to ~15.6 us. None of this changes a result: which thread
//! computes a pair or gathers a grain never changes the operations on it.

use std::ops::Range;

/// Pairs within this share of even of the grain cut's pair count are cut
/// there too (no seam between the cuts); else the pairs are cut evenly.
const SNAP: f64 = 0.02;

/// One thread's part of a step.
#[derive(Clone, Debug, Default)]
pub(crate) struct Share {
    /// Grains this thread gathers and moves (whole blocks).
    pub grains: Range<usize>,
    /// Pairs this thread computes.
    pub pairs: Range<usize>,
    /// Grains read by this thread's pairs and moved by another thread.
    pub foreign_grains: Vec<u32>,
    /// This thread's grains that another thread's pairs read.
    pub exported_grains: Vec<u32>,
    /// Pairs gathered here and computed by another thread.
    pub foreign_pairs: Vec<u32>,
    /// This thread's pairs that another thread gathers.
    pub exported_pairs: Vec<u32>,
}

/// The `t`-th of `nt` shares of `n` grains in whole blocks of `block`.
fn grain_range(n: usize, block: usize, nt: usize, t: usize) -> Range<usize> {
    let blocks = crate::pool::split_range(n.div_ceil(block), nt, t);
    blocks.start * block..(blocks.end * block).min(n)
}

/// The shares of `nt` threads over a pair list sorted by first grain
/// (`first_start[i]` its first pair of grain `i`).
pub(crate) fn shares(
    n: usize,
    block: usize,
    nt: usize,
    pairs: &[[u32; 2]],
    first_start: &[u32],
) -> Vec<Share> {
    assert_eq!(first_start.len(), n + 1);
    let n_pairs = pairs.len();
    let mut shares: Vec<Share> = (0..nt)
        .map(|t| Share {
            grains: grain_range(n, block, nt, t),
            ..Share::default()
        })
        .collect();
    let mut pair_cut: Vec<usize> = (0..=nt)
        .map(|t| {
            let even = n_pairs * t / nt;
            let at_grains = first_start[shares.get(t).map_or(n, |s| s.grains.start)] as usize;
            if (at_grains as f64 - even as f64).abs() <= SNAP * n_pairs as f64 / nt as f64 {
                at_grains
            } else {
                even
            }
        })
        .collect();
    pair_cut[0] = 0;
    pair_cut[nt] = n_pairs;
    for t in 1..=nt {
        pair_cut[t] = pair_cut[t].max(pair_cut[t - 1]);
    }
    for (t, s) in shares.iter_mut().enumerate() {
        s.pairs = pair_cut[t]..pair_cut[t + 1];
    }
    let grain_owner = |g: usize| shares.partition_point(|s| s.grains.end <= g);
    let mut pair_owner = 0;
    let mut crossings = Vec::new();
    for (p, pair) in pairs.iter().enumerate() {
        while p >= shares[pair_owner].pairs.end {
            pair_owner += 1;
        }
        for &g in pair {
            let g_owner = grain_owner(g as usize);
            if g_owner != pair_owner {
                crossings.push((pair_owner, g_owner, p as u32, g));
            }
        }
    }
    for (pair_owner, grain_owner, p, g) in crossings {
        shares[pair_owner].foreign_grains.push(g);
        shares[pair_owner].exported_pairs.push(p);
        shares[grain_owner].exported_grains.push(g);
        shares[grain_owner].foreign_pairs.push(p);
    }
    for s in &mut shares {
        for list in [
            &mut s.foreign_grains,
            &mut s.exported_grains,
            &mut s.foreign_pairs,
            &mut s.exported_pairs,
        ] {
            list.sort_unstable();
            list.dedup();
        }
    }
    shares
}

/// Ask for the cache lines of `data[i - base]`, `i` in `indices` (sorted),
/// each line once; with `write` for writing (the line is taken from the
/// other core's cache, not shared with it), where the CPU can. Indices out
/// of range are skipped.
#[inline]
pub(crate) fn prefetch<T>(data: &[T], base: usize, indices: &[u32], write: bool) {
    #[cfg(target_arch = "x86_64")]
    {
        let mut last = usize::MAX;
        for &i in indices {
            let Some(x) = data.get((i as usize).wrapping_sub(base)) else {
                continue;
            };
            let line = x as *const T as usize >> 6;
            if line != last {
                last = line;
                // SAFETY: a prefetch has no effect on memory.
                unsafe { prefetch_line(x as *const T as *const i8, write) };
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (data, base, indices, write);
}

#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn prefetch_line(p: *const i8, write: bool) {
    use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
    if write && has_prefetchw() {
        prefetch_write(p);
    } else {
        _mm_prefetch::<_MM_HINT_T0>(p);
    }
}

/// `prefetchw`, in assembly: a write hint to `_mm_prefetch` needs the
/// `prfchw` target feature (unstable), without it LLVM emits a read prefetch.
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn prefetch_write(p: *const i8) {
    std::arch::asm!("prefetchw [{0}]", in(reg) p, options(nostack, preserves_flags, readonly));
}

/// CPUID 0x8000_0001, ECX bit 8 (3DNowPrefetch: `prefetchw`).
#[cfg(target_arch = "x86_64")]
fn has_prefetchw() -> bool {
    static HAS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *HAS.get_or_init(|| {
        use std::arch::x86_64::__cpuid;
        let max = __cpuid(0x8000_0000).eax;
        max >= 0x8000_0001 && __cpuid(0x8000_0001).ecx & (1 << 8) != 0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of 8 grains, pairs (i, i+1) and (i, i+2), blocks of 2 on
    /// 2 threads: grains 0..4 and 4..8, pairs cut at grain 4.
    #[test]
    fn seams_of_a_chain() {
        let n = 8;
        let mut pairs = Vec::new();
        let mut first_start = vec![0u32];
        for i in 0..n as u32 {
            for j in [i + 1, i + 2] {
                if j < n as u32 {
                    pairs.push([i, j]);
                }
            }
            first_start.push(pairs.len() as u32);
        }
        let s = shares(n, 2, 2, &pairs, &first_start);
        assert_eq!(s[0].grains, 0..4);
        assert_eq!(s[1].grains, 4..8);
        // 13 pairs; grain 4's first pair is pair 8, an even cut would be 6.
        assert_eq!(s[0].pairs, 0..6);
        assert_eq!(s[1].pairs, 6..13);
        // Pair 6 = (3, 4) and 7 = (3, 5) are thread 1's: grain 3 is foreign
        // there; pair 5 = (2, 4) is thread 0's: grain 4 is foreign there.
        assert_eq!(pairs[5], [2, 4]);
        assert_eq!(s[0].foreign_grains, vec![4]);
        assert_eq!(s[0].exported_pairs, vec![5]);
        assert_eq!(s[1].exported_grains, vec![4]);
        assert_eq!(s[1].foreign_pairs, vec![5]);
        assert_eq!(s[1].foreign_grains, vec![3]);
        assert_eq!(s[1].exported_pairs, vec![6, 7]);
        assert_eq!(s[0].exported_grains, vec![3]);
        assert_eq!(s[0].foreign_pairs, vec![6, 7]);
    }

    #[test]
    fn a_near_grain_cut_is_taken_for_the_pairs() {
        // A chain of 512 grains, pairs (i, i + 1), blocks of 128: the grain
        // cut at 256 (pair 256) is one pair off the even cut (255).
        let n = 512;
        let pairs: Vec<[u32; 2]> = (0..n as u32 - 1).map(|i| [i, i + 1]).collect();
        let first_start: Vec<u32> = (0..=n as u32).map(|i| i.min(n as u32 - 1)).collect();
        let s = shares(n, 128, 2, &pairs, &first_start);
        assert_eq!((s[0].pairs.clone(), s[1].pairs.clone()), (0..256, 256..511));
        // Only pair 255 = (255, 256) crosses.
        assert_eq!(s[0].foreign_grains, vec![256]);
        assert_eq!(s[1].foreign_pairs, vec![255]);
        assert!(s[1].foreign_grains.is_empty() && s[0].foreign_pairs.is_empty());
        // One thread: everything, no seams.
        let one = shares(n, 128, 1, &pairs, &first_start);
        assert_eq!(
            (one[0].grains.clone(), one[0].pairs.clone()),
            (0..n, 0..511)
        );
        assert!(one[0].foreign_grains.is_empty() && one[0].exported_pairs.is_empty());
    }
}

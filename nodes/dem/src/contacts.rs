//! Candidate contact pairs with their history (tangential springs, status)
//! and the per-pair forces of the last evaluation.
//!
//! Pairs come from a cell list with a skin (Verlet list) and are kept sorted
//! by `(i, j)`, `i < j`. A rebuild merges the new list with the old one, so
//! springs survive it; it is needed only when some grain has moved more than
//! half the skin since the last one, which in quasi-static loading is rare.

use crate::contact_law::ContactStatus;
use crate::grains::GrainSet;
use crate::math::{ang_zero, tangent_zero, AngVector, Tangent, Vector, DIM};

/// Force of one pair on its first grain `i` (the second gets the opposite).
/// `repr(C)`, 32 bytes aligned: the SIMD kernels read and write it whole.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[repr(C, align(32))]
pub struct PairLoad {
    /// Total force on `i`: F_n n + F_t.
    pub force: Vector,
    /// n x F_t; the torque on either grain is `-r n x F_t`.
    pub moment: AngVector,
    /// F_n.
    pub normal_force: f64,
}

/// Counts of the six transitions between closed (C), sliding (S) and open (O)
/// grain-grain contacts, and of wall contacts opening and closing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Transitions {
    /// In order: C->S, S->C, C->O, O->C, S->O, O->S.
    pub pair: [u64; 6],
    /// Wall contacts (always sliding): O->S, S->O.
    pub wall: [u64; 2],
}

impl Transitions {
    /// Names of the six grain-grain transitions, in the order of `pair`.
    pub const PAIR_NAMES: [&'static str; 6] = ["C->S", "S->C", "C->O", "O->C", "S->O", "O->S"];

    #[inline(always)]
    pub fn record(&mut self, from: ContactStatus, to: ContactStatus) {
        use ContactStatus::*;
        let k = match (from, to) {
            (Closed, Sliding) => 0,
            (Sliding, Closed) => 1,
            (Closed, Open) => 2,
            (Open, Closed) => 3,
            (Sliding, Open) => 4,
            (Open, Sliding) => 5,
            _ => return,
        };
        self.pair[k] += 1;
    }

    pub fn add(&mut self, o: &Transitions) {
        for k in 0..6 {
            self.pair[k] += o.pair[k];
        }
        for k in 0..2 {
            self.wall[k] += o.wall[k];
        }
    }
}

/// Candidate pairs and their contact history.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactSet {
    /// `(i, j)`, `i < j`, sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Tangential spring D_t of each pair (zero when open).
    pub spring: Vec<Tangent>,
    pub status: Vec<ContactStatus>,
    pub load: Vec<PairLoad>,
    /// Pairs whose first grain is `i`: `first_start[i]..first_start[i + 1]`.
    pub first_start: Vec<u32>,
    /// Pairs whose second grain is `j`: `second_pairs[second_start[j]..second_start[j + 1]]`.
    pub second_start: Vec<u32>,
    pub second_pairs: Vec<u32>,
    /// Positions at the last rebuild.
    pub reference_position: Vec<Vector>,
    /// Neighbour skin: pairs closer than `r_i + r_j + skin` are candidates.
    pub skin: f64,
    /// Number of rebuilds so far.
    pub rebuilds: u64,
}

impl ContactSet {
    pub fn new(skin: f64) -> Self {
        ContactSet {
            skin,
            ..Default::default()
        }
    }

    /// Index of pair `(i, j)`, `i < j`, if it is a candidate.
    pub fn find(&self, i: usize, j: usize) -> Option<usize> {
        let range = self.first_start[i] as usize..self.first_start[i + 1] as usize;
        self.pairs[range.clone()]
            .binary_search_by_key(&(j as u32), |p| p[1])
            .ok()
            .map(|k| range.start + k)
    }

    /// Rebuild the candidate list from a cell list, keeping the history of
    /// pairs that stay candidates. O(N).
    pub fn rebuild(&mut self, grains: &GrainSet) {
        let n = grains.len();
        let r_max = grains.r_max();
        let cells = CellGrid::new(&grains.position, 2.0 * r_max + self.skin);
        let mut pairs = Vec::with_capacity(self.pairs.len().max(4 * n));
        let mut first_start = Vec::with_capacity(n + 1);
        let mut candidates: Vec<u32> = Vec::with_capacity(64);
        for i in 0..n {
            first_start.push(pairs.len() as u32);
            let xi = grains.position[i];
            let ri = grains.radius[i];
            candidates.clear();
            cells.for_each_near(xi, |j| {
                if j > i {
                    let cut = ri + grains.radius[j] + self.skin;
                    if (xi - grains.position[j]).norm_squared() < cut * cut {
                        candidates.push(j as u32);
                    }
                }
            });
            candidates.sort_unstable();
            pairs.extend(candidates.iter().map(|&j| [i as u32, j]));
        }
        first_start.push(pairs.len() as u32);

        // Carry springs and statuses over: both lists are sorted.
        let mut spring = vec![tangent_zero(); pairs.len()];
        let mut status = vec![ContactStatus::Open; pairs.len()];
        let mut load = vec![PairLoad::default(); pairs.len()];
        let mut old = 0;
        for (new, p) in pairs.iter().enumerate() {
            while old < self.pairs.len() && self.pairs[old] < *p {
                old += 1;
            }
            if old < self.pairs.len() && self.pairs[old] == *p {
                spring[new] = self.spring[old];
                status[new] = self.status[old];
                load[new] = self.load[old];
            }
        }
        // A pair dropped from the list must have been open: it was farther
        // apart than the skin allows for a touching pair.
        debug_assert!(self
            .pairs
            .iter()
            .zip(&self.status)
            .all(|(p, s)| !s.is_touching() || pairs.binary_search(p).is_ok()));

        // Index of pairs by second grain, in pair order (counting sort).
        let mut second_start = vec![0u32; n + 1];
        for p in &pairs {
            second_start[p[1] as usize + 1] += 1;
        }
        for j in 0..n {
            second_start[j + 1] += second_start[j];
        }
        let mut fill = second_start.clone();
        let mut second_pairs = vec![0u32; pairs.len()];
        for (k, p) in pairs.iter().enumerate() {
            let j = p[1] as usize;
            second_pairs[fill[j] as usize] = k as u32;
            fill[j] += 1;
        }

        self.pairs = pairs;
        self.spring = spring;
        self.status = status;
        self.load = load;
        self.first_start = first_start;
        self.second_start = second_start;
        self.second_pairs = second_pairs;
        self.reference_position.clone_from(&grains.position);
        self.rebuilds += 1;
    }

    /// Forget all tangential springs (friction switched on afresh).
    pub fn reset_springs(&mut self) {
        self.spring.iter_mut().for_each(|s| *s = tangent_zero());
    }

    /// Number of touching grain-grain contacts and of sliding ones.
    pub fn count_touching(&self) -> (usize, usize) {
        let mut m = 0;
        let mut ms = 0;
        for s in &self.status {
            match s {
                ContactStatus::Closed => m += 1,
                ContactStatus::Sliding => {
                    m += 1;
                    ms += 1
                }
                ContactStatus::Open => {}
            }
        }
        (m, ms)
    }

    /// Sum of the loads on grain `i` over its pairs, in a fixed order
    /// (pairs where it is first, then where it is second), so the result does
    /// not depend on how the work was split among threads.
    #[inline(always)]
    pub fn gather(&self, i: usize) -> (Vector, AngVector, bool) {
        let mut f = Vector::zeros();
        let mut m = ang_zero();
        let mut touching = false;
        for p in self.first_start[i] as usize..self.first_start[i + 1] as usize {
            let l = &self.load[p];
            f += l.force;
            m += l.moment;
            touching |= self.status[p].is_touching();
        }
        for &p in
            &self.second_pairs[self.second_start[i] as usize..self.second_start[i + 1] as usize]
        {
            let p = p as usize;
            let l = &self.load[p];
            f -= l.force;
            m += l.moment;
            touching |= self.status[p].is_touching();
        }
        (f, m, touching)
    }
}

/// A uniform grid of cells at least `cell_size` wide over the grains'
/// bounding box.
struct CellGrid {
    origin: Vector,
    inv_size: f64,
    dims: [usize; DIM],
    start: Vec<u32>,
    members: Vec<u32>,
}

impl CellGrid {
    fn new(position: &[Vector], cell_size: f64) -> Self {
        let mut lo = Vector::repeat(f64::INFINITY);
        let mut hi = Vector::repeat(f64::NEG_INFINITY);
        for x in position {
            lo = lo.inf(x);
            hi = hi.sup(x);
        }
        let dims: [usize; DIM] = std::array::from_fn(|a| {
            (((hi[a] - lo[a]) / cell_size).floor() as usize).clamp(1, 1 << 20)
        });
        let mut grid = CellGrid {
            origin: lo,
            inv_size: 1.0 / cell_size,
            dims,
            start: Vec::new(),
            members: Vec::new(),
        };
        let n_cells: usize = dims.iter().product();
        let cell_of: Vec<u32> = position.iter().map(|x| grid.cell_index(x) as u32).collect();
        let mut start = vec![0u32; n_cells + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; position.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            members[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        grid.start = start;
        grid.members = members;
        grid
    }

    fn coords(&self, x: &Vector) -> [usize; DIM] {
        std::array::from_fn(|a| {
            let c = ((x[a] - self.origin[a]) * self.inv_size).floor();
            (c.max(0.0) as usize).min(self.dims[a] - 1)
        })
    }

    fn cell_index(&self, x: &Vector) -> usize {
        let c = self.coords(x);
        (0..DIM).rev().fold(0, |acc, a| acc * self.dims[a] + c[a])
    }

    /// Call `f` for every grain in the cells around `x` (3^D cells).
    fn for_each_near(&self, x: Vector, mut f: impl FnMut(usize)) {
        let c = self.coords(&x);
        let lo: [usize; DIM] = std::array::from_fn(|a| c[a].saturating_sub(1));
        let hi: [usize; DIM] = std::array::from_fn(|a| (c[a] + 1).min(self.dims[a] - 1));
        let mut cur = lo;
        loop {
            let idx = (0..DIM).rev().fold(0, |acc, a| acc * self.dims[a] + cur[a]);
            for &j in &self.members[self.start[idx] as usize..self.start[idx + 1] as usize] {
                f(j as usize);
            }
            // Advance the multi-index over the box lo..=hi.
            let mut a = 0;
            loop {
                if a == DIM {
                    return;
                }
                if cur[a] < hi[a] {
                    cur[a] += 1;
                    break;
                }
                cur[a] = lo[a];
                a += 1;
            }
        }
    }
}

//! Small helpers for deterministic parallel loops.

use rayon::prelude::*;

/// A slice that parallel workers write at disjoint indices (each tree leaf owns its particle
/// range). Safety rests on that disjointness, which the leaf ranges of the tree guarantee.
pub struct DisjointSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _m: std::marker::PhantomData<&'a mut [T]>,
}

unsafe impl<T: Send> Send for DisjointSlice<'_, T> {}
unsafe impl<T: Send> Sync for DisjointSlice<'_, T> {}

impl<'a, T> DisjointSlice<'a, T> {
    pub fn new(s: &'a mut [T]) -> Self {
        DisjointSlice {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _m: std::marker::PhantomData,
        }
    }
    /// # Safety
    /// No two threads may write the same index, and nobody reads it meanwhile.
    #[inline(always)]
    pub unsafe fn set(&self, i: usize, v: T) {
        assert!(i < self.len);
        unsafe { *self.ptr.add(i) = v };
    }
    /// # Safety
    /// As for [`Self::set`]: index `i` belongs to the calling thread alone.
    #[inline(always)]
    pub unsafe fn get(&self, i: usize) -> &T {
        assert!(i < self.len);
        unsafe { &*self.ptr.add(i) }
    }
    /// # Safety
    /// As for [`Self::set`]: index `i` belongs to the calling thread alone.
    #[allow(clippy::mut_from_ref)]
    #[inline(always)]
    pub unsafe fn get_mut(&self, i: usize) -> &mut T {
        assert!(i < self.len);
        unsafe { &mut *self.ptr.add(i) }
    }
}

/// Entries to a task in the plain loops over every particle.
pub const CHUNK: usize = 4096;

/// The fewest particles a parallel loop over an active set's list hands to one thread, for
/// loops that cost tens of nanoseconds a particle: a sparse substep's few hundred particles
/// take less time on one thread than waking a second one (rayon's sleeping workers are woken
/// through the kernel) and joining it.
pub const SMALL_JOB: usize = 1024;

/// `f(range, chunk)` for each [`CHUNK`] entries of `out`, in parallel; `range` is the chunk's
/// place in `out`, to slice the arrays read beside it (a loop over sliced arrays has no bounds
/// check per entry, and vectorises).
pub fn for_chunks<T: Send>(out: &mut [T], f: impl Fn(std::ops::Range<usize>, &mut [T]) + Sync) {
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, s)| f(c * CHUNK..c * CHUNK + s.len(), s));
}

/// Sum of `f(i)` over 0..n in a fixed order whatever the thread count: fixed-size chunks summed
/// in parallel, then the chunk sums added in order.
pub fn det_sum<F: Fn(usize) -> f64 + Sync>(n: usize, f: F) -> f64 {
    total(&chunk_sums(n, |i| [f(i)]))
}

/// Particles a partial sum of [`det_sum`] runs over, in index order.
pub const SUM_CHUNK: usize = 4096;

/// The partial sums [`det_sum`] and [`det_sum3`] are made of: over each run of [`SUM_CHUNK`]
/// consecutive indices, in index order, from zero (each component alone).
pub fn chunk_sums<const K: usize, F: Fn(usize) -> [f64; K] + Sync>(
    n: usize,
    f: F,
) -> Vec<[f64; K]> {
    let nchunks = n.div_ceil(SUM_CHUNK);
    (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; K];
            for i in c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n) {
                let v = f(i);
                for k in 0..K {
                    s[k] += v[k];
                }
            }
            s
        })
        .collect()
}

/// [`det_sum`]'s total of its partial sums.
pub fn total(parts: &[[f64; 1]]) -> f64 {
    parts.iter().map(|p| p[0]).sum()
}

/// [`det_sum3`]'s total of its partial sums.
pub fn total3(parts: &[[f64; 3]]) -> [f64; 3] {
    parts
        .iter()
        .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]])
}

/// Vector version of [`det_sum`] for 3-vectors.
pub fn det_sum3<F: Fn(usize) -> [f64; 3] + Sync>(n: usize, f: F) -> [f64; 3] {
    total3(&chunk_sums(n, f))
}

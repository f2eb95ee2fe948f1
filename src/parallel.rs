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
    const CHUNK: usize = 4096;
    let nchunks = n.div_ceil(CHUNK);
    let parts: Vec<f64> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = 0.0;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s += f(i);
            }
            s
        })
        .collect();
    parts.iter().sum()
}

/// Vector version of [`det_sum`] for 3-vectors.
pub fn det_sum3<F: Fn(usize) -> [f64; 3] + Sync>(n: usize, f: F) -> [f64; 3] {
    const CHUNK: usize = 4096;
    let nchunks = n.div_ceil(CHUNK);
    let parts: Vec<[f64; 3]> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; 3];
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let v = f(i);
                s[0] += v[0];
                s[1] += v[1];
                s[2] += v[2];
            }
            s
        })
        .collect();
    parts
        .iter()
        .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]])
}

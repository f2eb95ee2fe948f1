//! The few collective operations a distributed-memory step is built from, behind one trait so
//! that the same code runs on MPI ranks ([`crate::ranks::Ranks`]) and, in the tests, on threads
//! of one process standing in for ranks ([`on_threads`]). Every operation is collective: each
//! rank calls it, in the same order, with its own data.
//!
//! Only exact reductions are offered (integer sums, minima): their result does not depend on
//! the order in which ranks' contributions meet, so every rank gets the same bits, whatever
//! the algorithm the MPI library picks.

use std::sync::{Barrier, Mutex};

pub trait Collective: Sync {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Element-wise sum over the ranks, in place (every rank's `v` of one length).
    fn sum_u64(&self, v: &mut [u64]);
    /// Element-wise minimum over the ranks, in place (a maximum is the minimum of −x).
    fn min_f64(&self, v: &mut [f64]);
    /// `send[q]` to rank q, for every q (this rank's own included); returns what each rank
    /// sent to this one, in rank order.
    fn all_to_all(&self, send: &[Vec<u8>]) -> Vec<Vec<u8>>;
}

/// Plain data as bytes, for [`Collective::all_to_all`].
pub fn as_bytes<T: Copy>(v: &[T]) -> &[u8] {
    // SAFETY: T is Copy plain data (numbers, arrays and vectors of them); any byte view of it
    // is valid
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// The bytes of plain data to write into, with the size of one entry: values of T from the
/// same build on another rank are written back as they came.
pub fn as_bytes_mut<T: Copy>(v: &mut [T]) -> (&mut [u8], usize) {
    // SAFETY: T is Copy plain data (numbers, arrays and vectors of them); any bytes written
    // through this view are those of values of T from the same build
    let b = unsafe {
        std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), std::mem::size_of_val(v))
    };
    (b, std::mem::size_of::<T>())
}

/// Bytes received by [`Collective::all_to_all`] back as the values of T another rank of the
/// same build sent.
pub fn from_bytes<T: Copy>(b: &[u8]) -> Vec<T> {
    let sz = std::mem::size_of::<T>();
    assert_eq!(b.len() % sz, 0, "a message of whole entries");
    let n = b.len() / sz;
    let mut out: Vec<T> = Vec::with_capacity(n);
    // SAFETY: the bytes are those of n values of T (Copy plain data, sent by the same build),
    // copied into the vector's own aligned storage, which then holds n initialised values
    unsafe {
        std::ptr::copy_nonoverlapping(b.as_ptr(), out.as_mut_ptr().cast::<u8>(), b.len());
        out.set_len(n);
    }
    out
}

/// Every rank's `mine`, concatenated in rank order, to every rank (collective).
pub fn all_gather<C: Collective + ?Sized, T: Copy>(c: &C, mine: &[T]) -> Vec<T> {
    let send = vec![as_bytes(mine).to_vec(); c.size()];
    c.all_to_all(&send)
        .iter()
        .flat_map(|b| from_bytes::<T>(b))
        .collect()
}

/// One rank: every collective is the identity.
pub struct Alone;

impl Collective for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn sum_u64(&self, _: &mut [u64]) {}
    fn min_f64(&self, _: &mut [f64]) {}
    fn all_to_all(&self, send: &[Vec<u8>]) -> Vec<Vec<u8>> {
        send.to_vec()
    }
}

/// What the threads of [`on_threads`] share: a barrier and one mailbox per rank.
struct Shared {
    barrier: Barrier,
    boxes: Mutex<Vec<Vec<Vec<u8>>>>,
}

/// A thread standing in for rank `rank` of [`on_threads`].
pub struct ThreadRank<'a> {
    rank: usize,
    size: usize,
    shared: &'a Shared,
}

impl ThreadRank<'_> {
    /// Post `mine` (one message per destination), wait for every rank, read with `f`, and
    /// wait again so that no rank posts the next before all have read this one.
    fn post<T>(&self, mine: Vec<Vec<u8>>, f: impl FnOnce(&[Vec<Vec<u8>>]) -> T) -> T {
        self.shared.boxes.lock().expect("mailbox")[self.rank] = mine;
        self.shared.barrier.wait();
        let out = f(&self.shared.boxes.lock().expect("mailbox"));
        self.shared.barrier.wait();
        out
    }
}

impl Collective for ThreadRank<'_> {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn sum_u64(&self, v: &mut [u64]) {
        let total = self.post(vec![as_bytes(v).to_vec()], |all| {
            let mut t = vec![0u64; v.len()];
            for m in all {
                for (a, b) in t.iter_mut().zip(from_bytes::<u64>(&m[0])) {
                    *a += b;
                }
            }
            t
        });
        v.copy_from_slice(&total);
    }
    fn min_f64(&self, v: &mut [f64]) {
        let least = self.post(vec![as_bytes(v).to_vec()], |all| {
            let mut t = vec![f64::INFINITY; v.len()];
            for m in all {
                for (a, b) in t.iter_mut().zip(from_bytes::<f64>(&m[0])) {
                    *a = a.min(b);
                }
            }
            t
        });
        v.copy_from_slice(&least);
    }
    fn all_to_all(&self, send: &[Vec<u8>]) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), self.size);
        self.post(send.to_vec(), |all| {
            all.iter().map(|m| m[self.rank].clone()).collect()
        })
    }
}

/// Run `f` on `size` threads, each standing in for one rank; returns each rank's result in
/// rank order (for tests of the distributed algorithms without `mpirun`).
pub fn on_threads<T: Send>(size: usize, f: impl Fn(&ThreadRank<'_>) -> T + Sync) -> Vec<T> {
    let shared = Shared {
        barrier: Barrier::new(size),
        boxes: Mutex::new(vec![Vec::new(); size]),
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..size)
            .map(|rank| {
                let (f, shared) = (&f, &shared);
                s.spawn(move || f(&ThreadRank { rank, size, shared }))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a rank's thread panicked"))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_reduce_and_exchange_like_ranks() {
        let out = on_threads(3, |c| {
            let r = c.rank() as u64;
            let mut s = vec![r, 10 * r];
            c.sum_u64(&mut s);
            let mut m = vec![r as f64, -(r as f64)];
            c.min_f64(&mut m);
            // rank r sends [r, q] to each q
            let send: Vec<Vec<u8>> = (0..c.size())
                .map(|q| as_bytes(&[r as u32, q as u32]).to_vec())
                .collect();
            let got: Vec<Vec<u32>> = c.all_to_all(&send).iter().map(|b| from_bytes(b)).collect();
            (s, m, got)
        });
        for (q, (s, m, got)) in out.into_iter().enumerate() {
            assert_eq!(s, vec![3, 30]);
            assert_eq!(m, vec![0.0, -2.0]);
            let want: Vec<Vec<u32>> = (0..3).map(|r| vec![r, q as u32]).collect();
            assert_eq!(got, want);
        }
    }
}

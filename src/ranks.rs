//! Several processes on one run (MPI through rsmpi, cargo feature `mpi`; issue 18, first
//! stage). Every rank holds every particle (replicated data); what is split is the work of the
//! three passes that cost (density, forces, self-gravity): rank r does the sums of a run of
//! consecutive tree leaves, and then every rank receives every other rank's results, an
//! all-gather of contiguous particle ranges (the particles are in tree order). The runs are
//! chosen so that each rank's share of the cost — the particles to update, weighted by their
//! neighbour counts — is even. A particle's sums are those of the one-rank run (the same tree,
//! the same partners in the same order), so the answers do not depend on the number of ranks,
//! bit for bit. Everything else (drift, kicks, EOS, timesteps, sinks) every rank does in full,
//! the same on each; rank 0 alone writes files and prints.
//!
//! That is the default of runs with individual timesteps, and the stage of runs with
//! `SPH_DISTRIBUTED=0`; on the global timestep a run on several ranks is distributed by
//! default, on individual timesteps with `SPH_DISTRIBUTED=1` (each rank holds its own
//! particles: `src/step/distributed.rs`, `src/domains/`), and uses the collectives here for
//! its reductions.
//!
//! Without the feature, or without `mpirun`, there is one rank and every call here is free.

#[cfg(feature = "mpi")]
use crate::error::Error;
use crate::error::Result;
use crate::tree::Tree;
use std::ops::Range;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// This process's place among the ranks of the run.
pub struct Ranks {
    rank: usize,
    size: usize,
    /// Ranks sharing this one's node (its memory): each holds the whole run.
    on_node: usize,
    /// What the exchanges cost this rank so far (counted, not estimated).
    stats: Counters,
    #[cfg(feature = "mpi")]
    comm: Option<mpi::topology::SimpleCommunicator>,
}

// SAFETY: MPI is initialised with MPI_THREAD_SERIALIZED, and the engine calls it from one
// thread at a time (the one running the command); the communicator is only a handle.
#[cfg(feature = "mpi")]
unsafe impl Sync for Ranks {}
#[cfg(feature = "mpi")]
unsafe impl Send for Ranks {}

/// Bytes this rank sent, nanoseconds it spent in the exchanges, and nanoseconds of those it
/// spent waiting for the slowest rank to reach them (the imbalance).
#[derive(Default)]
struct Counters {
    sent: AtomicU64,
    exchange_ns: AtomicU64,
    wait_ns: AtomicU64,
}

/// [`Ranks::stats`]: this rank's exchanges so far.
#[derive(Clone, Copy, Debug, Default)]
pub struct ExchangeStats {
    pub bytes_sent: u64,
    /// Seconds in the exchanges, the waits included.
    pub exchange: f64,
    /// Seconds of those waiting for the slowest rank.
    pub waiting: f64,
}

static WORLD: OnceLock<Ranks> = OnceLock::new();

/// The ranks of this run (one, until [`init`] finds more).
pub fn world() -> &'static Ranks {
    WORLD.get_or_init(|| Ranks {
        rank: 0,
        size: 1,
        on_node: 1,
        stats: Counters::default(),
        #[cfg(feature = "mpi")]
        comm: None,
    })
}

/// Held by `main` for the whole run: MPI is finalised when it is dropped.
pub struct Session {
    #[cfg(feature = "mpi")]
    _universe: Option<mpi::environment::Universe>,
}

/// Start MPI when built with it (a process started without `mpirun` is a run of one rank).
pub fn init() -> Session {
    #[cfg(feature = "mpi")]
    {
        use mpi::traits::Communicator;
        if let Some((universe, _)) = mpi::initialize_with_threading(mpi::Threading::Serialized) {
            let comm = universe.world();
            let node = comm.split_shared(comm.rank());
            let r = Ranks {
                rank: comm.rank() as usize,
                size: comm.size() as usize,
                on_node: node.size() as usize,
                stats: Counters::default(),
                comm: Some(comm),
            };
            let _ = WORLD.set(r);
            return Session {
                _universe: Some(universe),
            };
        }
        Session { _universe: None }
    }
    #[cfg(not(feature = "mpi"))]
    Session {}
}

/// The cuts (R + 1 fractions of the running weight, from 0 to 1) at which each rank would have
/// taken the same time, from the last cuts and each rank's seconds over them, as if each
/// rank's cost per unit weight were even over its run: the cost's running total is then
/// piecewise linear in the weight's, and the new cuts split it evenly.
pub fn rebalanced(cuts: &[f64], secs: &[f64]) -> Vec<f64> {
    let r = secs.len();
    let total: f64 = secs.iter().sum();
    let measured = |t: f64| t.is_finite() && t > 0.0;
    if !measured(total) || !secs.iter().all(|&t| measured(t)) {
        return cuts.to_vec();
    }
    let mut out = vec![0.0; r + 1];
    out[r] = 1.0;
    // walk the runs, placing cut k where the running cost reaches k/R of the total
    let (mut q, mut before) = (0usize, 0.0);
    for (k, o) in out.iter_mut().enumerate().take(r).skip(1) {
        let want = total * k as f64 / r as f64;
        while q < r - 1 && before + secs[q] < want {
            before += secs[q];
            q += 1;
        }
        let f = ((want - before) / secs[q]).clamp(0.0, 1.0);
        *o = cuts[q] + f * (cuts[q + 1] - cuts[q]);
    }
    out
}

/// The entries of one rank in an exchange: a range of particles, or listed ones.
#[cfg(feature = "mpi")]
enum Pick<'a> {
    Range(Range<usize>),
    List(&'a [u32]),
}

#[cfg(feature = "mpi")]
impl Pick<'_> {
    fn len(&self) -> usize {
        match self {
            Pick::Range(r) => r.len(),
            Pick::List(l) => l.len(),
        }
    }
    /// Append the picked entries (of `sz` bytes each) of `a` to `out`.
    fn pack(&self, a: &[u8], sz: usize, out: &mut Vec<u8>) {
        match self {
            Pick::Range(r) => out.extend_from_slice(&a[r.start * sz..r.end * sz]),
            Pick::List(l) => {
                for &i in *l {
                    let i = i as usize;
                    out.extend_from_slice(&a[i * sz..(i + 1) * sz]);
                }
            }
        }
    }
    /// Write the picked entries of `a` from `buf` at `at`; returns where they end.
    fn unpack(&self, a: &mut [u8], sz: usize, buf: &[u8], at: usize) -> usize {
        let len = self.len() * sz;
        let src = &buf[at..at + len];
        match self {
            Pick::Range(r) => a[r.start * sz..r.end * sz].copy_from_slice(src),
            Pick::List(l) => {
                for (k, &i) in l.iter().enumerate() {
                    let i = i as usize;
                    a[i * sz..(i + 1) * sz].copy_from_slice(&src[k * sz..(k + 1) * sz]);
                }
            }
        }
        at + len
    }
}

/// Per-particle arrays to exchange together ([`Ranks::share`]), as bytes with their entries'
/// sizes (arrays left empty, e.g. ζ without self-gravity, are left out).
#[derive(Default)]
pub struct Group<'a> {
    arrays: Vec<(&'a mut [u8], usize)>,
}

impl<'a> Group<'a> {
    /// Add `v` (plain data: its bytes are sent as they are and written back as they came).
    pub fn with<T: Copy>(mut self, v: &'a mut [T]) -> Self {
        if !v.is_empty() {
            self.arrays.push(crate::domains::comm::as_bytes_mut(v));
        }
        self
    }
}

/// Set once an error is known to have reached every rank at the same point.
static FAILED_TOGETHER: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl Ranks {
    pub fn rank(&self) -> usize {
        self.rank
    }
    /// How many ranks share this rank's node, and so its memory (1 without MPI).
    pub fn on_node(&self) -> usize {
        self.on_node
    }
    pub fn size(&self) -> usize {
        self.size
    }
    /// This rank's exchanges so far.
    pub fn stats(&self) -> ExchangeStats {
        let st = &self.stats;
        ExchangeStats {
            bytes_sent: st.sent.load(Ordering::Relaxed),
            exchange: st.exchange_ns.load(Ordering::Relaxed) as f64 * 1e-9,
            waiting: st.wait_ns.load(Ordering::Relaxed) as f64 * 1e-9,
        }
    }

    /// Rank 0: the one that writes files and prints.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// Each rank's particles for the passes: runs of consecutive leaves of `tree` (so
    /// contiguous particle ranges, in rank order, covering all particles), rank q's from where
    /// the running total of the leaves' weights `w` passes `cuts[q]` of the whole (cuts: R + 1 ascending
    /// fractions from 0 to 1; even ones give as near equal totals as leaf boundaries allow).
    /// Every rank computes the same split from the same (replicated) data, in the same order.
    pub fn split(&self, tree: &Tree, n: usize, w: &[f64], cuts: &[f64]) -> Vec<Range<usize>> {
        debug_assert_eq!(cuts.len(), self.size + 1);
        crate::domains::split_leaves(tree, n, w, cuts)
    }

    /// Every rank's entries `parts[q]` of each array of `group` from rank q, to every rank: one
    /// all-gather of them all packed together (one message per rank and pass, not one per
    /// array: on a busy machine each collective costs a wake-up of every rank). With `only`
    /// (the particles updated now, ascending), just those entries of each range: the others
    /// have not changed and are the same on every rank already.
    #[allow(unused_variables, unused_mut)]
    pub fn share(
        &self,
        mut group: Group<'_>,
        parts: &[Range<usize>],
        only: Option<&[u32]>,
    ) -> Result<()> {
        if self.size == 1 || group.arrays.is_empty() {
            return Ok(());
        }
        #[cfg(feature = "mpi")]
        {
            use mpi::datatype::PartitionMut;
            use mpi::traits::CommunicatorCollectives;
            let arrays = &mut group.arrays;
            // rank q's entries: its range, or the listed particles in it
            let picks: Vec<Pick<'_>> = parts
                .iter()
                .map(|r| match only {
                    None => Pick::Range(r.clone()),
                    Some(list) => {
                        let a = list.partition_point(|&i| (i as usize) < r.start);
                        let b = list.partition_point(|&i| (i as usize) < r.end);
                        Pick::List(&list[a..b])
                    }
                })
                .collect();
            let per: usize = arrays.iter().map(|(_, sz)| *sz).sum();
            let sizes: Vec<usize> = picks.iter().map(|p| p.len() * per).collect();
            let total: usize = sizes.iter().sum();
            let too_big = || {
                Error::Run(format!(
                    "rank {}: an exchange of {total} bytes is more than MPI's 2^31 a message (more ranks are needed)",
                    self.rank
                ))
            };
            i32::try_from(total).map_err(|_| too_big())?;
            if total == 0 {
                // (nothing to send anywhere: every rank knows it alike)
                return Ok(());
            }
            let counts: Vec<i32> = sizes.iter().map(|&c| c as i32).collect();
            let mut displs = vec![0i32; self.size];
            for q in 1..self.size {
                displs[q] = displs[q - 1] + counts[q - 1];
            }
            let mut mine = Vec::with_capacity(sizes[self.rank]);
            for (a, sz) in arrays.iter() {
                picks[self.rank].pack(a, *sz, &mut mine);
            }
            let t0 = std::time::Instant::now();
            let comm = self.comm.as_ref().expect("more than one rank");
            // (the wait for the slowest rank, timed apart from the exchange itself)
            comm.barrier();
            let waited = t0.elapsed();
            let mut all = vec![0u8; total];
            {
                let mut recv = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
                comm.all_gather_varcount_into(&mine[..], &mut recv);
            }
            for (q, p) in picks.iter().enumerate() {
                if q == self.rank {
                    continue;
                }
                let mut at = displs[q] as usize;
                for (a, sz) in arrays.iter_mut() {
                    at = p.unpack(a, *sz, &all, at);
                }
            }
            let st = &self.stats;
            st.sent
                .fetch_add((mine.len() * (self.size - 1)) as u64, Ordering::Relaxed);
            st.exchange_ns
                .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            st.wait_ns
                .fetch_add(waited.as_nanos() as u64, Ordering::Relaxed);
        }
        Ok(())
    }

    /// The largest of every rank's value of each entry, to every rank.
    #[allow(unused_variables)]
    pub fn max_u8(&self, data: &mut [u8]) {
        #[cfg(feature = "mpi")]
        if self.size > 1 && !data.is_empty() {
            use mpi::collective::SystemOperation;
            use mpi::traits::CommunicatorCollectives;
            let mine = data.to_vec();
            let comm = self.comm.as_ref().expect("more than one rank");
            comm.all_reduce_into(&mine[..], data, SystemOperation::max());
        }
    }

    /// Rank 0's values, to every rank (for what each rank would otherwise measure on its own
    /// clock: the wall-time limits must stop every rank at the same step).
    #[allow(unused_variables)]
    pub fn from_root(&self, x: &mut [f64]) {
        #[cfg(feature = "mpi")]
        if self.size > 1 {
            use mpi::traits::{Communicator, Root};
            let comm = self.comm.as_ref().expect("more than one rank");
            comm.process_at_rank(0).broadcast_into(x);
        }
    }

    /// Every rank's `x` (all of one length), in rank order, to every rank.
    pub fn gather(&self, x: &[f64]) -> Vec<f64> {
        #[cfg(feature = "mpi")]
        if self.size > 1 {
            use mpi::traits::CommunicatorCollectives;
            let mut all = vec![0.0; x.len() * self.size];
            let comm = self.comm.as_ref().expect("more than one rank");
            comm.all_gather_into(x, &mut all[..]);
            return all;
        }
        x.to_vec()
    }

    /// Wait for every rank (after rank 0 has written a file the others read).
    pub fn barrier(&self) {
        #[cfg(feature = "mpi")]
        if self.size > 1 {
            use mpi::traits::CommunicatorCollectives;
            self.comm.as_ref().expect("more than one rank").barrier();
        }
    }

    /// The same outcome on every rank: if any rank's `res` is an error, every rank returns the
    /// error of the lowest such rank (its message, naming the rank when there are several),
    /// so that all stop together rather than wait for one another.
    pub fn agree(&self, res: Result<()>) -> Result<()> {
        if self.size == 1 {
            return res;
        }
        #[cfg(feature = "mpi")]
        {
            use mpi::datatype::PartitionMut;
            use mpi::traits::CommunicatorCollectives;
            let comm = self.comm.as_ref().expect("more than one rank");
            let (code, msg) = match &res {
                Ok(()) => (0u8, String::new()),
                Err(e) => (e.exit_code() as u8, format!("rank {}: {e}", self.rank)),
            };
            let mut codes = vec![0u8; self.size];
            comm.all_gather_into(&code, &mut codes[..]);
            let Some(q) = codes.iter().position(|&c| c != 0) else {
                return Ok(());
            };
            let len = msg.len() as i32;
            let mut lens = vec![0i32; self.size];
            comm.all_gather_into(&len, &mut lens[..]);
            let mut displs = vec![0i32; self.size];
            for k in 1..self.size {
                displs[k] = displs[k - 1] + lens[k - 1];
            }
            let mut all = vec![0u8; lens.iter().map(|&l| l as usize).sum()];
            {
                let mut recv = PartitionMut::new(&mut all[..], &lens[..], &displs[..]);
                comm.all_gather_varcount_into(msg.as_bytes(), &mut recv);
            }
            let s = displs[q] as usize;
            let text = String::from_utf8_lossy(&all[s..s + lens[q] as usize]).into_owned();
            FAILED_TOGETHER.store(true, std::sync::atomic::Ordering::Relaxed);
            return Err(if codes[q] == 1 {
                Error::Run(text)
            } else {
                Error::Input(text)
            });
        }
        #[allow(unreachable_code)]
        res
    }

    /// Whether every rank is known to have met the error it now carries at the same point
    /// (an error [`Ranks::agree`] spread, or one marked by [`Ranks::failed_together`]): only
    /// then may the ranks do something collective with it, such as a crash dump.
    pub fn all_failed(&self) -> bool {
        FAILED_TOGETHER.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Mark the error this rank now carries as one every rank met at the same point (decided
    /// from values every rank shares, such as the least timestep).
    pub fn failed_together(&self) {
        FAILED_TOGETHER.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Stop every rank after an error that not every rank may have seen (MPI_Abort).
    pub fn abort(&self, code: i32) {
        #[cfg(feature = "mpi")]
        if self.size > 1 {
            use mpi::traits::Communicator;
            self.comm.as_ref().expect("more than one rank").abort(code);
        }
        let _ = code;
    }
}

/// The distributed-memory stage's collectives (src/domains) on the MPI ranks: sums and minima
/// by `MPI_Allreduce` (exact operations: every rank gets the same bits), messages by
/// `MPI_Alltoallv`; the bytes sent to other ranks are counted with the rest.
impl crate::domains::comm::Collective for Ranks {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    #[allow(unused_variables)]
    fn sum_u64(&self, v: &mut [u64]) {
        #[cfg(feature = "mpi")]
        self.reduce(v, mpi::collective::SystemOperation::sum());
    }
    #[allow(unused_variables)]
    fn min_f64(&self, v: &mut [f64]) {
        #[cfg(feature = "mpi")]
        self.reduce(v, mpi::collective::SystemOperation::min());
    }
    fn all_to_all(&self, send: &[Vec<u8>]) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), self.size);
        if self.size == 1 {
            return send.to_vec();
        }
        #[cfg(feature = "mpi")]
        {
            use mpi::datatype::{Partition, PartitionMut};
            use mpi::traits::CommunicatorCollectives;
            let comm = self.comm.as_ref().expect("more than one rank");
            let t0 = std::time::Instant::now();
            let counts: Vec<i32> = send
                .iter()
                .map(|m| i32::try_from(m.len()).expect("a message under 2^31 bytes"))
                .collect();
            let mut got = vec![0i32; self.size];
            comm.all_to_all_into(&counts[..], &mut got[..]);
            let displs = |c: &[i32]| {
                let mut d = vec![0i32; c.len()];
                for q in 1..c.len() {
                    d[q] = d[q - 1] + c[q - 1];
                }
                d
            };
            let (sd, rd) = (displs(&counts), displs(&got));
            // (two empty buffers must not share the dangling address of an empty Vec: MPI
            // refuses a send buffer that is the receive buffer; at least a byte each)
            let sent: usize = counts.iter().map(|&c| c as usize).sum();
            let mut flat: Vec<u8> = Vec::with_capacity(sent.max(1));
            for m in send {
                flat.extend_from_slice(m);
            }
            let total: usize = got.iter().map(|&c| c as usize).sum();
            let mut all = vec![0u8; total.max(1)];
            {
                let sbuf = Partition::new(&flat[..], &counts[..], &sd[..]);
                let mut rbuf = PartitionMut::new(&mut all[..total], &got[..], &rd[..]);
                comm.all_to_all_varcount_into(&sbuf, &mut rbuf);
            }
            let out = (0..self.size)
                .map(|q| all[rd[q] as usize..(rd[q] + got[q]) as usize].to_vec())
                .collect();
            let others: usize = send
                .iter()
                .enumerate()
                .filter(|(q, _)| *q != self.rank)
                .map(|(_, m)| m.len())
                .sum();
            self.count_sent(others);
            self.stats
                .exchange_ns
                .fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
            out
        }
        #[cfg(not(feature = "mpi"))]
        unreachable!("one rank without MPI")
    }
}

impl Ranks {
    /// `v` reduced element-wise over the ranks by `op`, in place, to every rank.
    #[cfg(feature = "mpi")]
    fn reduce<T: mpi::datatype::Equivalence + Copy>(
        &self,
        v: &mut [T],
        op: mpi::collective::SystemOperation,
    ) {
        use mpi::traits::CommunicatorCollectives;
        if self.size > 1 && !v.is_empty() {
            let mine = v.to_vec();
            let comm = self.comm.as_ref().expect("more than one rank");
            comm.all_reduce_into(&mine[..], v, op);
            self.count_sent(std::mem::size_of_val(v));
        }
    }

    /// Count `bytes` sent to the other ranks.
    #[cfg(feature = "mpi")]
    fn count_sent(&self, bytes: usize) {
        self.stats.sent.fetch_add(bytes as u64, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use crate::particles::V3;

    #[test]
    fn splits_into_contiguous_even_runs_of_leaves() {
        let pos: Vec<V3> = (0..1000)
            .map(|i| V3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64))
            .collect();
        let (tree, _) = Tree::build(&pos);
        for r in 1..=5 {
            let ranks = Ranks {
                rank: 0,
                size: r,
                on_node: r,
                stats: Counters::default(),
                #[cfg(feature = "mpi")]
                comm: None,
            };
            let even: Vec<f64> = (0..=r).map(|q| q as f64 / r as f64).collect();
            let w: Vec<f64> = tree
                .leaves
                .iter()
                .map(|&k| tree.nodes[k as usize].count as f64)
                .collect();
            let parts = ranks.split(&tree, pos.len(), &w, &even);
            assert_eq!(parts.len(), r);
            assert_eq!(parts[0].start, 0);
            assert_eq!(parts[r - 1].end, pos.len());
            for q in 1..r {
                assert_eq!(parts[q].start, parts[q - 1].end);
            }
            // within a leaf or two of an even share
            let leaf = crate::tree::LEAF_SIZE * 2;
            for p in &parts {
                assert!(p.len().abs_diff(pos.len() / r) <= leaf, "{parts:?}");
            }
        }
    }

    #[test]
    fn rebalancing_evens_out_the_time() {
        // rank 0 took three times as long as rank 1 over even cuts: its run shrinks so that
        // the cost, taken as even within each run, is halved
        let c = rebalanced(&[0.0, 0.5, 1.0], &[3.0, 1.0]);
        assert!((c[1] - 1.0 / 3.0).abs() < 1e-12, "{c:?}");
        // balanced: unchanged
        let c = rebalanced(&[0.0, 0.3, 0.7, 1.0], &[2.0, 2.0, 2.0]);
        assert!(
            c.iter()
                .zip([0.0, 0.3, 0.7, 1.0])
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        // nothing measured: unchanged
        assert_eq!(
            rebalanced(&[0.0, 0.5, 1.0], &[0.0, 1.0]),
            vec![0.0, 0.5, 1.0]
        );
    }

    #[test]
    fn one_rank_agrees_with_itself() {
        let w = world();
        assert_eq!((w.rank(), w.size()), (0, 1));
        assert!(w.agree(Ok(())).is_ok());
        assert!(w.agree(Err(Error::Run("x".into()))).is_err());
        let mut v = vec![1.0, 2.0];
        let whole = [Range { start: 0, end: 2 }];
        w.share(Group::default().with(&mut v), &whole, None)
            .unwrap();
        assert_eq!(v, vec![1.0, 2.0]);
    }
}

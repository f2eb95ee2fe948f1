//! How far several ranks can take a run (issue 18, item 9): the bytes each rank sends,
//! counted, and from them and the measured compute rate a model of strong and weak scaling to
//! 1 024 ranks.
//!
//!     cargo run --release --example rank_model [-- N...]        (default 1e5 3e5 1e6)
//!     SPH_MPI_BIN=target/mpi/release/sph cargo run --release --example rank_model
//!
//! For each N, the r2sphere collapse (self-gravity) is set up and its derivatives evaluated
//! (`nmax = 0`); a 2-step run on this machine's threads gives the compute time a step, each
//! pass apart. Then, on that state:
//! - **replicated data (today's several-rank stage)**: with `SPH_MPI_BIN` set, the MPI build is
//!   run on 2 and 4 ranks (`mpirun --oversubscribe`) for 2 steps and the bytes rank 0 sent are
//!   read from its report — counted by the code, not estimated;
//! - **domain decomposition (the next stage)**: the tree's leaves are cut into R even domains
//!   (R = 2 … 1 024, while a domain holds ≥ 100 particles) as the runs cut them, and each
//!   domain's imports are counted on the state (`sph::domains`): its hydro halo, particle by
//!   particle, and its gravity tree's locally essential part, by replaying the walk's opening
//!   decisions; bytes follow from what each import carries (below).
//!
//! The model (a rank = one core; the compute rate per core taken as this machine's per thread,
//! constant per particle):
//! - replicated: t(R) = t_split / R + t_rest + comm, where every rank still does the O(N)
//!   passes (tree, drift, kicks, EOS) in full and receives every other rank's results;
//! - decomposed: t(R) = t_step × n_max / N + comm, n_max the largest domain;
//! - comm = latency × messages + bytes / bandwidth, with the interconnect assumed below, every
//!   byte taken as crossing the network (no credit for ranks on one node) and no overlap of
//!   communication with computation.
//!
//! Weak scaling keeps N / R fixed: the imports of a domain of n particles are taken from the
//! census at the same n (interpolated in log n between counted points), the tree's top and
//! the reductions grow with R.
//!
//! Writes examples/output/rank_model.csv (every counted and modelled figure) and
//! rank_model_{strong,weak}.png.
use sph::domains::{self, essential, halo};
use sph::plot::{Series, loglog};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Interconnect: 100 Gb/s InfiniBand (EDR / HDR100), one rank per core, 32 cores a node
/// sharing the node's link.
const LATENCY: f64 = 1.5e-6;
const NODE_BANDWIDTH: f64 = 12.5e9;
const RANKS_PER_NODE: f64 = 32.0;
/// Bytes a rank receives per item (f64 everywhere, as the engine holds them):
/// before the density solve, each halo particle's position, velocity, h and a 4-byte index;
const DENSITY_BYTES: f64 = 8.0 * 7.0 + 4.0;
/// before the forces, each force-halo particle's new h, Ω, u and α (ρ and c_s follow from
/// them); particles only in the force halo also need the density bytes;
const FORCE_BYTES: f64 = 8.0 * 4.0;
/// a node of the locally essential tree: m, centre of mass, 6 second and 18 third moments
/// and r_max;
const NODE_BYTES: f64 = 8.0 * (1.0 + 3.0 + 6.0 + 18.0 + 1.0);
/// a particle summed directly in the near field: position, mass and h;
const NEAR_BYTES: f64 = 8.0 * 5.0;
/// a node of the tree's top: its moments (all-gathered) and its field expansion's 35
/// coefficients (summed over the ranks).
const TOP_BYTES: f64 = NODE_BYTES + 8.0 * 35.0;
/// Global reductions a step (the timestep, the `.ev` sums, the top's moments).
const REDUCTIONS: f64 = 3.0;
const STEPS: i64 = 2;

struct Measured {
    n: usize,
    threads: usize,
    /// Seconds a step on this machine: the split passes (density, force, gravity) and the rest.
    split: f64,
    rest: f64,
    dump: PathBuf,
    /// Counted by the MPI build: (R, bytes rank 0 sent a step).
    replicated: Vec<(usize, f64)>,
}

/// One census point: R domains of a state.
struct Census {
    n: usize,
    r: usize,
    /// Largest domain.
    nmax: usize,
    /// Per domain, the largest: density halo, force halo, hydro partners, LET nodes, near
    /// particles, gravity partners; and the top's node count.
    dens: f64,
    force: f64,
    hpart: f64,
    nodes: f64,
    near: f64,
    gpart: f64,
    top: f64,
}

impl Census {
    /// Bytes the busiest domain receives a step, and the messages it takes.
    fn bytes(&self) -> f64 {
        self.dens * DENSITY_BYTES
            + (self.force - self.dens) * DENSITY_BYTES
            + self.force * FORCE_BYTES
            + self.nodes * NODE_BYTES
            + self.near * NEAR_BYTES
    }
    fn messages(&self) -> f64 {
        2.0 * self.hpart + self.gpart
    }
    /// The CSV row of this point, with its modelled step and communication seconds.
    fn row(&self, kind: &str, t: f64, comm: f64) -> String {
        format!(
            "{kind},{},{},{},{},{},{},{},{},{},{},{:.4e},{},{t:.4e},{comm:.4e}\n",
            self.n,
            self.r,
            self.nmax,
            self.dens,
            self.force,
            self.hpart,
            self.nodes,
            self.near,
            self.gpart,
            self.top,
            self.bytes(),
            self.messages()
        )
    }
}

fn pass_seconds(table: &str, pass: &str) -> f64 {
    table
        .lines()
        .find(|l| l.split_whitespace().next() == Some(pass))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(0.0)
}

fn run(dir: &Path, n: usize, nmax: i64) -> sph::simulation::RunSummary {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let f = sph::setup::setup_with_overrides(
        "r2sphere",
        &dir.join("c"),
        &[("n_particles", &n.to_string())],
    )
    .unwrap();
    let inp = std::fs::read_to_string(&f.infile).unwrap();
    std::fs::write(
        &f.infile,
        inp.replace("nmax =          -1", &format!("nmax = {nmax:>11}")),
    )
    .unwrap();
    sph::simulation::run(&f.infile, &sph::simulation::RunOptions { quiet: true }).unwrap()
}

/// Bytes rank 0 sent a step on `r` ranks, from the MPI build's end-of-run report.
fn replicated_bytes(bin: &Path, dir: &Path, r: usize) -> Option<f64> {
    let out = Command::new("mpirun")
        .args(["-np", &r.to_string(), "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
        // (the replicated stage's bytes, which this model's "today" column is)
        .env("SPH_DISTRIBUTED", "0")
        .arg(bin)
        .args(["run", "--threads", "1", "c.in"])
        .current_dir(dir)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("ranks: "))?;
    let tail = line.split("bytes, ").nth(1)?;
    tail.split_whitespace().next()?.parse().ok()
}

fn measure(tmp: &Path, n: usize, mpi: Option<&Path>) -> Measured {
    let d0 = tmp.join(format!("n{n}-0"));
    let d1 = tmp.join(format!("n{n}-1"));
    let s0 = run(&d0, n, 0);
    let s1 = run(&d1, n, STEPS);
    // the step from the walls (the start-up's evaluation is in both), its split between the
    // passes from the longer run's table
    let step = (s1.wall - s0.wall) / STEPS as f64;
    let pass = |name: &str| pass_seconds(&s1.timing, name);
    let frac = (pass("density") + pass("force") + pass("gravity")) / pass("total").max(1e-12);
    let split = step * frac;
    let mut replicated = Vec::new();
    if let Some(bin) = mpi {
        for r in [2, 4] {
            if let Some(b) = replicated_bytes(bin, &d1, r) {
                replicated.push((r, b));
            }
        }
    }
    Measured {
        n: s0.npart,
        threads: rayon::current_num_threads(),
        split,
        rest: (step - split).max(0.0),
        dump: s0.dumps.last().unwrap().clone(),
        replicated,
    }
}

fn census(dump: &Path) -> Vec<Census> {
    let mut st = sph::io::snapshot::read_state(dump).unwrap();
    let (mut tree, order) = sph::tree::Tree::build(&st.parts.pos);
    st.parts.permute(&order);
    tree.refit(&st.parts.pos, &st.parts.h);
    let mom = sph::gravity::moments::build(&tree, &st.parts);
    let n = st.parts.len();
    // each leaf weighs its live particles (at t = 0 the neighbour counts are even)
    let w: Vec<f64> = tree
        .leaves
        .iter()
        .map(|&l| {
            let nd = &tree.nodes[l as usize];
            (nd.start..nd.start + nd.count)
                .filter(|&i| st.parts.h[i as usize] > 0.0)
                .count() as f64
        })
        .collect();
    let mut out = Vec::new();
    let mut r = 2;
    while r <= 1024 && n / r >= 100 {
        let ranges = domains::split_leaves(&tree, n, &w, &domains::even_cuts(r));
        let hs = halo::count(&st.parts, &st.domain, &tree, &ranges, 2.0);
        let es = essential::count(&tree, &mom, 0.5, &ranges);
        let max = |f: &dyn Fn(usize) -> f64| (0..r).map(f).fold(0.0, f64::max);
        let c = Census {
            n,
            r,
            nmax: ranges.iter().map(|x| x.len()).max().unwrap(),
            dens: max(&|q| hs[q].density as f64),
            force: max(&|q| hs[q].force as f64),
            hpart: max(&|q| hs[q].partners as f64),
            nodes: max(&|q| es[q].nodes as f64),
            near: max(&|q| es[q].particles as f64),
            gpart: max(&|q| es[q].partners as f64),
            top: es[0].top as f64,
        };
        println!(
            "N {n:>8} R {r:>5}: domain ≤ {:>7}, halo {:>6} (density {:>6}) from {:>3}, LET {:>6} nodes + {:>7} particles from {:>4}, top {:>5} nodes: {:.3e} B a step",
            c.nmax,
            c.force,
            c.dens,
            c.hpart,
            c.nodes,
            c.near,
            c.gpart,
            c.top,
            c.bytes()
        );
        out.push(c);
        r *= 2;
    }
    out
}

/// Per-rank bandwidth when every rank of a node sends at once.
fn bandwidth() -> f64 {
    NODE_BANDWIDTH / RANKS_PER_NODE
}

/// Seconds of a global reduction of `bytes` over `r` ranks: a reduce-scatter and an
/// all-gather (Rabenseifner's algorithm; Thakur, Rabenseifner & Gropp 2005), 2 log₂ R
/// latencies and twice the message through each rank's link.
fn reduction(r: f64, bytes: f64) -> f64 {
    2.0 * r.log2().ceil() * LATENCY + 2.0 * (r - 1.0) / r * bytes / bandwidth()
}

/// Modelled step of the decomposed run from a census point; (total, comm).
fn decomposed(m: &Measured, c: &Census) -> (f64, f64) {
    let per_particle = (m.split + m.rest) * m.threads as f64 / m.n as f64;
    let compute = per_particle * c.nmax as f64;
    let comm = LATENCY * c.messages()
        + c.bytes() / bandwidth()
        + reduction(c.r as f64, c.top * TOP_BYTES)
        + (REDUCTIONS - 1.0) * reduction(c.r as f64, 64.0);
    (compute + comm, comm)
}

/// Modelled step of the replicated run; (total, comm). Each rank receives (R − 1)/R of the
/// results of every pass: `b2` bytes a step counted on 2 ranks is half of what one rank's
/// results weigh.
fn replicated(m: &Measured, b2: f64, r: f64) -> (f64, f64) {
    replicated_at(m, b2, m.n as f64, r)
}

/// [`replicated`] for `n` particles in all, compute and bytes scaled from the measured N in
/// proportion.
fn replicated_at(m: &Measured, b2: f64, n: f64, r: f64) -> (f64, f64) {
    let t = m.threads as f64;
    let scale = n / m.n as f64;
    let compute = (m.split * t / r + m.rest * t) * scale;
    let whole = 2.0 * b2 * scale;
    let comm = 4.0 * r.log2().ceil() * LATENCY + whole * (r - 1.0) / r / bandwidth();
    (compute + comm, comm)
}

/// A census point at `n` particles a domain for each counted N: interpolated in log n between
/// that N's counted R.
fn at_n(cs: &[Census], n: f64) -> Option<Census> {
    let x = n.ln();
    let w = cs.windows(2).find(|w| {
        let (a, b) = ((w[1].nmax as f64).ln(), (w[0].nmax as f64).ln());
        x >= a && x <= b
    })?;
    let (a, b) = (&w[0], &w[1]);
    let (xa, xb) = ((a.nmax as f64).ln(), (b.nmax as f64).ln());
    let f = (x - xa) / (xb - xa);
    let lerp = |u: f64, v: f64| (u.max(1.0).ln() + f * (v.max(1.0).ln() - u.max(1.0).ln())).exp();
    Some(Census {
        n: a.n,
        r: ((a.r as f64).ln() + f * ((b.r as f64).ln() - (a.r as f64).ln())).exp() as usize,
        nmax: n as usize,
        dens: lerp(a.dens, b.dens),
        force: lerp(a.force, b.force),
        hpart: lerp(a.hpart, b.hpart),
        nodes: lerp(a.nodes, b.nodes),
        near: lerp(a.near, b.near),
        gpart: lerp(a.gpart, b.gpart),
        top: lerp(a.top, b.top),
    })
}

/// The imports of a domain of `n` particles among `r` ranks, from the census at the same n
/// of each counted N: the halo and the near field are the domain's surface, taken from the
/// largest N; the locally essential nodes grow as log R at fixed n (the far field of each
/// further level of the tree), a line in log₂ R through the two largest N's points (constant
/// with one N); the partners are capped at R − 1; the top grows as R.
fn census_at(points: &[Vec<Census>], n: f64, r: usize) -> Option<Census> {
    let at: Vec<Census> = points.iter().filter_map(|cs| at_n(cs, n)).collect();
    let last = at.last()?;
    let nodes = match at.len() {
        0 | 1 => last.nodes,
        k => {
            let (a, b) = (&at[k - 2], &at[k - 1]);
            let (la, lb) = ((a.r as f64).log2(), (b.r as f64).log2());
            let slope = (b.nodes - a.nodes) / (lb - la);
            (b.nodes + slope * ((r as f64).log2() - lb)).max(0.0)
        }
    };
    Some(Census {
        n: n as usize * r,
        r,
        nmax: n as usize,
        dens: last.dens,
        force: last.force,
        hpart: last.hpart.min(r as f64 - 1.0),
        nodes,
        near: last.near,
        gpart: last.gpart.min(r as f64 - 1.0),
        top: last.top / last.r as f64 * r as f64,
    })
}

fn main() {
    let ns: Vec<usize> = {
        let a: Vec<usize> = std::env::args()
            .skip(1)
            .filter_map(|s| s.parse::<f64>().ok().map(|x| x as usize))
            .collect();
        if a.is_empty() {
            vec![100_000, 300_000, 1_000_000]
        } else {
            a
        }
    };
    let mpi = std::env::var("SPH_MPI_BIN")
        .ok()
        .map(PathBuf::from)
        .filter(|p| p.is_file());
    let out = Path::new("examples/output");
    std::fs::create_dir_all(out).unwrap();
    let tmp = std::env::temp_dir().join(format!("sph-rank-model-{}", std::process::id()));
    let mut csv = String::from(
        "kind,n,r,domain_max,density_halo,force_halo,hydro_partners,let_nodes,near_particles,gravity_partners,top_nodes,bytes_per_step,messages,model_step_s,model_comm_s\n",
    );
    let mut measured = Vec::new();
    let mut points = Vec::new();
    for &n in &ns {
        let m = measure(&tmp, n, mpi.as_deref());
        println!(
            "N {:>8}: {:.3} s a step on {} threads ({:.3} s density + force + gravity, {:.3} s the rest)",
            m.n,
            m.split + m.rest,
            m.threads,
            m.split,
            m.rest
        );
        for &(r, b) in &m.replicated {
            println!(
                "N {:>8} R {r}: replicated data, rank 0 sent {b:.3e} bytes a step (counted)",
                m.n
            );
            csv += &format!("replicated_counted,{},{r},,,,,,,,,{b:.4e},,,\n", m.n);
        }
        let cs = census(&m.dump);
        for c in &cs {
            let (t, comm) = decomposed(&m, c);
            csv += &c.row("decomposed_counted", t, comm);
        }
        measured.push(m);
        points.push(cs);
    }
    let _ = std::fs::remove_dir_all(&tmp);

    // strong scaling at the largest N: modelled step against R, both stages
    let (m, cs) = (measured.last().unwrap(), points.last().unwrap());
    let t1 = (m.split + m.rest) * m.threads as f64;
    let mut dec = vec![(1.0, t1)];
    let mut rep = vec![(1.0, t1)];
    let b2 = m
        .replicated
        .iter()
        .find(|x| x.0 == 2)
        .map(|x| x.1)
        // without the MPI build: 120 bytes a particle, as counted on 2 ranks at 10⁶
        // (README, "Several ranks")
        .unwrap_or(120.0 * m.n as f64);
    println!(
        "\nstrong scaling, N = {} (latency {:.1} µs, {:.2} GB/s a rank: {:.1} GB/s a node of {} ranks)",
        m.n,
        LATENCY * 1e6,
        bandwidth() / 1e9,
        NODE_BANDWIDTH / 1e9,
        RANKS_PER_NODE
    );
    println!("| R | decomposed: step | comm | efficiency | replicated: step | comm | efficiency |");
    println!("|---|---|---|---|---|---|---|");
    for c in cs {
        let (td, cd) = decomposed(m, c);
        let (tr, cr) = replicated(m, b2, c.r as f64);
        let r = c.r as f64;
        println!(
            "| {} | {td:.4} s | {:.0}% | {:.0}% | {tr:.3} s | {:.0}% | {:.0}% |",
            c.r,
            100.0 * cd / td,
            100.0 * t1 / (r * td),
            100.0 * cr / tr,
            100.0 * t1 / (r * tr)
        );
        csv += &format!(
            "replicated_model,{},{},,,,,,,,,,,{tr:.4e},{cr:.4e}\n",
            m.n, c.r
        );
        dec.push((r, td));
        rep.push((r, tr));
    }
    let ideal: Vec<(f64, f64)> = dec.iter().map(|&(r, _)| (r, t1 / r)).collect();
    loglog(
        &out.join("rank_model_strong.png"),
        &format!(
            "strong scaling, r2sphere N = {:.0e} (model from counted imports)",
            m.n as f64
        ),
        "ranks R (one core each)",
        "time a step [s]",
        &[
            Series {
                label: "domain decomposition (next stage)".into(),
                points: dec,
                color: (200, 30, 30),
                line: true,
            },
            Series {
                label: "replicated data (today)".into(),
                points: rep,
                color: (30, 30, 200),
                line: true,
            },
            Series {
                label: "ideal".into(),
                points: ideal,
                color: (120, 120, 120),
                line: true,
            },
        ],
    )
    .unwrap();

    // weak scaling: n particles a rank, N = nR
    let mut weak_series = Vec::new();
    println!("\nweak scaling (decomposed, and today's replicated data at 1e5 a rank)");
    println!("| n a rank | R | N | step | comm | efficiency |");
    println!("|---|---|---|---|---|---|");
    for (k, &n) in [1e4, 1e5].iter().enumerate() {
        let mut pts = Vec::new();
        let per_particle = (m.split + m.rest) * m.threads as f64 / m.n as f64;
        let t1 = per_particle * n;
        for r in [1usize, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024] {
            let t = if r == 1 {
                t1
            } else {
                let Some(c) = census_at(&points, n, r) else {
                    println!("| {n:.0e} | (no counted N holds domains of {n:.0e}) | | | | |");
                    break;
                };
                let (t, comm) = decomposed(m, &c);
                if [2, 64, 1024].contains(&r) {
                    println!(
                        "| {n:.0e} | {r} | {:.1e} | {t:.4} s | {:.0}% | {:.0}% |",
                        n * r as f64,
                        100.0 * comm / t,
                        100.0 * t1 / t
                    );
                }
                csv += &c.row("weak_model", t, comm);
                t
            };
            pts.push((r as f64, t));
        }
        weak_series.push(Series {
            label: format!("{n:.0e} particles a rank"),
            points: pts,
            color: [(200, 30, 30), (30, 120, 30)][k],
            line: true,
        });
    }
    // today's replicated data at 10⁵ a rank, for contrast: every rank does N's O(N) passes
    // and receives every result
    let rep_weak: Vec<(f64, f64)> = [1usize, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024]
        .iter()
        .map(|&r| {
            let (t, _) = replicated_at(m, b2, 1e5 * r as f64, r as f64);
            if [64, 1024].contains(&r) {
                println!(
                    "| 1e5 | {r} | {:.1e} | {t:.3} s (replicated data) | | |",
                    1e5 * r as f64
                );
            }
            (r as f64, t)
        })
        .collect();
    weak_series.push(Series {
        label: "1e5 a rank, replicated data (today)".into(),
        points: rep_weak,
        color: (30, 30, 200),
        line: true,
    });
    loglog(
        &out.join("rank_model_weak.png"),
        "weak scaling, r2sphere (model from counted imports)",
        "ranks R (one core each)",
        "time a step [s]",
        &weak_series,
    )
    .unwrap();
    std::fs::write(out.join("rank_model.csv"), csv).unwrap();
    println!("wrote examples/output/rank_model.csv, rank_model_strong.png, rank_model_weak.png");
}

//! Several ranks (MPI, `--features mpi`; issue 18, first stage: replicated data, the passes'
//! work split among the ranks, src/ranks.rs): a run on 2 or 4 ranks of one thread each writes
//! the dumps, `.ev` and `.sink` of a run on one rank, bit for bit — global and individual
//! timesteps, hydro alone (Sod, Sedov), self-gravity (Evrard) and a sink (r2sphere); and with
//! the particles held distributed across the ranks (Sod, Sedov, Evrard, r2sphere and its
//! sink on the global timestep; Sedov and Sod on individual timesteps). The MPI build is `$SPH_MPI_BIN`
//! (scripts/test.sh builds it with OpenMPI); where it or `mpirun` is missing the tests skip with
//! a message, except under CI (`CI=true`), where that is a failure.

mod common;
use std::path::{Path, PathBuf};
use std::process::Command;

fn mpi_bin() -> Option<PathBuf> {
    let found = std::env::var("SPH_MPI_BIN")
        .ok()
        .map(PathBuf::from)
        .filter(|p| p.is_file())
        .filter(|_| Command::new("mpirun").arg("--version").output().is_ok());
    if found.is_none() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "SPH_MPI_BIN (the --features mpi build) or mpirun missing under CI"
        );
        eprintln!("SKIP: no MPI build (set SPH_MPI_BIN, see scripts/test.sh) or no mpirun");
    }
    found
}

/// `mpirun -np R` on this machine whatever its cores and user (OpenMPI refuses root and more
/// ranks than cores unless told).
fn mpirun(bin: &Path, ranks: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["-np", &ranks.to_string(), "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
        // (replicated unless a test asks for the distributed stage, the default)
        .env("SPH_DISTRIBUTED", "0")
        .arg(bin);
    c
}

/// Set up `scene` once per run, run it on one rank (two threads) and on each of `ranks` ranks
/// (one thread each), and compare every dump, the `.ev` and the `.sink` of each with the
/// one-rank run's byte for byte. Returns the directory of the last several-rank run.
fn same_on_ranks(
    name: &str,
    scene: &str,
    over: &[(&str, &str)],
    keys: &[&str],
    ranks: &[usize],
) -> Option<PathBuf> {
    same_on_ranks_held(name, scene, over, keys, ranks, false)
}

/// [`same_on_ranks`], the several-rank runs holding their particles distributed across the
/// ranks (`distributed`: the default, step/distributed.rs; checked from the run's report) or
/// replicated (SPH_DISTRIBUTED=0).
fn same_on_ranks_held(
    name: &str,
    scene: &str,
    over: &[(&str, &str)],
    keys: &[&str],
    ranks: &[usize],
    distributed: bool,
) -> Option<PathBuf> {
    same_on_ranks_with(name, scene, (over, keys), ranks, distributed, &[])
}

/// [`same_on_ranks_held`] with `env` set for the several-rank runs.
fn same_on_ranks_with(
    name: &str,
    scene: &str,
    (over, keys): (&[(&str, &str)], &[&str]),
    ranks: &[usize],
    distributed: bool,
    env: &[(&str, &str)],
) -> Option<PathBuf> {
    let bin = mpi_bin()?;
    let one = common::scratch(&format!("ranks-{name}-1"));
    let run = |dir: &Path, r: usize| {
        let inp = common::setup_scene(dir, scene, "c", over);
        common::add_keys(&inp, keys);
        if r == 1 {
            common::ok(
                common::sph()
                    .args(["run", "-q", "--threads", "2"])
                    .arg(&inp),
            );
            return;
        }
        let mut cmd = mpirun(&bin, r);
        if distributed {
            // (the default with several ranks on the global timestep; asked for on
            // individual timesteps)
            cmd.env_remove("SPH_DISTRIBUTED");
            if keys.iter().any(|k| k.contains("ind_timesteps = T")) {
                cmd.env("SPH_DISTRIBUTED", "1");
            }
        }
        cmd.envs(env.iter().copied());
        let out = common::ok(cmd.args(["run", "--threads", "1"]).arg(&inp));
        if env.iter().any(|(k, _)| *k == "SPH_TEST_RECHOOSE") {
            assert!(
                !out.contains("(0 halo choices redone"),
                "{name} on {r} ranks: no halo chosen again\n{out}"
            );
        }
        assert_eq!(
            out.contains("distributed memory:"),
            distributed,
            "{name} on {r} ranks: the particles not held as asked\n{out}"
        );
    };
    run(&one, 1);
    let mut files: Vec<String> = std::fs::read_dir(&one)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with("c_") || f.ends_with(".ev") || f.ends_with(".sink"))
        .collect();
    files.sort();
    assert!(files.iter().filter(|f| f.starts_with("c_")).count() >= 2);
    let mut last = None;
    for &r in ranks {
        let dir = common::scratch(&format!("ranks-{name}-{r}"));
        run(&dir, r);
        for f in &files {
            let (a, b) = (one.join(f), dir.join(f));
            assert!(b.exists(), "{name}: {f} not written on {r} ranks");
            let same = if f.starts_with("c_") {
                common::dump_body(&a) == common::dump_body(&b)
            } else {
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap()
            };
            assert!(same, "{name}: {f} differs between 1 and {r} ranks");
        }
        last = Some(dir);
    }
    last
}

#[test]
fn sod_global_same_on_two_and_four_ranks() {
    let over = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.05"),
        ("dtmax", "0.025"),
    ];
    same_on_ranks("sod", "sod", &over, &[], &[2, 4]);
}

/// The distributed-memory stage: each rank holds its own particles and a halo, the tree
/// built across the ranks (hydro alone, global timestep).
#[test]
fn distributed_sod_and_sedov_same_on_two_and_four_ranks() {
    let sod = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.05"),
        ("dtmax", "0.025"),
    ];
    same_on_ranks_held("dsod", "sod", &sod, &[], &[2, 4], true);
    let sedov = [("nx", "16"), ("tmax", "0.02"), ("dtmax", "0.01")];
    same_on_ranks_held("dsedov", "sedov", &sedov, &[], &[2, 4], true);
}

/// A halo chosen again in the middle of a step (as when h grows past it; here forced at
/// chosen checks, `SPH_TEST_RECHOOSE`): the step's own per-particle arrays (the half-step
/// velocities and u, the corrector's v*) go with the state's to the new local particles, and
/// the run keeps the one-rank bits. (Until 2026-12-21 such a step stopped on an index out of
/// bounds in the corrector: those arrays kept the old halo's length.)
#[test]
fn distributed_halo_chosen_again_mid_step_same_as_one_rank() {
    let sedov = [("nx", "16"), ("tmax", "0.02"), ("dtmax", "0.01")];
    // (a failure twice in a row, and one every few checks to the end, every other one of
    // the forces' reach alone: the pass kept, the halo chosen again after it)
    let calls: Vec<String> = [3, 5, 7, 8, 10]
        .into_iter()
        .chain((12..400).step_by(4))
        .map(|k| {
            if k % 8 == 0 || k % 5 == 0 {
                format!("n{k}")
            } else {
                k.to_string()
            }
        })
        .collect();
    let calls = calls.join(",");
    let at = [("SPH_TEST_RECHOOSE", calls.as_str())];
    same_on_ranks_with("drechoose", "sedov", (&sedov, &[]), &[2, 3], true, &at);
    let r2 = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    same_on_ranks_with("drechoose2", "r2sphere", (&r2, &[]), &[2], true, &at);
    // individual timesteps: the halo chosen again in the middle of substeps, between the
    // tree's rebuilds (the substep's active set, the bins, times and half-step values and
    // what the particles not updated keep, over the new local particles)
    let ind = ["ind_timesteps = T"];
    same_on_ranks_with("direchoose", "sedov", (&sedov, &ind), &[2, 3], true, &at);
    // (and with self-gravity: the moments made beside a pass that is kept are made again
    // over the new local tree)
    same_on_ranks_with("direchoose2", "r2sphere", (&r2, &ind), &[2], true, &at);
}

/// Self-gravity distributed: each rank's locally essential tree gathered for its walk
/// (src/domains/gravity.rs); Evrard's adiabatic collapse and a barotropic r2sphere without
/// sinks.
#[test]
fn distributed_self_gravity_same_on_two_and_four_ranks() {
    let evrard = [("n_particles", "2000"), ("tmax", "0.2"), ("dtmax", "0.1")];
    same_on_ranks_held("devrard", "evrard", &evrard, &[], &[2, 4], true);
    let r2 = [
        ("n_particles", "3000"),
        ("tmax_tff", "0.01"),
        ("dtmax_tff", "0.005"),
    ];
    same_on_ranks_held(
        "dr2",
        "r2sphere",
        &r2,
        &["icreate_sinks = 0"],
        &[2, 3],
        true,
    );
}

/// A sink that forms and accretes, distributed: created once (by the rank holding the
/// candidate), every accretion merged on every rank in the global order, the gas's pull on
/// the sinks summed across the ranks with the one-rank bits.
#[test]
fn distributed_r2sphere_with_a_sink_same_on_two_and_four_ranks() {
    let over = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    let Some(dir) = same_on_ranks_held("dr2sink", "r2sphere", &over, &[], &[2, 4], true) else {
        return;
    };
    let rows = sph::io::sinkfile::read(&dir.join("c01.sink")).unwrap();
    assert!(rows.len() > 2, "no sink formed");
}

#[test]
fn sedov_individual_same_on_two_and_four_ranks() {
    let over = [("nx", "12"), ("tmax", "0.02"), ("dtmax", "0.01")];
    same_on_ranks("sedov", "sedov", &over, &["ind_timesteps = T"], &[2, 4]);
}

/// Individual timesteps with the particles distributed: Sedov's blast (adiabatic, the limiter
/// waking neighbours across the ranks' boundaries, the tree rebuilt only where every particle
/// is synchronised, the halo chosen again as the particles drift) and Sod's tube.
#[test]
fn distributed_individual_same_on_two_and_four_ranks() {
    let over = [("nx", "12"), ("tmax", "0.02"), ("dtmax", "0.01")];
    let keys = ["ind_timesteps = T"];
    same_on_ranks_held("disedov", "sedov", &over, &keys, &[2, 4], true);
    let over = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.05"),
        ("dtmax", "0.025"),
    ];
    same_on_ranks_held("disod", "sod", &over, &keys, &[2, 3], true);
}

/// Individual timesteps with self-gravity, distributed: each substep's locally essential tree
/// gathered for the active particles alone (Evrard's collapse, adiabatic, on 2 and 4 ranks;
/// a barotropic r2sphere without sinks on 3).
#[test]
fn distributed_individual_self_gravity_same_on_two_and_four_ranks() {
    let keys = ["ind_timesteps = T"];
    let evrard = [("n_particles", "2000"), ("tmax", "0.2"), ("dtmax", "0.1")];
    same_on_ranks_held("dievrard", "evrard", &evrard, &keys, &[2, 4], true);
    let r2 = [
        ("n_particles", "3000"),
        ("tmax_tff", "0.02"),
        ("dtmax_tff", "0.01"),
    ];
    let keys = ["ind_timesteps = T", "icreate_sinks = 0"];
    same_on_ranks_held("dir2", "r2sphere", &r2, &keys, &[3], true);
}

/// Individual timesteps with a sink that forms and accretes, distributed (its creation at a
/// substep's start from the halo's velocities, accretion in the drift's substeps).
#[test]
fn distributed_individual_with_a_sink_same_on_two_and_four_ranks() {
    let over = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    let keys = ["ind_timesteps = T"];
    let Some(dir) = same_on_ranks_held("dir2sink", "r2sphere", &over, &keys, &[2, 4], true) else {
        return;
    };
    let rows = sph::io::sinkfile::read(&dir.join("c01.sink")).unwrap();
    assert!(rows.len() > 2, "no sink formed");
}

/// Self-gravity and a sink that forms and accretes, with both integrators (the global one also
/// on 4 ranks).
#[test]
fn r2sphere_with_a_sink_same_on_two_and_four_ranks() {
    let over = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    same_on_ranks("r2ind", "r2sphere", &over, &["ind_timesteps = T"], &[2]);
    let Some(dir) = same_on_ranks("r2glob", "r2sphere", &over, &[], &[2, 4]) else {
        return;
    };
    let rows = sph::io::sinkfile::read(&dir.join("c01.sink")).unwrap();
    assert!(rows.len() > 2, "no sink formed");
}

/// Self-gravity with an adiabatic gas: the start of Evrard's collapse, global timestep.
#[test]
fn evrard_same_on_two_and_four_ranks() {
    let over = [("n_particles", "2000"), ("tmax", "0.2"), ("dtmax", "0.1")];
    same_on_ranks("evrard", "evrard", &over, &[], &[2, 4]);
}

/// Run a command that must fail with exactly one `error:` line on stderr; that line.
fn one_error_line(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let ours: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(ours.len(), 1, "{err}");
    ours[0].to_string()
}

/// Bad input on 2 ranks: one error line naming the file, and a failed exit.
#[test]
fn bad_input_on_two_ranks_is_one_line() {
    let Some(bin) = mpi_bin() else { return };
    let dir = common::scratch("ranks-bad");
    let inp = common::setup_scene(&dir, "sod", "c", &[("nx", "8"), ("ny", "8")]);
    let text = std::fs::read_to_string(&inp).unwrap();
    std::fs::write(&inp, text.replace("c_00000.tmp", "missing_00000.tmp")).unwrap();
    let line = one_error_line(mpirun(&bin, 2).args(["run", "-q"]).arg(&inp));
    assert!(line.contains("missing_00000.tmp"), "{line}");
}

/// A tube too thin for its kernels (3 h beyond half the periodic box), run distributed: the
/// guard that stops one rank stops every rank with one line naming the rank and the particle
/// (its density solve, in a halo that can never hold it, once chased h from one choice of the
/// halo to the next without end).
#[test]
fn a_guard_on_distributed_ranks_is_one_line() {
    let Some(bin) = mpi_bin() else { return };
    let dir = common::scratch("ranks-thin");
    let inp = common::setup_scene(&dir, "sod", "c", &[("nx", "8"), ("ny", "4")]);
    let mut cmd = mpirun(&bin, 2);
    cmd.env("SPH_DISTRIBUTED", "1");
    let line = one_error_line(cmd.args(["run", "-q"]).arg(&inp));
    assert!(
        line.contains("rank ") && line.contains("particle") && line.contains("periodic box"),
        "{line}"
    );
}

/// Distributed, a run whose step falls below dtmin (every rank stops at the same step: the
/// step is the least of every rank's) stops with one line and writes, from every rank's part,
/// the crash dump a run on one rank writes.
#[test]
fn a_distributed_run_that_stops_writes_the_one_rank_crash_dump() {
    let Some(bin) = mpi_bin() else { return };
    let over = [("nx", "12"), ("tmax", "0.1"), ("dtmax", "0.05")];
    let (a, b) = (
        common::scratch("ranks-dcrash-1"),
        common::scratch("ranks-dcrash-2"),
    );
    let ina = common::setup_scene(&a, "sedov", "c", &over);
    let inb = common::setup_scene(&b, "sedov", "c", &over);
    common::add_keys(&ina, &["dtmin = 0.009"]);
    common::add_keys(&inb, &["dtmin = 0.009"]);
    let one = one_error_line(common::sph().args(["run", "-q"]).arg(&ina));
    let two = one_error_line(
        mpirun(&bin, 2)
            .env("SPH_DISTRIBUTED", "1")
            .args(["run", "-q", "--threads", "1"])
            .arg(&inb),
    );
    for line in [&one, &two] {
        assert!(
            line.contains("fell below dtmin") && line.contains("c_crash"),
            "{line}"
        );
    }
    assert!(
        common::dump_body(&a.join("c_crash")) == common::dump_body(&b.join("c_crash")),
        "the crash dumps differ"
    );
}

/// A dump that fits one rank's memory but not two ranks' on one node (each holds the whole
/// run) is refused on 2 ranks with one line that says so, before anything is allocated.
#[test]
fn a_dump_too_large_for_two_ranks_on_a_node_is_refused() {
    let Some(bin) = mpi_bin() else { return };
    let dir = common::scratch("ranks-memory");
    let over = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.025"),
        ("dtmax", "0.025"),
    ];
    let inp = common::setup_scene(&dir, "sod", "c", &over);
    let (n, len) = sph::io::fits::declared_particles(&dir.join("c_00000.tmp")).unwrap();
    // just short of two ranks' need: ample for one (which also reads back its own, larger,
    // full dumps)
    let avail = (2 * sph::io::fits::needed(n, len, 2) - 1).to_string();
    let line = one_error_line(
        mpirun(&bin, 2)
            .env("SPH_MEMORY_AVAILABLE", &avail)
            .args(["run", "-q", "--threads", "1"])
            .arg(&inp),
    );
    assert!(
        line.contains("on each of the 2 ranks on this node"),
        "{line}"
    );
    // the same memory is enough for two ranks that hold the particles distributed (each
    // reads and runs its half), and for one rank
    let dist = common::scratch("ranks-memory-distributed");
    let dinp = common::setup_scene(&dist, "sod", "c", &over);
    common::ok(
        mpirun(&bin, 2)
            .env("SPH_MEMORY_AVAILABLE", &avail)
            .env("SPH_DISTRIBUTED", "1")
            .args(["run", "-q", "--threads", "1"])
            .arg(&dinp),
    );
    // but not half of it: a share that does not fit is refused by name
    let half = (sph::io::fits::needed(n / 2, len / 2, 2) - 1).to_string();
    let line = one_error_line(
        mpirun(&bin, 2)
            .env("SPH_MEMORY_AVAILABLE", &half)
            .env("SPH_DISTRIBUTED", "1")
            .args(["run", "-q", "--threads", "1"])
            .arg(&dinp),
    );
    assert!(
        line.contains(&format!(
            "holds {n} particles, {} of them this rank's share",
            n / 2
        )) && line.contains("on each of the 2 ranks on this node"),
        "{line}"
    );
    common::ok(
        common::sph()
            .env("SPH_MEMORY_AVAILABLE", &avail)
            .args(["run", "-q"])
            .arg(&inp),
    );
}

/// A Sedov run set up and run to its end on one rank in `<name>-a`, and the same set up (not
/// run) in `<name>-b`: the directories and the twin's `.in`.
fn sedov_and_twin(
    name: &str,
    prefix: &str,
    over: &[(&str, &str)],
    keys: &[&str],
) -> (PathBuf, PathBuf, PathBuf) {
    let (a, b) = (
        common::scratch(&format!("{name}-a")),
        common::scratch(&format!("{name}-b")),
    );
    let ina = common::setup_scene(&a, "sedov", prefix, over);
    common::add_keys(&ina, keys);
    common::ok(common::sph().args(["run", "-q"]).arg(&ina));
    let inb = common::setup_scene(&b, "sedov", prefix, over);
    common::add_keys(&inb, keys);
    (a, b, inb)
}

/// A run stopped on 2 ranks (`nmaxdumps`) and restarted on one ends with the dumps of a run
/// never stopped (each rank reads the whole dump; the answers do not depend on R).
#[test]
fn stopped_on_two_ranks_restarted_on_one() {
    let Some(bin) = mpi_bin() else { return };
    let over = [("nx", "12"), ("tmax", "0.02"), ("dtmax", "0.005")];
    let (a, b, inb) = sedov_and_twin("ranks-restart", "c", &over, &["ind_timesteps = T"]);
    common::add_keys(&inb, &["nmaxdumps = 2"]);
    common::ok(
        mpirun(&bin, 2)
            .args(["run", "-q", "--threads", "1"])
            .arg(&inb),
    );
    assert!(b.join("c_00002").exists() && !b.join("c_00003").exists());
    common::ok(common::sph().args(["run", "-q"]).arg(&inb));
    common::assert_same_dumps(&a, &b, "c", 1..=4);
}

/// Distributed, a run stopped on 3 ranks and restarted on 2 ends with the dumps of a run on
/// one rank never stopped: each rank reads only its share of the dump it starts from (the
/// shares are cut anew for the new R), and rank 0 writes each dump from every rank's part.
/// Both integrators (individual timesteps: the bins from the dump's `dt` array).
#[test]
fn distributed_stopped_on_three_ranks_restarted_on_two() {
    let Some(bin) = mpi_bin() else { return };
    let over = [("nx", "12"), ("tmax", "0.02"), ("dtmax", "0.005")];
    for (name, keys) in [
        ("ranks-drestart", &[][..]),
        ("ranks-direstart", &["ind_timesteps = T"][..]),
    ] {
        let (a, b, inb) = sedov_and_twin(name, "c", &over, keys);
        common::add_keys(&inb, &["nmaxdumps = 2"]);
        let run = |r: usize| {
            let out = common::ok(
                mpirun(&bin, r)
                    .env("SPH_DISTRIBUTED", "1")
                    .args(["run", "--threads", "1"])
                    .arg(&inb),
            );
            assert!(
                out.contains("each rank read its share of the dump"),
                "{out}"
            );
        };
        run(3);
        assert!(b.join("c_00002").exists() && !b.join("c_00003").exists());
        run(2);
        common::assert_same_dumps(&a, &b, "c", 1..=4);
    }
}

/// The pid of the process of rank `rank` of the run of `infile` started by mpirun from `bin`
/// (OpenMPI sets OMPI_COMM_WORLD_RANK in each rank's environment).
fn pid_of_rank(bin: &Path, rank: usize, infile: &Path) -> Option<u32> {
    let want = format!("OMPI_COMM_WORLD_RANK={rank}");
    let exe = std::fs::canonicalize(bin).ok()?;
    let inf = infile.to_string_lossy().into_owned();
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let e = e.ok()?;
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let path = e.path();
        (std::fs::read_link(path.join("exe")).ok()? == exe).then_some(())?;
        // (this run's rank, not one of another test's runs beside it)
        let cmd = std::fs::read(path.join("cmdline")).ok()?;
        cmd.split(|&b| b == 0)
            .any(|a| a == inf.as_bytes())
            .then_some(())?;
        let env = std::fs::read(path.join("environ")).ok()?;
        env.split(|&b| b == 0)
            .any(|v| v == want.as_bytes())
            .then_some(pid)
    })
}

/// A rank killed mid-run (SIGKILL) stops every rank; the dumps already written are whole, and
/// the run started again from its `.in` (on one rank) ends with the dumps of a run never
/// stopped.
#[test]
fn a_rank_killed_stops_the_run_and_its_last_dump_goes_on() {
    let Some(bin) = mpi_bin() else { return };
    let over = [("nx", "20"), ("tmax", "0.06"), ("dtmax", "0.01")];
    let (a, b, inb) = sedov_and_twin("ranks-killed", "s", &over, &[]);
    let mut child = mpirun(&bin, 2)
        .args(["run", "-q", "--threads", "1"])
        .arg(&inb)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !b.join("s_00002").exists() {
        assert!(t0.elapsed().as_secs() < 120, "no dump s_00002");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let pid = pid_of_rank(&bin, 1, &inb).expect("rank 1's process");
    assert!(
        Command::new("kill")
            .args(["-9", &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
    // every rank stops, and the run fails
    let t1 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t1.elapsed().as_secs() < 60, "the other rank went on");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(!status.success());
    assert!(
        !b.join("s_00006").exists(),
        "the run finished before it was killed: the test proves nothing"
    );
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        err.contains("rank 1"),
        "mpirun did not name the rank: {err}"
    );
    // what was written is whole, and goes on to the uninterrupted run's dumps
    for k in 0..6 {
        let f = b.join(format!("s_{k:05}"));
        if f.exists() {
            sph::io::snapshot::read_state(&f).unwrap();
        }
    }
    common::ok(common::sph().args(["run", "-q"]).arg(&inb));
    common::assert_same_dumps(&a, &b, "s", 3..=6);
}

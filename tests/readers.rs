//! The real readers: Splash 3.6.0 (Debian `splash`) and sarracen (PyPI) load our dumps and report
//! our particle counts, time, units and values (../shared/docs/reading-dumps-with-splash-and-sarracen.md).
//! Missing readers skip with a message on a user's machine and fail under CI.

mod common;
use sph::io::snapshot::read_state;
use std::path::{Path, PathBuf};
use std::process::Command;

fn need(what: &str) -> bool {
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("{what} is missing under CI");
    }
    eprintln!("SKIP: {what} not found (run scripts/test.sh to install it)");
    false
}

fn python() -> Option<PathBuf> {
    let p = std::env::var("SPH_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-readers/bin/python"));
    let ok = p.exists()
        && Command::new(&p)
            .args(["-c", "import sarracen"])
            .output()
            .is_ok_and(|o| o.status.success());
    ok.then_some(p)
}

/// Run splash in `dir` (stdin closed, 120 s limit); it must succeed without a read error.
/// Returns its stdout and stderr.
fn splash(dir: &Path, args: &[&str]) -> String {
    let out = Command::new("timeout")
        .arg("120")
        .arg("splash")
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "splash failed: {log}");
    assert!(
        !log.contains("ERROR") && !log.contains("END OF FILE"),
        "{log}"
    );
    log
}

/// Run a Python script with sarracen on one file argument; it must succeed. Returns stdout.
fn sarracen(py: &Path, script: &str, arg: &Path) -> String {
    let out = Command::new(py)
        .args(["-c", script, arg.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sarracen failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A short Sod run: a t = 0 dump and one after a few steps (with boundary particles, u, α, ∇·v).
fn make_dumps(name: &str) -> (PathBuf, Vec<PathBuf>) {
    let dir = common::scratch(name);
    let inp = common::setup_scene(
        &dir,
        "sod",
        "rd",
        &[
            ("nx", "16"),
            ("ny", "16"),
            ("tmax", "0.02"),
            ("dtmax", "0.01"),
        ],
    );
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    (dir, s.dumps)
}

#[test]
fn splash_reads_our_dumps() {
    if Command::new("splash").arg("--version").output().is_err() && !need("splash") {
        return;
    }
    let (dir, dumps) = make_dumps("splash");
    let dump = dumps.last().unwrap();
    let st = read_state(dump).unwrap();
    let tmp = dir.join("splash");
    std::fs::create_dir_all(&tmp).unwrap();
    std::os::unix::fs::symlink(dump, tmp.join("d00001")).unwrap();
    let log = splash(
        &tmp,
        &["-f", "phantom", "to", "csv", "--codeunits", "d00001"],
    );
    assert!(!log.contains("error"), "{log}");
    let ngas = st.parts.count_of_type(1);
    let nb = st.parts.count_of_type(3);
    let count = |label: &str| -> usize {
        let i = log
            .find(label)
            .unwrap_or_else(|| panic!("no '{label}' in: {log}"));
        let rest = log[i + label.len()..].trim_start();
        rest.split(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!(count("n(gas) ="), ngas);
    assert_eq!(
        count("n(ghost) ="),
        nb,
        "boundary particles are Splash's 'ghost' type"
    );
    let csv = std::fs::read_to_string(tmp.join("d00001.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.trim().parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), st.parts.len());
    // splash writes gas first, then the other types; match by position
    let mut by_pos: Vec<(i64, i64, i64, usize)> = (0..st.parts.len())
        .map(|i| {
            let p = st.parts.pos[i];
            (
                (p[0] * 1e9) as i64,
                (p[1] * 1e9) as i64,
                (p[2] * 1e9) as i64,
                i,
            )
        })
        .collect();
    by_pos.sort();
    for r in &rows {
        let key = (
            (r[0] * 1e9) as i64,
            (r[1] * 1e9) as i64,
            (r[2] * 1e9) as i64,
        );
        let k = by_pos
            .binary_search_by(|e| (e.0, e.1, e.2).cmp(&key))
            .expect("splash row matches a particle");
        let i = by_pos[k].3;
        let rho = st.rho_from_h(i);
        assert!(
            (r[4] - st.parts.h[i] as f32 as f64).abs() <= 1e-6 * r[4].abs(),
            "h"
        );
        assert!(
            (r[5] - rho).abs() <= 1e-5 * rho,
            "density {} vs {rho}",
            r[5]
        );
        assert!(
            (r[6] - st.parts.vel[i][0]).abs() <= 1e-13 + 1e-13 * r[6].abs(),
            "vx"
        );
        assert!(
            (r[9] - st.parts.u[i]).abs() <= 1e-13 * st.parts.u[i].abs(),
            "u"
        );
    }
    assert!(
        log.contains("time =") && log.contains(&format!("hfact = {:5.2}", st.hfact)),
        "{log}"
    );
}

#[test]
fn sarracen_reads_our_dumps() {
    let Some(py) = python() else {
        need("python with sarracen");
        return;
    };
    let (_dir, dumps) = make_dumps("sarracen");
    let dump = dumps.last().unwrap();
    let st = read_state(dump).unwrap();
    let script = r#"
import sys, warnings; warnings.simplefilter("ignore"); import sarracen, numpy as np
res = sarracen.read_phantom(sys.argv[1])
gas = res[0] if isinstance(res, list) else res
p = gas.params
gas.calc_density()
print(len(gas), repr(float(p["time"])), repr(float(p["udist"])), repr(float(p["hfact"])), p["nparttot"])
print(repr(float(gas["rho"].sum())), repr(float(gas["u"].sum())), repr(float(gas["vx"].abs().sum())))
"#;
    let so = sarracen(&py, script, dump);
    let l: Vec<Vec<&str>> = so.lines().map(|x| x.split_whitespace().collect()).collect();
    assert_eq!(l[0][0].parse::<usize>().unwrap(), st.parts.len());
    assert_eq!(l[0][1].parse::<f64>().unwrap(), st.time);
    assert_eq!(l[0][2].parse::<f64>().unwrap(), st.units.udist);
    assert_eq!(l[0][3].parse::<f64>().unwrap(), st.hfact);
    assert_eq!(l[0][4].parse::<usize>().unwrap(), st.parts.len());
    let rho: f64 = (0..st.parts.len()).map(|i| st.rho_from_h(i)).sum();
    let u: f64 = st.parts.u.iter().sum();
    let vx: f64 = st.parts.vel.iter().map(|v| v[0].abs()).sum();
    let rel = |a: &str, b: f64| (a.parse::<f64>().unwrap() - b).abs() / b.abs().max(1e-300);
    assert!(rel(l[1][0], rho) < 1e-5, "rho sum");
    assert!(rel(l[1][1], u) < 1e-12, "u sum");
    assert!(rel(l[1][2], vx) < 1e-12, "vx sum");
}

#[test]
fn sarracen_reads_our_ev_file() {
    let Some(py) = python() else {
        need("python with sarracen");
        return;
    };
    let (dir, _dumps) = make_dumps("sarracen-ev");
    let ev = dir.join("rd01.ev");
    let ours = sph::io::ev::read(&ev).unwrap();
    let script = r#"
import sys, warnings; warnings.simplefilter("ignore"); import sarracen
df = sarracen.read_phantom_ev(sys.argv[1])
print(len(df), len(df.columns))
print("|".join(df.columns))
print(repr(float(df["etot"].iloc[-1])), repr(float(df["time"].iloc[-1])))
"#;
    let so = sarracen(&py, script, &ev);
    let l: Vec<&str> = so.lines().collect();
    let counts: Vec<usize> = l[0]
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(counts, [ours.rows.len(), ours.labels.len()]);
    assert_eq!(l[1].split('|').collect::<Vec<_>>(), ours.labels);
    let last: Vec<f64> = l[2]
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let k = ours.labels.iter().position(|x| x == "etot").unwrap();
    let row = ours.rows.last().unwrap();
    assert_eq!(last[0], row[k]);
    assert_eq!(last[1], row[0]);
}

/// A dump holding a sink: the `shu` scene's initial state (a seed sink at the centre).
fn sink_dump(name: &str) -> (PathBuf, PathBuf) {
    let dir = common::scratch(name);
    common::setup_scene(&dir, "shu", "sh", &[("n_particles", "2000")]);
    let tmp = dir.join("rd");
    std::fs::create_dir_all(&tmp).unwrap();
    std::os::unix::fs::symlink(dir.join("sh_00000.tmp"), tmp.join("d00000")).unwrap();
    (dir, tmp)
}

#[test]
fn splash_reads_and_renders_a_dump_with_a_sink() {
    if Command::new("splash").arg("--version").output().is_err() && !need("splash") {
        return;
    }
    let (_dir, tmp) = sink_dump("splash-sink");
    let run = |args: &[&str]| splash(&tmp, args);
    let log = run(&["-f", "phantom", "to", "csv", "--codeunits", "d00000"]);
    assert!(
        log.contains("n(sink) =    1") || log.contains("n(sink) = 1"),
        "splash does not see the sink: {log}"
    );
    let csv = std::fs::read_to_string(tmp.join("d00000.csv")).unwrap();
    let last = csv.lines().last().unwrap();
    let cols: Vec<f64> = last
        .split(',')
        .map(|x| x.trim().parse().unwrap_or(f64::NAN))
        .collect();
    // the sink row: at the origin, itype 3 (splash's sink type) last
    assert_eq!(
        *cols.last().unwrap(),
        3.0,
        "last row is not the sink: {last}"
    );
    assert!(cols[0].abs() < 1e-12 && cols[1].abs() < 1e-12);
    // a column-density render with the sink drawn: log colour bar with fixed limits (the
    // automatic log limits of Splash 3.6.0 are broken; see the Splash doc)
    std::fs::write(
        tmp.join("r.defaults"),
        "&dataopts /\n&plotopts /\n&pageopts\n iadapt=F,\n/\n&renderopts /\n&vectoropts /\n\
         &xsecrotopts /\n&powerspecopts /\n&exactopts /\n&exactparams /\n&multi\n itrans(6)=1,\n/\n",
    )
    .unwrap();
    std::fs::write(
        tmp.join("r.limits"),
        "-2000 2000\n-2000 2000\n-2000 2000\n0 1\n0 1\n1e-8 1e-4\n",
    )
    .unwrap();
    run(&[
        "-f",
        "phantom",
        "-p",
        "r",
        "--codeunits",
        "-x",
        "1",
        "-y",
        "2",
        "-r",
        "6",
        "-dev",
        "frame.png/png",
        "d00000",
    ]);
    let png = std::fs::metadata(tmp.join("frame.png")).unwrap();
    assert!(png.len() > 10_000, "render is only {} bytes", png.len());
}

#[test]
fn sarracen_reads_our_sink_table() {
    let Some(py) = python() else {
        need("python with sarracen");
        return;
    };
    let (dir, _tmp) = sink_dump("sarracen-sink");
    let dump = dir.join("sh_00000.tmp");
    let st = read_state(&dump).unwrap();
    let script = r#"
import sys, warnings; warnings.simplefilter("ignore"); import sarracen
res = sarracen.read_phantom(sys.argv[1])
gas, sinks = res[0], res[1]
print(len(gas), len(sinks), repr(float(sinks["m"].iloc[0])), repr(float(sinks["h"].iloc[0])), repr(float(sinks["x"].iloc[0])))
"#;
    let so = sarracen(&py, script, &dump);
    let v: Vec<&str> = so.split_whitespace().collect();
    assert_eq!(v[0].parse::<usize>().unwrap(), st.parts.len());
    assert_eq!(v[1], "1");
    assert_eq!(v[2].parse::<f64>().unwrap(), st.sinks[0].mass);
    assert_eq!(v[3].parse::<f64>().unwrap(), st.sinks[0].h_acc);
    assert_eq!(v[4].parse::<f64>().unwrap(), st.sinks[0].pos[0]);
}

/// Phantom's MPI dumps (one set of array blocks per rank, the header's `nblocks` = ranks, the
/// sinks repeated in each rank's set): our dump of the shu scene (a sink) written as from three
/// ranks reads back, with our reader, sarracen and Splash, as the one-rank file does.
#[test]
fn a_dump_written_as_from_three_ranks_reads_as_the_one_rank_file() {
    let (dir, tmp) = sink_dump("mpi-blocks");
    let one = dir.join("sh_00000.tmp");
    let d = sph::io::snapshot::read_dump(&one).unwrap();
    let mut bytes = Vec::new();
    d.write_ranks_to(&mut bytes, 3).unwrap();
    let three = tmp.join("m00000");
    std::fs::write(&three, &bytes).unwrap();
    // ours: the same blocks, and the file's rank count
    let back = sph::io::snapshot::read_dump(&three).unwrap();
    assert_eq!(back.ranks, 3);
    assert_eq!(back.int("nblocks"), Some(3));
    assert_eq!(back.blocks, d.blocks);
    let (s1, s3) = (read_state(&one).unwrap(), read_state(&three).unwrap());
    assert_eq!(s1.parts.pos, s3.parts.pos);
    assert_eq!(s3.sinks.len(), 1);
    if let Some(py) = python() {
        let script = r#"
import sys, warnings; warnings.simplefilter("ignore"); import sarracen
gas, sinks = sarracen.read_phantom(sys.argv[1])
print(len(gas), len(sinks), repr(float(gas["x"].sum())), repr(float(gas["h"].sum())), repr(float(sinks["m"].sum())))
"#;
        assert_eq!(sarracen(&py, script, &one), sarracen(&py, script, &three));
    } else {
        need("python with sarracen");
    }
    if Command::new("splash").arg("--version").output().is_ok() {
        for f in ["d00000", "m00000"] {
            splash(&tmp, &["-f", "phantom", "to", "csv", "--codeunits", f]);
        }
        let csv = |f: &str| std::fs::read_to_string(tmp.join(f)).unwrap();
        assert_eq!(csv("d00000.csv"), csv("m00000.csv"));
    } else {
        need("splash");
    }
}

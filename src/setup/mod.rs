//! `sph setup`: the scene registry, and writing `<prefix>.setup`, `<prefix>.in` and
//! `<prefix>_00000.tmp` (as phantomsetup does).

pub mod boss_bodenheimer;
pub mod cloud;
pub mod cluster;
pub mod colliding_flows;
pub mod evrard;
pub mod lattice;
pub mod noh;
pub mod r2sphere;
pub mod scene;
pub mod sedov;
pub mod shock_tube;
pub mod sphere;
pub mod turbulence;

use crate::error::{Error, Result};
use crate::io::atomic;
use crate::io::snapshot;
use crate::params::{InLayout, Params, timestamp};
use crate::state::State;
use scene::SceneParams;
use std::path::{Path, PathBuf};

/// What a scene builds: the initial state, the runtime parameters for the `.in`, and the
/// quantities a user should check before running.
pub struct SetupOut {
    pub state: State,
    pub params: Params,
    pub report: Vec<String>,
}

pub struct Scene {
    pub name: &'static str,
    pub summary: &'static str,
    pub template: &'static str,
    pub build: fn(&SceneParams) -> Result<SetupOut>,
}

pub const SCENES: &[Scene] = &[
    Scene {
        name: "sod",
        summary: "Sod shock tube (Phantom's shock setup): close-packed lattice, fixed boundaries, periodic in y, z",
        template: include_str!("../../setups/sod.toml"),
        build: shock_tube::build,
    },
    Scene {
        name: "sedov",
        summary: "Sedov-Taylor blast wave in a periodic box, E = 1 in the kernel of the centre",
        template: include_str!("../../setups/sedov.toml"),
        build: sedov::build,
    },
    Scene {
        name: "noh",
        summary: "Noh implosion: a cold uniform ball falling in at unit speed; shock at t/3, density 64 behind it",
        template: include_str!("../../setups/noh.toml"),
        build: noh::build,
    },
    Scene {
        name: "colliding-flows",
        summary: "isothermal streams colliding head-on at Mach 100: a layer 10^4 times denser (rho2/rho1 = M^2)",
        template: include_str!("../../setups/colliding-flows.toml"),
        build: colliding_flows::build,
    },
    Scene {
        name: "evrard",
        summary: "Evrard collapse: adiabatic self-gravitating sphere, rho ~ 1/r, M = R = G = 1, u = 0.05",
        template: include_str!("../../setups/evrard.toml"),
        build: evrard::build,
    },
    Scene {
        name: "r2sphere",
        summary: "the lab's collapsing 2 Msun, 0.05 pc, 10 K cloud with rho ~ r^-2 (sinks form; optional rotation)",
        template: include_str!("../../setups/r2sphere.toml"),
        build: r2sphere::build,
    },
    Scene {
        name: "shu",
        summary: "Shu's singular isothermal sphere with a central seed sink: accretes at 0.975 cs^3/G",
        template: include_str!("../../setups/shu.toml"),
        build: r2sphere::build,
    },
    Scene {
        name: "cluster",
        summary: "uniform isothermal cloud with a turbulent P(k) ~ k^-4 velocity field at a given virial ratio",
        template: include_str!("../../setups/cluster.toml"),
        build: cluster::build,
    },
    Scene {
        name: "boss-bodenheimer",
        summary: "Boss & Bodenheimer's rotating cloud with a 10% m = 2 perturbation: fragments into sinks",
        template: include_str!("../../setups/boss-bodenheimer.toml"),
        build: boss_bodenheimer::build,
    },
];

pub fn find(name: &str) -> Result<&'static Scene> {
    SCENES.iter().find(|s| s.name == name).ok_or_else(|| {
        Error::Input(format!(
            "unknown scene '{name}' (known: {})",
            SCENES.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
        ))
    })
}

/// Files written by a setup.
pub struct SetupFiles {
    pub setup: PathBuf,
    pub infile: PathBuf,
    pub dump: PathBuf,
    pub in_written: bool,
    pub report: Vec<String>,
}

/// Write `<prefix>.setup` as the scene's defaults with `overrides` (key, value as written in
/// the .setup: strings quoted) substituted, then run the setup on it — for studies and tests
/// that vary a scene's keys.
pub fn setup_with_overrides(
    scene_name: &str,
    prefix: &Path,
    overrides: &[(&str, &str)],
) -> Result<SetupFiles> {
    let scene = find(scene_name)?;
    let path = with_ext(prefix, "setup");
    let text = scene::with_overrides(scene.template, overrides);
    std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
    run_setup(scene_name, prefix)
}

/// Run a scene: read `<prefix>.setup` if it exists (else the defaults), build the particles,
/// write the three files. The `.in` is written only when absent, as phantomsetup does.
pub fn run_setup(scene_name: &str, prefix: &Path) -> Result<SetupFiles> {
    let scene = find(scene_name)?;
    let setup_path = with_ext(prefix, "setup");
    let sp = if setup_path.exists() {
        let text = std::fs::read_to_string(&setup_path).map_err(|e| Error::io(&setup_path, e))?;
        let sp = SceneParams::parse(&text, scene.template, &setup_path)?;
        let s = sp.str("scene");
        if s != scene.name {
            return Err(Error::Input(format!(
                "{}: this file is for scene '{s}', not '{}' (remove it or use that scene)",
                setup_path.display(),
                scene.name
            )));
        }
        sp
    } else {
        SceneParams::parse(scene.template, scene.template, &setup_path)?
    };
    let mut out = (scene.build)(&sp)?;
    let base = prefix
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let dump_name = format!("{base}_00000.tmp");
    out.params.dumpfile = dump_name.clone();
    out.params.logfile = format!("{base}01.log");
    check_initial(&out.state)?;
    let dir = prefix.parent().map(Path::to_path_buf).unwrap_or_default();
    let dump_path = dir.join(&dump_name);
    let hp = out.params.header_params();
    let d = snapshot::to_dump(
        &out.state,
        &hp,
        true,
        &snapshot::fileid(true, out.state.gravity, &timestamp()),
    );
    atomic::write_with(&dump_path, |f| d.write_to(f))?;
    atomic::write(&setup_path, sp.render(&out.report).as_bytes())?;
    let in_path = with_ext(prefix, "in");
    let in_written = !in_path.exists();
    if in_written {
        let layout = InLayout {
            gravity: out.state.gravity,
            sinks_section: out.state.gravity,
        };
        atomic::write(
            &in_path,
            out.params.to_in_string(layout, &timestamp()).as_bytes(),
        )?;
    }
    Ok(SetupFiles {
        setup: setup_path,
        infile: in_path,
        dump: dump_path,
        in_written,
        report: out.report,
    })
}

fn with_ext(prefix: &Path, ext: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Refuse initial conditions with NaN or non-positive h before anything is written.
fn check_initial(st: &State) -> Result<()> {
    let p = &st.parts;
    for i in 0..p.len() {
        let ok = p.pos[i].iter().all(|x| x.is_finite())
            && p.vel[i].iter().all(|x| x.is_finite())
            && p.h[i].is_finite()
            && p.h[i] > 0.0
            && p.u.get(i).is_none_or(|u| u.is_finite() && *u >= 0.0);
        if !ok {
            return Err(Error::Input(format!(
                "the scene produced an invalid particle {} (NaN or h <= 0)",
                i + 1
            )));
        }
    }
    if p.is_empty() {
        return Err(Error::Input("the scene produced no particles".into()));
    }
    Ok(())
}

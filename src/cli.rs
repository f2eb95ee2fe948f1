//! The command line: `sph setup`, `sph run`, `sph info`, `sph analyse` and `sph plot`.

use crate::error::{Error, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "sph",
    version,
    about = "Smoothed particle hydrodynamics for star formation, with Phantom-compatible files",
    long_about = "sph sets up and runs SPH simulations and writes Phantom's dump, .ev and .in files, \
                  so that Splash and sarracen read them as they read Phantom's.\n\n\
                  Typical use:\n  sph setup sod tube     # writes tube.setup, tube.in, tube_00000.tmp\n  \
                  sph run tube.in        # writes tube_00000, tube_00001, ..., tube01.ev"
)]
pub struct Cli {
    /// Number of threads (default: RAYON_NUM_THREADS, else all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Write <prefix>.setup, <prefix>.in and <prefix>_00000.tmp for a scene.
    ///
    /// If <prefix>.setup exists it is read instead of the defaults (edit it and rerun, as with
    /// phantomsetup); <prefix>.in is written only when it does not exist yet.
    Setup {
        /// Scene name (see --list).
        scene: Option<String>,
        /// Prefix of the files to write.
        prefix: Option<PathBuf>,
        /// List the scenes and exit.
        #[arg(long)]
        list: bool,
    },
    /// Run from a .in file to tmax, writing dumps every dtmax and the .ev file.
    ///
    /// The run starts from the dump named by 'dumpfile' in the .in (a setup's .tmp file or any
    /// full dump, ours or Phantom's); after each full dump the .in is rewritten to point at it.
    /// nmax = 0 computes the derivatives once, writes a full dump and stops.
    /// Under `mpirun -np R` (the `mpi` build) each rank holds its own particles on the global
    /// timestep; `SPH_DISTRIBUTED=0`, and individual timesteps, keep every particle on every rank.
    Run {
        /// The runtime parameter file (Phantom .in layout).
        infile: PathBuf,
        /// Print no progress lines.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Print a dump's header (time, counts, units, EOS) and each array's min and max.
    Info {
        /// A Phantom dump (ours or Phantom's own).
        dump: PathBuf,
    },
    /// Analyses of a dump (ours or Phantom's).
    #[command(subcommand)]
    Analyse(Analyse),
    /// Figures (PNG with axes, units and legend, plus a CSV of the plotted numbers).
    #[command(subcommand)]
    Plot(Plot),
}

#[derive(Subcommand, Debug)]
pub enum Plot {
    /// Jeans mass M_J = 5.46 (kT/(G mu m_u))^(3/2) rho^(-1/2) against density.
    ///
    /// For the isothermal T and, with --in (a .in with ieos = 8) or --barotropic, for the
    /// barotropic T(rho) = T (P/rho)/c_s^2 of Phantom's piecewise polytrope (rhocrit1..4,
    /// gamma1..4 of the .in; Phantom's defaults with --barotropic alone). Molecular-cloud and
    /// protostellar-core densities are marked. Writes <out>.csv and <out>.png.
    Jeans {
        /// Temperature [K].
        #[arg(long = "temp", default_value_t = 10.0)]
        temperature: f64,
        /// Mean molecular weight.
        #[arg(long, default_value_t = 2.381)]
        mu: f64,
        /// A .in file whose barotropic thresholds to use.
        #[arg(long = "in")]
        infile: Option<PathBuf>,
        /// Draw the barotropic curve with Phantom's default thresholds.
        #[arg(long)]
        barotropic: bool,
        /// Density range [g/cm^3].
        #[arg(long, default_value_t = 1e-24)]
        rho_min: f64,
        #[arg(long, default_value_t = 1e-8)]
        rho_max: f64,
        /// Sink masses to mark (dumps or sink files, as `plot imf`; masses in Msun): their
        /// range and median against M_J, and where the gas stops being isothermal.
        #[arg(long, num_args = 1..)]
        mark_sinks: Vec<PathBuf>,
        #[arg(long, default_value = "jeans")]
        out: PathBuf,
    },
    /// Spherically averaged density rho(r) of one or more dumps on one log-log plot.
    ///
    /// About the most massive sink, else the densest particle; mass in logarithmic shells over
    /// the shell volume; r^-2 and r^-3/2 guide lines. Writes <out>.csv and <out>.png.
    Profile {
        /// Dumps (ours or Phantom's).
        dumps: Vec<PathBuf>,
        /// Inner and outer radius [au] (default: half the smallest h, the outermost particle).
        #[arg(long)]
        rmin: Option<f64>,
        #[arg(long)]
        rmax: Option<f64>,
        #[arg(long, default_value_t = 30)]
        nbins: usize,
        /// Output prefix (default: <first dump>_profile).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Sink masses M(t) (each and total) and accretion rates against Shu's 0.975 c_s^3/G.
    ///
    /// With more than ten sinks the ten most massive are drawn in colour and labelled, the
    /// others in grey; the total's rate is drawn too.
    ///
    /// Reads a .sink file (ours or Phantom's) or, given a prefix, its <prefix>Sink*.ev files.
    /// dM/dt is the slope of a least-squares line through M(t) in consecutive windows from each
    /// sink's formation. Units and c_s come from --dump (any dump of the run); without it the
    /// code units are taken as au, Msun, G = 1 and c_s from --temp and --mu. Writes <out>.csv,
    /// <out>_mass.png and <out>_rate.png.
    Sinks {
        /// A sink file or a per-sink .ev prefix.
        path: PathBuf,
        /// Window of the rate fits [yr].
        #[arg(long, default_value_t = 1000.0)]
        window: f64,
        #[arg(long)]
        dump: Option<PathBuf>,
        #[arg(long = "temp", default_value_t = 10.0)]
        temperature: f64,
        #[arg(long, default_value_t = 2.381)]
        mu: f64,
        /// Another run's sink file (e.g. the non-turbulent lab run beside a cluster run): its
        /// total mass and rate on the same figures.
        #[arg(long)]
        compare: Option<PathBuf>,
        /// Time from each run's first sink formation on the x axes (to set runs side by side).
        #[arg(long)]
        since_formation: bool,
        /// Output prefix (default: <sink file without extension>_sinks).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Column-density images: the kernel integrated exactly along the line of sight.
    ///
    /// Sigma = sum m/h^2 F(R/h) with F the line-of-sight integral of the cubic spline (as
    /// Splash's projections), each particle drawn with at least half a pixel of smoothing and
    /// its footprint normalised to its mass. Log colour scale with a colour bar [g/cm^2], axes in
    /// au, sinks as circles, optional velocity arrows. Several dumps give numbered frames on the
    /// first one's view and colour range; --movie joins them with ffmpeg. Writes <out>.png and
    /// <out>.csv (the map in g/cm^2) per frame.
    Render {
        /// Dumps (ours or Phantom's); several give numbered frames.
        dumps: Vec<PathBuf>,
        /// Projection: xy, xz or yz.
        #[arg(long, default_value = "xy")]
        proj: String,
        /// Pixels across.
        #[arg(long, default_value_t = 512)]
        npix: usize,
        /// Centre of the view [au], as x,y (default: the gas's centre of mass).
        #[arg(
            long,
            value_delimiter = ',',
            num_args = 2,
            allow_negative_numbers = true
        )]
        centre: Option<Vec<f64>>,
        /// Width of the view [au] (default: the whole gas).
        #[arg(long)]
        width: Option<f64>,
        /// Colour-bar limits, log10 Sigma [g/cm^2] (default: the maximum and 4 decades below).
        #[arg(long, allow_negative_numbers = true)]
        vmin: Option<f64>,
        #[arg(long, allow_negative_numbers = true)]
        vmax: Option<f64>,
        /// Velocity arrows.
        #[arg(long)]
        vectors: bool,
        /// Join the frames into this movie (needs ffmpeg).
        #[arg(long)]
        movie: Option<PathBuf>,
        /// Output prefix (default: <first dump>_render).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The sinks' mass function against the Salpeter, Kroupa and Chabrier IMFs.
    ///
    /// Sink masses from dumps (their sinks) or sink files (each sink's last mass; ours or
    /// Phantom's, or a prefix of per-sink .ev files); several files are pooled. dN/dlog10 M in
    /// about sqrt(N) equal log bins with Poisson errors, the IMFs normalised to the number of
    /// objects over the binned range, the median and the peak (mode of a kernel density
    /// estimate, bootstrap error) marked, and the high-mass slope Gamma of dN/dlog M by maximum
    /// likelihood. Writes <out>.csv and <out>.png.
    Imf {
        /// Dumps or sink files (ours or Phantom's).
        paths: Vec<PathBuf>,
        /// A dump of the run, for the mass unit of sink files (default: Msun).
        #[arg(long)]
        dump: Option<PathBuf>,
        /// Lower end of the slope fit [Msun] (default: 3x the peak).
        #[arg(long)]
        tail_from: Option<f64>,
        /// Output prefix (default: <first file without extension>_imf).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Columns of .ev files against time (several files of one run are joined in order).
    Ev {
        /// .ev files of one run, in order (ours or Phantom's).
        files: Vec<PathBuf>,
        /// Columns to plot, by their header names, comma-separated (e.g. etot,ekin,epot).
        #[arg(long, value_delimiter = ',', required = true)]
        y: Vec<String>,
        /// Column for the x axis.
        #[arg(long, default_value = "time")]
        x: String,
        /// Logarithmic axes.
        #[arg(long)]
        log: bool,
        /// Output prefix (default: <first file without extension>_ev).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `<path without extension><suffix>`.
fn out_name(p: &std::path::Path, suffix: &str) -> PathBuf {
    PathBuf::from(format!("{}{suffix}", p.with_extension("").display()))
}

fn print_lines(lines: Vec<String>) {
    for l in lines {
        println!("{l}");
    }
}

#[derive(Subcommand, Debug)]
pub enum Analyse {
    /// A dump's particles decomposed across this run's ranks as the distributed-memory stage
    /// will hold them (run it under mpirun): the kd-tree built across the ranks, each rank's
    /// halo, checked against one rank's tree; each rank's particles, halo and bytes sent.
    Domains {
        /// A Phantom dump (ours or Phantom's own).
        dump: PathBuf,
    },
    /// Discs around sinks: gas rotation v_phi against Keplerian v_K = sqrt(G M(<r)/r).
    ///
    /// For each sink: the plane normal to the angular momentum of the gas within --rmax of it
    /// (relative to the sink), the mass-weighted v_phi of the gas within |z| < --thick R in
    /// --nbins radial bins, v_K from the sink plus the gas inside r, the rotationally supported
    /// region (v_phi >= 0.8 v_K), its radius, mass and mean |v_phi/v_K - 1|. Writes
    /// <out>_disc<k>.csv and .png.
    Disc {
        dump: PathBuf,
        /// Outer radius of the analysis [au].
        #[arg(long, default_value_t = 200.0)]
        rmax: f64,
        /// Radial bins.
        #[arg(long, default_value_t = 20)]
        nbins: usize,
        /// Half-thickness of the disc slab as a fraction of R.
        #[arg(long, default_value_t = 0.3)]
        thick: f64,
        /// Output prefix (default: the dump's name).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Energy ratios per dump: alpha = E_therm/|E_grav|, beta = E_rot/|E_grav|, E_kin.
    ///
    /// E_rot = L^2/(2I) of the net rotation about the total angular-momentum axis through the
    /// centre of mass; E_grav = sum of poten when the dump has it, else the softened tree
    /// gravity of the particles; E_therm = sum m u, or (3/2) m P/rho for isothermal and
    /// barotropic gas. Also E_kin/|E_grav| (the virial ratio of the cluster scene).
    Energies {
        dumps: Vec<PathBuf>,
        /// Also write the table as CSV here.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
}

pub fn main_with(cli: Cli) -> Result<()> {
    if let Some(n) = cli.threads.or_else(|| {
        std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|s| s.parse().ok())
    }) {
        if n == 0 {
            return Err(Error::Input("--threads must be at least 1".into()));
        }
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    // the command runs on a thread of the pool: a parallel loop then starts on the calling
    // worker at once instead of being handed over from outside and waited for — a wake-up
    // and a hand-back per loop, which dominates the substeps of individual timesteps that
    // update few particles (tens of µs each on a VM)
    // (rayon::scope runs its body on a worker of the global pool)
    rayon::scope(|_| dispatch(cli.command))
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Setup { list: true, .. } => {
            for s in crate::setup::SCENES {
                println!("{:<17} {}", s.name, s.summary);
            }
            Ok(())
        }
        Command::Setup {
            scene: Some(scene),
            prefix: Some(prefix),
            ..
        } => {
            let f = crate::setup::run_setup(&scene, &prefix)?;
            for r in &f.report {
                println!("  {r}");
            }
            println!("wrote {}", f.setup.display());
            println!("wrote {}", f.dump.display());
            if f.in_written {
                println!("wrote {}", f.infile.display());
            } else {
                println!(
                    "kept existing {} (delete it to get a fresh one)",
                    f.infile.display()
                );
                let tmp = f.dump.file_name().map(|s| s.to_string_lossy().to_string());
                if let (Ok(prm), Some(tmp)) = (crate::params::Params::read(&f.infile), tmp)
                    && prm.dumpfile != tmp
                {
                    println!(
                        "note: {} starts from {}, not the new {tmp}; delete it or set dumpfile = {tmp}",
                        f.infile.display(),
                        prm.dumpfile
                    );
                }
            }
            println!("next: sph run {}", f.infile.display());
            Ok(())
        }
        Command::Setup { .. } => Err(Error::Input(
            "usage: sph setup <scene> <prefix>  (or sph setup --list)".into(),
        )),
        Command::Run { infile, quiet } => {
            crate::simulation::run(&infile, &crate::simulation::RunOptions { quiet })?;
            Ok(())
        }
        Command::Info { dump } => {
            print!("{}", crate::info::info(&dump)?);
            Ok(())
        }
        Command::Analyse(Analyse::Domains { dump }) => {
            let s = crate::domains::check::report(&dump)?;
            if crate::ranks::world().is_root() {
                print!("{s}");
            }
            Ok(())
        }
        Command::Analyse(Analyse::Disc {
            dump,
            rmax,
            nbins,
            thick,
            out,
        }) => {
            let pos = |x: f64| x.is_finite() && x > 0.0;
            if !pos(rmax) || nbins == 0 || !pos(thick) {
                return Err(Error::Input(
                    "sph analyse disc: --rmax and --thick must be > 0 and --nbins >= 1".into(),
                ));
            }
            let out = out.unwrap_or_else(|| dump.clone());
            print!(
                "{}",
                crate::analysis::disc::report_dump(&dump, rmax, nbins, thick, &out)?
            );
            Ok(())
        }
        Command::Analyse(Analyse::Energies { dumps, csv }) => {
            if dumps.is_empty() {
                return Err(Error::Input(
                    "usage: sph analyse energies DUMP... [--csv FILE]".into(),
                ));
            }
            print!(
                "{}",
                crate::analysis::energies::report(&dumps, csv.as_deref())?
            );
            Ok(())
        }
        Command::Plot(p) => plot(p),
    }
}

fn plot(p: Plot) -> Result<()> {
    use crate::analysis::{evplot, jeans, profile, sinkplot};
    let pos = |x: f64| x.is_finite() && x > 0.0;
    match p {
        Plot::Jeans {
            temperature,
            mu,
            infile,
            barotropic,
            rho_min,
            rho_max,
            mark_sinks,
            out,
        } => {
            if !pos(temperature) || !pos(mu) || !pos(rho_min) || !pos(rho_max) || rho_max <= rho_min
            {
                return Err(Error::Input(
                    "sph plot jeans: --temp, --mu, --rho-min must be > 0 and --rho-max above --rho-min"
                        .into(),
                ));
            }
            let baro = match &infile {
                Some(f) => {
                    let prm = crate::params::Params::read(f)?;
                    if prm.ieos == 8 {
                        Some(prm)
                    } else {
                        // the lab's first task on its default (isothermal) .in: the
                        // isothermal curve, and how to get the other
                        println!(
                            "{}: ieos = {} (not barotropic): drawing the isothermal curve; the barotropic one needs ieos = 8 in the .in (or --barotropic for Phantom's thresholds)",
                            f.display(),
                            prm.ieos
                        );
                        None
                    }
                }
                None => barotropic.then(crate::params::Params::default),
            }
            .map(|prm| {
                (
                    [prm.rhocrit1, prm.rhocrit2, prm.rhocrit3, prm.rhocrit4],
                    prm.gammas(),
                )
            });
            let mut sinks = Vec::new();
            for f in &mark_sinks {
                sinks.extend(crate::analysis::imfplot::sink_masses(f, 1.0)?);
            }
            sinks.retain(|&m| m > 0.0);
            if !mark_sinks.is_empty() && sinks.is_empty() {
                return Err(Error::Input(format!(
                    "--mark-sinks: no sink with mass in {}",
                    mark_sinks[0].display()
                )));
            }
            let o = jeans::JeansOpts {
                temperature,
                mu,
                barotropic: baro,
                rho_min,
                rho_max,
                sinks,
            };
            print_lines(jeans::run(&o, &out)?);
        }
        Plot::Profile {
            dumps,
            rmin,
            rmax,
            nbins,
            out,
        } => {
            if nbins == 0 || rmin.is_some_and(|r| !pos(r)) || rmax.is_some_and(|r| !pos(r)) {
                return Err(Error::Input(
                    "sph plot profile: --nbins must be >= 1 and --rmin, --rmax > 0".into(),
                ));
            }
            let Some(first) = dumps.first() else {
                return Err(Error::Input(
                    "usage: sph plot profile DUMP... [--out PREFIX]".into(),
                ));
            };
            let out = out.unwrap_or_else(|| PathBuf::from(format!("{}_profile", first.display())));
            let o = profile::ProfileOpts { rmin, rmax, nbins };
            print_lines(profile::run(&dumps, &o, &out)?);
        }
        Plot::Sinks {
            path,
            window,
            dump,
            temperature,
            mu,
            compare,
            since_formation,
            out,
        } => {
            let out = out.unwrap_or_else(|| out_name(&path, "_sinks"));
            let o = sinkplot::SinkOpts {
                window_yr: window,
                dump,
                temperature,
                mu,
                compare,
                since_formation,
            };
            print_lines(sinkplot::run(&path, &o, &out)?);
        }
        Plot::Imf {
            paths,
            dump,
            tail_from,
            out,
        } => {
            let out = match (out, paths.first()) {
                (Some(o), _) => o,
                (None, Some(p)) => out_name(p, "_imf"),
                (None, None) => PathBuf::from("imf"),
            };
            let o = crate::analysis::imfplot::ImfOpts { dump, tail_from };
            print_lines(crate::analysis::imfplot::run(&paths, &o, &out)?);
        }
        Plot::Render {
            dumps,
            proj,
            npix,
            centre,
            width,
            vmin,
            vmax,
            vectors,
            movie,
            out,
        } => {
            let axes = match proj.as_str() {
                "xy" => (0, 1),
                "xz" => (0, 2),
                "yz" => (1, 2),
                p => {
                    return Err(Error::Input(format!(
                        "sph plot render: --proj must be xy, xz or yz, not '{p}'"
                    )));
                }
            };
            if !(8..=8192).contains(&npix) || width.is_some_and(|w| !pos(w)) {
                return Err(Error::Input(
                    "sph plot render: --npix must be 8..8192 and --width > 0".into(),
                ));
            }
            let Some(first) = dumps.first() else {
                return Err(Error::Input(
                    "usage: sph plot render DUMP... [--out PREFIX]".into(),
                ));
            };
            let out = out.unwrap_or_else(|| PathBuf::from(format!("{}_render", first.display())));
            let o = crate::render::RenderOpts {
                axes,
                npix,
                centre: centre.map(|c| (c[0], c[1])),
                width,
                vmin,
                vmax,
                vectors,
                movie,
            };
            print_lines(crate::render::run(&dumps, &o, &out)?);
        }
        Plot::Ev {
            files,
            y,
            x,
            log,
            out,
        } => {
            let Some(first) = files.first() else {
                return Err(Error::Input(
                    "usage: sph plot ev FILE... --y COL,COL".into(),
                ));
            };
            let out = out.unwrap_or_else(|| out_name(first, "_ev"));
            print_lines(evplot::run(&files, &evplot::EvOpts { y, x, log }, &out)?);
        }
    }
    Ok(())
}

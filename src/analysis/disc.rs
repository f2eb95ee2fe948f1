//! Discs around sinks: the gas's rotation about a sink against Keplerian rotation
//! v_K(r) = √(G M(<r)/r), M(<r) the sink plus the gas inside r. The disc plane is normal to the
//! angular momentum of the gas within `r_max` of the sink (relative to the sink); the gas is
//! binned in cylindrical radius within |z| < `thick` · R of that plane, and v_φ is mass-averaged
//! per bin. Rotationally supported bins (v_φ ≥ 0.8 v_K, after Phantom users' usual cut) make the
//! disc; its radius is the outer edge of the contiguous supported bins from the centre.

use crate::particles::{Particles, Sink, V3};

/// One radial bin.
#[derive(Clone, Copy, Debug)]
pub struct Bin {
    pub r_in: f64,
    pub r_out: f64,
    pub mass: f64,
    pub vphi: f64,
    pub vkep: f64,
}

#[derive(Clone, Debug)]
pub struct Disc {
    pub axis: V3,
    pub bins: Vec<Bin>,
    /// Radius and gas mass of the rotationally supported region.
    pub radius: f64,
    pub mass: f64,
    /// Mean |v_φ/v_K − 1| over the supported bins (NaN if none).
    pub mean_deviation: f64,
}

pub const SUPPORTED: f64 = 0.8;

/// Analyse the gas around `sink` out to `r_max` in `nbins` linear bins.
pub fn analyse(p: &Particles, sink: &Sink, g: f64, r_max: f64, nbins: usize, thick: f64) -> Disc {
    let live: Vec<usize> = (0..p.len())
        .filter(|&i| p.h[i] > 0.0 && (p.pos[i] - sink.pos).norm() < r_max)
        .collect();
    let mut l = V3::zeros();
    for &i in &live {
        l += (p.pos[i] - sink.pos).cross(&(p.vel[i] - sink.vel)) * p.mass(i);
    }
    let axis = if l.norm() > 0.0 {
        l / l.norm()
    } else {
        V3::z()
    };
    // enclosed mass by spherical radius
    let mut rs: Vec<(f64, f64)> = live
        .iter()
        .map(|&i| ((p.pos[i] - sink.pos).norm(), p.mass(i)))
        .collect();
    rs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cum = Vec::with_capacity(rs.len());
    let mut m = 0.0;
    for &(_, mi) in &rs {
        m += mi;
        cum.push(m);
    }
    let menc = |r: f64| {
        let k = rs.partition_point(|x| x.0 < r);
        sink.mass + if k > 0 { cum[k - 1] } else { 0.0 }
    };
    let dr = r_max / nbins as f64;
    let mut mass = vec![0.0; nbins];
    let mut mv = vec![0.0; nbins];
    for &i in &live {
        let d = p.pos[i] - sink.pos;
        let z = d.dot(&axis);
        let rc = d - axis * z;
        let rcyl = rc.norm();
        if rcyl == 0.0 || z.abs() > thick * rcyl {
            continue;
        }
        let k = ((rcyl / dr) as usize).min(nbins - 1);
        let ephi = axis.cross(&rc) / rcyl;
        let vphi = (p.vel[i] - sink.vel).dot(&ephi);
        mass[k] += p.mass(i);
        mv[k] += p.mass(i) * vphi;
    }
    let bins: Vec<Bin> = (0..nbins)
        .map(|k| {
            let rc = (k as f64 + 0.5) * dr;
            Bin {
                r_in: k as f64 * dr,
                r_out: (k + 1) as f64 * dr,
                mass: mass[k],
                vphi: if mass[k] > 0.0 { mv[k] / mass[k] } else { 0.0 },
                vkep: (g * menc(rc) / rc).sqrt(),
            }
        })
        .collect();
    let mut radius = 0.0;
    let mut dmass = 0.0;
    let mut dev = Vec::new();
    let mut started = false;
    for b in &bins {
        if b.mass == 0.0 {
            if started {
                break;
            }
            continue;
        }
        if b.vphi >= SUPPORTED * b.vkep {
            started = true;
            radius = b.r_out;
            dmass += b.mass;
            dev.push((b.vphi / b.vkep - 1.0).abs());
        } else if started {
            break;
        }
    }
    let mean_deviation = if dev.is_empty() {
        f64::NAN
    } else {
        dev.iter().sum::<f64>() / dev.len() as f64
    };
    Disc {
        axis,
        bins,
        radius,
        mass: dmass,
        mean_deviation,
    }
}

/// `sph analyse disc`: analyse every sink of a dump; print a table per sink, write
/// `<out>_disc<k>.csv` and `<out>_disc<k>.png` (v_φ and v_K against r). Returns the text.
pub fn report_dump(
    dump: &std::path::Path,
    r_max: f64,
    nbins: usize,
    thick: f64,
    out: &std::path::Path,
) -> crate::error::Result<String> {
    use crate::plot::{Series, linear};
    let st = crate::io::snapshot::read_state(dump)?;
    if st.sinks.is_empty() {
        return Err(crate::error::Error::Input(format!(
            "{}: the dump holds no sink particles",
            dump.display()
        )));
    }
    let g = st.units.g_code();
    let au = crate::units::AU / st.units.udist;
    let kms = st.units.unit_velocity() / 1e5;
    let msun = st.units.umass / crate::units::SOLARM;
    let mut text = String::new();
    for (k, s) in st.sinks.iter().enumerate() {
        if s.mass <= 0.0 {
            continue;
        }
        let d = analyse(&st.parts, s, g, r_max * au, nbins, thick);
        text += &format!(
            "sink {}: mass {:.4e} Msun at ({:.1}, {:.1}, {:.1}) au; disc axis ({:.3}, {:.3}, {:.3})\n",
            k + 1,
            s.mass * msun,
            s.pos[0] / au,
            s.pos[1] / au,
            s.pos[2] / au,
            d.axis[0],
            d.axis[1],
            d.axis[2]
        );
        text += "  r_in[au]  r_out[au]   mass[Msun]  v_phi[km/s]  v_K[km/s]  v_phi/v_K\n";
        let mut csv = String::from("r_in_au,r_out_au,mass_msun,vphi_kms,vkep_kms,ratio\n");
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for bin in &d.bins {
            let ratio = if bin.vkep > 0.0 {
                bin.vphi / bin.vkep
            } else {
                0.0
            };
            let row = [
                bin.r_in / au,
                bin.r_out / au,
                bin.mass * msun,
                bin.vphi * kms,
                bin.vkep * kms,
                ratio,
            ];
            text += &format!(
                "  {:8.1}  {:9.1}  {:11.4e}  {:11.4}  {:9.4}  {:9.3}\n",
                row[0], row[1], row[2], row[3], row[4], row[5]
            );
            let cells: Vec<String> = row.iter().map(|x| format!("{x:e}")).collect();
            csv += &cells.join(",");
            csv.push('\n');
            let rc = 0.5 * (bin.r_in + bin.r_out) / au;
            if bin.mass > 0.0 {
                a.push((rc, bin.vphi * kms));
            }
            b.push((rc, bin.vkep * kms));
        }
        if d.radius > 0.0 {
            text += &format!(
                "  rotationally supported (v_phi >= {SUPPORTED} v_K) out to {:.1} au: disc mass {:.4e} Msun, mean |v_phi/v_K - 1| = {:.3}\n",
                d.radius / au,
                d.mass * msun,
                d.mean_deviation
            );
        } else {
            text += "  no rotationally supported disc (v_phi < 0.8 v_K in the innermost bins)\n";
        }
        let stem = format!("{}_disc{}", out.display(), k + 1);
        let csv_path = std::path::PathBuf::from(format!("{stem}.csv"));
        crate::io::atomic::write(&csv_path, csv.as_bytes())?;
        linear(
            &std::path::PathBuf::from(format!("{stem}.png")),
            &format!("sink {}: rotation of the gas within |z| < {thick} R", k + 1),
            "cylindrical radius R [au]",
            "velocity [km/s]",
            &[
                Series {
                    label: "v_phi (mass-weighted)".into(),
                    points: a,
                    color: (31, 119, 180),
                    line: true,
                },
                Series {
                    label: "v_K = sqrt(G M(<r)/r)".into(),
                    points: b,
                    color: (214, 39, 40),
                    line: true,
                },
            ],
        )?;
        text += &format!("  wrote {stem}.csv, {stem}.png\n");
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::IGAS;

    /// A thin disc of test particles on circular orbits, v = f · v_K, around a unit sink.
    fn ring_disc(f: f64) -> (Particles, Sink) {
        let mut p = Particles::default();
        p.massoftype[0] = 1e-9;
        let mut rng = crate::rng::XorShift(5);
        for _ in 0..20000 {
            let r = 10.0 + 90.0 * rng.next_f64();
            let ph = std::f64::consts::TAU * rng.next_f64();
            let z = 0.02 * r * (rng.next_f64() - 0.5);
            let v = f * (1.0 / r).sqrt();
            p.push(
                V3::new(r * ph.cos(), r * ph.sin(), z),
                V3::new(-v * ph.sin(), v * ph.cos(), 0.0),
                1.0,
                IGAS,
            );
        }
        let s = Sink {
            mass: 1.0,
            h_acc: 1.0,
            ..Default::default()
        };
        (p, s)
    }

    #[test]
    fn keplerian_disc_is_found_keplerian() {
        let (p, s) = ring_disc(1.0);
        let d = analyse(&p, &s, 1.0, 100.0, 20, 0.2);
        assert!(d.mean_deviation < 0.02, "deviation {}", d.mean_deviation);
        assert!((d.radius - 100.0).abs() < 1e-9, "radius {}", d.radius);
        assert!((d.axis - V3::z()).norm() < 1e-2, "axis {}", d.axis);
    }

    #[test]
    fn sub_keplerian_disc_is_not() {
        let (p, s) = ring_disc(0.5);
        let d = analyse(&p, &s, 1.0, 100.0, 20, 0.2);
        assert_eq!(d.radius, 0.0);
        assert!(d.mean_deviation.is_nan());
    }
}

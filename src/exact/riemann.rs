//! Exact solution of the Riemann problem for an ideal gas (Toro 2009, "Riemann Solvers and
//! Numerical Methods for Fluid Dynamics", ch. 4): the star-region pressure by Newton iteration on
//! f_L(p) + f_R(p) + Δu = 0 (Toro eq. 4.5), then sampling at ξ = (x − x₀)/t (Toro §4.5).

#[derive(Clone, Copy, Debug)]
pub struct GasState {
    pub rho: f64,
    pub u: f64,
    pub p: f64,
}

#[derive(Clone, Copy, Debug)]
pub struct Riemann {
    pub left: GasState,
    pub right: GasState,
    pub gamma: f64,
    /// Star-region pressure and velocity.
    pub p_star: f64,
    pub u_star: f64,
}

impl Riemann {
    pub fn new(left: GasState, right: GasState, gamma: f64) -> Self {
        let mut r = Riemann {
            left,
            right,
            gamma,
            p_star: 0.0,
            u_star: 0.0,
        };
        r.solve();
        r
    }

    /// Sod's (1978) problem: (ρ, v, P) = (1, 0, 1) left and (0.125, 0, 0.1) right.
    pub fn sod(gamma: f64) -> Self {
        Riemann::new(
            GasState {
                rho: 1.0,
                u: 0.0,
                p: 1.0,
            },
            GasState {
                rho: 0.125,
                u: 0.0,
                p: 0.1,
            },
            gamma,
        )
    }

    fn cs(&self, s: &GasState) -> f64 {
        (self.gamma * s.p / s.rho).sqrt()
    }

    /// Toro eqs. 4.6–4.7 and derivative.
    fn f(&self, p: f64, s: &GasState) -> (f64, f64) {
        let g = self.gamma;
        let c = self.cs(s);
        if p > s.p {
            let a = 2.0 / ((g + 1.0) * s.rho);
            let b = (g - 1.0) / (g + 1.0) * s.p;
            let q = (a / (p + b)).sqrt();
            ((p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (p + b)))
        } else {
            let e = (g - 1.0) / (2.0 * g);
            let f = 2.0 * c / (g - 1.0) * ((p / s.p).powf(e) - 1.0);
            (f, (p / s.p).powf(-(g + 1.0) / (2.0 * g)) / (s.rho * c))
        }
    }

    fn solve(&mut self) {
        let (l, r) = (self.left, self.right);
        let du = r.u - l.u;
        let mut p = 0.5 * (l.p + r.p);
        for _ in 0..100 {
            let (fl, dfl) = self.f(p, &l);
            let (fr, dfr) = self.f(p, &r);
            let pn = (p - (fl + fr + du) / (dfl + dfr)).max(1e-12 * p);
            let done = (2.0 * (pn - p) / (pn + p)).abs() < 1e-14;
            p = pn;
            if done {
                break;
            }
        }
        let (fl, _) = self.f(p, &l);
        let (fr, _) = self.f(p, &r);
        self.p_star = p;
        self.u_star = 0.5 * (l.u + r.u) + 0.5 * (fr - fl);
    }

    /// (ρ, u, p) at similarity coordinate ξ = x/t (Toro §4.5, Fig. 4.14).
    pub fn sample(&self, xi: f64) -> GasState {
        let g = self.gamma;
        let (ps, us) = (self.p_star, self.u_star);
        let gm = (g - 1.0) / (g + 1.0);
        if xi <= us {
            let s = self.left;
            let c = self.cs(&s);
            if ps > s.p {
                let sl =
                    s.u - c * ((g + 1.0) / (2.0 * g) * ps / s.p + (g - 1.0) / (2.0 * g)).sqrt();
                if xi < sl {
                    s
                } else {
                    let rho = s.rho * (ps / s.p + gm) / (gm * ps / s.p + 1.0);
                    GasState { rho, u: us, p: ps }
                }
            } else {
                let shl = s.u - c;
                let cst = c * (ps / s.p).powf((g - 1.0) / (2.0 * g));
                let stl = us - cst;
                if xi < shl {
                    s
                } else if xi > stl {
                    GasState {
                        rho: s.rho * (ps / s.p).powf(1.0 / g),
                        u: us,
                        p: ps,
                    }
                } else {
                    let f = 2.0 / (g + 1.0) + gm / c * (s.u - xi);
                    GasState {
                        rho: s.rho * f.powf(2.0 / (g - 1.0)),
                        u: 2.0 / (g + 1.0) * (c + (g - 1.0) / 2.0 * s.u + xi),
                        p: s.p * f.powf(2.0 * g / (g - 1.0)),
                    }
                }
            }
        } else {
            let s = self.right;
            let c = self.cs(&s);
            if ps > s.p {
                let sr =
                    s.u + c * ((g + 1.0) / (2.0 * g) * ps / s.p + (g - 1.0) / (2.0 * g)).sqrt();
                if xi > sr {
                    s
                } else {
                    let rho = s.rho * (ps / s.p + gm) / (gm * ps / s.p + 1.0);
                    GasState { rho, u: us, p: ps }
                }
            } else {
                let shr = s.u + c;
                let cst = c * (ps / s.p).powf((g - 1.0) / (2.0 * g));
                let str_ = us + cst;
                if xi > shr {
                    s
                } else if xi < str_ {
                    GasState {
                        rho: s.rho * (ps / s.p).powf(1.0 / g),
                        u: us,
                        p: ps,
                    }
                } else {
                    let f = 2.0 / (g + 1.0) - gm / c * (s.u - xi);
                    GasState {
                        rho: s.rho * f.powf(2.0 / (g - 1.0)),
                        u: 2.0 / (g + 1.0) * (-c + (g - 1.0) / 2.0 * s.u + xi),
                        p: s.p * f.powf(2.0 * g / (g - 1.0)),
                    }
                }
            }
        }
    }
}

/// Volume-weighted L1 errors of ρ, v_x and P of the gas particles with x in (xmin, xmax)
/// against the exact solution at time t with the interface at x = 0:
/// Σ (m/ρ)|q − q_exact| / Σ (m/ρ) (as the Phantom reference README measures them).
pub fn l1_errors(st: &crate::state::State, exact: &Riemann, xmin: f64, xmax: f64) -> [f64; 3] {
    use crate::particles::IGAS;
    let p = &st.parts;
    let mut e = [0.0; 3];
    let mut vol = 0.0;
    for i in 0..p.len() {
        let x = p.pos[i][0];
        if p.itype[i] != IGAS || p.h[i] <= 0.0 || x <= xmin || x >= xmax {
            continue;
        }
        let rho = st.rho_from_h(i);
        let pr = st.eos.pressure_cs(rho, p.u[i]).0;
        let ex = exact.sample(x / st.time);
        let w = p.mass(i) / rho;
        vol += w;
        e[0] += w * (rho - ex.rho).abs();
        e[1] += w * (p.vel[i][0] - ex.u).abs();
        e[2] += w * (pr - ex.p).abs();
    }
    e.map(|x| x / vol)
}

#[cfg(test)]
mod tests {
    use super::*;
    /// The star state of Sod's problem with γ = 5/3, as in the Phantom reference README.
    #[test]
    fn sod_star_state() {
        let r = Riemann::sod(5.0 / 3.0);
        assert!((r.p_star - 0.293945).abs() < 2e-6, "{}", r.p_star);
        assert!((r.u_star - 0.841195).abs() < 2e-6, "{}", r.u_star);
        let l = r.sample(r.u_star - 1e-9);
        let rr = r.sample(r.u_star + 1e-9);
        assert!((l.rho - 0.479689).abs() < 2e-6);
        assert!((rr.rho - 0.229806).abs() < 2e-6);
    }
}

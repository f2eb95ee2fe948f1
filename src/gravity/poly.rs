//! Local field expansions as polynomials: the potential about a node's centre as
//! Φ(d) = Σ_{|α| ≤ 4} c_α d^α over the 35 monomials d^α = dx^αx dy^αy dz^αz, so that a fully
//! symmetric rank-n tensor T contributes c_α = −T_α / α! (α! = αx! αy! αz!), the acceleration
//! is −∇Φ, and moving the centre is the exact re-expansion c'_β = Σ_{α ≥ β} C(α, β) δ^{α−β} c_α.
//! Only the unique components of the symmetric tensors are ever formed.

use std::sync::OnceLock;

/// Highest degree of the potential polynomial.
pub const DEG: usize = 4;
/// Number of monomials of degree ≤ 4 in three variables.
pub const NMONO: usize = 35;

pub struct Tables {
    /// Exponents of each monomial, by increasing degree.
    pub exps: [[u8; 3]; NMONO],
    /// 1/α!.
    pub inv_fact: [f64; NMONO],
    /// For each monomial and axis: the index of α − e_axis and the factor α_axis (0 if none).
    pub deriv: [[(u8, f64); 3]; NMONO],
    /// Shift terms (α, β, α−β, C(α, β)) for β ≤ α.
    pub shift: Vec<(u8, u8, u8, f64)>,
    /// Index of each exponent triple.
    pub index: [[[u8; DEG + 1]; DEG + 1]; DEG + 1],
    /// The tensor indices a monomial stands for, e.g. x²y → (0, 0, 1).
    pub axes: [[usize; DEG]; NMONO],
}

fn binom(n: u8, k: u8) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

pub fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let mut exps = [[0u8; 3]; NMONO];
        let mut index = [[[u8::MAX; DEG + 1]; DEG + 1]; DEG + 1];
        let mut k = 0;
        for deg in 0..=DEG as u8 {
            for ax in (0..=deg).rev() {
                for ay in (0..=deg - ax).rev() {
                    let az = deg - ax - ay;
                    exps[k] = [ax, ay, az];
                    index[ax as usize][ay as usize][az as usize] = k as u8;
                    k += 1;
                }
            }
        }
        let fact = |n: u8| (1..=n).map(|x| x as f64).product::<f64>();
        let mut inv_fact = [0.0; NMONO];
        let mut deriv = [[(0u8, 0.0); 3]; NMONO];
        let mut shift = Vec::new();
        for (a, e) in exps.iter().enumerate() {
            inv_fact[a] = 1.0 / (fact(e[0]) * fact(e[1]) * fact(e[2]));
            for ax in 0..3 {
                if e[ax] > 0 {
                    let mut f = *e;
                    f[ax] -= 1;
                    deriv[a][ax] = (
                        index[f[0] as usize][f[1] as usize][f[2] as usize],
                        e[ax] as f64,
                    );
                }
            }
            for (b, g) in exps.iter().enumerate() {
                if g[0] <= e[0] && g[1] <= e[1] && g[2] <= e[2] {
                    let d = [e[0] - g[0], e[1] - g[1], e[2] - g[2]];
                    let c = binom(e[0], g[0]) * binom(e[1], g[1]) * binom(e[2], g[2]);
                    shift.push((
                        a as u8,
                        b as u8,
                        index[d[0] as usize][d[1] as usize][d[2] as usize],
                        c,
                    ));
                }
            }
        }
        let mut axes = [[0usize; DEG]; NMONO];
        for (a, e) in exps.iter().enumerate() {
            let mut n = 0;
            for (ax, &count) in e.iter().enumerate() {
                for _ in 0..count {
                    axes[a][n] = ax;
                    n += 1;
                }
            }
        }
        Tables {
            exps,
            inv_fact,
            deriv,
            shift,
            index,
            axes,
        }
    })
}

/// All monomials d^α of degree ≤ 4.
#[inline]
pub fn monomials(d: &[f64; 3]) -> [f64; NMONO] {
    let t = tables();
    let mut px = [1.0; DEG + 1];
    let mut py = [1.0; DEG + 1];
    let mut pz = [1.0; DEG + 1];
    for n in 1..=DEG {
        px[n] = px[n - 1] * d[0];
        py[n] = py[n - 1] * d[1];
        pz[n] = pz[n - 1] * d[2];
    }
    let mut m = [0.0; NMONO];
    for (k, e) in t.exps.iter().enumerate() {
        m[k] = px[e[0] as usize] * py[e[1] as usize] * pz[e[2] as usize];
    }
    m
}

/// A local expansion: the 35 polynomial coefficients of the potential.
#[derive(Clone, Copy, Debug)]
pub struct Local {
    pub c: [f64; NMONO],
}

impl Default for Local {
    fn default() -> Self {
        Local { c: [0.0; NMONO] }
    }
}

impl Local {
    pub fn add(&mut self, o: &Local) {
        for k in 0..NMONO {
            self.c[k] += o.c[k];
        }
    }
    /// The same field about a centre displaced by δ.
    pub fn shifted(&self, d: &[f64; 3]) -> Local {
        let m = monomials(d);
        let mut out = Local::default();
        for &(a, b, g, c) in &tables().shift {
            out.c[b as usize] += c * m[g as usize] * self.c[a as usize];
        }
        out
    }
    /// (acceleration, potential) at offset d: a = −∇Φ.
    #[inline]
    pub fn eval(&self, d: &[f64; 3]) -> ([f64; 3], f64) {
        let t = tables();
        let m = monomials(d);
        let mut phi = 0.0;
        let mut a = [0.0; 3];
        for k in 0..NMONO {
            phi += self.c[k] * m[k];
            for (ax, acc) in a.iter_mut().enumerate() {
                let (j, f) = t.deriv[k][ax];
                if f > 0.0 {
                    *acc -= f * self.c[k] * m[j as usize];
                }
            }
        }
        (a, phi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn shift_is_exact() {
        let mut l = Local::default();
        for k in 0..NMONO {
            l.c[k] = (k as f64 * 0.37).sin();
        }
        let delta = [0.3, -0.2, 0.1];
        let s = l.shifted(&delta);
        let x = [0.05, 0.11, -0.07];
        let (a1, p1) = s.eval(&x);
        let (a2, p2) = l.eval(&[x[0] + delta[0], x[1] + delta[1], x[2] + delta[2]]);
        assert!((p1 - p2).abs() < 1e-13);
        for i in 0..3 {
            assert!((a1[i] - a2[i]).abs() < 1e-12);
        }
    }
}

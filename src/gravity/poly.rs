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

/// Exponents of each monomial, ordered by degree: 0 constant, 1..4 linear, 4..10 quadratic,
/// 10..20 cubic, 20..35 quartic. Compile-time tables, so that the loops over monomials in the
/// expansion and evaluation unroll with every index and factor folded in.
pub const EXPS: [[u8; 3]; NMONO] = exps();
/// 1/α!.
pub const INV_FACT: [f64; NMONO] = inv_fact();
/// For each monomial and axis: the index of α − e_axis and the factor α_axis (0 if none).
pub const DERIV: [[(u8, f64); 3]; NMONO] = deriv();
/// The tensor indices a monomial stands for, e.g. x²y → (0, 0, 1).
pub const AXES: [[usize; DEG]; NMONO] = axes();

const fn exps() -> [[u8; 3]; NMONO] {
    let mut e = [[0u8; 3]; NMONO];
    let mut k = 0;
    let mut deg = 0u8;
    while deg <= DEG as u8 {
        let mut ax = deg as i32;
        while ax >= 0 {
            let mut ay = deg as i32 - ax;
            while ay >= 0 {
                e[k] = [ax as u8, ay as u8, deg - ax as u8 - ay as u8];
                k += 1;
                ay -= 1;
            }
            ax -= 1;
        }
        deg += 1;
    }
    e
}

const fn index_of(e: [u8; 3]) -> usize {
    let mut k = 0;
    while k < NMONO {
        let f = EXPS[k];
        if f[0] == e[0] && f[1] == e[1] && f[2] == e[2] {
            return k;
        }
        k += 1;
    }
    panic!("no such monomial")
}

const fn fact(n: u8) -> f64 {
    let mut f = 1.0;
    let mut i = 2;
    while i <= n {
        f *= i as f64;
        i += 1;
    }
    f
}

const fn inv_fact() -> [f64; NMONO] {
    let mut out = [0.0; NMONO];
    let mut k = 0;
    while k < NMONO {
        let e = EXPS[k];
        out[k] = 1.0 / (fact(e[0]) * fact(e[1]) * fact(e[2]));
        k += 1;
    }
    out
}

const fn deriv() -> [[(u8, f64); 3]; NMONO] {
    let mut out = [[(0u8, 0.0); 3]; NMONO];
    let mut k = 0;
    while k < NMONO {
        let mut ax = 0;
        while ax < 3 {
            let mut f = EXPS[k];
            if f[ax] > 0 {
                let n = f[ax];
                f[ax] -= 1;
                out[k][ax] = (index_of(f) as u8, n as f64);
            }
            ax += 1;
        }
        k += 1;
    }
    out
}

const fn axes() -> [[usize; DEG]; NMONO] {
    let mut out = [[0usize; DEG]; NMONO];
    let mut k = 0;
    while k < NMONO {
        let mut n = 0;
        let mut ax = 0;
        while ax < 3 {
            let mut c = 0;
            while c < EXPS[k][ax] {
                out[k][n] = ax;
                n += 1;
                c += 1;
            }
            ax += 1;
        }
        k += 1;
    }
    out
}

fn binom(n: u8, k: u8) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

/// Shift terms (α, β, α−β, C(α, β)) for β ≤ α: moving a centre re-expands every coefficient.
pub fn shift_terms() -> &'static [(u8, u8, u8, f64)] {
    static T: OnceLock<Vec<(u8, u8, u8, f64)>> = OnceLock::new();
    T.get_or_init(|| {
        let mut shift = Vec::new();
        for (a, e) in EXPS.iter().enumerate() {
            for g in EXPS.iter() {
                if g[0] <= e[0] && g[1] <= e[1] && g[2] <= e[2] {
                    let d = [e[0] - g[0], e[1] - g[1], e[2] - g[2]];
                    let c = binom(e[0], g[0]) * binom(e[1], g[1]) * binom(e[2], g[2]);
                    shift.push((a as u8, index_of(*g) as u8, index_of(d) as u8, c));
                }
            }
        }
        shift
    })
}

/// All monomials d^α of degree ≤ 4.
#[inline]
pub fn monomials(d: &[f64; 3]) -> [f64; NMONO] {
    let mut px = [1.0; DEG + 1];
    let mut py = [1.0; DEG + 1];
    let mut pz = [1.0; DEG + 1];
    for n in 1..=DEG {
        px[n] = px[n - 1] * d[0];
        py[n] = py[n - 1] * d[1];
        pz[n] = pz[n - 1] * d[2];
    }
    let mut m = [0.0; NMONO];
    for (k, e) in EXPS.iter().enumerate() {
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
        for &(a, b, g, c) in shift_terms() {
            out.c[b as usize] += c * m[g as usize] * self.c[a as usize];
        }
        out
    }
    /// (acceleration, potential) at offset d: a = −∇Φ.
    #[inline]
    pub fn eval(&self, d: &[f64; 3]) -> ([f64; 3], f64) {
        let m = monomials(d);
        let mut phi = 0.0;
        let mut a = [0.0; 3];
        for k in 0..NMONO {
            phi += self.c[k] * m[k];
            for (ax, acc) in a.iter_mut().enumerate() {
                let (j, f) = DERIV[k][ax];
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

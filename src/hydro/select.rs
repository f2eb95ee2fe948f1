//! Picking one particle's neighbours out of its leaf's candidates, in two branch-free sweeps.
//!
//! A leaf's candidate list covers the whole leaf box widened by the largest kernel, so only
//! ~12% (density) to ~20% (force) of the candidates are within reach of a given particle.
//! Testing them one by one inside the pair loop costs a mispredicted branch every few pairs.
//! Instead the squared distances of all candidates are computed in one loop the compiler
//! vectorises, and the indices that pass are written out without a branch, in the candidates'
//! order; the pair loops then run over the survivors only (four at a time, in lanes: see
//! density.rs and force.rs), so the candidates they leave out are exactly those that would have
//! added nothing.

use crate::boundary;

/// Squared distance from `xi` to every candidate, `(x, y, z)` the candidates' positions relative
/// to the same origin, folded to the nearest periodic image where `fold` is given — the same
/// operations in the same order as the pair loops use, so the values are bit for bit theirs.
/// Written to `r2` (resized to the candidates' count).
pub fn distances2(
    xi: &[f64; 3],
    (x, y, z): (&[f64], &[f64], &[f64]),
    fold: Option<&[f64; 3]>,
    r2: &mut Vec<f64>,
) {
    let n = x.len();
    r2.resize(n, 0.0);
    let (y, z, r2) = (&y[..n], &z[..n], &mut r2[..n]);
    match fold {
        None => {
            for k in 0..n {
                let dx = xi[0] - x[k];
                let dy = xi[1] - y[k];
                let dz = xi[2] - z[k];
                r2[k] = dx * dx + dy * dy + dz * dz;
            }
        }
        Some(l) => {
            for k in 0..n {
                let mut d = [xi[0] - x[k], xi[1] - y[k], xi[2] - z[k]];
                boundary::fold(&mut d, l);
                r2[k] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            }
        }
    }
}

/// The indices k with `r2[k] < lim`, in increasing order, into `sel` (resized to r2's length,
/// the first returned-count entries meaningful). Every index is written and the cursor
/// advanced by the test's outcome, so there is no branch to mispredict.
#[inline]
pub fn within(r2: &[f64], lim: f64, sel: &mut Vec<u32>) -> usize {
    sel.resize(r2.len(), 0);
    let out = &mut sel[..];
    let mut m = 0;
    for (k, &r) in r2.iter().enumerate() {
        // SAFETY: m ≤ k < out.len()
        unsafe { *out.get_unchecked_mut(m) = k as u32 };
        m += (r < lim) as usize;
    }
    m
}

/// As [`within`], for the pairs within either kernel: `r2[k] < lim` or `r2[k] < lim_b[k]`.
#[inline]
pub fn within_either(r2: &[f64], lim: f64, lim_b: &[f64], sel: &mut Vec<u32>) -> usize {
    sel.resize(r2.len(), 0);
    let out = &mut sel[..];
    let mut m = 0;
    for (k, (&r, &lb)) in r2.iter().zip(&lim_b[..r2.len()]).enumerate() {
        // SAFETY: m ≤ k < out.len()
        unsafe { *out.get_unchecked_mut(m) = k as u32 };
        m += ((r < lim) | (r < lb)) as usize;
    }
    m
}

/// Grow a scratch array to at least `n` entries, never shrinking it: the pair loops' caches
/// keep their own length, so memory is not refilled for every leaf and particle.
pub fn grow<T: Copy + Default>(v: &mut Vec<T>, n: usize) {
    if v.len() < n {
        v.resize(n, T::default());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_in_order_what_passes() {
        let x = [0.0, 1.0, 2.0, 3.0, 0.5];
        let zero = [0.0; 5];
        let mut r2 = Vec::new();
        distances2(&[0.0; 3], (&x, &zero, &zero), None, &mut r2);
        assert_eq!(r2, vec![0.0, 1.0, 4.0, 9.0, 0.25]);
        let mut sel = Vec::new();
        let m = within(&r2, 2.0, &mut sel);
        assert_eq!(&sel[..m], &[0, 1, 4]);
        let m = within(&r2, 10.0, &mut sel);
        assert_eq!(&sel[..m], &[0, 1, 2, 3, 4]);
        assert_eq!(within(&[], 1.0, &mut sel), 0);
        let m = within_either(&r2, 0.5, &[0.0, 2.0, 0.0, 10.0, 0.0], &mut sel);
        assert_eq!(&sel[..m], &[0, 1, 3, 4]);
    }

    #[test]
    fn folds_to_the_nearest_image() {
        let x = [0.9];
        let mut r2 = Vec::new();
        distances2(
            &[0.0; 3],
            (&x, &[0.0], &[0.0]),
            Some(&[1.0, 0.0, 0.0]),
            &mut r2,
        );
        assert!((r2[0] - 0.01).abs() < 1e-15);
    }
}

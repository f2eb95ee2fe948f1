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
use crate::lanes::{F4, LANES};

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

/// The indices k with `r2[k] < lim`, in increasing order, into `sel` (resized to r2's length
/// rounded up to [`LANES`], the first returned-count entries meaningful).
#[inline]
pub fn within(r2: &[f64], lim: f64, sel: &mut Vec<u32>) -> usize {
    let l = F4::splat(lim);
    pack(
        r2.len(),
        sel,
        // SAFETY (both tests): pack asks only k + 3 < r2.len()
        |k| {
            F4::new(std::array::from_fn(|j| unsafe { *r2.get_unchecked(k + j) }))
                .lt(l)
                .bits()
        },
        |k| r2[k] < lim,
    )
}

/// As [`within`], for the pairs within either kernel: `r2[k] < lim` or `r2[k] < lim_b[k]`.
#[inline]
pub fn within_either(r2: &[f64], lim: f64, lim_b: &[f64], sel: &mut Vec<u32>) -> usize {
    let l = F4::splat(lim);
    let lim_b = &lim_b[..r2.len()];
    pack(
        r2.len(),
        sel,
        |k| {
            // SAFETY: pack asks only k + 3 < r2.len() = lim_b.len()
            let r = F4::new(std::array::from_fn(|j| unsafe { *r2.get_unchecked(k + j) }));
            let lb = F4::new(std::array::from_fn(|j| unsafe {
                *lim_b.get_unchecked(k + j)
            }));
            r.lt(l).or(r.lt(lb)).bits()
        },
        |k| (r2[k] < lim) | (r2[k] < lim_b[k]),
    )
}

/// For each mask of four lanes, the lanes set, first to last (the rest 0).
const PACK: [[u32; LANES]; 16] = {
    let mut t = [[0u32; LANES]; 16];
    let mut m = 0;
    while m < 16 {
        let (mut j, mut c) = (0, 0);
        while j < LANES {
            if m & (1 << j) != 0 {
                t[m][c] = j as u32;
                c += 1;
            }
            j += 1;
        }
        m += 1;
    }
    t
};

/// k + p[j] into the four u32 at `dst` (one 128-bit store where the build has SSE2).
///
/// # Safety
/// `dst` must be valid for four u32 writes.
#[inline(always)]
unsafe fn store4(dst: *mut u32, k: u32, p: &[u32; LANES]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    unsafe {
        use std::arch::x86_64::*;
        let v = _mm_add_epi32(_mm_set1_epi32(k as i32), _mm_loadu_si128(p.as_ptr().cast()));
        _mm_storeu_si128(dst.cast(), v);
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    for j in 0..LANES {
        unsafe { *dst.add(j) = k + p[j] };
    }
}

/// The indices below n that pass, in increasing order, packed into `sel`: `test4(k)` gives
/// the bits of candidates k … k + 3 that pass, `test1(k)` whether k does. Four at a time,
/// without a branch: the set lanes' indices are written at the cursor (the slots past it
/// overwritten by the next four) and the cursor advanced by their count; the last n mod 4
/// one by one, the same way.
#[inline(always)]
fn pack(
    n: usize,
    sel: &mut Vec<u32>,
    test4: impl Fn(usize) -> u32,
    test1: impl Fn(usize) -> bool,
) -> usize {
    sel.resize(n.next_multiple_of(LANES), 0);
    let out = &mut sel[..];
    let mut m = 0;
    let full = n - n % LANES;
    for k in (0..full).step_by(LANES) {
        let bits = test4(k) as usize & 15;
        // SAFETY: m ≤ k and k + LANES ≤ out.len()
        unsafe { store4(out.as_mut_ptr().add(m), k as u32, &PACK[bits]) };
        m += bits.count_ones() as usize;
    }
    for k in full..n {
        out[m] = k as u32;
        m += test1(k) as usize;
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
    fn packs_four_at_a_time_as_one_by_one() {
        // every length up to a few fours (the tail one by one), every pattern of passes
        let mut sel = Vec::new();
        for n in 0..23usize {
            let r2: Vec<f64> = (0..n).map(|k| ((k * 7919) % 13) as f64).collect();
            let lb: Vec<f64> = (0..n).map(|k| ((k * 104_729) % 11) as f64).collect();
            for lim in [0.0, 3.0, 6.5, 13.0] {
                let want: Vec<u32> = (0..n as u32).filter(|&k| r2[k as usize] < lim).collect();
                let m = within(&r2, lim, &mut sel);
                assert_eq!(&sel[..m], &want[..]);
                let want: Vec<u32> = (0..n as u32)
                    .filter(|&k| r2[k as usize] < lim || r2[k as usize] < lb[k as usize])
                    .collect();
                let m = within_either(&r2, lim, &lb, &mut sel);
                assert_eq!(&sel[..m], &want[..]);
            }
        }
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

//! The computational domain: open, or periodic along chosen axes (Sod: y and z; Sedov: all).
//! Pair separations use the minimum image; positions are wrapped back into the box.

use crate::lanes::F4;
use crate::particles::V3;

#[derive(Clone, Debug, PartialEq)]
pub struct Domain {
    pub min: V3,
    pub max: V3,
    pub periodic: [bool; 3],
}

impl Domain {
    pub fn open() -> Self {
        Domain {
            min: V3::zeros(),
            max: V3::zeros(),
            periodic: [false; 3],
        }
    }
    pub fn any_periodic(&self) -> bool {
        self.periodic.iter().any(|&p| p)
    }
    pub fn length(&self, k: usize) -> f64 {
        self.max[k] - self.min[k]
    }
    /// For pair separations taken between positions relative to a tree leaf's centre (as the
    /// density and force loops do): the periodic lengths to fold them with when that difference
    /// may not be the nearest image — when 2 hw + radius exceeds half the box in a periodic
    /// direction (hw the leaf's half-width, radius how far from the box its partners lie); None
    /// when no fold is needed, the usual case.
    pub fn fold_lengths(&self, hw: &[f64; 3], radius: f64) -> Option<[f64; 3]> {
        let mut l = [0.0; 3];
        let mut any = false;
        for k in 0..3 {
            if self.periodic[k] {
                let lk = self.max[k] - self.min[k];
                if 2.0 * hw[k] + radius > 0.5 * lk {
                    l[k] = lk;
                    any = true;
                }
            }
        }
        any.then_some(l)
    }

    /// Minimum-image separation a − b (for |a − b| ≤ 2 L along a periodic axis of length
    /// L: positions in the box), by [`Separator`].
    #[inline(always)]
    pub fn sep(&self, a: &V3, b: &V3) -> V3 {
        V3::from(self.separator().sep(a, b))
    }
    /// The box's lengths worked out once, for loops over many pairs ([`Domain::sep`] makes
    /// one for each separation).
    #[inline(always)]
    pub fn separator(&self) -> Separator {
        let mut s = Separator {
            l: [0.0; 3],
            half: [f64::INFINITY; 3],
        };
        for k in 0..3 {
            if self.periodic[k] {
                s.l[k] = self.max[k] - self.min[k];
                s.half[k] = 0.5 * s.l[k];
            }
        }
        s
    }
    /// Wrap a position into the box along periodic axes.
    #[inline]
    pub fn wrap(&self, x: &mut V3) {
        for k in 0..3 {
            if self.periodic[k] {
                let l = self.max[k] - self.min[k];
                if x[k] < self.min[k] || x[k] >= self.max[k] {
                    x[k] = self.min[k] + (x[k] - self.min[k]).rem_euclid(l);
                    if x[k] >= self.max[k] {
                        x[k] = self.min[k];
                    }
                }
            }
        }
    }
}

/// The minimum-image separation with the box's lengths at hand ([`Domain::separator`]),
/// without a branch: an open axis has half-length ∞, which no separation passes. d − L is
/// exact for L/2 < d ≤ 2L (Sterbenz), so the second select never undoes the first.
#[derive(Clone, Copy, Debug)]
pub struct Separator {
    l: [f64; 3],
    half: [f64; 3],
}

impl Separator {
    #[inline(always)]
    pub fn sep(&self, a: &V3, b: &V3) -> [f64; 3] {
        std::array::from_fn(|k| {
            let x = a[k] - b[k];
            let x = if x > self.half[k] { x - self.l[k] } else { x };
            if x < -self.half[k] { x + self.l[k] } else { x }
        })
    }
}

/// Fold a separation into the nearest image along the directions with a length in `l` (from
/// [`Domain::fold_lengths`]; 0 = leave alone).
#[inline(always)]
pub fn fold(d: &mut [f64; 3], l: &[f64; 3]) {
    for k in 0..3 {
        // as selects (the pair loops' hottest lines where a leaf is wide against the box).
        // A length of 0 needs no test of its own: d ∓ 0 is d (and −0 passes neither test)
        let x = d[k];
        let x = if x > 0.5 * l[k] { x - l[k] } else { x };
        d[k] = if x < -0.5 * l[k] { x + l[k] } else { x };
    }
}

/// [`fold`] along one axis of length l, in lanes (the same selects: each lane's value is the
/// scalar one's).
#[inline(always)]
pub fn fold4(d: F4, l: f64) -> F4 {
    let (l4, half) = (F4::splat(l), F4::splat(0.5 * l));
    let d = half.lt(d).select(d - l4, d);
    d.lt(-half).select(d + l4, d)
}

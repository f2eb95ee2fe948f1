//! The dual tree walk's opening rule (fmm.rs): for an ordered pair of nodes (target A, source B),
//! whether B's expansion reaches A as it is, the two are summed particle by particle, or one
//! of them is opened — and the compact table of what that rule reads of each node.
//!
//! The rule reads a node's centre of mass, its r_max and whether it is a leaf: 36 bytes of the
//! 256 of its moments and of the 72 of its tree node. Read from those, each decision touched
//! four cache lines spread over 1.3 MB (32 799 particles), more than the core's L2 cache holds,
//! and the walk cost as much as the near-field sums (sparse substeps of individual
//! timesteps, where the walk is a larger share); [`Table`] holds them in 36 bytes a node.

use super::moments::Moments;
use crate::tree::Tree;

/// What the walk decides for an ordered pair (target A, source B).
pub(crate) enum Visit {
    /// Either node is empty (all its particles accreted).
    Skip,
    /// Well separated: B's expansion is added to A's.
    Far,
    /// Two leaves (or a leaf with itself): summed particle by particle.
    Near,
    /// Open the target: (A₁, B) and (A₂, B).
    SplitA,
    /// Open the source: (A, B₁) and (A, B₂).
    SplitB,
    /// A node with itself: its children's four ordered pairs.
    SplitSelf,
}

/// What the rule reads of a node's moments: the centre of mass and r_max, or r = −1 for a node
/// without mass (all its particles accreted).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Reach {
    pub z: [f64; 3],
    pub r: f64,
}

impl Reach {
    #[inline]
    pub fn of(m: &Moments) -> Reach {
        Reach {
            z: m.z,
            r: if m.m == 0.0 { -1.0 } else { m.rmax },
        }
    }
}

/// The walk's decision for the ordered pair (a, b) from the two nodes' (index, reach, whether
/// a leaf) — the indices global ones where the tree is held in parts (the locally essential
/// tree, src/domains/gravity.rs), so that a walk there decides as the one-rank walk does. The
/// rule is mirror-symmetric — (b, a) gets the mirrored decision, a tie between equal sizes
/// going to the lower node index — so the far and near pairs of the walk come in mirrored
/// couples and the force of A on B is minus that of B on A.
#[inline]
pub(crate) fn decide_on(
    theta2: f64,
    (a, ra, la): (u32, &Reach, bool),
    (b, rb, lb): (u32, &Reach, bool),
) -> Visit {
    if ra.r < 0.0 || rb.r < 0.0 {
        return Visit::Skip;
    }
    if a == b {
        return if la { Visit::Near } else { Visit::SplitSelf };
    }
    let d = [ra.z[0] - rb.z[0], ra.z[1] - rb.z[1], ra.z[2] - rb.z[2]];
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let sep = ra.r + rb.r;
    // (r_max,A + r_max,B) < θ R, squared
    if sep * sep < theta2 * r2 {
        Visit::Far
    } else if la && lb {
        Visit::Near
    } else if !la && (lb || ra.r > rb.r || (ra.r == rb.r && a < b)) {
        Visit::SplitA
    } else {
        Visit::SplitB
    }
}

/// [`decide_on`] for two nodes of `tree` with moments `mom` (what a walk that runs once a
/// step, not in the hot loop, reads directly).
#[inline]
pub(crate) fn decide(tree: &Tree, mom: &[Moments], theta2: f64, a: u32, b: u32) -> Visit {
    let node = |k: u32| {
        let k = k as usize;
        (Reach::of(&mom[k]), tree.nodes[k].is_leaf())
    };
    let ((ra, la), (rb, lb)) = (node(a), node(b));
    decide_on(theta2, (a, &ra, la), (b, &rb, lb))
}

/// Push the child pairs of a split onto the walk's stack, the first to be taken last; `right`
/// gives a node's right child (its left one is the next node).
#[inline]
pub(crate) fn open_by(
    right: impl Fn(u32) -> u32,
    split: Visit,
    (a, b): (u32, u32),
    stack: &mut Vec<(u32, u32)>,
) {
    match split {
        Visit::SplitA => {
            stack.push((right(a), b));
            stack.push((a + 1, b));
        }
        Visit::SplitB => {
            stack.push((a, right(b)));
            stack.push((a, b + 1));
        }
        Visit::SplitSelf => {
            let (c1, c2) = (a + 1, right(a));
            stack.push((c2, c1));
            stack.push((c2, c2));
            stack.push((c1, c2));
            stack.push((c1, c1));
        }
        Visit::Skip | Visit::Far | Visit::Near => {}
    }
}

/// [`open_by`] over `tree`.
#[inline]
pub(crate) fn open(tree: &Tree, split: Visit, pair: (u32, u32), stack: &mut Vec<(u32, u32)>) {
    open_by(|k| tree.nodes[k as usize].right, split, pair, stack);
}

/// Per node, what the rule reads, packed: the reach (32 bytes) and the right child (0 for a
/// leaf).
#[derive(Default)]
pub(crate) struct Table {
    reach: Vec<Reach>,
    right: Vec<u32>,
}

impl Table {
    /// The table of `tree` with moments `mom`, into this one's storage.
    pub fn fill(&mut self, tree: &Tree, mom: &[Moments]) {
        self.reach.clear();
        self.reach.extend(mom.iter().map(Reach::of));
        self.right.clear();
        self.right.extend(tree.nodes.iter().map(|nd| nd.right));
    }

    /// [`decide_on`] for nodes a and b.
    #[inline]
    pub fn decide(&self, theta2: f64, a: u32, b: u32) -> Visit {
        let (a_, b_) = (a as usize, b as usize);
        decide_on(
            theta2,
            (a, &self.reach[a_], self.right[a_] == 0),
            (b, &self.reach[b_], self.right[b_] == 0),
        )
    }

    /// Node k's right child (0 for a leaf).
    #[inline]
    pub fn right(&self, k: u32) -> u32 {
        self.right[k as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Particles;
    use crate::rng::XorShift;

    /// The table decides every pair as the tree and moments do, empty nodes included.
    #[test]
    fn table_decides_as_the_moments() {
        let mut rng = XorShift(7);
        let n = 600;
        let mut p = Particles::default();
        for _ in 0..n {
            let x = [rng.next_f64(), rng.next_f64(), 0.3 * rng.next_f64()];
            p.push(x.into(), Default::default(), 0.05, 1);
        }
        p.massoftype[0] = 1.0 / n as f64;
        let (tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        // a few particles accreted, so that some leaves are empty
        for i in 0..40 {
            p.h[i] = -p.h[i].abs();
        }
        let mut tree = tree;
        tree.refit(&p.pos, &p.h);
        let mom = super::super::moments::build(&tree, &p);
        let mut t = Table::default();
        t.fill(&tree, &mom);
        let nn = tree.nodes.len() as u32;
        let code = |v: Visit| v as u8;
        for theta in [0.3, 0.5, 0.9] {
            for a in 0..nn {
                for b in 0..nn {
                    assert_eq!(
                        code(t.decide(theta * theta, a, b)),
                        code(decide(&tree, &mom, theta * theta, a, b))
                    );
                }
            }
        }
    }
}

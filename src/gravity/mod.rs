//! Self-gravity: kernel softening (softening.rs), node moments (moments.rs), the tree's fast
//! multipole method (fmm.rs) with its walk's opening rule (walk.rs) and the direct-summation reference (direct.rs).

pub mod direct;
pub mod fmm;
pub mod moments;
pub mod poly;
pub mod softening;
pub mod walk;

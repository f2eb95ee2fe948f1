//! The kd-tree: build (median splits, particles reordered along the tree), refit of node boxes
//! and h_max after particles move, and neighbour-candidate queries that know about periodic axes.

pub mod active;
mod build;
pub mod query;

pub use active::ActiveSet;
pub use build::{LEAF_SIZE, Node, Tree};
pub(crate) use build::{build_rec, fit_subtree, node_count};
pub use query::{box_gap2, candidates, point_box_gap2};

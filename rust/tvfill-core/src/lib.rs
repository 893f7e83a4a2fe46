//! Pure-Rust core of tvfill-rs: the per-point work of tensor voting on raw point clouds.
//!
//! * [`kdtree`]: a kd-tree for k-nearest and fixed-radius neighbour queries ([`knn`], [`spacing`]).
//! * [`boundary`]: the per-point hole-boundary criteria ([`boundary_criteria`]).
//! * [`surface`]: heights of fitted quadric surfaces at new points ([`quadric_heights`]).
//! * [`sym3`]: symmetric 3x3 tensors; [`eigen`]: their eigen-decomposition ([`eigh3`]).
//! * [`vote`]: the closed-form stick, plate and ball votes, sparse voting among the points
//!   ([`tensor_field`]) and dense voting at receiver-only locations ([`vote_at`]).
//!
//! Everything here is float64, deterministic (each output is computed by one thread in a
//! fixed order, so the result does not depend on the number of threads) and free of panics
//! on bad input: invalid arguments come back as [`Error`].

pub mod boundary;
pub mod eigen;
pub mod error;
pub mod kdtree;
mod kernel;
pub mod parallel;
mod simd;
pub mod surface;
pub mod sym3;
pub mod vote;

pub use boundary::{boundary_criteria, boundary_criteria_in, BoundaryCriteria};
pub use eigen::{eigh3, eigh3_batch, eigh3_columns, eigh3_lanes, eigh3_rows, Eigen3};
pub use error::Error;
pub use kdtree::{knn, knn_in, spaced_subset, spacing, KdTree};
pub use parallel::{with_threads, with_threads_for};
pub use surface::quadric_heights;
pub use sym3::Sym3;
pub use vote::{
    stick_field_near, stick_field_near_in, tensor_field, vote_at, vote_at_in, TensorField, Token, VoteParams,
};

/// Result type of the crate.
pub type Result<T> = std::result::Result<T, Error>;

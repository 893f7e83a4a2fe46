//! Pure-Rust core of tvfill-rs: the per-point work of tensor voting on raw point clouds.
//!
//! A [`Cloud`] holds points, their kd-tree and its sampling statistics, built once and passed
//! to every stage. The modules, in the order data flows through them:
//!
//! * [`checks`] (crate-private), [`tree`], [`order`], [`sampling`], [`cloud`]: the points
//!   checked, their kd-tree, orders of work, the spacing `d` and duplicates, the [`Cloud`].
//! * [`boundary`]: the per-point hole-boundary criteria ([`boundary_criteria`]).
//! * [`sym3`] and [`eigen`]: symmetric 3x3 tensors and their eigen-decomposition ([`eigh3`]).
//! * [`token`] and [`vote`]: voting tokens, the closed-form stick, plate and ball votes,
//!   sparse voting among the points ([`tensor_field`], [`stick_field_near`]) and dense voting
//!   at receiver-only locations ([`vote_at`]).
//! * [`surface`]: heights of fitted quadric surfaces at new points ([`quadric_heights`]).
//! * [`spline`]: the cubic polyharmonic spline a smooth hole's fill grows on ([`CubicSpline`]).
//! * [`parallel`]: the thread pools the work runs on ([`with_threads`]).
//!
//! Everything here is float64, deterministic (each output is computed by one thread in a
//! fixed order, so the result does not depend on the number of threads) and free of panics
//! on bad input: invalid arguments come back as an [`Error`] naming the problem.

pub mod boundary;
mod checks;
pub mod cloud;
pub mod eigen;
pub mod error;
mod kernel;
pub mod order;
pub mod parallel;
pub mod sampling;
mod simd;
pub mod spline;
pub mod surface;
pub mod sym3;
pub mod token;
pub mod tree;
pub mod vote;

pub use boundary::{boundary_criteria, BoundaryCriteria};
pub use cloud::{spaced_subset, Cloud, Neighbours};
pub use eigen::{eigh3, eigh3_batch, eigh3_columns, eigh3_lanes, eigh3_rows, Eigen3};
pub use error::Error;
pub use parallel::{with_threads, with_threads_for};
pub use sampling::Sampling;
pub use spline::CubicSpline;
pub use surface::quadric_heights;
pub use sym3::Sym3;
pub use token::{tokens_from_rows, Token};
pub use tree::KdTree;
pub use vote::{stick_field_near, tensor_field, vote_at, TensorField, VoteParams};

/// Result type of the crate.
pub type Result<T> = std::result::Result<T, Error>;

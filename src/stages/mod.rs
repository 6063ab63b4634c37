//! Pipeline stages, in the order the pipeline runs them. Each has a typed
//! input and output and its own tests, takes only its own parameter group
//! (`crate::params`), and imports only earlier stages and the shared
//! helpers below them (`crate::imaging`, `crate::geometry`).

pub mod classify;
pub mod edges;
pub mod hough;
pub mod interference;
pub mod labels;
pub mod merge;
pub mod overlay;
pub mod preprocess;
pub mod profile;
pub mod refine;
pub mod rotation;
pub mod suggestion;
pub mod translation;
pub mod vanishing;

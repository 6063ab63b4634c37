//! Pipeline stages, in the order the pipeline runs them. Each has a typed
//! input and output and its own tests.

pub mod classify;
pub mod components;
pub mod edges;
pub mod filters;
pub mod hough;
pub mod interference;
pub mod labels;
pub mod merge;
pub mod preprocess;
pub mod profile;
pub mod refine;
pub mod rotation;
pub mod suggestion;
pub mod translation;
pub mod vanishing;

//! Pipeline stages. Each has a typed input and output and its own tests,
//! takes only its own parameter group (`crate::params`), and imports only
//! earlier stages in [`ORDER`] and the shared helpers below them
//! (`crate::imaging`, `crate::geometry`); `tests/layering.rs` checks it.

pub mod classify;
pub mod confidence;
pub mod edges;
pub mod hough;
pub mod interference;
pub mod labels;
pub mod merge;
pub mod overlay;
pub mod plate_text;
pub mod preprocess;
pub mod profile;
pub mod refine;
pub mod rotation;
pub mod suggestion;
pub mod translation;
pub mod vanishing;

/// The stages in the order the pipeline runs them (the module list above
/// is sorted by rustfmt). A stage may use the stages before it.
pub const ORDER: [&str; 16] = [
    "preprocess",
    "overlay",
    "interference",
    "edges",
    "hough",
    "merge",
    "refine",
    "classify",
    "labels",
    "plate_text",
    "profile",
    "rotation",
    "confidence",
    "vanishing",
    "translation",
    "suggestion",
];

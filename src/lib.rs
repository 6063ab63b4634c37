//! rovvision: line-feature visual guidance and valve-label detection for
//! ROV dive video, after Chen (NTNU 2018), with the geometry and output of docs/format.md.
//!
//! The library is a chain of small stages ([`stages`]) run per frame by
//! [`pipeline::Pipeline`]; [`report`] turns an analysis into the guidance JSON (docs/format.md),
//! [`annotate`] draws it, [`video`] and [`output`] handle files, and
//! [`scene`] renders synthetic test scenes with known geometry.

pub mod annotate;
pub mod capture;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod imaging;
pub mod interrupt;
pub mod inventory;
pub mod latency;
pub mod output;
pub mod params;
pub mod pipeline;
pub mod plate_track;
pub mod progress;
pub mod report;
pub mod resources;
pub mod runner;
pub mod scene;
pub mod stages;
pub mod subtitles;
pub mod synth;
pub mod temporal;
pub mod timeline;
pub mod video;

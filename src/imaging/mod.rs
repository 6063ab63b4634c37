//! Image helpers shared by the stages, below them: no stage type is known
//! here. Histograms and quantiles, grain, the frame border and black
//! bands, the isolated-pixel filter, connected components, and large
//! filters computed on a pyramid level.

pub mod border;
pub mod components;
pub mod edge_index;
pub mod filters;
pub mod grain;
pub mod histogram;
pub mod segments;

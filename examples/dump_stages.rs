//! Writes the intermediate images of one image's analysis, as the
//! pipeline ran them (downscaling and masks included), to look at what
//! each stage sees: `OUTDIR/frame_000000/<stage>.png`.
//!
//!     cargo run --example dump_stages -- IMAGE OUTDIR
//!
//! `rovvision guide --debug-stages DIR` does the same for every frame of
//! a video.

use anyhow::{Context, Result};
use opencv::imgcodecs;
use rovvision::params::Params;
use rovvision::pipeline::{Pipeline, StageImageDir};
use std::path::Path;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (input, out) = (
        args.first().context("IMAGE")?,
        args.get(1).context("OUTDIR")?,
    );
    let img = imgcodecs::imread_def(input)?;
    let pipeline = Pipeline::new(Params::default());
    let mut trace = StageImageDir::new(Path::new(out), 0);
    let a = pipeline.analyze_traced(&img, None, &mut trace)?;
    println!(
        "{} lines, {} labels, suggestion {}",
        a.lines.len(),
        a.labels.len(),
        a.suggestion.as_str()
    );
    Ok(())
}

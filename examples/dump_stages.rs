//! Writes the intermediate images of the line and label stages for one
//! image, to look at what each stage sees:
//!
//!     cargo run --example dump_stages -- IMAGE OUTDIR

use anyhow::{Context, Result};
use opencv::imgcodecs;
use rovvision::params::Params;
use rovvision::stages::{edges, interference, labels, preprocess};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (input, out) = (
        args.first().context("IMAGE")?,
        args.get(1).context("OUTDIR")?,
    );
    std::fs::create_dir_all(out)?;
    let img = preprocess::to_bgr8(&imgcodecs::imread_def(input)?)?;
    let pre = preprocess::preprocess(&img)?;
    let params = Params::default();
    let fp = params.for_frame(pre.width, pre.height);
    let mask = interference::interference_mask(&pre, &params, &fp)?;
    let em = edges::edge_map(&pre, &mask, &params, &fp)?;
    let keep = labels::overlay_mask(&pre, &params, &fp)?;
    let write =
        |name: &str, m: &opencv::core::Mat| imgcodecs::imwrite_def(&format!("{out}/{name}.png"), m);
    write("line_mask", &mask)?;
    write("edges", &em.edges)?;
    write("label_mask", &keep)?;
    Ok(())
}

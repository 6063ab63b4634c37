//! Writes the label stage's black-hat image of one image, scaled x4, to
//! see what the shadow model makes of it:
//!
//!     cargo run --example dump_labels -- IMAGE OUT.png
use anyhow::Context;
use opencv::core::{self, Mat};
use opencv::imgcodecs;
use opencv::prelude::*;
use rovvision::params::Params;
use rovvision::stages::{labels, preprocess};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (input, out) = (args.first().context("IMAGE")?, args.get(1).context("OUT")?);
    let img = preprocess::to_bgr8(&imgcodecs::imread_def(input)?)?;
    let pre = preprocess::preprocess(&img)?;
    let fp = Params::default().for_frame(pre.width, pre.height);
    let (_, black) = labels::shadow_model(&pre, &fp.labels, labels::Reading::GreyMinusV)?;
    let mut shown = Mat::default();
    black.convert_to(&mut shown, core::CV_8U, 4.0, 0.0)?;
    imgcodecs::imwrite_def(out, &shown)?;
    Ok(())
}

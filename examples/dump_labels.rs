//! Writes the label stage's black-hat image of one image, scaled x4, to
//! see what the shadow model makes of it:
//!
//!     cargo run --example dump_labels -- IMAGE OUT.png
use anyhow::Context;
use opencv::core::{self, Mat, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use rovvision::params::Params;
use rovvision::stages::preprocess;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (input, out) = (args.first().context("IMAGE")?, args.get(1).context("OUT")?);
    let img = preprocess::to_bgr8(&imgcodecs::imread_def(input)?)?;
    let pre = preprocess::preprocess(&img)?;
    let fp = Params::default().for_frame(pre.width, pre.height);
    let kernel = imgproc::get_structuring_element_def(
        imgproc::MORPH_RECT,
        Size::new(fp.label_close, fp.label_close),
    )?;
    let mut closed = Mat::default();
    imgproc::morphology_ex_def(&pre.gray, &mut closed, imgproc::MORPH_CLOSE, &kernel)?;
    let mut black = Mat::default();
    core::subtract_def(&closed, &pre.v, &mut black)?;
    let mut shown = Mat::default();
    black.convert_to(&mut shown, core::CV_8U, 4.0, 0.0)?;
    imgcodecs::imwrite_def(out, &shown)?;
    Ok(())
}

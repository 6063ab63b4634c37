//! Times the line-mask, edge and label stages on one image, 50 rounds each,
//! single-threaded, at the analysis height:
//!
//!     cargo run --release --example stage_costs -- IMAGE [ROWS]
use anyhow::Context;
use opencv::core::{self, Mat, Size};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use rovvision::params::Params;
use rovvision::stages::{edges, hough, interference, labels, preprocess};
use std::time::Instant;

fn time<T>(name: &str, mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<T> {
    let rounds = 50;
    let start = Instant::now();
    let mut out = None;
    for _ in 0..rounds {
        out = Some(f()?);
    }
    println!(
        "{name:<24} {:>7.3} ms",
        start.elapsed().as_secs_f64() * 1000.0 / rounds as f64
    );
    Ok(out.unwrap())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args.first().context("IMAGE")?;
    let rows: i32 = args.get(1).map_or(Ok(480), |s| s.parse())?;
    core::set_num_threads(1)?;
    let img = preprocess::to_bgr8(&imgcodecs::imread_def(input)?)?;
    let cols = (img.cols() as f64 * rows as f64 / img.rows() as f64).round() as i32;
    let mut small = Mat::default();
    imgproc::resize(
        &img,
        &mut small,
        Size::new(cols, rows),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    let params = Params::default();
    let fp = params.for_frame(cols as u32, rows as u32);
    let pre = time("preprocess", || preprocess::preprocess(&small))?;
    let keep = time("overlay mask", || labels::overlay_mask(&pre, &params, &fp))?;
    let mask = time("interference mask", || {
        interference::interference_mask(&pre, &params, &fp)
    })?;
    time("grain estimate", || edges::grain(&pre.gray))?;
    let em = time("edges", || edges::edge_map(&pre, &mask, &params, &fp))?;
    time("hough", || hough::hough_lines(&em.edges, &params, &fp))?;
    time("edge points", || em.points())?;
    time("labels", || {
        labels::detect_labels(&pre, &keep, &params, &fp)
    })?;
    Ok(())
}

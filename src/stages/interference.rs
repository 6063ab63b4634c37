//! Interference mask for line extraction (thesis "Removal of interfere
//! information"): yellow (S - H) plus white (V - S), thresholded, dilated,
//! with the frame border, inverted so 255 means "keep". Departure: a 3x3
//! median before the threshold, so isolated noise pixels mask nothing.

use super::preprocess::Preprocessed;
use crate::params::{FrameParams, Params};
use anyhow::Result;
use opencv::core::{self, Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// Paints a `border`-pixel frame of 255 into a single-channel mask.
pub fn paint_border(mask: &mut Mat, border: i32) -> Result<()> {
    if border <= 0 {
        return Ok(());
    }
    let (w, h) = (mask.cols(), mask.rows());
    let b = border.min(w).min(h);
    let white = Scalar::all(255.0);
    for r in [
        Rect::new(0, 0, w, b),
        Rect::new(0, h - b, w, b),
        Rect::new(0, 0, b, h),
        Rect::new(w - b, 0, b, h),
    ] {
        imgproc::rectangle(mask, r, white, imgproc::FILLED, imgproc::LINE_8, 0)?;
    }
    Ok(())
}

pub fn interference_mask(pre: &Preprocessed, params: &Params, fp: &FrameParams) -> Result<Mat> {
    let mut yellow = Mat::default();
    core::subtract_def(&pre.s, &pre.h, &mut yellow)?;
    let mut white = Mat::default();
    core::subtract_def(&pre.v, &pre.s, &mut white)?;
    let mut sum = Mat::default();
    core::add_def(&yellow, &white, &mut sum)?;
    // A 3x3 median first: without it every noise pixel above the threshold
    // blanks a whole dilation square, cutting real edges into pieces.
    let mut smooth = Mat::default();
    imgproc::median_blur(&sum, &mut smooth, 3)?;
    let mut labels = Mat::default();
    imgproc::threshold(
        &smooth,
        &mut labels,
        params.mask_threshold,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    let kernel = imgproc::get_structuring_element_def(
        imgproc::MORPH_RECT,
        Size::new(fp.mask_dilate, fp.mask_dilate),
    )?;
    let mut mask = Mat::default();
    imgproc::dilate(
        &labels,
        &mut mask,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    paint_border(&mut mask, fp.border)?;
    let mut keep = Mat::default();
    core::bitwise_not_def(&mask, &mut keep)?;
    Ok(keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::preprocess::preprocess;

    #[test]
    fn white_text_and_border_are_masked_water_is_kept() {
        // Blue-green water with a white blob at (100, 100).
        let mut img = Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap();
        imgproc::rectangle(
            &mut img,
            Rect::new(95, 95, 10, 10),
            Scalar::all(250.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let pre = preprocess(&img).unwrap();
        let params = Params::default();
        let fp = params.for_frame(640, 360);
        let keep = interference_mask(&pre, &params, &fp).unwrap();
        let at = |y: i32, x: i32| *keep.at_2d::<u8>(y, x).unwrap();
        assert_eq!(at(100, 100), 0, "white blob masked");
        assert_eq!(at(100, 100 + fp.mask_dilate / 2), 0, "dilated around it");
        assert_eq!(at(300, 500), 255, "water kept");
        assert_eq!(at(2, 300), 0, "border masked");
        assert_eq!(at(300, 637), 0, "border masked");
    }
}

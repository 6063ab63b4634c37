//! Interference mask for line extraction (thesis "Removal of interfere
//! information"): yellow (S - H) plus white (V - S), thresholded, dilated,
//! with the frame border, inverted so 255 means "keep". Departure: isolated
//! pixels above the threshold are dropped before dilating.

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

/// Keeps set pixels with at least two set 8-neighbours. Without this every
/// noise pixel above the threshold blanks a whole dilation square, cutting
/// real edges into pieces; a 1-px text stroke still has two neighbours.
pub fn drop_isolated_pixels(binary: &Mat) -> Result<Mat> {
    let mut ones = Mat::default();
    imgproc::threshold(binary, &mut ones, 0.0, 1.0, imgproc::THRESH_BINARY)?;
    let mut count = Mat::default();
    imgproc::box_filter(
        &ones,
        &mut count,
        -1,
        Size::new(3, 3),
        Point::new(-1, -1),
        false,
        core::BORDER_CONSTANT,
    )?;
    let mut dense = Mat::default();
    imgproc::threshold(&count, &mut dense, 2.5, 255.0, imgproc::THRESH_BINARY)?;
    let mut out = Mat::default();
    core::bitwise_and_def(&dense, binary, &mut out)?;
    Ok(out)
}

pub fn interference_mask(pre: &Preprocessed, params: &Params, fp: &FrameParams) -> Result<Mat> {
    let mut yellow = Mat::default();
    core::subtract_def(&pre.s, &pre.h, &mut yellow)?;
    let mut white = Mat::default();
    core::subtract_def(&pre.v, &pre.s, &mut white)?;
    let mut sum = Mat::default();
    core::add_def(&yellow, &white, &mut sum)?;
    let mut raw = Mat::default();
    imgproc::threshold(
        &sum,
        &mut raw,
        params.mask_threshold,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    let labels = drop_isolated_pixels(&raw)?;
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
    fn isolated_pixels_go_thin_strokes_stay() {
        let mut m =
            Mat::new_rows_cols_with_default(40, 40, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        *m.at_2d_mut::<u8>(5, 5).unwrap() = 255;
        *m.at_2d_mut::<u8>(20, 30).unwrap() = 255;
        *m.at_2d_mut::<u8>(20, 31).unwrap() = 255;
        imgproc::line(
            &mut m,
            Point::new(10, 30),
            Point::new(30, 30),
            Scalar::all(255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let out = drop_isolated_pixels(&m).unwrap();
        assert_eq!(*out.at_2d::<u8>(5, 5).unwrap(), 0);
        assert_eq!(*out.at_2d::<u8>(20, 30).unwrap(), 0);
        assert_eq!(*out.at_2d::<u8>(30, 20).unwrap(), 255);
        assert_eq!(
            core::count_non_zero(&out).unwrap(),
            19,
            "stroke minus its two end pixels"
        );
    }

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

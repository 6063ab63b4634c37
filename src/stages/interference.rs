//! Interference mask for line extraction (thesis "Removal of interfere
//! information"): yellow (S - H) plus white (V - S), thresholded, dilated,
//! with the frame border, inverted so 255 means "keep". Departures: isolated
//! pixels and small blobs (marine snow) are dropped before dilating.

use super::filters::{dilate_square, dilate_square_coarse};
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

/// Keeps only blobs that, joined by a `join`-px dilation, cover at least
/// `min_area` px: words of overlay text and label plates, not specks of
/// marine snow, each of which would otherwise blank a whole dilation square.
/// Returns the joined (dilated by `join`) mask of the kept blobs.
pub fn keep_large_blobs(binary: &Mat, join: i32, min_area: i32) -> Result<Mat> {
    let joined = dilate_square(binary, join)?;
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(
        &joined,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        core::CV_32S,
    )?;
    let keep: Vec<bool> = (0..n)
        .map(|i| {
            i > 0
                && stats
                    .at_2d::<i32>(i, imgproc::CC_STAT_AREA)
                    .map_or(false, |a| *a >= min_area)
        })
        .collect();
    let mut out = Mat::new_rows_cols_with_default(
        joined.rows(),
        joined.cols(),
        core::CV_8UC1,
        Scalar::all(0.0),
    )?;
    for y in 0..joined.rows() {
        let lab = labels.at_row::<i32>(y)?;
        let row = out.at_row_mut::<u8>(y)?;
        for (o, l) in row.iter_mut().zip(lab) {
            if keep[*l as usize] {
                *o = 255;
            }
        }
    }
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
    let (joined, rest) = if params.thesis_method {
        (raw, fp.mask_dilate)
    } else {
        let labels = drop_isolated_pixels(&raw)?;
        let join = fp.mask_join.min(fp.mask_dilate);
        // Rectangular dilations add: join + rest - 1 = the thesis's square.
        (
            keep_large_blobs(&labels, join, fp.mask_min_blob)?,
            fp.mask_dilate - join + 1,
        )
    };
    let mut mask = if params.thesis_method {
        dilate_square(&joined, rest)?
    } else {
        dilate_square_coarse(&joined, rest)?
    };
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
    fn snow_specks_go_text_words_stay() {
        let mut m =
            Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        imgproc::circle(
            &mut m,
            Point::new(50, 50),
            5,
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::put_text(
            &mut m,
            "DEPTH 12",
            Point::new(100, 150),
            imgproc::FONT_HERSHEY_SIMPLEX,
            1.0,
            Scalar::all(255.0),
            2,
            imgproc::LINE_8,
            false,
        )
        .unwrap();
        let kept = keep_large_blobs(&m, 15, 1600).unwrap();
        assert_eq!(*kept.at_2d::<u8>(50, 50).unwrap(), 0, "speck dropped");
        assert_eq!(*kept.at_2d::<u8>(140, 140).unwrap(), 255, "word kept");
    }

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
        // Blue-green water with a word-sized white blob around (100, 100).
        let mut img = Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap();
        imgproc::rectangle(
            &mut img,
            Rect::new(80, 94, 40, 12),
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

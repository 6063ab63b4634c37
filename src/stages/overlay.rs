//! Burned-in overlay text (date, depth, heading in the top and bottom
//! bands) and the frame border: masked for the label stage, and for the
//! line stages too (thin strokes of small text slip through the thesis
//! mask's blob filters, and a line of text is a long horizontal edge).

use super::preprocess::Preprocessed;
use crate::imaging::border::{paint_border, paint_border_beyond};
use crate::imaging::filters::dilate_square;
use crate::params::{Departure, Departures, OverlayParams, OverlaySizes};
use anyhow::Result;
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// A white top-hat of at least this many levels is a stroke: text stands
/// well out of the plate or water behind it; a white plate's flat face
/// does not.
const STROKE_TOPHAT: f64 = 40.0;

/// Thin near-white strokes (overlay text) in a part of the frame.
fn overlay_strokes(v: &Mat, s: &Mat, params: &OverlayParams, sizes: &OverlaySizes) -> Result<Mat> {
    let mut white = Mat::default();
    core::subtract_def(v, s, &mut white)?;
    let mut near_white = Mat::default();
    imgproc::threshold(
        &white,
        &mut near_white,
        // Anti-aliased strokes of small overlay text fall below the line
        // mask's 200; in the bands, any near-white stroke is taken as overlay.
        params.overlay_threshold,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    // Strokes, not areas: a white label plate near the top of the frame is
    // wide and flat, so its white top-hat is low; text strokes stand out.
    let stroke = imgproc::get_structuring_element_def(
        imgproc::MORPH_RECT,
        Size::new(sizes.stroke, sizes.stroke),
    )?;
    let mut tophat = Mat::default();
    imgproc::morphology_ex_def(v, &mut tophat, imgproc::MORPH_TOPHAT, &stroke)?;
    let mut thin = Mat::default();
    imgproc::threshold(
        &tophat,
        &mut thin,
        STROKE_TOPHAT,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    let mut text = Mat::default();
    core::bitwise_and_def(&near_white, &thin, &mut text)?;
    Ok(text)
}

/// 255 = keep: everything but white overlay text in the top and bottom
/// bands and the frame border.
pub fn overlay_mask(
    pre: &Preprocessed,
    params: &OverlayParams,
    sizes: &OverlaySizes,
    departures: Departures,
) -> Result<Mat> {
    let (w, h) = (pre.width as i32, pre.height as i32);
    // Real labels may be white too: only the bands where burned-in overlay
    // text sits are searched for it, and only they are computed (a quarter
    // of the frame).
    let band = ((params.overlay_band * h as f64).round() as i32).clamp(0, h);
    let bands = if band * 2 < h {
        vec![(0, band), (h - band, h)]
    } else {
        vec![(0, h)]
    };
    let mut text = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
    for (y0, y1) in bands {
        if y1 <= y0 {
            continue;
        }
        // Rows beyond the band give the top-hat its context.
        let pad = sizes.stroke;
        let (a, b) = ((y0 - pad).max(0), (y1 + pad).min(h));
        let roi = Rect::new(0, a, w, b - a);
        let strokes = overlay_strokes(
            &Mat::roi(&pre.v, roi)?.try_clone()?,
            &Mat::roi(&pre.s, roi)?.try_clone()?,
            params,
            sizes,
        )?;
        let inner = Rect::new(0, y0 - a, w, y1 - y0);
        let mut dst = Mat::roi_mut(&mut text, Rect::new(0, y0, w, y1 - y0))?;
        Mat::roi(&strokes, inner)?.copy_to(&mut dst)?;
    }
    let mut mask = dilate_square(&text, sizes.dilate)?;
    if departures.on(Departure::BlackBands) {
        paint_border_beyond(&mut mask, sizes.border, pre.black_bands()?)?;
    } else {
        paint_border(&mut mask, sizes.border)?;
    }
    let mut keep = Mat::default();
    core::bitwise_not_def(&mask, &mut keep)?;
    Ok(keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::stages::preprocess::preprocess;
    use opencv::core::Point;

    #[test]
    fn overlay_text_in_the_top_band_is_masked() {
        let mut img = Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(90.0, 70.0, 20.0, 0.0),
        )
        .unwrap();
        imgproc::put_text(
            &mut img,
            "DEPTH 123.4 m",
            Point::new(20, 30),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.8,
            Scalar::all(255.0),
            2,
            imgproc::LINE_8,
            false,
        )
        .unwrap();
        let pre = preprocess(&img).unwrap();
        let params = Params::default();
        let fp = params.for_frame(640, 360);
        let keep = overlay_mask(&pre, &params.overlay, &fp.overlay, params.departures).unwrap();
        assert_eq!(*keep.at_2d::<u8>(22, 60).unwrap(), 0, "the text is masked");
        assert_eq!(
            *keep.at_2d::<u8>(180, 320).unwrap(),
            255,
            "the middle is kept"
        );
        assert_eq!(
            *keep.at_2d::<u8>(180, 0).unwrap(),
            0,
            "the border is masked"
        );
    }
}

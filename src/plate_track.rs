//! A label plate followed from one frame of a video to the next by
//! normalised cross-correlation of its grey patch, with how sure the
//! match is.
//!
//! Used to carry the label stage's plates from a key frame to the next
//! few (see [`crate::runner`]): between frames 1/30 s apart a plate
//! slides with the view, and where it does not (a fast turn, a cut, a
//! flash, the plate leaving the view) the match is weak and the caller
//! finds the plates afresh. The patch, not the whole view, is matched:
//! marine snow, lamp fall-off and open water make a global shift of
//! the frame unreliable (phase correlation of a static close-up answered
//! shifts of 100-250 px), while a plate's text is a strong pattern of
//! its own.

use anyhow::Result;
use opencv::core::{self, Mat, Point, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// Patch height, px: plates are matched at this height whatever their
/// size in the frame, which bounds the cost of a match (about 0.1 ms)
/// and keeps the text's strokes a few px wide.
pub const PATCH_HEIGHT: f64 = 24.0;

/// How far a plate is looked for around where it was, in plate heights
/// (and at least [`MIN_REACH_PX`] frame px): a plate seen moving a plate
/// height in two frames is moving faster than the label stage's carry
/// should trust.
pub const REACH_HEIGHTS: f64 = 2.5;
pub const MIN_REACH_PX: f64 = 24.0;

/// Share of a patch's pixels, at each end of its grey levels, that are
/// clamped before matching, in the patch and in the region searched:
/// marine snow in front of a dim plate is 20 times the text's contrast
/// and would decide the correlation alone.
pub const CLAMP_SHARE: f64 = 0.05;

/// A plate's grey patch from the frame it was found in.
pub struct PlatePatch {
    patch: Mat,
    /// The grey levels the patch is clamped to (see [`CLAMP_SHARE`]).
    levels: (f64, f64),
    /// Patch px per frame px.
    scale: f64,
    /// Where the plate was, frame px.
    rect: Rect,
}

/// Grey of `frame` (BGR or grey, 8-bit) inside `r`, scaled by `scale`.
fn grey_patch(frame: &Mat, r: Rect, scale: f64) -> Result<Mat> {
    let roi = Mat::roi(frame, r)?;
    let grey = if roi.channels() == 3 {
        let mut g = Mat::default();
        imgproc::cvt_color_def(&roi, &mut g, imgproc::COLOR_BGR2GRAY)?;
        g
    } else {
        roi.try_clone()?
    };
    let size = Size::new(
        ((r.width as f64) * scale).round().max(1.0) as i32,
        ((r.height as f64) * scale).round().max(1.0) as i32,
    );
    let mut out = Mat::default();
    imgproc::resize(&grey, &mut out, size, 0.0, 0.0, imgproc::INTER_AREA)?;
    Ok(out)
}

/// The grey levels below and above which [`CLAMP_SHARE`] of `grey`'s
/// pixels lie.
fn clamp_levels(grey: &Mat) -> Result<(f64, f64)> {
    let hist = crate::imaging::histogram::histogram(grey)?;
    let n = grey.total() as u64;
    let at = |q: f64| crate::imaging::histogram::quantile_of(&hist, n, q);
    Ok((at(CLAMP_SHARE), at(1.0 - CLAMP_SHARE)))
}

/// `grey` clamped to `levels`.
fn clamped(grey: &Mat, (low, high): (f64, f64)) -> Result<Mat> {
    let mut capped = Mat::default();
    imgproc::threshold(grey, &mut capped, high, 255.0, imgproc::THRESH_TRUNC)?;
    Ok(core::max_mat_f64(&capped, low)?.to_mat()?)
}

/// The frame's rectangle, for clipping.
fn frame_rect(frame: &Mat) -> Rect {
    Rect::new(0, 0, frame.cols(), frame.rows())
}

impl PlatePatch {
    /// The patch of the plate at `r` (frame px) in `frame`; `None` for a
    /// box outside the frame or too small to match.
    pub fn of(frame: &Mat, r: Rect) -> Result<Option<PlatePatch>> {
        let r = r & frame_rect(frame);
        if r.width < 4 || r.height < 4 {
            return Ok(None);
        }
        let scale = (PATCH_HEIGHT / r.height as f64).min(1.0);
        let grey = grey_patch(frame, r, scale)?;
        let levels = clamp_levels(&grey)?;
        Ok(Some(PlatePatch {
            patch: clamped(&grey, levels)?,
            levels,
            scale,
            rect: r,
        }))
    }

    /// Where the plate is in `frame` (a box of its size, frame px) and the
    /// match's normalised cross-correlation (-1 to 1); `None` where the
    /// search region left the frame too far to hold the patch.
    pub fn find_in(&self, frame: &Mat) -> Result<Option<(Rect, f64)>> {
        let reach = (REACH_HEIGHTS * self.rect.height as f64)
            .max(MIN_REACH_PX)
            .round() as i32;
        let search = Rect::new(
            self.rect.x - reach,
            self.rect.y - reach,
            self.rect.width + 2 * reach,
            self.rect.height + 2 * reach,
        ) & frame_rect(frame);
        let region = clamped(&grey_patch(frame, search, self.scale)?, self.levels)?;
        if region.cols() < self.patch.cols() || region.rows() < self.patch.rows() {
            return Ok(None);
        }
        let mut scores = Mat::default();
        imgproc::match_template_def(&region, &self.patch, &mut scores, imgproc::TM_CCOEFF_NORMED)?;
        let mut best = 0.0;
        let mut at = Point::default();
        core::min_max_loc(
            &scores,
            None,
            Some(&mut best),
            None,
            Some(&mut at),
            &core::no_array(),
        )?;
        let x = search.x + ((at.x as f64) / self.scale).round() as i32;
        let y = search.y + ((at.y as f64) / self.scale).round() as i32;
        let found = Rect::new(x, y, self.rect.width, self.rect.height) & frame_rect(frame);
        Ok(Some((found, if best.is_finite() { best } else { -1.0 })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    /// A grey frame with a light plate carrying dark strokes at `(x, y)`.
    fn frame_with_plate(x: i32, y: i32) -> Mat {
        let mut m =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC3, Scalar::all(60.0)).unwrap();
        imgproc::rectangle(
            &mut m,
            Rect::new(x, y, 120, 40),
            Scalar::all(200.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        for (i, h) in [30, 18, 30, 24].iter().enumerate() {
            let r = Rect::new(x + 12 + 26 * i as i32, y + 5, 8, *h);
            imgproc::rectangle(&mut m, r, Scalar::all(30.0), -1, imgproc::LINE_8, 0).unwrap();
        }
        m
    }

    #[test]
    fn a_plate_that_slid_is_found_where_it_went() {
        let key = frame_with_plate(200, 150);
        let patch = PlatePatch::of(&key, Rect::new(200, 150, 120, 40))
            .unwrap()
            .unwrap();
        let (r, score) = patch.find_in(&frame_with_plate(217, 141)).unwrap().unwrap();
        assert!((r.x - 217).abs() <= 2 && (r.y - 141).abs() <= 2, "{r:?}");
        assert!(score > 0.9, "{score}");
    }

    #[test]
    fn a_plate_gone_from_view_matches_weakly() {
        let key = frame_with_plate(200, 150);
        let patch = PlatePatch::of(&key, Rect::new(200, 150, 120, 40))
            .unwrap()
            .unwrap();
        let empty =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC3, Scalar::all(60.0)).unwrap();
        let (_, score) = patch.find_in(&empty).unwrap().unwrap();
        assert!(score < 0.5, "{score}");
    }

    #[test]
    fn a_box_outside_the_frame_has_no_patch() {
        let key = frame_with_plate(200, 150);
        assert!(PlatePatch::of(&key, Rect::new(700, 10, 50, 20))
            .unwrap()
            .is_none());
    }
}

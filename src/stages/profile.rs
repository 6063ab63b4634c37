//! Cross-section of a refined line in the grey image: is it a step between
//! two surfaces (an edge of the module's top, a beam against the seabed) or
//! a thin ridge or groove with the same surface on both sides (a cable, a
//! pipe, a crack, a seam in the seabed)?
//!
//! Canny marks both kinds, and Hough cannot tell them apart; the thesis
//! takes either as a structure line. Only a step bounds a surface.

use super::refine::Segment;
use anyhow::Result;
use opencv::core::Mat;
use opencv::prelude::*;

/// Mean grey levels across a line, averaged along its segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeProfile {
    /// Mean of the band on the normal's negative side.
    pub below: f64,
    /// Mean of the band on the line (within `core` px).
    pub centre: f64,
    /// Mean of the band on the normal's positive side.
    pub above: f64,
    /// How far the mean cross-section within `near` px of the line leaves
    /// the range between the two sides' means, at its extreme (0 when it
    /// stays within). Canny puts the edges of a thin line on its flanks,
    /// a blur width from its crest, and the refined line follows one of
    /// them: the centre band then misses the crest, which this finds.
    pub excursion: f64,
    /// Samples taken on each side.
    pub samples: usize,
}

impl EdgeProfile {
    /// Grey-level difference between the two sides.
    pub fn step(&self) -> f64 {
        (self.above - self.below).abs()
    }

    /// How far the line itself stands out from the mean of its sides.
    pub fn ridge(&self) -> f64 {
        (self.centre - 0.5 * (self.above + self.below)).abs()
    }

    /// A thin line on one surface rather than the border of two: its
    /// centre departs from both sides by more than the sides differ, or
    /// (departure 44) its crest beside the line stands beyond both sides
    /// by more than that. A step's cross-section runs from one side's
    /// level to the other's and leaves that range only by its ringing.
    pub fn is_ridge(&self) -> bool {
        self.samples > 0 && (self.ridge() > self.step() || self.excursion > self.step())
    }

    /// The border of two surfaces: not a ridge, and the sides differ by at
    /// least [`MIN_STEP`] grey levels.
    pub fn is_surface_edge(&self) -> bool {
        self.samples > 0 && !self.is_ridge() && self.step() >= MIN_STEP
    }
}

/// Least brightness step, grey levels, between the two sides of a surface
/// edge: the module's reference edges measured 3.9 to 100 on the rendered
/// sets, lines along faint seabed grooves 0.4 to 1.0.
pub const MIN_STEP: f64 = 2.5;

/// The cross-section of a candidate edge: its core band, and the near and
/// far distances its sides are sampled between (px).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileWidths {
    pub core: f64,
    pub near: f64,
    pub far: f64,
}

/// Samples the grey image along `segment` every pixel: a band within
/// `core` px of the line and two bands `near..far` px away on either side.
pub fn edge_profile(
    grey: &Mat,
    segment: &Segment,
    core: f64,
    near: f64,
    far: f64,
) -> Result<EdgeProfile> {
    let (w, h) = (grey.cols(), grey.rows());
    let (dx, dy) = (
        segment.end.x - segment.start.x,
        segment.end.y - segment.start.y,
    );
    let length = dx.hypot(dy);
    let mut profile = EdgeProfile {
        below: 0.0,
        centre: 0.0,
        above: 0.0,
        excursion: 0.0,
        samples: 0,
    };
    if length < 1.0 || w == 0 || h == 0 {
        return Ok(profile);
    }
    let (ux, uy) = (dx / length, dy / length);
    // The unit normal: perpendicular to the direction of the segment.
    let (nx, ny) = (-uy, ux);
    let data = grey.data_bytes()?;
    let stride = grey.mat_step().first().copied().unwrap_or(0);
    let at = |x: f64, y: f64| -> Option<f64> {
        let (xi, yi) = (x.round() as i32, y.round() as i32);
        if xi < 0 || yi < 0 || xi >= w || yi >= h {
            return None;
        }
        data.get(yi as usize * stride + xi as usize)
            .map(|v| *v as f64)
    };
    let steps = length.floor() as usize;
    // Whole-pixel offsets inside the near band, for the cross-section.
    let reach = near.floor().max(0.0) as i32;
    let offsets = (2 * reach + 1) as usize;
    let mut section = vec![0.0; offsets];
    // Mean of the samples at offsets a..=b along the normal from (px, py).
    let band = |px: f64, py: f64, a: f64, b: f64| -> Option<f64> {
        let n = (b - a).ceil().max(1.0) as usize;
        let (mut sum, mut count) = (0.0, 0usize);
        for i in 0..=n {
            let o = a + (b - a) * i as f64 / n as f64;
            if let Some(v) = at(px + nx * o, py + ny * o) {
                sum += v;
                count += 1;
            }
        }
        (count > 0).then(|| sum / count as f64)
    };
    let (mut sb, mut sc, mut sa) = (0.0, 0.0, 0.0);
    let mut nb = 0usize;
    for i in 0..=steps {
        let t = i as f64;
        let (px, py) = (segment.start.x + ux * t, segment.start.y + uy * t);
        // Only positions where all three bands are inside the frame count,
        // so the means compare like with like.
        let (Some(below), Some(above), Some(centre)) = (
            band(px, py, -far, -near),
            band(px, py, near, far),
            band(px, py, -core, core),
        ) else {
            continue;
        };
        // Between the two side bands, so inside the frame where they are.
        for (acc, o) in section.iter_mut().zip(-reach..=reach) {
            *acc += at(px + nx * o as f64, py + ny * o as f64).unwrap_or(0.0);
        }
        sb += below;
        sa += above;
        sc += centre;
        nb += 1;
    }
    if nb == 0 {
        return Ok(profile);
    }
    profile.below = sb / nb as f64;
    profile.above = sa / nb as f64;
    profile.centre = sc / nb as f64;
    profile.samples = nb;
    let (low, high) = (
        profile.below.min(profile.above),
        profile.below.max(profile.above),
    );
    profile.excursion = section
        .iter()
        .map(|v| v / nb as f64)
        .map(|v| (v - high).max(low - v).max(0.0))
        .fold(0.0, f64::max);
    Ok(profile)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Line, Point};
    use opencv::core::{self, Point as CvPoint, Rect, Scalar};
    use opencv::imgproc;

    fn segment(y: f64, w: f64) -> Segment {
        Segment {
            line: Line::through(Point::new(10.0, y), Point::new(w - 10.0, y)),
            start: Point::new(10.0, y),
            end: Point::new(w - 10.0, y),
            support: 100,
        }
    }

    #[test]
    fn a_step_is_not_a_ridge_a_groove_is() {
        let mut img =
            Mat::new_rows_cols_with_default(100, 200, core::CV_8UC1, Scalar::all(40.0)).unwrap();
        // A bright surface below y = 50.
        imgproc::rectangle(
            &mut img,
            Rect::new(0, 50, 200, 50),
            Scalar::all(120.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let step = edge_profile(&img, &segment(50.0, 200.0), 1.0, 4.0, 10.0).unwrap();
        assert!(step.step() > 70.0 && !step.is_ridge(), "{step:?}");

        // A 3-px dark groove on a uniform surface at y = 25.
        imgproc::line(
            &mut img,
            CvPoint::new(0, 25),
            CvPoint::new(199, 25),
            Scalar::all(20.0),
            3,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let groove = edge_profile(&img, &segment(25.0, 200.0), 1.0, 4.0, 10.0).unwrap();
        assert!(groove.is_ridge(), "{groove:?}");
        assert!(groove.step() < 1.0 && groove.ridge() > 15.0, "{groove:?}");
    }

    /// A 3-px bright line on a gently shaded surface, seen along a line
    /// 2 px beside its crest (where Canny puts the flank's edge after the
    /// blur): its centre band misses the crest and the shading makes a
    /// step, but the crest stands beyond both sides (real pool frame
    /// 1500.jpg: a rope taken as the reference edge). A blurred step with
    /// a little ringing stays a surface edge.
    #[test]
    fn a_thin_line_seen_from_its_flank_is_a_ridge_a_ringing_step_is_not() {
        let (w, h) = (200, 60);
        let mut img =
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for y in 0..h {
            // 0.5 levels of shading per row, and the line at rows 29-31.
            let base = 100.0 + 0.5 * y as f64;
            let v = if (29..=31).contains(&y) {
                base + 16.0
            } else {
                base
            };
            for x in 0..w {
                *img.at_2d_mut::<u8>(y, x).unwrap() = v.round() as u8;
            }
        }
        let flank = edge_profile(&img, &segment(28.0, w as f64), 0.75, 3.0, 7.5).unwrap();
        assert!(
            flank.ridge() < flank.step(),
            "the old test alone passes it: {flank:?}"
        );
        assert!(
            flank.excursion > flank.step() && flank.is_ridge(),
            "{flank:?}"
        );

        for y in 0..h {
            // A step of 60 levels over 4 rows with 10% overshoot each side.
            let v = match y {
                ..=27 => 80.0,
                28 => 74.0,
                29 => 95.0,
                30 => 125.0,
                31 => 146.0,
                _ => 140.0,
            };
            for x in 0..w {
                *img.at_2d_mut::<u8>(y, x).unwrap() = v as u8;
            }
        }
        let step = edge_profile(&img, &segment(29.5, w as f64), 0.75, 3.0, 7.5).unwrap();
        assert!(step.excursion > 0.0 && !step.is_ridge(), "{step:?}");
        assert!(step.is_surface_edge(), "{step:?}");
    }

    #[test]
    fn a_segment_outside_the_frame_has_no_samples() {
        let img =
            Mat::new_rows_cols_with_default(50, 50, core::CV_8UC1, Scalar::all(40.0)).unwrap();
        let p = edge_profile(&img, &segment(500.0, 50.0), 1.0, 4.0, 10.0).unwrap();
        assert_eq!(p.samples, 0);
        assert!(!p.is_ridge());
    }
}

//! Standard Hough lines (thesis: 1 px, 1 degree, 60 votes), normalised.

use crate::geometry::Line;
use crate::params::{LineParams, LineSizes};
use anyhow::Result;
use opencv::core::{Mat, Vec3f, Vector};
use opencv::imgproc;

/// A Hough line with its accumulator votes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VotedLine {
    pub line: Line,
    pub votes: f64,
}

/// Lines strongest first, at most `params.hough_max_lines`.
pub fn hough_lines(edges: &Mat, params: &LineParams, sizes: &LineSizes) -> Result<Vec<VotedLine>> {
    // A 3-channel output makes OpenCV return each line's votes too.
    let mut raw: Vector<Vec3f> = Vector::new();
    imgproc::hough_lines_def(
        edges,
        &mut raw,
        params.hough_rho_px,
        params.hough_theta_deg.to_radians(),
        sizes.hough_votes,
    )?;
    let mut lines: Vec<VotedLine> = raw
        .iter()
        .filter(|v| v[0].is_finite() && v[1].is_finite())
        .map(|v| VotedLine {
            line: Line::new(v[0] as f64, v[1] as f64),
            votes: v[2] as f64,
        })
        .collect();
    lines.sort_by(|a, b| b.votes.total_cmp(&a.votes));
    lines.truncate(params.hough_max_lines);
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{self, Point, Scalar};

    #[test]
    fn line_at_known_angle_is_found() {
        let mut img =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        // 30 degrees above the x axis, rising to the right.
        let (x0, y0) = (100.0f64, 300.0f64);
        let a = 30f64.to_radians();
        let p2 = (x0 + 400.0 * a.cos(), y0 - 400.0 * a.sin());
        imgproc::line(
            &mut img,
            Point::new(x0 as i32, y0 as i32),
            Point::new(p2.0 as i32, p2.1 as i32),
            Scalar::all(255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let params = crate::params::Params::default();
        let fp = params.for_frame(640, 360).lines;
        let lines = hough_lines(&img, &params.lines, &fp).unwrap();
        assert!(!lines.is_empty());
        let best = lines[0];
        assert!(best.line.rho >= 0.0);
        assert!(
            (best.line.image_angle_deg() - 30.0).abs() <= 1.0,
            "{}",
            best.line.image_angle_deg()
        );
        assert!(best.votes >= fp.hough_votes as f64);
        assert!(hough_lines(
            &Mat::new_rows_cols_with_default(50, 50, core::CV_8UC1, Scalar::all(0.0)).unwrap(),
            &params.lines,
            &fp
        )
        .unwrap()
        .is_empty());
    }
}

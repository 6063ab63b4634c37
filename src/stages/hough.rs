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

/// Lines strongest first, at most `params.hough_max_lines`, and beyond
/// them steep lines until `sizes.hough_min_steep` steep lines are kept
/// (departure 53, `steep-lines`: a textured water surface or seabed gives
/// hundreds of level lines stronger than a post or a module's side edge,
/// which the cap then dropped; TRANSDEC gate posts with a near-vertical
/// line, half A 86.9 -> 90.9%).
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
    Ok(keep_strongest(
        lines,
        params.hough_max_lines,
        sizes.hough_min_steep,
    ))
}

/// Whether a line is steep: its normal within 45 degrees of the x axis
/// (the classes 4-6 of the classification, which comes later).
fn steep(l: &VotedLine) -> bool {
    l.line.theta.cos().abs() > std::f64::consts::FRAC_1_SQRT_2
}

/// The strongest `max` of `lines` (sorted strongest first), and beyond
/// them the next steep lines until `steep_min` steep lines are kept:
/// the list stays sorted.
fn keep_strongest(mut lines: Vec<VotedLine>, max: usize, steep_min: usize) -> Vec<VotedLine> {
    if lines.len() <= max {
        return lines;
    }
    let rest = lines.split_off(max);
    let mut count = lines.iter().filter(|l| steep(l)).count();
    for l in rest {
        if count >= steep_min {
            break;
        }
        if steep(&l) {
            lines.push(l);
            count += 1;
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steep_lines_beyond_the_cap_are_kept_to_their_own_minimum() {
        let level = |votes: f64| VotedLine {
            line: Line::new(100.0, 1.5),
            votes,
        };
        let steep_line = |votes: f64| VotedLine {
            line: Line::new(100.0, 0.1),
            votes,
        };
        // Five strong level lines, then two steep ones and a level one.
        let mut lines: Vec<VotedLine> = (0..5).map(|i| level(100.0 - i as f64)).collect();
        lines.extend([steep_line(50.0), level(45.0), steep_line(40.0)]);
        let cut = keep_strongest(lines.clone(), 4, 0);
        assert_eq!(cut, lines[..4].to_vec());
        let kept = keep_strongest(lines.clone(), 4, 1);
        assert_eq!(kept.len(), 5);
        assert_eq!(kept[4], lines[5]);
        // Steep lines already within the cap count to the minimum.
        let mut inside = lines.clone();
        inside[2] = steep_line(98.0);
        assert_eq!(keep_strongest(inside, 4, 1).len(), 4);
        assert_eq!(keep_strongest(lines.clone(), 4, 5).len(), 6);
        // Fewer lines than the cap: all of them.
        assert_eq!(keep_strongest(lines.clone(), 20, 5), lines);
    }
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

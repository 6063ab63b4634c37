//! Vanishing point of the near-vertical structure lines (SPEC section 4).

use crate::geometry::{Line, Point};

/// Least-squares intersection: the point minimising the sum of squared
/// distances to the lines. `None` for fewer than two lines or when they
/// are (nearly) parallel, so the point would be at infinity.
pub fn least_squares_intersection<'a>(lines: impl IntoIterator<Item = &'a Line>) -> Option<Point> {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut n = 0;
    for l in lines {
        let (c, s) = l.normal();
        a11 += c * c;
        a12 += c * s;
        a22 += s * s;
        b1 += c * l.rho;
        b2 += s * l.rho;
        n += 1;
    }
    if n < 2 {
        return None;
    }
    let det = a11 * a22 - a12 * a12;
    // det / trace^2 is 0 for parallel normals and 1/4 for perpendicular
    // ones: below 1e-6 the lines differ by less than about 0.1 degree.
    let trace = a11 + a22;
    if det <= 1e-6 * trace * trace {
        return None;
    }
    let p = Point::new((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
    p.is_finite().then_some(p)
}

/// A structure line with its visible extent, for the robust estimate.
#[derive(Clone, Copy, Debug)]
pub struct AnchoredLine {
    pub line: Line,
    /// A point on the visible segment (its midpoint).
    pub anchor: Point,
    /// Visible length, px: longer lines count for more.
    pub weight: f64,
}

/// Angle (rad) between a line and the ray from its anchor to `p`.
fn disagreement(l: &AnchoredLine, p: Point) -> f64 {
    let (dx, dy) = l.line.direction();
    let (vx, vy) = (p.x - l.anchor.x, p.y - l.anchor.y);
    let n = vx.hypot(vy);
    if n < 1e-9 {
        return 0.0;
    }
    ((dx * vy - dy * vx) / n).abs().min(1.0).asin()
}

/// Robust vanishing point: every pairwise intersection is a hypothesis,
/// scored by the length of the lines that point at it within `tol_rad`;
/// the best is refined by least squares over its inliers. Near-vertical
/// classes also hold receding top edges, clutter and texture that meet
/// elsewhere, so a plain least-squares point of all of them is not the
/// vertical one. Among near-equal hypotheses the one whose lines are
/// closest to vertical in the image wins. Departure from SPEC's plain
/// least squares, which is the special case of all lines agreeing.
/// `horizon`: the camera's horizon row and a band around it to reject.
pub fn robust_intersection(
    lines: &[AnchoredLine],
    tol_rad: f64,
    horizon: Option<(f64, f64)>,
) -> Option<Point> {
    if lines.len() < 2 {
        return None;
    }
    let on_horizon = |p: Point| horizon.is_some_and(|(row, band)| (p.y - row).abs() < band);
    let mut hypotheses: Vec<(f64, f64, Vec<usize>)> = Vec::new();
    for i in 0..lines.len() {
        for j in i + 1..lines.len() {
            let Some(p) = least_squares_intersection([&lines[i].line, &lines[j].line]) else {
                continue;
            };
            // A point on the horizon row is where horizontal edges (the
            // receding sides of the top surface) meet, never verticals.
            if on_horizon(p) {
                continue;
            }
            let inliers: Vec<usize> = (0..lines.len())
                .filter(|k| disagreement(&lines[*k], p) <= tol_rad)
                .collect();
            // Lines near the image vertical count most: classes 4-6 reach 45
            // degrees, where perspective lines of horizontal structure live.
            let score: f64 = inliers
                .iter()
                .map(|k| {
                    let o = lines[*k].line.orientation();
                    lines[*k].weight * (2.0 * o.min(std::f64::consts::PI - o)).cos().max(0.0)
                })
                .sum();
            // Mean tilt from the image vertical (orientation 0 or pi).
            let tilt: f64 = inliers
                .iter()
                .map(|k| {
                    let o = lines[*k].line.orientation();
                    o.min(std::f64::consts::PI - o)
                })
                .sum::<f64>()
                / inliers.len().max(1) as f64;
            if inliers.len() >= 2 {
                hypotheses.push((score, tilt, inliers));
            }
        }
    }
    hypotheses.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top = hypotheses.first()?.0;
    // Near-equal scores: the more vertical family first.
    let mut ranked: Vec<&(f64, f64, Vec<usize>)> =
        hypotheses.iter().filter(|h| h.0 >= 0.9 * top).collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
    ranked.extend(hypotheses.iter().filter(|h| h.0 < 0.9 * top));
    ranked
        .into_iter()
        .filter_map(|(_, _, inliers)| {
            weighted_intersection(inliers.iter().map(|k| (&lines[*k].line, lines[*k].weight)))
        })
        .find(|p| !on_horizon(*p))
}

/// Least-squares intersection with a weight per line.
fn weighted_intersection<'a>(lines: impl IntoIterator<Item = (&'a Line, f64)>) -> Option<Point> {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut n = 0;
    for (l, w) in lines {
        let (c, s) = l.normal();
        a11 += w * c * c;
        a12 += w * c * s;
        a22 += w * s * s;
        b1 += w * c * l.rho;
        b2 += w * s * l.rho;
        n += 1;
    }
    let det = a11 * a22 - a12 * a12;
    let trace = a11 + a22;
    if n < 2 || det <= 1e-6 * trace * trace {
        return None;
    }
    let p = Point::new((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
    p.is_finite().then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_through_a_point_meet_there() {
        let vp = Point::new(640.0, 1160.0);
        let lines: Vec<Line> = [100.0, 400.0, 900.0, 1200.0]
            .iter()
            .map(|x| Line::through(Point::new(*x, 0.0), vp))
            .collect();
        let p = least_squares_intersection(&lines).unwrap();
        assert!((p.x - vp.x).abs() < 1e-6 && (p.y - vp.y).abs() < 1e-6);
    }

    #[test]
    fn robust_point_ignores_lines_meeting_elsewhere() {
        let vp = Point::new(640.0, 1400.0);
        let other = Point::new(700.0, -900.0);
        let mk = |x: f64, to: Point, y0: f64| {
            let line = Line::through(Point::new(x, y0), to);
            AnchoredLine {
                line,
                anchor: Point::new(x, y0),
                weight: 300.0,
            }
        };
        let mut lines: Vec<AnchoredLine> = [200.0, 450.0, 900.0]
            .iter()
            .map(|x| mk(*x, vp, 500.0))
            .collect();
        lines.extend([100.0, 1100.0].iter().map(|x| mk(*x, other, 200.0)));
        let p = robust_intersection(&lines, 0.01, None).unwrap();
        assert!(
            (p.x - vp.x).abs() < 1.0 && (p.y - vp.y).abs() < 1.0,
            "{p:?}"
        );
        // The plain least-squares point of all five is far from both.
        let all: Vec<Line> = lines.iter().map(|l| l.line).collect();
        let q = least_squares_intersection(&all).unwrap();
        assert!((q.y - vp.y).abs() > 100.0);
        assert!(robust_intersection(&lines[..1], 0.01, None).is_none());
        // With the horizon row at the other point's height, that point cannot win.
        assert!(robust_intersection(&lines, 0.01, Some((-900.0, 50.0))).is_some());
    }

    #[test]
    fn one_line_or_parallel_lines_give_none() {
        let a = Line::new(100.0, 0.0);
        let b = Line::new(300.0, 0.0);
        assert!(least_squares_intersection([&a]).is_none());
        assert!(least_squares_intersection([&a, &b]).is_none());
    }
}

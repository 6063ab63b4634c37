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
    fn one_line_or_parallel_lines_give_none() {
        let a = Line::new(100.0, 0.0);
        let b = Line::new(300.0, 0.0);
        assert!(least_squares_intersection([&a]).is_none());
        assert!(least_squares_intersection([&a, &b]).is_none());
    }
}

//! Line refinement: fits each merged Hough line to the edge pixels that
//! support it and finds the visible segment.
//!
//! Hough quantises theta to 1 degree, which the camera model turns into
//! about 2 degrees of yaw; a total-least-squares fit over the supporting
//! edge pixels recovers sub-degree accuracy. The segment's ends are also
//! what the lateral target (docs/format.md section 4) needs: the midpoint of the
//! reference edge, not of an infinite line.

use crate::geometry::{orientation_difference, Line, Point};
use crate::imaging::edge_index::EdgeIndex;

/// A line with the extent of its longest run of supporting edge pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub line: Line,
    pub start: Point,
    pub end: Point,
    /// Edge pixels in the run (0 when the line was not refined).
    pub support: usize,
}

impl Segment {
    pub fn midpoint(&self) -> Point {
        self.start.midpoint(self.end)
    }

    pub fn length(&self) -> f64 {
        (self.end.x - self.start.x).hypot(self.end.y - self.start.y)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct RefineConfig {
    /// Pixels farther than this from the line do not support it.
    pub tolerance_px: f64,
    /// A gap longer than this along the line ends a run.
    pub max_gap_px: f64,
    /// Fewer supporting pixels than this: keep the Hough line.
    pub min_support: usize,
    /// A fit that turns the line by more than this is rejected.
    pub max_turn_rad: f64,
}

/// Total-least-squares line through points, if they are not degenerate.
fn fit_line(points: &[Point]) -> Option<Line> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.x, a.1 + p.y));
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x - mx, p.y - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // Direction of largest spread; the normal is perpendicular to it.
    let dir = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    if !(sxx + syy).is_finite() || sxx + syy < 1e-9 {
        return None;
    }
    let theta = dir + std::f64::consts::FRAC_PI_2;
    let (s, c) = theta.sin_cos();
    Some(Line::new(mx * c + my * s, theta))
}

/// Length of the part of the gap between `t0` and `t1` along `line` that
/// was observed (not masked), sampled every 2 px.
fn observed_gap(line: &Line, t0: f64, t1: f64, observed: &dyn Fn(Point) -> bool) -> f64 {
    let step = 2.0;
    let n = ((t1 - t0) / step).floor() as usize;
    (1..n)
        .filter(|i| observed(line.point_at(t0 + *i as f64 * step)))
        .count() as f64
        * step
}

/// Pixels within `tol` of `line`, sorted along it, and the longest run.
/// A run breaks at a gap only where the gap was observed: an edge hidden
/// behind the mask is not evidence that it ends.
fn longest_run(
    line: &Line,
    edges: &[Point],
    cfg: &RefineConfig,
    tol: f64,
    observed: &dyn Fn(Point) -> bool,
) -> Vec<Point> {
    // The normal once per line, not per pixel: this loop sees every edge
    // pixel near every merged line.
    let (c, s) = line.normal();
    let mut near: Vec<(f64, Point)> = edges
        .iter()
        .filter(|p| (p.x * c + p.y * s - line.rho).abs() <= tol)
        .map(|p| (p.y * c - p.x * s, *p))
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut best, mut best_len) = ((0, 0), 0);
    let mut start = 0;
    for i in 0..near.len() {
        if i > 0
            && near[i].0 - near[i - 1].0 > cfg.max_gap_px
            && observed_gap(line, near[i - 1].0, near[i].0, observed) > cfg.max_gap_px
        {
            start = i;
        }
        if i + 1 - start > best_len {
            best_len = i + 1 - start;
            best = (start, i + 1);
        }
    }
    near[best.0..best.1].iter().map(|e| e.1).collect()
}

/// Refines one line; falls back to the line clipped to the image.
/// `observed` says whether a pixel was visible to the edge detector.
pub fn refine(
    line: &Line,
    edges: &EdgeIndex,
    cfg: &RefineConfig,
    width: f64,
    height: f64,
    observed: &dyn Fn(Point) -> bool,
) -> Segment {
    let fallback = || {
        let (a, b) = line
            .clip(width, height)
            .unwrap_or((line.foot(), line.foot()));
        Segment {
            line: *line,
            start: a,
            end: b,
            support: 0,
        }
    };
    // Wide first (Hough's line can be a few px off at the ends), then
    // tighter: each fit reaches further along the edge than the last.
    let mut current = *line;
    let mut run = Vec::new();
    // A 2-degree turn moves the line by up to ~35 px per 1000 px of
    // length; the band also covers that, so the subset loses nothing the
    // passes would have used on frames up to ~2000 px.
    let band = cfg.tolerance_px * 4.0 + width.hypot(height) * cfg.max_turn_rad.tan();
    // The edge pixels any pass can use: the fits stay within a few pixels
    // of the run they were fitted to.
    let edges = &edges.near_line(line, band)[..];
    for tol in [
        cfg.tolerance_px * 2.0,
        cfg.tolerance_px * 1.5,
        cfg.tolerance_px,
        cfg.tolerance_px,
    ] {
        run = longest_run(&current, edges, cfg, tol, observed);
        if run.len() < cfg.min_support {
            return fallback();
        }
        match fit_line(&run) {
            Some(fit)
                if orientation_difference(fit.orientation(), line.orientation())
                    <= cfg.max_turn_rad =>
            {
                // Keep the input's orientation of the normal (same side of origin).
                current = fit;
            }
            _ => return fallback(),
        }
    }
    let ts = run.iter().map(|p| current.along(*p));
    let (t0, t1) = ts.fold((f64::INFINITY, f64::NEG_INFINITY), |a, t| {
        (a.0.min(t), a.1.max(t))
    });
    Segment {
        line: current,
        start: current.point_at(t0),
        end: current.point_at(t1),
        support: run.len(),
    }
}

/// Segments that are not the same edge found twice: strongest first, a
/// segment is dropped where a kept one lies within `max_angle_rad` of its
/// direction and within `max_offset_px` of its midpoint. Neighbouring Hough
/// lines of one edge refine onto it to within a fraction of Hough's 1
/// degree and 1 px bins.
pub fn distinct(
    mut segments: Vec<Segment>,
    max_angle_rad: f64,
    max_offset_px: f64,
) -> Vec<Segment> {
    segments.sort_by_key(|s| std::cmp::Reverse(s.support));
    let mut kept: Vec<Segment> = Vec::new();
    for s in segments {
        let m = s.midpoint();
        let duplicate = kept.iter().any(|k| {
            orientation_difference(k.line.orientation(), s.line.orientation()) < max_angle_rad
                && k.line.signed_distance(m).abs() < max_offset_px
        });
        if !duplicate {
            kept.push(s);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    const CFG: RefineConfig = RefineConfig {
        tolerance_px: 2.0,
        max_gap_px: 25.0,
        min_support: 20,
        max_turn_rad: 0.1,
    };

    #[test]
    fn distinct_drops_the_same_edge_found_twice_and_keeps_neighbours() {
        let seg = |a: (f64, f64), b: (f64, f64), support: usize| {
            let (a, b) = (Point::new(a.0, a.1), Point::new(b.0, b.1));
            Segment {
                line: Line::through(a, b),
                start: a,
                end: b,
                support,
            }
        };
        let strong = seg((100.0, 0.0), (110.0, 400.0), 300);
        // The same edge, 0.1 deg and half a pixel off: a duplicate.
        let twin = seg((100.5, 0.0), (111.2, 400.0), 200);
        // A parallel edge 6 px away and one 3 deg off through the same
        // midpoint: other edges.
        let beside = seg((106.0, 0.0), (116.0, 400.0), 250);
        let turned = seg((115.5, 0.0), (94.5, 400.0), 100);
        let kept = distinct(vec![twin, beside, strong, turned], 0.5f64.to_radians(), 2.0);
        assert_eq!(kept, vec![strong, beside, turned]);
    }

    #[test]
    fn fit_recovers_exact_angle_from_quantised_hough_line() {
        let truth = Line::through(Point::new(101.0, 132.0), Point::new(869.0, 69.0));
        let edges: Vec<Point> = (101..=869)
            .map(|x| {
                let x = x as f64;
                let y = 132.0 + (x - 101.0) * (69.0 - 132.0) / 768.0;
                Point::new(x, y.round())
            })
            .collect();
        // Hough's 1-degree bins put the line near theta = 85 deg.
        let hough = Line::new(truth.rho + 1.0, 85f64.to_radians());
        let seg = refine(&hough, &EdgeIndex::new(edges), &CFG, 1280.0, 720.0, &|_| {
            true
        });
        assert!(seg.support > 700);
        assert!(
            orientation_difference(seg.line.orientation(), truth.orientation()) < 0.002,
            "fit {} truth {}",
            seg.line.theta,
            truth.theta
        );
        assert!((seg.start.x.min(seg.end.x) - 101.0).abs() < 2.0);
        assert!((seg.start.x.max(seg.end.x) - 869.0).abs() < 2.0);
    }

    #[test]
    fn longest_run_ignores_distant_fragment() {
        let mut edges: Vec<Point> = (100..400).map(|x| Point::new(x as f64, 200.0)).collect();
        edges.extend((600..640).map(|x| Point::new(x as f64, 200.0)));
        let seg = refine(
            &Line::new(200.0, std::f64::consts::FRAC_PI_2),
            &EdgeIndex::new(edges),
            &CFG,
            1280.0,
            720.0,
            &|_| true,
        );
        assert_eq!(seg.support, 300);
        assert!((seg.midpoint().x - 249.5).abs() < 1e-6);
    }

    #[test]
    fn masked_gap_does_not_end_the_run() {
        let mut edges: Vec<Point> = (100..400).map(|x| Point::new(x as f64, 200.0)).collect();
        edges.extend((500..640).map(|x| Point::new(x as f64, 200.0)));
        let masked = |p: Point| !(400.0..500.0).contains(&p.x);
        let seg = refine(
            &Line::new(200.0, std::f64::consts::FRAC_PI_2),
            &EdgeIndex::new(edges),
            &CFG,
            1280.0,
            720.0,
            &masked,
        );
        assert_eq!(seg.support, 440);
        assert!((seg.start.x.min(seg.end.x) - 100.0).abs() < 1e-6);
        assert!((seg.start.x.max(seg.end.x) - 639.0).abs() < 1e-6);
    }

    #[test]
    fn too_little_support_keeps_the_hough_line() {
        let edges = vec![Point::new(10.0, 10.0)];
        let l = Line::new(300.0, 0.0);
        let seg = refine(&l, &EdgeIndex::new(edges), &CFG, 640.0, 480.0, &|_| true);
        assert_eq!(seg.support, 0);
        assert_eq!(seg.line, l);
        assert!((seg.length() - 480.0).abs() < 1e-6);
    }
}

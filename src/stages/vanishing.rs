//! Vanishing point of the near-vertical structure lines (docs/format.md section 4).

use super::classify::{classify, ClassifiedLine, EdgeEvidence};
use super::hough::VotedLine;
use super::refine::{distinct, Segment};
use crate::geometry::{Camera, Line, Point};
use crate::imaging::segments::{gradient_segments, GradientSegment, SegmentConfig};
use anyhow::Result;
use opencv::core::Mat;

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

/// The sphere of viewing directions the segments are lifted onto: the
/// principal point and the focal length, px. A pixel `p` is the ray
/// `(p.x - cx, p.y - cy, f)`; a vanishing point is a direction, so one at
/// infinity in the image is no special case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub cx: f64,
    pub cy: f64,
    pub f: f64,
}

impl Sphere {
    fn ray(&self, p: Point) -> V3 {
        [p.x - self.cx, p.y - self.cy, self.f]
    }

    /// The image point of a direction; `None` when it lies (numerically)
    /// in the image plane's parallel through the camera, i.e. at infinity:
    /// farther than a million focal lengths, where lines are parallel to
    /// within a microradian and no pixel position means anything.
    fn project(&self, d: V3) -> Option<Point> {
        if d[2].abs() < 1e-6 * norm(d) {
            return None;
        }
        let p = Point::new(
            self.cx + self.f * d[0] / d[2],
            self.cy + self.f * d[1] / d[2],
        );
        p.is_finite().then_some(p)
    }
}

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

fn unit(a: V3) -> Option<V3> {
    let n = norm(a);
    (n > 1e-12 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// A segment on the sphere: the normal of its great circle (the plane
/// through the camera centre and the image line), the direction of its
/// midpoint and its weight.
#[derive(Clone, Copy, Debug)]
struct Arc {
    n: V3,
    m: V3,
    w: f64,
}

impl Arc {
    fn new(l: &AnchoredLine, s: &Sphere) -> Option<Arc> {
        let (dx, dy) = l.line.direction();
        let m = unit(s.ray(l.anchor))?;
        let n = unit(cross(m, [dx, dy, 0.0]))?;
        (l.weight > 0.0 && l.weight.is_finite()).then_some(Arc { n, m, w: l.weight })
    }

    /// Angle (rad) at the segment's midpoint between the segment and the
    /// great circle from the midpoint to direction `d`: the sphere's form
    /// of the angle between a segment and the ray from its midpoint to the
    /// vanishing point. It is the segment's own orientation error, the same
    /// for a near and a far point, unlike the distance of `d` from the
    /// infinite line.
    fn residual(&self, d: V3) -> f64 {
        let off = norm(cross(self.m, d));
        if off < 1e-12 {
            return 0.0;
        }
        (dot(self.n, d).abs() / off).min(1.0).asin()
    }
}

/// Tukey's biweight: 1 at zero residual, falling smoothly to 0 at `c`.
fn biweight(r: f64, c: f64) -> f64 {
    let u = r / c;
    if u >= 1.0 {
        0.0
    } else {
        (1.0 - u * u).powi(2)
    }
}

/// Eigenvalues (ascending) and unit eigenvectors of a symmetric 3x3 matrix
/// (cyclic Jacobi rotations).
// Jacobi rotations read as the textbook writes them, by index.
#[allow(clippy::needless_range_loop)]
fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> ([f64; 3], [V3; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 * (a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2)).max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (vkp, vkq) = (row[p], row[q]);
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    let mut idx = [0, 1, 2];
    idx.sort_by(|i, j| a[*i][*i].total_cmp(&a[*j][*j]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (vals, vecs)
}

/// Iteratively re-weighted least squares on the sphere from `d`: each round
/// minimises the length-weighted sum of squared sines of the residuals
/// (the smallest eigenvector of the weighted scatter of circle normals,
/// each divided by its midpoint's distance from `d` so that the term is
/// the angle at the midpoint), with biweight weights of the last round's
/// residuals at scale `c`. `None` when fewer than two segments carry
/// weight or they all lie on one circle (the point is then undetermined).
fn refine(arcs: &[Arc], mut d: V3, c: f64) -> Option<V3> {
    for _ in 0..30 {
        let mut m = [[0.0; 3]; 3];
        let mut used = 0;
        for a in arcs {
            let k = biweight(a.residual(d), c);
            if k <= 0.0 {
                continue;
            }
            let off = norm(cross(a.m, d)).max(1e-6);
            let w = a.w * k / (off * off);
            used += 1;
            for (i, row) in m.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x += w * a.n[i] * a.n[j];
                }
            }
        }
        if used < 2 {
            return None;
        }
        let (vals, vecs) = symmetric_eigen(m);
        let trace = vals.iter().sum::<f64>();
        // Two (near-)zero eigenvalues: the segments share one great circle.
        // Not greater also when either is NaN: a degenerate fit.
        if vals[1].partial_cmp(&(1e-9 * trace)) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let mut e = vecs[0];
        if dot(e, d) < 0.0 {
            e = [-e[0], -e[1], -e[2]];
        }
        let step = norm(cross(e, d));
        d = e;
        if step < 1e-12 {
            break;
        }
    }
    Some(d)
}

/// What the estimate knows besides the lines.
#[derive(Clone, Copy, Debug)]
struct Prior {
    /// Reject hypotheses on this image row, +- the band (px): the horizon,
    /// where the receding horizontal edges meet.
    horizon: Option<(f64, f64)>,
    /// Scale (rad) of the weak zero-roll prior: the vertical direction
    /// leans from the image's vertical centre plane by the roll angle.
    roll_scale: Option<f64>,
}

/// The robust estimate on the sphere: every pairwise intersection of two
/// segments' great circles is a hypothesis, scored by the number of
/// segments that agree with it (the biweight of each one's residual, the
/// angle at its midpoint, at scale `tol_rad`) times the prior. Detection
/// counts segments, not length: a chance agreement within `tol_rad` is as
/// likely for a long segment as for a short one. The best distinct
/// hypotheses are refined by re-weighted least squares, where length does
/// count (a longer fit is more precise), and re-scored; the best refined
/// one wins. `None` when it lies at infinity (parallel lines). Hypotheses
/// are the pairs among the first `pairs_of` lines (the caller's strongest):
/// the cost is bounded by `pairs_of` squared times the lines.
fn robust_direction(
    lines: &[AnchoredLine],
    tol_rad: f64,
    sphere: &Sphere,
    prior: Prior,
    pairs_of: usize,
) -> Option<Point> {
    let arcs: Vec<Arc> = lines.iter().filter_map(|l| Arc::new(l, sphere)).collect();
    if arcs.len() < 2 {
        return None;
    }
    let on_horizon = |d: V3| {
        prior
            .horizon
            .is_some_and(|(row, band)| sphere.project(d).is_some_and(|p| (p.y - row).abs() < band))
    };
    let score = |d: V3| -> f64 {
        if on_horizon(d) {
            return 0.0;
        }
        let support: f64 = arcs.iter().map(|a| biweight(a.residual(d), tol_rad)).sum();
        // Roll: the lean of the projected vertical at the principal point.
        let roll = prior.roll_scale.map_or(1.0, |s| {
            1.0 / (1.0 + (d[0].abs().atan2(d[1].abs()) / s).powi(2))
        });
        support * roll
    };
    let mut hypotheses: Vec<(f64, V3)> = Vec::new();
    let firsts = arcs.len().min(pairs_of);
    for i in 0..firsts {
        for j in i + 1..firsts {
            let Some(d) = unit(cross(arcs[i].n, arcs[j].n)) else {
                continue;
            };
            let s = score(d);
            if s > 0.0 {
                hypotheses.push((s, d));
            }
        }
    }
    hypotheses.sort_by(|a, b| b.0.total_cmp(&a.0));
    // Refine the best distinct hypotheses: a pair of near-parallel segments
    // can put the raw intersection of the right family off its centre.
    let mut seeds: Vec<V3> = Vec::new();
    for (_, d) in &hypotheses {
        if seeds.len() >= 8 {
            break;
        }
        if seeds.iter().all(|e| norm(cross(*e, *d)) > tol_rad.sin()) {
            seeds.push(*d);
        }
    }
    seeds
        .into_iter()
        .filter_map(|d| refine(&arcs, d, tol_rad))
        .filter(|d| !on_horizon(*d))
        .map(|d| (score(d), d))
        .filter(|(s, _)| *s > 0.0)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .and_then(|(_, d)| sphere.project(d))
}

/// Robust vanishing point of lines without a camera: the estimate of
/// [`vertical_vanishing_point`] on a sphere centred on the lines' anchors
/// with a focal length of their spread, without the roll prior. Near-
/// vertical classes also hold receding top edges, clutter and texture that
/// meet elsewhere, so a plain least-squares point of all of them is not the
/// vertical one. Departure from the format's plain least squares, which is the
/// special case of all lines agreeing.
/// `horizon`: an image row and a band around it to reject.
pub fn robust_intersection(
    lines: &[AnchoredLine],
    tol_rad: f64,
    horizon: Option<(f64, f64)>,
) -> Option<Point> {
    if lines.len() < 2 {
        return None;
    }
    let n = lines.len() as f64;
    let cx = lines.iter().map(|l| l.anchor.x).sum::<f64>() / n;
    let cy = lines.iter().map(|l| l.anchor.y).sum::<f64>() / n;
    let spread = lines
        .iter()
        .map(|l| (l.anchor.x - cx).hypot(l.anchor.y - cy) + 0.5 * l.weight)
        .fold(1.0, f64::max);
    let sphere = Sphere { cx, cy, f: spread };
    robust_direction(
        lines,
        tol_rad,
        &sphere,
        Prior {
            horizon,
            roll_scale: None,
        },
        usize::MAX,
    )
}

/// Scale of the zero-roll prior (docs/format.md section 2 assumes zero roll): a
/// direction leaning by this much from the image's vertical centre plane
/// counts half. Weak: it only decides between families, a vehicle rolled by
/// a few degrees still finds its vertical.
pub const ROLL_PRIOR_DEG: f64 = 10.0;

/// Agreement tolerance of a segment with a vanishing direction.
pub const VERTICAL_TOL_DEG: f64 = 2.0;

/// Vanishing point of the vertical structure (docs/format.md section 4) with the
/// camera: the robust estimate on the camera's sphere of directions, with
/// the zero-roll prior of the camera model and the horizon row (where
/// horizontal edges meet, never verticals) rejected. No prior on the tilt:
/// the tilt moves the point along the centre line, and a camera level
/// rather than tilted as configured must still find its vertical.
pub fn vertical_vanishing_point(lines: &[AnchoredLine], camera: &Camera) -> Option<Point> {
    vertical_point_of(lines, camera, usize::MAX)
}

/// [`vertical_vanishing_point`] with hypotheses from the first `pairs_of`
/// lines only.
fn vertical_point_of(lines: &[AnchoredLine], camera: &Camera, pairs_of: usize) -> Option<Point> {
    let sphere = Sphere {
        cx: camera.cx,
        cy: camera.cy,
        f: camera.f,
    };
    robust_direction(
        lines,
        VERTICAL_TOL_DEG.to_radians(),
        &sphere,
        Prior {
            horizon: Some((camera.horizon_row(), 0.1 * camera.f)),
            roll_scale: Some(ROLL_PRIOR_DEG.to_radians()),
        },
        pairs_of,
    )
}

/// What the gradient segments of departure `gradient-vp` are cut from the
/// frame with (see [`vertical_segments`]).
#[derive(Clone, Copy, Debug)]
pub struct VerticalSegmentRules {
    /// Least gradient, 3x3 Sobel units (`--vp-gradient`).
    pub min_gradient: f64,
    /// Shortest segment, px (`--vp-segment-px`, resolved).
    pub min_length: f64,
    /// At most this many, the longest (`--vp-max-segments`).
    pub max_segments: usize,
}

/// Departure 52 (`gradient-vp`): the near-vertical straight segments of
/// the grey image's gradient where `keep` is set (the overlay text's
/// keep-mask: the interference mask, made to hide plates and glare, also
/// hides sunlit walls and pale structure whose edges fix the point),
/// longest first. A region of one gradient direction is fitted across the
/// whole blurred profile of its edge with each pixel's own weight; the
/// line stages' Canny chains after a blur of 11 px at 480 rows are a pixel
/// wide and merge the close edges of window frames and mullions. Cost:
/// one blur, one 3x3 gradient and one pass growing each pixel into at most
/// one region.
pub fn vertical_segments(
    gray: &Mat,
    keep: &Mat,
    rules: VerticalSegmentRules,
) -> Result<Vec<GradientSegment>> {
    let config = SegmentConfig {
        sigma: SEGMENT_SIGMA_PX,
        min_gradient: rules.min_gradient,
        angle_tol_rad: SEGMENT_ANGLE_TOL_DEG.to_radians(),
        min_length: rules.min_length,
        steep_only: true,
        max_segments: rules.max_segments,
    };
    Ok(gradient_segments(gray, Some(keep), &config)?
        .into_iter()
        .filter(|s| classify(&Line::through(s.start, s.end)).is_some_and(|c| c.is_vertical()))
        .collect())
}

/// The gradient segments' blur, px: enough to tie a JPEG's or a camera's
/// noise into a region, little enough to keep two edges 4 px apart apart.
/// York Urban half A (the tuning half, docs/results.md): segments fitted
/// after sigma 0.6, 1.0 and 1.5 px fixed the true vertical (every segment
/// within 1 deg of it, re-weighted) to a median 0.64, 0.53 and 0.88 deg.
pub const SEGMENT_SIGMA_PX: f64 = 1.0;

/// A pixel joins a region within this angle of its mean gradient
/// direction (LSD's 22.5 deg).
pub const SEGMENT_ANGLE_TOL_DEG: f64 = 22.5;

/// Hypotheses of the gradient point are the pairs of the longest this
/// many segments; every segment scores them. York Urban half A: 32 and 64
/// gave the same median (0.86 deg at the 2 deg tolerance).
pub const VP_HYPOTHESIS_SEGMENTS: usize = 32;

/// The vertical vanishing point `start`, refined (re-weighted least
/// squares at the agreement tolerance, as [`vertical_vanishing_point`]'s
/// last step) on `lines`: more segments of the family `start` belongs to
/// fix it more precisely, and segments of other families (receding top
/// edges meet on the horizon) carry no weight that far from their point.
/// `start` itself where the refinement fails or moves by more than twice
/// the tolerance (it then left the family).
pub fn refine_vertical_vanishing_point(
    start: Point,
    lines: &[AnchoredLine],
    camera: &Camera,
) -> Point {
    let sphere = Sphere {
        cx: camera.cx,
        cy: camera.cy,
        f: camera.f,
    };
    let tol = VERTICAL_TOL_DEG.to_radians();
    let arcs: Vec<Arc> = lines.iter().filter_map(|l| Arc::new(l, &sphere)).collect();
    let refined = unit(sphere.ray(start)).and_then(|d0| {
        let d = refine(&arcs, d0, tol)?;
        (norm(cross(d, d0)) <= (2.0 * tol).sin())
            .then(|| sphere.project(d))
            .flatten()
    });
    refined.unwrap_or(start)
}

/// The vertical vanishing point of the frame's near-vertical lines. With
/// `robust` (departure `robust-vp`) the estimate on the camera's sphere of
/// directions: on the gradient `segments` of departure 52 (`gradient-vp`)
/// where there are any and they give a point; else on the merged lines,
/// refined (with `evidence`, departure `refine-lines`) on every
/// near-vertical Hough line fitted to its own edge. Without `robust`, the
/// least-squares intersection of classes 4-6.
pub fn vanishing_point(
    lines: &[ClassifiedLine],
    hough: &[VotedLine],
    evidence: Option<&EdgeEvidence>,
    segments: &[GradientSegment],
    camera: &Camera,
    robust: bool,
) -> Option<Point> {
    if robust {
        let steep: Vec<AnchoredLine> = segments
            .iter()
            .map(|s| AnchoredLine {
                line: Line::through(s.start, s.end),
                anchor: s.start.midpoint(s.end),
                weight: s.length().max(1.0),
            })
            .collect();
        if let Some(vp) = vertical_point_of(&steep, camera, VP_HYPOTHESIS_SEGMENTS) {
            return Some(vp);
        }
    }
    let verticals: Vec<AnchoredLine> = lines
        .iter()
        .filter(|l| l.class.is_vertical())
        .map(|l| anchored(&l.segment))
        .collect();
    if !robust {
        return least_squares_intersection(verticals.iter().map(|v| &v.line));
    }
    // Hypotheses from the strongest lines only, as for the segments: all
    // pairs of a textured frame's few hundred lines would cost their cube.
    let vp = vertical_point_of(&verticals, camera, VP_HYPOTHESIS_SEGMENTS)?;
    let Some(evidence) = evidence else {
        return Some(vp);
    };
    // Departure: the point is refined on every near-vertical Hough line,
    // each fitted to its own edge, not only the merged groups: merging
    // (within 40 px and 0.25 rad) keeps one line of each bundle of
    // converging verticals, and the bundles fix the point. The merged
    // lines still choose the family (unmerged, the receding top edges
    // outnumber the verticals in a view down onto the module).
    let is_vertical = |l: &Line| classify(l).is_some_and(|c| c.is_vertical());
    let refined: Vec<Segment> = hough
        .iter()
        .filter(|v| is_vertical(&v.line))
        .take(VP_REFINE_LINES)
        .map(|v| evidence.refine(&v.line))
        .filter(|s| s.support > 0 && is_vertical(&s.line))
        .collect();
    let all: Vec<AnchoredLine> =
        distinct(refined, DISTINCT_ANGLE_DEG.to_radians(), DISTINCT_OFFSET_PX)
            .iter()
            .map(anchored)
            .collect();
    Some(refine_vertical_vanishing_point(vp, &all, camera))
}

/// A segment as a line anchored at its midpoint, weighted by its length.
fn anchored(s: &Segment) -> AnchoredLine {
    AnchoredLine {
        line: s.line,
        anchor: s.midpoint(),
        weight: s.length().max(1.0),
    }
}

/// The vanishing point is refined on at most this many near-vertical
/// Hough lines, the strongest (Hough orders them by votes): the weak ones
/// add noise within the agreement tolerance and cost a refinement each.
/// York Urban median error with all of them 1.88 deg, the strongest 128
/// 1.88, 64 1.59, 32 1.46 (75th percentile 3.75, 3.75, 3.67, 3.90); the
/// rendered sets' vertical points unchanged by any of these.
const VP_REFINE_LINES: usize = 64;

/// Refined Hough lines of one edge agree to within a fraction of Hough's
/// 1 degree and 1 px bins: closer than this they are one line.
const DISTINCT_ANGLE_DEG: f64 = 0.5;
const DISTINCT_OFFSET_PX: f64 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refinement_moves_to_the_family_and_not_to_another() {
        let camera = Camera::from_hfov(640, 480, 60.0, 45.0);
        let vp = Point::new(330.0, 900.0);
        let through = |x: f64, to: Point| {
            let a = Point::new(x, 0.0);
            AnchoredLine {
                line: Line::through(a, to),
                anchor: a.midpoint(to),
                weight: 200.0,
            }
        };
        let family: Vec<AnchoredLine> = [40.0, 150.0, 260.0, 420.0, 560.0]
            .iter()
            .map(|x| through(*x, vp))
            .collect();
        // A start 1 deg or so off the point is pulled onto it.
        let near = refine_vertical_vanishing_point(Point::new(318.0, 880.0), &family, &camera);
        assert!(
            (near.x - vp.x).abs() < 0.5 && (near.y - vp.y).abs() < 0.5,
            "{near:?}"
        );
        // Receding edges meeting far above do not drag a start below to them.
        let horizon = Point::new(320.0, -2000.0);
        let receding: Vec<AnchoredLine> = [100.0, 200.0, 300.0, 450.0, 600.0, 620.0]
            .iter()
            .map(|x| through(*x, horizon))
            .collect();
        let start = Point::new(330.0, 900.0);
        let kept = refine_vertical_vanishing_point(start, &receding, &camera);
        assert_eq!(kept, start);
    }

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

    /// The image segment between two camera-frame points (x right, y
    /// down, z forward) seen by `cam`.
    fn seen(cam: &Camera, a: V3, b: V3) -> AnchoredLine {
        let px = |p: V3| Point::new(cam.cx + cam.f * p[0] / p[2], cam.cy + cam.f * p[1] / p[2]);
        let (pa, pb) = (px(a), px(b));
        AnchoredLine {
            line: Line::through(pa, pb),
            anchor: pa.midpoint(pb),
            weight: (pb.x - pa.x).hypot(pb.y - pa.y),
        }
    }

    /// Angle (deg) between the ray of image point `p` and direction `d`.
    fn angle_deg(cam: &Camera, p: Point, d: V3) -> f64 {
        let r = [p.x - cam.cx, p.y - cam.cy, cam.f];
        (dot(r, d).abs() / (norm(r) * norm(d)))
            .min(1.0)
            .acos()
            .to_degrees()
    }

    /// A point `right`, `forward`, `up` metres from a camera tilted down by
    /// `tau`, in camera coordinates.
    fn world(tau: f64, right: f64, forward: f64, up: f64) -> V3 {
        let (s, c) = tau.sin_cos();
        [right, -s * forward - c * up, c * forward - s * up]
    }

    #[test]
    fn module_side_edges_meet_below_a_tilted_camera() {
        // The camera of docs/format.md at 45 degrees over a 3.02 m module: its four side
        // edges meet at (cx, cy + f / tan(tilt)); the top edges that recede
        // meet on the horizon row and must not win although they are more.
        let cam = Camera::from_hfov(1280, 720, 60.0, 45.0);
        let tau = cam.tilt_rad;
        let mut lines = Vec::new();
        for (x, y) in [(-1.5, 4.0), (1.5, 4.0), (-1.5, 6.0), (1.5, 6.0)] {
            lines.push(seen(&cam, world(tau, x, y, -1.5), world(tau, x, y, -4.52)));
        }
        for x in [-1.5, -0.5, 0.5, 1.5] {
            lines.push(seen(
                &cam,
                world(tau, x, 4.0, -1.5),
                world(tau, x, 6.0, -1.5),
            ));
        }
        let p = vertical_vanishing_point(&lines, &cam).unwrap();
        let want = Point::new(cam.cx, cam.cy + cam.f / tau.tan());
        assert!(
            (p.x - want.x).abs() < 0.5 && (p.y - want.y).abs() < 0.5,
            "{p:?} vs {want:?}"
        );
    }

    #[test]
    fn level_camera_finds_its_vertical_at_nearly_infinity() {
        // Verticals of a level camera are parallel to within a fraction of
        // a degree; the point is a million pixels away but well defined.
        let cam = Camera::from_hfov(640, 480, 50.7, 45.0);
        let down = [0.01, 1.0, -0.002];
        let lines: Vec<AnchoredLine> = [-3.0, -1.2, 0.4, 2.5, 3.3]
            .iter()
            .map(|x| {
                let base = [*x, -1.0, 6.0];
                let foot = [x + 2.5 * down[0], -1.0 + 2.5 * down[1], 6.0 + 2.5 * down[2]];
                seen(&cam, base, foot)
            })
            .collect();
        let p = vertical_vanishing_point(&lines, &cam).unwrap();
        assert!(angle_deg(&cam, p, down) < 0.01, "{p:?}");
    }

    #[test]
    fn zero_roll_prior_prefers_the_vertical_family() {
        // A level camera (the configured tilt is wrong, so the horizon band
        // is elsewhere): three verticals, and four receding edges of a
        // horizontal family meeting just right of the image on the true
        // horizon, steep enough to be classes 4-6. The receding family has
        // more segments; only the prior sends the estimate to the verticals.
        let cam = Camera::from_hfov(640, 480, 50.7, 45.0);
        let vertical = Point::new(cam.cx + 5.0, cam.cy + 8000.0);
        let side = Point::new(cam.cx + 380.0, cam.cy);
        let mk = |a: Point, to: Point| {
            let (dx, dy) = (to.x - a.x, to.y - a.y);
            let k = 120.0 / dx.hypot(dy);
            let b = Point::new(a.x + k * dx, a.y + k * dy);
            AnchoredLine {
                line: Line::through(a, b),
                anchor: a.midpoint(b),
                weight: 120.0,
            }
        };
        let mut lines: Vec<AnchoredLine> = [80.0, 250.0, 420.0]
            .iter()
            .map(|x| mk(Point::new(*x, 150.0), vertical))
            .collect();
        for (x, y) in [(500.0, 20.0), (530.0, 40.0), (490.0, 470.0), (520.0, 440.0)] {
            lines.push(mk(Point::new(x, y), side));
        }
        assert!(lines[3..].iter().all(|l| {
            let o = l.line.orientation();
            o.min(std::f64::consts::PI - o) < std::f64::consts::FRAC_PI_4
        }));
        let p = vertical_vanishing_point(&lines, &cam).unwrap();
        let d = [vertical.x - cam.cx, vertical.y - cam.cy, cam.f];
        assert!(angle_deg(&cam, p, d) < 0.01, "{p:?}");
        // Without the prior the receding family wins.
        let q = robust_intersection(&lines, VERTICAL_TOL_DEG.to_radians(), None).unwrap();
        assert!(
            (q.x - side.x).abs() < 1.0 && (q.y - side.y).abs() < 1.0,
            "{q:?}"
        );
    }

    #[test]
    fn refinement_averages_orientation_noise() {
        // Six verticals through one point, each turned about its midpoint
        // by +-0.5 degree: every pair's intersection is off by degrees, the
        // re-weighted fit over all of them much less.
        let cam = Camera::from_hfov(640, 480, 50.7, 45.0);
        let vp = Point::new(330.0, 2400.0);
        let d = [vp.x - cam.cx, vp.y - cam.cy, cam.f];
        let lines: Vec<AnchoredLine> = [40.0, 140.0, 250.0, 360.0, 470.0, 600.0]
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let a = Point::new(*x, 100.0);
                let k = 140.0 / (vp.y - a.y);
                let m = Point::new(a.x + k * (vp.x - a.x), 240.0);
                let turn = if i % 2 == 0 { 0.5f64 } else { -0.5 }.to_radians();
                let u = (vp.y - a.y).atan2(vp.x - a.x) + turn;
                let b = Point::new(m.x + 150.0 * u.cos(), m.y + 150.0 * u.sin());
                AnchoredLine {
                    line: Line::through(m, b),
                    anchor: m,
                    weight: 300.0,
                }
            })
            .collect();
        let p = vertical_vanishing_point(&lines, &cam).unwrap();
        let pairs: Vec<f64> = (0..lines.len() - 1)
            .filter_map(|i| least_squares_intersection([&lines[i].line, &lines[i + 1].line]))
            .map(|q| angle_deg(&cam, q, d))
            .collect();
        let worst_pair = pairs.iter().cloned().fold(0.0, f64::max);
        assert!(worst_pair > 2.0, "{pairs:?}");
        let err = angle_deg(&cam, p, d);
        let best_pair = pairs.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(
            err < 1.0 && err < best_pair / 5.0,
            "{p:?}: {err} deg, pairs {pairs:?}"
        );
    }

    #[test]
    fn gradient_segments_fix_a_facades_vertical_to_a_tenth_of_a_degree() {
        use opencv::core::{self, Scalar, Vector};
        use opencv::imgproc;
        // A pale facade seen by a camera looking up: dark window columns
        // whose sides meet far above the frame, drawn anti-aliased, and a
        // few level sills, which are not steep and must not count.
        let cam = Camera::from_hfov(640, 480, 50.7, 45.0);
        let vp = Point::new(cam.cx + 150.0, cam.cy - 9000.0);
        let mut img =
            Mat::new_rows_cols_with_default(480, 640, core::CV_8UC1, Scalar::all(200.0)).unwrap();
        let x_at = |x0: f64, y: f64| x0 + (vp.x - x0) * (y - 480.0) / (vp.y - 480.0);
        let sub = |x: f64, y: f64| core::Point::new((x * 16.0) as i32, (y * 16.0) as i32);
        for x0 in [60.0, 170.0, 300.0, 430.0, 550.0] {
            let quad: Vector<core::Point> = [
                sub(x_at(x0, 40.0), 40.0),
                sub(x_at(x0 + 45.0, 40.0), 40.0),
                sub(x_at(x0 + 45.0, 440.0), 440.0),
                sub(x_at(x0, 440.0), 440.0),
            ]
            .into_iter()
            .collect();
            imgproc::fill_poly(
                &mut img,
                &Vector::<Vector<core::Point>>::from(vec![quad]),
                Scalar::all(70.0),
                imgproc::LINE_AA,
                4,
                core::Point::new(0, 0),
            )
            .unwrap();
        }
        for y in [120, 260, 400] {
            imgproc::line(
                &mut img,
                core::Point::new(0, y),
                core::Point::new(639, y + 6),
                Scalar::all(120.0),
                3,
                imgproc::LINE_AA,
                0,
            )
            .unwrap();
        }
        let keep =
            Mat::new_rows_cols_with_default(480, 640, core::CV_8UC1, Scalar::all(255.0)).unwrap();
        let rules = VerticalSegmentRules {
            min_gradient: 40.0,
            min_length: 20.0,
            max_segments: 256,
        };
        let segs = vertical_segments(&img, &keep, rules).unwrap();
        assert!(segs.len() >= 10, "{} segments", segs.len());
        let p = vanishing_point(&[], &[], None, &segs, &cam, true).unwrap();
        let d = [vp.x - cam.cx, vp.y - cam.cy, cam.f];
        let err = angle_deg(&cam, p, d);
        assert!(err < 0.1, "{p:?}: {err} deg");
        // Without the segments (departure off) and without lines: none.
        assert!(vanishing_point(&[], &[], None, &[], &cam, true).is_none());
        // Where the keep-mask hides the facade, no segment is cut.
        let hidden =
            Mat::new_rows_cols_with_default(480, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        assert!(vertical_segments(&img, &hidden, rules).unwrap().is_empty());
    }

    #[test]
    fn one_line_or_parallel_lines_give_none() {
        let a = Line::new(100.0, 0.0);
        let b = Line::new(300.0, 0.0);
        assert!(least_squares_intersection([&a]).is_none());
        assert!(least_squares_intersection([&a, &b]).is_none());
    }
}

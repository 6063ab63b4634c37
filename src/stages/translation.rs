//! Lateral target: the midpoint of the reference edge (docs/format.md section 4).

use super::refine::Segment;
use super::rotation::{ClassifiedLine, Direction, Rotation};
use crate::geometry::{Camera, Line, Point};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Translation {
    pub target: Point,
    pub offset_px: f64,
    pub offset_m: Option<f64>,
    pub direction: Direction,
}

/// The reference edge's visible extent, widened by the parallel edges
/// beside it: the other edge of the same beam (within `gap` px, at most
/// 2 deg apart, overlapping it along the line). A beam's two edges show
/// the same side, but snow, light or texture break one edge's pixels
/// where the other's go on (or its line, a fraction of a degree off,
/// leaves the edge pixels); the side reaches as far as either shows.
/// And by the runs of its own line (both ends within `collinear` px of it)
/// that continue it across a break of at most `gap` px (departure 42): a
/// snow particle on the edge, or a stretch that heavy compression smeared,
/// splits the edge into runs whose fitted lines differ by a few px, and
/// the reference took the one its Hough line fitted.
/// Departure from the thesis, which takes one line's run.
pub fn beam_extent(
    reference: &Segment,
    parallels: &[Segment],
    gap: f64,
    collinear: f64,
) -> Segment {
    let line = reference.line;
    let (t0, t1) = (line.along(reference.start), line.along(reference.end));
    let (mut lo, mut hi) = (t0.min(t1), t0.max(t1));
    let (c0, s0) = line.normal();
    let mut runs = Vec::new();
    for other in parallels {
        let (c, s) = other.line.normal();
        // Normals may point either way: compare the lines' directions.
        let cos = (c * c0 + s * s0).abs().min(1.0);
        if cos.acos().to_degrees() > 2.0 {
            continue;
        }
        let (a, b) = (line.along(other.start), line.along(other.end));
        let (olo, ohi) = (a.min(b), a.max(b));
        // Both ends on the reference's line: a run of the same edge.
        let off = line
            .signed_distance(other.start)
            .abs()
            .max(line.signed_distance(other.end).abs());
        if off <= collinear {
            runs.push((olo, ohi));
            continue;
        }
        let d = line.signed_distance(other.midpoint()).abs();
        if d > gap || d < 1.0 {
            continue;
        }
        let overlap = ohi.min(t0.max(t1)) - olo.max(t0.min(t1));
        if overlap < 0.0 {
            continue;
        }
        lo = lo.min(olo);
        hi = hi.max(ohi);
    }
    // Runs join one after another, each within `gap` of the extent so far.
    let (mut run_lo, mut run_hi) = (t0.min(t1), t0.max(t1));
    loop {
        let before = (run_lo, run_hi);
        for &(olo, ohi) in &runs {
            if olo <= run_hi + gap && ohi >= run_lo - gap {
                run_lo = run_lo.min(olo);
                run_hi = run_hi.max(ohi);
            }
        }
        if (run_lo, run_hi) == before {
            break;
        }
    }
    lo = lo.min(run_lo);
    hi = hi.max(run_hi);
    let mut out = *reference;
    if t0 <= t1 {
        out.start = line.point_at(lo);
        out.end = line.point_at(hi);
    } else {
        out.start = line.point_at(hi);
        out.end = line.point_at(lo);
    }
    out
}

/// Whether `p` lies within `margin` px of the frame's edge.
fn at_border(p: Point, (width, height): (f64, f64), margin: f64) -> bool {
    p.x <= margin || p.y <= margin || p.x >= width - margin || p.y >= height - margin
}

/// Where the reference edge runs out of the frame, its visible midpoint is
/// not the side's midpoint. The module's corner on that side still lies
/// where a near-vertical structure line (a vertical corner edge, or a
/// receding top edge) crosses the reference line beyond the frame: the
/// nearest such crossing replaces the clipped end. Departure from the
/// thesis, which has no notion of the edge's extent.
pub fn extend_to_corners(
    reference: &Segment,
    verticals: &[Segment],
    width: f64,
    height: f64,
    margin: f64,
) -> Segment {
    let line = reference.line;
    let at_border = |p: Point| at_border(p, (width, height), margin);
    let (t0, t1) = (line.along(reference.start), line.along(reference.end));
    let length = (t1 - t0).abs();
    let beyond = |t_end: f64, outward: f64| -> Option<f64> {
        verticals
            .iter()
            .filter_map(|v| {
                let p = intersection(&line, &v.line)?;
                // Departure: a corner's line runs to the corner, so out of
                // the frame towards it; a bar on the side face ends below
                // the edge, its line crossing the edge's beyond the frame
                // by chance.
                let (nearest, distance) = nearest_end(v, p);
                (at_border(nearest) || distance <= CORNER_REACH * height).then_some(p)
            })
            .map(|p| line.along(p))
            .filter(|t| (t - t_end) * outward > 0.0 && (t - t_end).abs() < 1.5 * length)
            .min_by(|a, b| (a - t_end).abs().total_cmp(&(b - t_end).abs()))
    };
    let mut out = *reference;
    let outward = (t1 - t0).signum();
    if at_border(reference.start) {
        if let Some(t) = beyond(t0, -outward) {
            out.start = line.point_at(t);
        }
    }
    if at_border(reference.end) {
        if let Some(t) = beyond(t1, outward) {
            out.end = line.point_at(t);
        }
    }
    out
}

/// The x direction (-1 left, +1 right) in which the side runs on beyond
/// what is seen when exactly one of its ends is not a corner: an end at
/// the border in the visible `edge` and not moved to a corner by
/// [`extend_to_corners`] (`extended`) runs out of the frame; an end inside
/// the frame where no corner line meets it (`cornered` false for it) is
/// where its edge pixels faded (light fall-off, haze), not a corner. The
/// side's true midpoint lies farther that way than the midpoint found.
/// `None` when both or neither end are corners.
pub fn open_end_side(
    edge: &Segment,
    extended: &Segment,
    (width, height): (f64, f64),
    margin: f64,
    cornered: (bool, bool),
) -> Option<f64> {
    let at_border = |p: Point| at_border(p, (width, height), margin);
    // At the border an end is open unless moved to a corner beyond it or
    // a corner line meets it there (a corner just inside the border:
    // the run stops short of the border either way); inside, unless a
    // corner line meets it.
    let is_open = |p: Point, moved: bool, seen: bool| {
        if at_border(p) {
            !moved && !seen
        } else {
            !seen
        }
    };
    let start_open = is_open(edge.start, extended.start != edge.start, cornered.0);
    let end_open = is_open(edge.end, extended.end != edge.end, cornered.1);
    let (open, closed) = match (start_open, end_open) {
        (true, false) => (extended.start, extended.end),
        (false, true) => (extended.end, extended.start),
        _ => return None,
    };
    let dx = open.x - closed.x;
    (dx.abs() > 1.0).then_some(dx.signum())
}

/// Departure: an end of the reference inside the frame where no corner
/// line meets it is where the edge's pixels faded (departure 29); the side
/// still ends where the nearest near-vertical structure line beyond that
/// end crosses the reference line, if that line reaches the crossing (an
/// end within `along` px of it: a corner's vertical edge starts at the
/// corner, a receding top edge at it) and the crossing lies in the frame
/// (within `margin` px outside it). `cornered`: which ends a corner line
/// meets already; an end within `margin` of the border is not faded but
/// leaves the frame. Returns the edge with such ends moved there, and
/// which ends were moved.
pub fn extend_faded_ends(
    reference: &Segment,
    verticals: &[Segment],
    (width, height): (f64, f64),
    margin: f64,
    along: f64,
    cornered: (bool, bool),
) -> (Segment, (bool, bool)) {
    let frame = (width, height);
    let faded = (
        !cornered.0 && !at_border(reference.start, frame, margin),
        !cornered.1 && !at_border(reference.end, frame, margin),
    );
    let line = reference.line;
    let (t0, t1) = (line.along(reference.start), line.along(reference.end));
    let outward = (t1 - t0).signum();
    let inside = |p: Point| {
        p.x >= -margin && p.y >= -margin && p.x <= width + margin && p.y <= height + margin
    };
    let beyond = |t_end: f64, out: f64| -> Option<f64> {
        verticals
            .iter()
            .filter_map(|v| {
                let p = intersection(&line, &v.line)?;
                (inside(p) && nearest_end(v, p).1 <= along).then(|| line.along(p))
            })
            .filter(|t| (t - t_end) * out > 0.0)
            .min_by(|a, b| (a - t_end).abs().total_cmp(&(b - t_end).abs()))
    };
    let mut out = *reference;
    let mut moved = (false, false);
    if faded.0 {
        if let Some(t) = beyond(t0, -outward) {
            out.start = line.point_at(t);
            moved.0 = true;
        }
    }
    if faded.1 {
        if let Some(t) = beyond(t1, outward) {
            out.end = line.point_at(t);
            moved.1 = true;
        }
    }
    (out, moved)
}

/// The end of `v` nearest to `p`, and its distance from `p`.
fn nearest_end(v: &Segment, p: Point) -> (Point, f64) {
    let near = |q: Point| (q.x - p.x).hypot(q.y - p.y);
    if near(v.start) <= near(v.end) {
        (v.start, near(v.start))
    } else {
        (v.end, near(v.end))
    }
}

/// A corner line reaches the corner: its nearest end lies within this
/// fraction of the frame height of it (the corner's vertical edge starts
/// at the beam's lower edge just below it), or at the frame's border.
pub const CORNER_REACH: f64 = 0.15;

/// Whether a near-vertical structure line meets the reference edge at
/// `end`: passes within `across` px of it and has an end within `along`
/// px of it (a corner's vertical edge starts at the corner, or at the
/// beam's lower edge just below it).
pub fn corner_at(end: Point, verticals: &[Segment], across: f64, along: f64) -> bool {
    verticals
        .iter()
        .any(|v| v.line.signed_distance(end).abs() <= across && nearest_end(v, end).1 <= along)
}

/// How far inside the edge's run a corner line may cross it and the end
/// still be the corner, as a fraction of the frame width.
pub const CORNER_INSET: f64 = 0.06;

/// Whether a near-vertical structure line crosses `edge` at most `depth`
/// px inside its end (`at_start`: the start, else the end) and reaches
/// the crossing (an end within `along` px of it). The receding top edge
/// seen is often the inner edge of the side's beam, and the reference the
/// outer edge of the front beam, which runs on to the outer corner: the
/// run then ends a beam's width beyond the corner line, too far from it
/// for [`corner_at`] at close range (set 1717's lateral sweep: 32 px at
/// 853 wide; a closed-loop frame of seed 9191: 46 px at 960), and the corner
/// counted as an end leaving the frame or fading out.
pub fn corner_within(
    edge: &Segment,
    at_start: bool,
    verticals: &[Segment],
    depth: f64,
    along: f64,
) -> bool {
    let (end, other) = if at_start {
        (edge.start, edge.end)
    } else {
        (edge.end, edge.start)
    };
    let length = (other.x - end.x).hypot(other.y - end.y);
    if length < 1e-9 {
        return false;
    }
    let inward = ((other.x - end.x) / length, (other.y - end.y) / length);
    verticals.iter().any(|v| {
        intersection(&v.line, &edge.line).is_some_and(|c| {
            let t = (c.x - end.x) * inward.0 + (c.y - end.y) * inward.1;
            (0.0..=depth.min(length)).contains(&t) && nearest_end(v, c).1 <= along
        })
    })
}

/// A corner line passes within this fraction of the frame width of the
/// end it meets ([`corner_at`]).
pub const CORNER_ACROSS: f64 = 0.03;

/// Which ends of `edge` are corners: a corner line meets the end
/// ([`corner_at`]) or crosses the run just inside it ([`corner_within`]),
/// and reaches it ([`CORNER_REACH`]).
pub fn cornered_ends(
    edge: &Segment,
    verticals: &[Segment],
    (width, height): (f64, f64),
) -> (bool, bool) {
    let along = CORNER_REACH * height;
    let cornered = |end: Point, at_start: bool| {
        corner_at(end, verticals, CORNER_ACROSS * width, along)
            || corner_within(edge, at_start, verticals, CORNER_INSET * width, along)
    };
    (cornered(edge.start, true), cornered(edge.end, false))
}

/// With one end of the side out of view, the target is put at least this
/// many hold tolerances from the image centre towards that end.
pub const OPEN_END_STEP: f64 = 2.0;

impl Translation {
    /// Departure: with one end of the side out of view, a visible midpoint
    /// within the hold tolerance does not mean centred; the vehicle must
    /// move towards the open end until the far corner comes into view.
    /// The true midpoint lies beyond the visible one by an unknown amount:
    /// the target is moved along the edge to [`OPEN_END_STEP`] tolerances
    /// from the centre, so that `offset_px` and `offset_m` ask for a step
    /// of that size rather than none. A visible midpoint on the other side
    /// but nearer the centre than that step gets the same step: the far
    /// corner is as likely to put the true midpoint past the centre as
    /// not, and the vehicle, told "left" and "right" in turn as the
    /// visible midpoint crossed the centre, swayed to and fro for ever.
    pub fn towards_open_end(
        self,
        side: Option<f64>,
        edge: &Line,
        camera: &Camera,
        tolerance: f64,
        camera_height_m: Option<f64>,
    ) -> Translation {
        let Some(side) = side else {
            return self;
        };
        let step = OPEN_END_STEP * tolerance * camera.width;
        let away = match self.direction {
            Direction::Left => side > 0.0,
            Direction::Right => side < 0.0,
            Direction::Hold => false,
        };
        // Farther out on the other side the measurement stands: the open
        // end only moves the true midpoint towards it.
        if (away && self.offset_px.abs() >= step) || (!away && self.direction != Direction::Hold) {
            return self;
        }
        let x = camera.cx + side * step;
        let (c, s) = edge.normal();
        let y = if s.abs() > 1e-6 {
            (edge.rho - c * x) / s
        } else {
            self.target.y
        };
        let mut t = translation_at(Point::new(x, y), camera, tolerance, camera_height_m);
        t.direction = if side < 0.0 {
            Direction::Left
        } else {
            Direction::Right
        };
        t
    }
}

fn intersection(a: &Line, b: &Line) -> Option<Point> {
    let ((c1, s1), (c2, s2)) = (a.normal(), b.normal());
    let det = c1 * s2 - s1 * c2;
    if det.abs() < 1e-6 {
        return None;
    }
    let p = Point::new(
        (a.rho * s2 - b.rho * s1) / det,
        (c1 * b.rho - c2 * a.rho) / det,
    );
    p.is_finite().then_some(p)
}

/// `tolerance` is a fraction of the frame width; `camera_height_m` is the
/// camera's height above the top surface, for the metric offset.
pub fn estimate_translation(
    reference: &Segment,
    camera: &Camera,
    tolerance: f64,
    camera_height_m: Option<f64>,
) -> Translation {
    translation_at(reference.midpoint(), camera, tolerance, camera_height_m)
}

fn translation_at(
    target: Point,
    camera: &Camera,
    tolerance: f64,
    camera_height_m: Option<f64>,
) -> Translation {
    let offset_px = target.x - camera.cx;
    let offset_m = camera_height_m
        .and_then(|h| camera.ground_point(target, h))
        .map(|(right, _)| right);
    Translation {
        target,
        offset_px,
        offset_m,
        direction: Direction::of(offset_px, tolerance * camera.width),
    }
}

/// The frame the lateral target is found in.
#[derive(Clone, Copy, Debug)]
pub struct TargetFrame {
    pub width: u32,
    pub height: u32,
    /// The line stages' masked border, px.
    pub border: i32,
    /// The lines were refined (departure `refine-lines`): their extents
    /// are known. Unrefined Hough lines span the frame.
    pub refined: bool,
}

/// The lateral target of the reference edge (docs/format.md section 4), with its
/// clipped ends extended to corners where structure lines show them. The
/// steps: the beam's extent, corners, faded ends, the open end.
pub fn lateral_target(
    rotation: &Rotation,
    lines: &[ClassifiedLine],
    camera: &Camera,
    frame: &TargetFrame,
    tolerance: f64,
    height_m: Option<f64>,
) -> Translation {
    let (w, h, border) = (frame.width, frame.height, frame.border);
    if !frame.refined {
        // Unrefined Hough lines span the frame: no extent to reason about.
        return estimate_translation(&rotation.reference.segment, camera, tolerance, height_m);
    }
    let segments_of = |horizontal: bool| -> Vec<Segment> {
        lines
            .iter()
            .filter(|l| l.class.is_horizontal() == horizontal)
            .map(|l| l.segment)
            .collect()
    };
    let vertical_runs = segments_of(false);
    // An edge run stops a little short of the masked border (the blur's
    // reach, the run's gap rule): an end this close to the border is where
    // the edge leaves the frame, not a corner.
    let margin = border as f64 + (0.02 * w as f64).max(3.0);
    let frame = (w as f64, h as f64);
    let visible = beam_extent(
        &rotation.reference.segment,
        &segments_of(true),
        BEAM_GAP * h as f64,
        COLLINEAR_RUN * h as f64,
    );
    let edge = extend_to_corners(&visible, &vertical_runs, frame.0, frame.1, margin);
    let corners = cornered_ends(&visible, &vertical_runs, frame);
    let (edge, reached) = extend_faded_ends(
        &edge,
        &vertical_runs,
        frame,
        margin,
        CORNER_REACH * frame.1,
        corners,
    );
    let corners = (corners.0 || reached.0, corners.1 || reached.1);
    let side = open_end_side(&visible, &edge, frame, margin, corners);
    estimate_translation(&edge, camera, tolerance, height_m)
        .towards_open_end(side, &edge.line, camera, tolerance, height_m)
}

/// Farthest an end of another run may lie from the reference's line, as
/// a fraction of the frame height, for the run to be the same edge (4 px
/// at 480 rows). 2 px at 480 rows joined none of the runs that H.264 at
/// CRF 40 splits (sway on sets 4242/6464 so compressed 69.6%); 4 and 6:
/// 78.6%, every figure of the clean sets and the closed loop unchanged.
const COLLINEAR_RUN: f64 = 0.008;

/// The widest gap between a beam's two edges, as a fraction of the frame
/// height (a 0.2 m beam at 1.5 m range and 60 deg field of view, 720 rows:
/// about 40 px).
const BEAM_GAP: f64 = 0.06;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Line;

    fn segment(a: Point, b: Point) -> Segment {
        Segment {
            line: Line::through(a, b),
            start: a,
            end: b,
            support: 100,
        }
    }

    #[test]
    fn target_right_of_centre_means_move_right() {
        let cam = Camera::from_hfov(1280, 720, 60.0, 45.0);
        let t = estimate_translation(
            &segment(Point::new(500.0, 400.0), Point::new(1000.0, 380.0)),
            &cam,
            0.03,
            None,
        );
        assert!((t.offset_px - 110.0).abs() < 1e-9);
        assert_eq!(t.direction, Direction::Right);
        assert!(t.offset_m.is_none());
        let c = estimate_translation(
            &segment(Point::new(300.0, 400.0), Point::new(990.0, 400.0)),
            &cam,
            0.03,
            None,
        );
        assert_eq!(c.direction, Direction::Hold);
    }

    #[test]
    fn clipped_end_extends_to_the_corner_beyond_the_frame() {
        // The edge y = 400 runs out of the frame on the left; a vertical
        // corner edge crosses it at x = -150, another line at x = 900 lies
        // inside the visible part and must not be taken.
        let seg = segment(Point::new(5.0, 400.0), Point::new(1000.0, 400.0));
        // The top surface's receding left edge, from the corner at x =
        // -150 into the frame: its visible run starts at the border.
        let corner = segment(Point::new(0.0, 175.0), Point::new(50.0, 100.0));
        let inside = segment(Point::new(900.0, 300.0), Point::new(900.0, 600.0));
        let ext = extend_to_corners(&seg, &[corner, inside], 1280.0, 720.0, 13.0);
        assert!((ext.start.x + 150.0).abs() < 1e-6, "{:?}", ext.start);
        assert_eq!(ext.end, seg.end);
        // A bar on the side face whose line crosses the edge's beyond the
        // right border, its top 166 px below the crossing: not a corner.
        let across = segment(Point::new(5.0, 400.0), Point::new(1275.0, 400.0));
        let bar = segment(Point::new(1240.0, 560.0), Point::new(1200.0, 700.0));
        let ext = extend_to_corners(&across, &[bar], 1280.0, 720.0, 13.0);
        assert_eq!(ext, across);
        // An end inside the frame is the corner itself: unchanged.
        let inner = segment(Point::new(200.0, 400.0), Point::new(1000.0, 400.0));
        assert_eq!(
            extend_to_corners(&inner, &[corner], 1280.0, 720.0, 13.0),
            inner
        );
    }

    #[test]
    fn the_beams_other_edge_widens_the_extent_far_lines_do_not() {
        // The reference runs 90..830 at y = 227; the beam's upper edge at
        // y = 200 runs on to the left border; a pipe 100 px lower runs
        // wider still, a short tilted line is no beam edge, and a piece of
        // the upper edge beyond the reference's end does not join it.
        let reference = segment(Point::new(830.0, 227.0), Point::new(90.0, 227.0));
        let upper = segment(Point::new(8.0, 200.0), Point::new(830.0, 200.5));
        let pipe = segment(Point::new(0.0, 327.0), Point::new(960.0, 327.0));
        let tilted = segment(Point::new(0.0, 215.0), Point::new(400.0, 245.0));
        let apart = segment(Point::new(840.0, 200.0), Point::new(950.0, 200.0));
        let out = beam_extent(
            &reference,
            &[upper, pipe, tilted, apart, reference],
            32.0,
            4.0,
        );
        assert!((out.end.x - 8.0).abs() < 0.5, "{:?}", out.end);
        assert!((out.start.x - 830.0).abs() < 0.5, "{:?}", out.start);
        assert!(
            (out.end.y - 227.0).abs() < 0.5,
            "stays on the reference line"
        );
    }

    #[test]
    fn runs_of_the_same_line_join_across_a_short_break_only() {
        // The reference runs 90..600 at y = 227; the same edge goes on
        // from 620 to 900 after a snow particle (fitted 3.5 px off at one
        // end), and again from 1000; a run beside it, 5 px lower, is a
        // parallel edge that does not overlap the reference.
        let reference = segment(Point::new(90.0, 227.0), Point::new(600.0, 227.0));
        let on = segment(Point::new(620.0, 230.5), Point::new(900.0, 227.0));
        let far = segment(Point::new(1000.0, 227.0), Point::new(1200.0, 227.0));
        let beside = segment(Point::new(610.0, 232.0), Point::new(700.0, 232.0));
        let out = beam_extent(&reference, &[on, far, beside], 32.0, 4.0);
        assert!((out.start.x - 90.0).abs() < 0.5, "{:?}", out.start);
        assert!((out.end.x - 900.0).abs() < 1.0, "{:?}", out.end);
        let alone = beam_extent(&reference, &[far, beside], 32.0, 4.0);
        assert!((alone.end.x - 600.0).abs() < 0.5, "{:?}", alone.end);
        // Chained: a second short break after the first.
        let next = segment(Point::new(920.0, 227.0), Point::new(990.0, 227.0));
        let chained = beam_extent(&reference, &[far, next, on], 32.0, 4.0);
        assert!((chained.end.x - 1200.0).abs() < 1.0, "{:?}", chained.end);
    }

    #[test]
    fn faded_ends_reach_the_corner_lines_that_reach_the_edge() {
        let frame = (960.0, 540.0);
        // The edge's pixels show from 364 to 652 on row 186; the corners'
        // vertical edges start at the edge near x = 172 and x = 955.
        let seen = segment(Point::new(364.0, 186.0), Point::new(652.0, 186.0));
        let left = segment(Point::new(175.0, 200.0), Point::new(230.0, 480.0));
        let right = segment(Point::new(955.0, 195.0), Point::new(880.0, 350.0));
        // A bar on the side face, its top far below the edge.
        let bar = segment(Point::new(700.0, 330.0), Point::new(705.0, 530.0));
        let (edge, moved) = extend_faded_ends(
            &seen,
            &[left, right, bar],
            frame,
            27.0,
            81.0,
            (false, false),
        );
        assert_eq!(moved, (true, true));
        assert!((edge.start.x - 172.3).abs() < 1.0, "{:?}", edge.start);
        assert!((edge.end.x - 959.4).abs() < 1.0, "{:?}", edge.end);
        // An end a corner line meets stays; no reaching line beyond: stays.
        let (edge, moved) = extend_faded_ends(&seen, &[bar], frame, 27.0, 81.0, (true, false));
        assert_eq!(moved, (false, false));
        assert_eq!(edge, seen);
    }

    #[test]
    fn one_open_end_means_move_towards_it_even_within_tolerance() {
        let cam = Camera::from_hfov(1280, 720, 60.0, 45.0);
        // Runs out of the frame on the left; the right corner is at 1220.
        let seg = segment(Point::new(2.0, 400.0), Point::new(1220.0, 380.0));
        let frame = (1280.0, 720.0);
        let side = open_end_side(&seg, &seg, frame, 13.0, (false, true));
        assert_eq!(side, Some(-1.0));
        let t = estimate_translation(&seg, &cam, 0.03, None);
        assert_eq!(t.direction, Direction::Hold);
        let moved = t.towards_open_end(side, &seg.line, &cam, 0.03, Some(1.2));
        assert_eq!(moved.direction, Direction::Left);
        // The target moves along the edge to two tolerances left of centre.
        assert!((moved.offset_px + 2.0 * 0.03 * 1280.0).abs() < 1e-6);
        assert!(seg.line.signed_distance(moved.target).abs() < 1e-6);
        assert!(moved.offset_m.unwrap() < 0.0);
        // Both ends inside, or both at the border: no open end.
        let inner = segment(Point::new(300.0, 400.0), Point::new(990.0, 400.0));
        assert_eq!(
            open_end_side(&inner, &inner, frame, 13.0, (true, true)),
            None
        );
        // An inside end that no corner line meets is open too.
        assert_eq!(
            open_end_side(&inner, &inner, frame, 13.0, (true, false)),
            Some(1.0)
        );
        let across = segment(Point::new(1.0, 400.0), Point::new(1279.0, 400.0));
        assert_eq!(
            open_end_side(&across, &across, frame, 13.0, (false, false)),
            None
        );
        // Across the frame, with the right end moved to a corner beyond
        // it: the left end is the open one.
        let mut cornered = across;
        cornered.end = Point::new(1400.0, 400.0);
        assert_eq!(
            open_end_side(&across, &cornered, frame, 13.0, (false, false)),
            Some(-1.0)
        );
        // Or with a corner line meeting the right end at the border.
        assert_eq!(
            open_end_side(&across, &across, frame, 13.0, (false, true)),
            Some(-1.0)
        );
        // A target on the other side beyond the step (2 x 0.03 x 1280 =
        // 76.8 px) stays as measured; nearer the centre it is in doubt and
        // becomes the step towards the open end.
        let far = estimate_translation(&inner, &cam, 0.03, None);
        let mut right = far;
        right.offset_px = 120.0;
        right.direction = Direction::Right;
        assert_eq!(
            right
                .towards_open_end(Some(-1.0), &inner.line, &cam, 0.03, None)
                .direction,
            Direction::Right
        );
        right.offset_px = 50.0;
        let doubt = right.towards_open_end(Some(-1.0), &inner.line, &cam, 0.03, None);
        assert_eq!(doubt.direction, Direction::Left);
        assert!((doubt.offset_px + 76.8).abs() < 1e-6);
        // Already towards the open end: as measured, however small.
        let mut left = far;
        left.offset_px = -40.0;
        left.direction = Direction::Left;
        let kept = left.towards_open_end(Some(-1.0), &inner.line, &cam, 0.03, None);
        assert_eq!((kept.direction, kept.offset_px), (Direction::Left, -40.0));
    }

    #[test]
    fn a_corner_line_crossing_just_inside_the_run_makes_its_end_a_corner() {
        // The run ends at x = 830; the side's receding edge meets the line
        // 32 px inside, at x = 798, and reaches to 22 px above it.
        let edge = segment(Point::new(7.0, 171.0), Point::new(830.0, 171.0));
        let receding = segment(Point::new(709.0, 7.0), Point::new(786.0, 149.0));
        let crossing_x = 786.0 + (171.0 - 149.0) * (786.0 - 709.0) / (149.0 - 7.0);
        assert!((crossing_x - 798.0_f64).abs() < 1.0);
        assert!(corner_within(&edge, false, &[receding], 51.0, 72.0));
        // Not for the other end, nor when it crosses deeper inside than
        // allowed, nor when it stops far above the crossing.
        assert!(!corner_within(&edge, true, &[receding], 51.0, 72.0));
        assert!(!corner_within(&edge, false, &[receding], 20.0, 72.0));
        let short = segment(Point::new(709.0, 7.0), Point::new(740.0, 64.0));
        assert!(!corner_within(&edge, false, &[short], 51.0, 72.0));
        // A crossing beyond the end is corner_at's or extend_to_corners'.
        let beyond = segment(Point::new(760.0, 7.0), Point::new(840.0, 149.0));
        assert!(!corner_within(&edge, false, &[beyond], 51.0, 72.0));
    }

    #[test]
    fn a_corner_line_meets_the_end_a_distant_or_passing_line_does_not() {
        let end = Point::new(700.0, 300.0);
        // Starts at the beam's lower edge 20 px below the corner.
        let corner = segment(Point::new(702.0, 320.0), Point::new(760.0, 600.0));
        assert!(corner_at(end, &[corner], 30.0, 100.0));
        // On the same line but starting 300 px below: a bar, no corner.
        let bar = segment(Point::new(763.0, 600.0), Point::new(780.0, 700.0));
        assert!(!corner_at(end, &[bar], 30.0, 100.0));
        // Near the end but off its line by 80 px.
        let beside = segment(Point::new(780.0, 310.0), Point::new(800.0, 500.0));
        assert!(!corner_at(end, &[beside], 30.0, 100.0));
    }

    #[test]
    fn metric_offset_follows_the_camera_model() {
        let cam = Camera::from_hfov(1280, 720, 60.0, 45.0);
        let left = cam.project([-0.5, 2.0, -1.2]).unwrap();
        let right = cam.project([0.1, 2.0, -1.2]).unwrap();
        let t = estimate_translation(&segment(left, right), &cam, 0.03, Some(1.2));
        assert!((t.offset_m.unwrap() + 0.2).abs() < 1e-6, "{:?}", t.offset_m);
        assert_eq!(t.direction, Direction::Left);
    }
}

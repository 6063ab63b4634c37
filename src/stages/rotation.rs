//! Reference line and rotation (thesis step 1, docs/format.md section 4).

pub use super::classify::ClassifiedLine;
use super::labels::LabelBox;
use super::profile::{edge_profile, ProfileWidths};
use crate::geometry::Camera;
use crate::stages::refine::Segment;
use opencv::core::Mat;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    Left,
    Right,
    Hold,
}

impl Direction {
    /// Direction of a signed quantity (positive is right) with a hold band.
    pub fn of(value: f64, tolerance: f64) -> Self {
        if value.abs() < tolerance || value.abs() == 0.0 {
            Direction::Hold
        } else if value > 0.0 {
            Direction::Right
        } else {
            Direction::Left
        }
    }

    pub fn opposite(self) -> Self {
        match self {
            Direction::Left => Direction::Right,
            Direction::Right => Direction::Left,
            Direction::Hold => Direction::Hold,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    pub reference: ClassifiedLine,
    pub image_angle_deg: f64,
    pub psi_deg: f64,
    pub yaw_correction_deg: f64,
    pub direction: Direction,
}

/// Thesis step 1 orbit: sway opposite to the turn, then turn half of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Maneuver {
    pub sway: Direction,
    pub sway_m: f64,
    pub turn_deg: f64,
}

/// The reference edge. The thesis takes the top-surface edge (class 1-3)
/// closest to the image horizontal; that choice fixes which side to square
/// up to. Lines parallel to it in the world (same yaw through the camera
/// model, within `family_tol_deg`) are the far edge, label plates, pipes on
/// the face and the facing edge itself; the facing edge is the nearest, so
/// it is the longest in the image: departure, that one is the reference.
/// The side itself is chosen among candidates at least half as long as the
/// longest, so a short level bit of clutter does not decide it.
///
/// With `min_length` (refined lines) only lines whose supporting edge run
/// is at least that long (px) are candidates; `None` (unrefined Hough
/// lines, no extent known) is the thesis rule alone.
pub fn reference_line(
    lines: &[ClassifiedLine],
    min_length: Option<f64>,
    camera: &Camera,
    family_tol_deg: f64,
) -> Option<ClassifiedLine> {
    let candidates = reference_candidates(lines, min_length);
    // The side is chosen among the long candidates: a short straight bit
    // (plate edge, text, texture) that happens to be level must not pick it.
    let longest = candidates
        .iter()
        .map(|l| l.segment.length())
        .fold(0.0, f64::max);
    let long_enough =
        |l: &&&ClassifiedLine| min_length.is_none() || l.segment.length() >= 0.5 * longest;
    let most_horizontal = candidates.iter().filter(long_enough).min_by(|a, b| {
        let ka = a.line().image_angle_deg().abs();
        let kb = b.line().image_angle_deg().abs();
        ka.total_cmp(&kb).then(b.votes.total_cmp(&a.votes))
    })?;
    if min_length.is_none() {
        return Some(**most_horizontal);
    }
    let psi = camera.psi_deg(most_horizontal.line());
    candidates
        .iter()
        .filter(|l| (camera.psi_deg(l.line()) - psi).abs() <= family_tol_deg)
        .max_by(|a, b| a.segment.length().total_cmp(&b.segment.length()))
        .map(|l| **l)
}

/// The lines that may be the reference edge: near-horizontal (classes
/// 1-3) and, with `min_length`, refined with an edge run at least that
/// long (px).
pub fn reference_candidates(
    lines: &[ClassifiedLine],
    min_length: Option<f64>,
) -> Vec<&ClassifiedLine> {
    lines
        .iter()
        .filter(|l| l.class.is_horizontal())
        .filter(|l| min_length.is_none_or(|m| l.segment.support > 0 && l.segment.length() >= m))
        .collect()
}

pub fn estimate_rotation(
    reference: ClassifiedLine,
    camera: &Camera,
    tolerance_deg: f64,
) -> Rotation {
    let psi = camera.psi_deg(reference.line());
    let correction = -psi;
    Rotation {
        reference,
        image_angle_deg: reference.line().image_angle_deg(),
        psi_deg: psi,
        yaw_correction_deg: correction,
        direction: Direction::of(correction, tolerance_deg),
    }
}

pub fn maneuver(rotation: &Rotation, sway_m: f64) -> Maneuver {
    if rotation.direction == Direction::Hold {
        return Maneuver {
            sway: Direction::Hold,
            sway_m: 0.0,
            turn_deg: 0.0,
        };
    }
    Maneuver {
        sway: rotation.direction.opposite(),
        sway_m,
        turn_deg: rotation.yaw_correction_deg / 2.0,
    }
}

/// The rules that decide which lines may bound the top surface.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceRules {
    /// Departure `ridges`: a thin line with the same surface on both sides
    /// is not an edge.
    pub ridges: bool,
    /// Departure `label-lines`: a line within a label plate is not an edge.
    pub label_lines: bool,
    /// Frame height over the reference height: the profile's widths scale.
    pub scale: f64,
}

/// The lines that may be surface edges. A reference edge bounds the top
/// surface, so it is a step in brightness; a thin line with the same
/// surface on both sides (a cable or pipe on the seabed, a crack, a seam)
/// is not. Nor is a line that lies within a label plate (its text, its
/// rim): the thesis's mask meant to erase plates, but a plate whose colour
/// falls short of the mask's threshold stays. Near-vertical lines all stay.
pub fn surface_edges(
    lines: &[ClassifiedLine],
    gray: &Mat,
    labels: &[LabelBox],
    rules: SurfaceRules,
) -> Vec<ClassifiedLine> {
    let k = rules.scale;
    lines
        .iter()
        .filter(|l| {
            if !l.class.is_horizontal() {
                return true;
            }
            let ridge = rules.ridges && {
                let w = edge_widths(k);
                edge_profile(gray, &l.segment, w.core, w.near, w.far)
            }
            .is_ok_and(|pr| !pr.is_surface_edge());
            let on_label = rules.label_lines
                && labels
                    .iter()
                    .any(|b| within_box(&l.segment, b, label_margin(b, k)));
            !ridge && !on_label
        })
        .copied()
        .collect()
}

/// The cross-section of a candidate edge (px at 720 rows): its core
/// band, and the near and far distances its sides are sampled between
/// (a blur width and more from the line, where the surfaces are plain).
const PROFILE_CORE_PX: f64 = 1.5;
const PROFILE_NEAR_PX: f64 = 6.0;
const PROFILE_FAR_PX: f64 = 15.0;

/// The cross-section of a candidate edge in a frame `scale` times the
/// reference height.
pub fn edge_widths(scale: f64) -> ProfileWidths {
    ProfileWidths {
        core: PROFILE_CORE_PX * scale,
        near: PROFILE_NEAR_PX * scale,
        far: PROFILE_FAR_PX * scale,
    }
}

/// A line within this many px (at 720 rows) of a label box is the box's:
/// its rim is drawn a pixel or two outside the ink.
const LABEL_MARGIN_PX: f64 = 3.0;

/// How far outside label box `b` a line may end and still be the plate's
/// (px, in a frame `k` times the reference height): the rim is drawn a
/// pixel or two outside the ink, and a box found from the plate's own
/// boundary can fall a few percent short of its blurred rim.
pub fn label_margin(b: &LabelBox, k: f64) -> f64 {
    LABEL_MARGIN_PX * k + LABEL_RIM_SHARE * b.w.min(b.h) as f64
}

/// The share of a label box's short side its rim may lie outside it.
const LABEL_RIM_SHARE: f64 = 0.05;

/// Whether most of `segment` (at least [`LABEL_LINE_SHARE`] of its length)
/// lies inside `b` grown by `margin` px: a plate's rim or text. A plate
/// partly hidden or boxed a little short still holds most of its rim.
pub fn within_box(segment: &Segment, b: &LabelBox, margin: f64) -> bool {
    let (x0, y0) = (b.x as f64 - margin, b.y as f64 - margin);
    let (x1, y1) = ((b.x + b.w) as f64 + margin, (b.y + b.h) as f64 + margin);
    let (p, q) = (segment.start, segment.end);
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    // Liang-Barsky: the parameter range [t0, t1] of the segment inside.
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (d, lo, hi, v) in [(dx, x0, x1, p.x), (dy, y0, y1, p.y)] {
        if d.abs() < 1e-12 {
            if v < lo || v > hi {
                return false;
            }
            continue;
        }
        let (a, c) = ((lo - v) / d, (hi - v) / d);
        t0 = t0.max(a.min(c));
        t1 = t1.min(a.max(c));
    }
    t1 - t0 >= LABEL_LINE_SHARE
}

/// The share of a line's length inside a label box that makes it the
/// plate's.
pub const LABEL_LINE_SHARE: f64 = 0.7;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Line;
    use crate::geometry::Point;
    use crate::stages::classify::classify;

    fn classified(a: Point, b: Point) -> ClassifiedLine {
        let line = Line::through(a, b);
        ClassifiedLine {
            segment: Segment {
                line,
                start: a,
                end: b,
                support: 100,
            },
            class: classify(&line).unwrap(),
            votes: 100.0,
        }
    }

    fn camera() -> Camera {
        Camera::from_hfov(1280, 720, 2.0 * (0.8f64).atan().to_degrees(), 45.0)
    }

    #[test]
    fn reference_is_the_most_horizontal_top_edge() {
        let cam = camera();
        let steep = classified(Point::new(0.0, 400.0), Point::new(640.0, 200.0));
        let flat = classified(Point::new(101.0, 132.0), Point::new(869.0, 69.0));
        let vertical = classified(Point::new(300.0, 0.0), Point::new(310.0, 700.0));
        let r = reference_line(&[steep, vertical, flat], Some(100.0), &cam, 3.0).unwrap();
        assert_eq!(r, flat);
        assert!(reference_line(&[vertical], Some(100.0), &cam, 3.0).is_none());
        // Too short to be a module edge: the steeper long line wins.
        let stub = classified(Point::new(500.0, 300.0), Point::new(560.0, 300.0));
        assert_eq!(
            reference_line(&[steep, stub], Some(100.0), &cam, 3.0).unwrap(),
            steep
        );
        assert_eq!(
            reference_line(&[steep, stub], None, &cam, 3.0).unwrap(),
            stub
        );
        let mut unsupported = flat;
        unsupported.segment.support = 0;
        assert_eq!(
            reference_line(&[steep, unsupported], Some(100.0), &cam, 3.0).unwrap(),
            steep
        );
    }

    #[test]
    fn facing_edge_is_the_longest_of_the_parallel_family() {
        // Square on (psi 0): the far edge is short and high, a label edge
        // shorter, the facing edge long and low; all level in the image.
        let cam = camera();
        let far = classified(Point::new(500.0, 40.0), Point::new(780.0, 40.0));
        let label = classified(Point::new(560.0, 200.0), Point::new(700.0, 200.0));
        let near = classified(Point::new(200.0, 500.0), Point::new(1080.0, 500.0));
        let r = reference_line(&[far, label, near], Some(100.0), &cam, 3.0).unwrap();
        assert_eq!(r, near);
        // Thesis rule without extents: simply the most horizontal.
        assert_eq!(
            reference_line(&[far, label, near], None, &cam, 3.0)
                .unwrap()
                .class,
            far.class
        );
    }

    #[test]
    fn line_rising_right_means_turn_left() {
        let r = estimate_rotation(
            classified(Point::new(101.0, 132.0), Point::new(869.0, 69.0)),
            &camera(),
            1.0,
        );
        assert!(r.image_angle_deg > 0.0);
        assert!((r.psi_deg - 10.0).abs() < 0.05);
        assert!((r.yaw_correction_deg + 10.0).abs() < 0.05);
        assert_eq!(r.direction, Direction::Left);
        let m = maneuver(&r, 0.85);
        assert_eq!(m.sway, Direction::Right);
        assert!((m.turn_deg + 5.0).abs() < 0.05);
    }

    #[test]
    fn level_line_holds() {
        let r = estimate_rotation(
            classified(Point::new(100.0, 300.0), Point::new(1100.0, 300.0)),
            &camera(),
            1.0,
        );
        assert!(r.psi_deg.abs() < 1e-9);
        assert_eq!(r.direction, Direction::Hold);
        assert_eq!(maneuver(&r, 0.85).sway, Direction::Hold);
    }

    #[test]
    fn a_line_mostly_inside_a_label_box_is_the_plates() {
        let b = LabelBox {
            x: 100,
            y: 100,
            w: 200,
            h: 60,
            ink: 0.2,
            text: None,
            quad: None,
        };
        let seg = |a: Point, c: Point| Segment {
            line: Line::through(a, c),
            start: a,
            end: c,
            support: 10,
        };
        // The rim, running a little past the box at one end.
        let rim = seg(Point::new(80.0, 158.0), Point::new(300.0, 158.0));
        assert!(within_box(&rim, &b, 2.0));
        // A long edge crossing the box: mostly outside.
        let edge = seg(Point::new(0.0, 130.0), Point::new(640.0, 130.0));
        assert!(!within_box(&edge, &b, 2.0));
        // Level, beside the box.
        let beside = seg(Point::new(100.0, 200.0), Point::new(300.0, 200.0));
        assert!(!within_box(&beside, &b, 2.0));
        let vertical = seg(Point::new(150.0, 90.0), Point::new(150.0, 150.0));
        assert!(within_box(&vertical, &b, 2.0));
    }

    #[test]
    fn direction_tolerance_band() {
        assert_eq!(Direction::of(0.5, 1.0), Direction::Hold);
        assert_eq!(Direction::of(-1.5, 1.0), Direction::Left);
        assert_eq!(Direction::of(2.0, 1.0), Direction::Right);
        assert_eq!(Direction::of(0.0, 0.0), Direction::Hold);
    }
}

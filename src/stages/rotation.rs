//! Reference line and rotation (thesis step 1, docs/format.md section 4).

pub use super::classify::ClassifiedLine;
use super::labels::LabelBox;
use super::profile::edge_profile;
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
            let ridge = rules.ridges
                && edge_profile(
                    gray,
                    &l.segment,
                    PROFILE_CORE_PX * k,
                    PROFILE_NEAR_PX * k,
                    PROFILE_FAR_PX * k,
                )
                .is_ok_and(|pr| !pr.is_surface_edge());
            let on_label = rules.label_lines
                && labels
                    .iter()
                    .any(|b| within_box(&l.segment, b, LABEL_MARGIN_PX * k));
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

/// A line within this many px (at 720 rows) of a label box is the box's:
/// its rim is drawn a pixel or two outside the ink.
const LABEL_MARGIN_PX: f64 = 3.0;

/// Both ends of `segment` inside `b` grown by `margin` px.
pub fn within_box(segment: &Segment, b: &LabelBox, margin: f64) -> bool {
    let inside = |q: crate::geometry::Point| {
        q.x >= b.x as f64 - margin
            && q.x <= (b.x + b.w) as f64 + margin
            && q.y >= b.y as f64 - margin
            && q.y <= (b.y + b.h) as f64 + margin
    };
    inside(segment.start) && inside(segment.end)
}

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
    fn direction_tolerance_band() {
        assert_eq!(Direction::of(0.5, 1.0), Direction::Hold);
        assert_eq!(Direction::of(-1.5, 1.0), Direction::Left);
        assert_eq!(Direction::of(2.0, 1.0), Direction::Right);
        assert_eq!(Direction::of(0.0, 0.0), Direction::Hold);
    }
}

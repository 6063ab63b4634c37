//! Lateral target: the midpoint of the reference edge (SPEC section 4).

use super::refine::Segment;
use super::rotation::Direction;
use crate::geometry::{Camera, Point};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Translation {
    pub target: Point,
    pub offset_px: f64,
    pub offset_m: Option<f64>,
    pub direction: Direction,
}

/// `tolerance` is a fraction of the frame width; `camera_height_m` is the
/// camera's height above the top surface, for the metric offset.
pub fn estimate_translation(
    reference: &Segment,
    camera: &Camera,
    tolerance: f64,
    camera_height_m: Option<f64>,
) -> Translation {
    let target = reference.midpoint();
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
    fn metric_offset_follows_the_camera_model() {
        let cam = Camera::from_hfov(1280, 720, 60.0, 45.0);
        let left = cam.project([-0.5, 2.0, -1.2]).unwrap();
        let right = cam.project([0.1, 2.0, -1.2]).unwrap();
        let t = estimate_translation(&segment(left, right), &cam, 0.03, Some(1.2));
        assert!((t.offset_m.unwrap() + 0.2).abs() < 1e-6, "{:?}", t.offset_m);
        assert_eq!(t.direction, Direction::Left);
    }
}

//! The per-frame suggestion: rotation first (thesis step 1), then the
//! sideways move (step 2).

use super::rotation::{Direction, Rotation};
use super::translation::Translation;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Suggestion {
    RotateLeft,
    RotateRight,
    MoveLeft,
    MoveRight,
    Hold,
    Search,
}

impl Suggestion {
    pub const ALL: [Suggestion; 6] = [
        Suggestion::RotateLeft,
        Suggestion::RotateRight,
        Suggestion::MoveLeft,
        Suggestion::MoveRight,
        Suggestion::Hold,
        Suggestion::Search,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Suggestion::RotateLeft => "rotate_left",
            Suggestion::RotateRight => "rotate_right",
            Suggestion::MoveLeft => "move_left",
            Suggestion::MoveRight => "move_right",
            Suggestion::Hold => "hold",
            Suggestion::Search => "search",
        }
    }
}

/// Without a reference edge there is no top surface to square up to, so
/// the pilot has to search, even if vertical lines are in view.
pub fn suggest(rotation: Option<&Rotation>, translation: Option<&Translation>) -> Suggestion {
    let Some(rotation) = rotation else {
        return Suggestion::Search;
    };
    match rotation.direction {
        Direction::Left => Suggestion::RotateLeft,
        Direction::Right => Suggestion::RotateRight,
        Direction::Hold => match translation.map(|t| t.direction) {
            Some(Direction::Left) => Suggestion::MoveLeft,
            Some(Direction::Right) => Suggestion::MoveRight,
            _ => Suggestion::Hold,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Line, Point};
    use crate::stages::classify::LineClass;
    use crate::stages::refine::Segment;
    use crate::stages::rotation::ClassifiedLine;

    fn rotation(direction: Direction) -> Rotation {
        let line = Line::new(300.0, 1.57);
        Rotation {
            reference: ClassifiedLine {
                segment: Segment {
                    line,
                    start: Point::new(0.0, 300.0),
                    end: Point::new(600.0, 300.0),
                    support: 10,
                },
                class: LineClass(1),
                votes: 10.0,
            },
            image_angle_deg: 0.0,
            psi_deg: 0.0,
            yaw_correction_deg: 0.0,
            direction,
        }
    }

    fn translation(direction: Direction) -> Translation {
        Translation {
            target: Point::new(0.0, 0.0),
            offset_px: 0.0,
            offset_m: None,
            direction,
        }
    }

    #[test]
    fn rotation_comes_before_the_sideways_move() {
        let t = translation(Direction::Right);
        assert_eq!(
            suggest(Some(&rotation(Direction::Left)), Some(&t)),
            Suggestion::RotateLeft
        );
        assert_eq!(
            suggest(Some(&rotation(Direction::Right)), Some(&t)),
            Suggestion::RotateRight
        );
        assert_eq!(
            suggest(Some(&rotation(Direction::Hold)), Some(&t)),
            Suggestion::MoveRight
        );
        let l = translation(Direction::Left);
        assert_eq!(
            suggest(Some(&rotation(Direction::Hold)), Some(&l)),
            Suggestion::MoveLeft
        );
        let h = translation(Direction::Hold);
        assert_eq!(
            suggest(Some(&rotation(Direction::Hold)), Some(&h)),
            Suggestion::Hold
        );
        assert_eq!(suggest(None, Some(&t)), Suggestion::Search);
        assert_eq!(Suggestion::MoveLeft.as_str(), "move_left");
    }
}

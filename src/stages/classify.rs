//! Six-way line classification (thesis section 2.6.6, SPEC section 2 table).

use crate::geometry::Line;
use serde::Serialize;

/// Class 1-3: near-horizontal (top-surface edges); 4-6: near-vertical.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct LineClass(pub u8);

impl LineClass {
    pub fn is_horizontal(self) -> bool {
        (1..=3).contains(&self.0)
    }

    pub fn is_vertical(self) -> bool {
        (4..=6).contains(&self.0)
    }
}

const K: f64 = 0.707;

/// Class of a normalised line, or `None` for a normal direction that no
/// line crossing the image can have (both cosine and sine negative).
/// Ranges are tested in class order, so boundary ties go to the lower class.
pub fn classify(line: &Line) -> Option<LineClass> {
    let (c, s) = line.normal();
    let class = if (0.0..=K).contains(&c) && s > K && s <= 1.0 {
        1
    } else if (-K..=0.0).contains(&c) && s > K && s <= 1.0 {
        2
    } else if (0.0..=K).contains(&c) && (-1.0..-K).contains(&s) {
        3
    } else if c > K && c <= 1.0 && (-K..=0.0).contains(&s) {
        4
    } else if c > K && c <= 1.0 && (0.0..=K).contains(&s) {
        5
    } else if (-1.0..-K).contains(&c) && (0.0..=K).contains(&s) {
        6
    } else if c >= 0.0 && s >= 0.0 {
        // SPEC's 0.707 leaves a sliver around 45 degrees between classes
        // 1 and 5 (and 3/4, 2/6) uncovered: a boundary tie, so the lower class.
        1
    } else if c >= 0.0 {
        3
    } else if s >= 0.0 {
        2
    } else {
        return None;
    };
    Some(LineClass(class))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    fn class_of(a: (f64, f64), b: (f64, f64)) -> Option<u8> {
        classify(&Line::through(Point::new(a.0, a.1), Point::new(b.0, b.1))).map(|c| c.0)
    }

    #[test]
    fn one_line_of_each_class() {
        // Rising to the right, crossing the image: normal in the first quadrant.
        assert_eq!(class_of((0.0, 300.0), (640.0, 250.0)), Some(1));
        // Falling to the right: normal in the second quadrant.
        assert_eq!(class_of((0.0, 250.0), (640.0, 300.0)), Some(2));
        // Steep line (about 40 degrees) crossing the top-left corner region:
        // rho >= 0 forces the normal below the x axis.
        let l = Line::new(100.0, 1.5 * std::f64::consts::PI + 0.3);
        assert_eq!(classify(&l).map(|c| c.0), Some(3));
        let l4 = Line::new(300.0, -0.1);
        assert_eq!(classify(&l4).map(|c| c.0), Some(4));
        let l5 = Line::new(300.0, 0.1);
        assert_eq!(classify(&l5).map(|c| c.0), Some(5));
        let l6 = Line::new(100.0, std::f64::consts::PI - 0.1);
        assert_eq!(classify(&l6).map(|c| c.0), Some(6));
    }

    #[test]
    fn ties_go_to_the_lower_class() {
        // Exactly horizontal: c = 0 is in both class 1 and 2.
        assert_eq!(
            classify(&Line::new(200.0, std::f64::consts::FRAC_PI_2)).map(|c| c.0),
            Some(1)
        );
        // Exactly vertical: s = 0 is in both class 4 and 5.
        assert_eq!(classify(&Line::new(200.0, 0.0)).map(|c| c.0), Some(4));
    }

    #[test]
    fn the_45_degree_sliver_goes_to_the_lower_class() {
        let q = std::f64::consts::FRAC_PI_4;
        assert_eq!(classify(&Line::new(55.0, q)).map(|c| c.0), Some(1));
        assert_eq!(
            classify(&Line::new(55.0, std::f64::consts::PI - q)).map(|c| c.0),
            Some(2)
        );
        assert_eq!(
            classify(&Line::new(55.0, std::f64::consts::TAU - q)).map(|c| c.0),
            Some(3)
        );
    }

    #[test]
    fn impossible_normals_have_no_class() {
        assert_eq!(
            classify(&Line::new(10.0, 1.25 * std::f64::consts::PI)),
            None
        );
    }

    #[test]
    fn every_line_through_the_image_has_a_class() {
        for i in 0..3600 {
            let theta = i as f64 * std::f64::consts::TAU / 3600.0;
            let line = Line::new(5.0 + (i % 400) as f64, theta);
            if line.clip(640.0, 480.0).is_some() {
                assert!(classify(&line).is_some(), "theta {theta} rho {}", line.rho);
            }
        }
    }
}

//! Six-way line classification (thesis section 2.6.6, docs/format.md section 3 table).

use super::merge::MergedLine;
use super::refine::{refine, RefineConfig, Segment};
use crate::geometry::{Line, Point};
use crate::imaging::edge_index::EdgeIndex;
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
        // The 0.707 of the class table leaves a sliver around 45 degrees between classes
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

/// A merged, refined, classified line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassifiedLine {
    pub segment: Segment,
    pub class: LineClass,
    pub votes: f64,
}

impl ClassifiedLine {
    pub fn line(&self) -> &Line {
        &self.segment.line
    }
}

/// The edge pixels that merged lines are refined on (departure
/// `refine-lines`), and where the edge detector could see.
pub struct EdgeEvidence<'a> {
    pub points: &'a EdgeIndex,
    pub config: RefineConfig,
    /// The frame, px.
    pub size: (f64, f64),
    /// Whether a pixel was visible to the edge detector (not masked).
    pub observed: &'a dyn Fn(Point) -> bool,
}

impl EdgeEvidence<'_> {
    pub fn refine(&self, line: &Line) -> Segment {
        refine(
            line,
            self.points,
            &self.config,
            self.size.0,
            self.size.1,
            self.observed,
        )
    }
}

/// The merged lines as classified segments, strongest first. With
/// `evidence` each is refined on its edge pixels and dropped without an
/// edge run; without, Hough's line clipped to the frame (the thesis).
/// Lines whose normal no image line can have are dropped.
pub fn classify_merged(
    merged: &[MergedLine],
    evidence: Option<&EdgeEvidence>,
    (w, h): (f64, f64),
) -> Vec<ClassifiedLine> {
    merged
        .iter()
        .filter_map(|m| {
            let segment = match evidence {
                Some(e) => {
                    let s = refined_group(m, e);
                    // A Hough peak without a run of edge pixels along it
                    // is votes gathered across texture and snow, not an
                    // edge: dropped (drawn, it would span the frame; kept,
                    // it pulls the vanishing point and corners).
                    if s.support == 0 {
                        return None;
                    }
                    s
                }
                None => {
                    let (a, b) = m.line.clip(w, h)?;
                    Segment {
                        line: m.line,
                        start: a,
                        end: b,
                        support: 0,
                    }
                }
            };
            Some(ClassifiedLine {
                segment,
                class: classify(&segment.line)?,
                votes: m.votes,
            })
        })
        .collect()
}

/// Refines a group from its mean (the thesis's line), and from its
/// strongest member when the mean lies between edges; a near-horizontal
/// group (a reference candidate, whose extent is the lateral target) keeps
/// the longer of the two runs: it can hold both edges of a beam and a
/// broken line between them, where the mean finds a short run of that line
/// and the member its whole edge.
fn refined_group(m: &MergedLine, e: &EdgeEvidence) -> Segment {
    let horizontal = classify(&m.line).is_some_and(|c| c.is_horizontal());
    let s = e.refine(&m.line);
    if m.members > 1 && (s.support == 0 || horizontal) {
        let t = e.refine(&m.seed);
        if t.support > s.support {
            return t;
        }
    }
    s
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

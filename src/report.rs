//! SPEC section 5's per-frame JSON object ("guidance line").

use crate::pipeline::FrameAnalysis;
use crate::stages::rotation::Direction;
use crate::stages::suggestion::Suggestion;
use serde::Serialize;

fn round(v: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    let r = (v * k).round() / k;
    // JSON has no NaN or infinity; the pipeline never makes them, but a
    // stray one must not make the line unparsable.
    if r.is_finite() {
        r
    } else {
        0.0
    }
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct GuidanceLine {
    pub frame: u64,
    pub pts_ms: f64,
    pub lines: LinesJson,
    pub rotation: Option<RotationJson>,
    pub maneuver: Option<ManeuverJson>,
    pub vanishing_point: Option<PointJson>,
    pub translation: Option<TranslationJson>,
    pub labels: Vec<LabelJson>,
    pub suggestion: Suggestion,
    /// Present (true) when the reference edge was chosen to continue the
    /// edge tracked over the previous video frames (not in SPEC's list:
    /// an added field).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub reference_from_track: bool,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct LinesJson {
    pub hough: usize,
    pub merged: usize,
    pub by_class: [usize; 6],
    /// `[rho, theta, class]` per merged line.
    pub items: Vec<(f64, f64, u8)>,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct ReferenceLineJson {
    pub rho: f64,
    pub theta: f64,
    pub class: u8,
    /// The visible extent of the edge, `[[x1, y1], [x2, y2]]`.
    pub segment: [[f64; 2]; 2],
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct RotationJson {
    pub image_angle_deg: f64,
    pub psi_deg: f64,
    pub yaw_correction_deg: f64,
    pub direction: Direction,
    pub reference_line: ReferenceLineJson,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct ManeuverJson {
    pub sway: Direction,
    pub sway_m: f64,
    pub turn_deg: f64,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct PointJson {
    pub x: f64,
    pub y: f64,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct TranslationJson {
    pub offset_px: f64,
    pub direction: Direction,
    /// The lateral target (midpoint of the reference edge) in pixels.
    pub target: PointJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<f64>,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct LabelJson {
    pub bbox: [i32; 4],
}

impl GuidanceLine {
    pub fn new(frame: u64, pts_ms: f64, a: &FrameAnalysis) -> Self {
        let point = |p: crate::geometry::Point| PointJson {
            x: round(p.x, 1),
            y: round(p.y, 1),
        };
        GuidanceLine {
            frame,
            pts_ms: round(pts_ms, 3),
            lines: LinesJson {
                hough: a.hough_count,
                merged: a.lines.len(),
                by_class: a.by_class(),
                items: a
                    .lines
                    .iter()
                    .map(|l| (round(l.line().rho, 2), round(l.line().theta, 5), l.class.0))
                    .collect(),
            },
            rotation: a.rotation.as_ref().map(|r| {
                let s = &r.reference.segment;
                RotationJson {
                    image_angle_deg: round(r.image_angle_deg, 3),
                    psi_deg: round(r.psi_deg, 3),
                    yaw_correction_deg: round(r.yaw_correction_deg, 3),
                    direction: r.direction,
                    reference_line: ReferenceLineJson {
                        rho: round(s.line.rho, 2),
                        theta: round(s.line.theta, 5),
                        class: r.reference.class.0,
                        segment: [
                            [round(s.start.x, 1), round(s.start.y, 1)],
                            [round(s.end.x, 1), round(s.end.y, 1)],
                        ],
                    },
                }
            }),
            maneuver: a.maneuver.as_ref().map(|m| ManeuverJson {
                sway: m.sway,
                sway_m: round(m.sway_m, 3),
                turn_deg: round(m.turn_deg, 3),
            }),
            vanishing_point: a.vanishing_point.map(point),
            translation: a.translation.as_ref().map(|t| TranslationJson {
                offset_px: round(t.offset_px, 1),
                direction: t.direction,
                target: point(t.target),
                offset_m: t.offset_m.map(|m| round(m, 3)),
            }),
            labels: a
                .labels
                .iter()
                .map(|l| LabelJson { bbox: l.bbox() })
                .collect(),
            suggestion: a.suggestion,
            reference_from_track: a.reference_from_track,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_never_emits_non_finite_numbers() {
        assert_eq!(round(f64::NAN, 2), 0.0);
        assert_eq!(round(1.23456, 2), 1.23);
        assert_eq!(round(-0.005, 1), -0.0);
    }
}

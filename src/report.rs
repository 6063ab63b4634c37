//! docs/format.md section 4's per-frame JSON object ("guidance line").

use crate::pipeline::FrameAnalysis;
use crate::stages::rotation::Direction;
use crate::stages::suggestion::Suggestion;
use serde::{Deserialize, Serialize};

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

///
/// One type for writing (`guide`, `frame`) and reading back (`diff`).
/// Reading is lenient like the untyped reading it replaced: unknown fields
/// are ignored, and a line needs only `frame`; a missing part reads as
/// absent (`None`, empty, zero, `search`: what a frame where nothing was
/// found says). Writing is unaffected by the defaults.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct GuidanceLine {
    pub frame: u64,
    #[serde(default)]
    pub pts_ms: f64,
    #[serde(default)]
    pub lines: LinesJson,
    #[serde(default)]
    pub rotation: Option<RotationJson>,
    #[serde(default)]
    pub maneuver: Option<ManeuverJson>,
    #[serde(default)]
    pub vanishing_point: Option<PointJson>,
    #[serde(default)]
    pub translation: Option<TranslationJson>,
    #[serde(default)]
    pub labels: Vec<LabelJson>,
    #[serde(default = "no_suggestion")]
    pub suggestion: Suggestion,
    /// Present (true) when the reference edge was chosen to continue the
    /// edge tracked over the previous video frames (not in the format's base list:
    /// an added field, absent from older lines).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reference_from_track: bool,
}

/// A line read without a suggestion says what a frame without structure
/// says.
fn no_suggestion() -> Suggestion {
    Suggestion::Search
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
pub struct LinesJson {
    pub hough: usize,
    pub merged: usize,
    pub by_class: [usize; 6],
    /// `[rho, theta, class]` per merged line.
    pub items: Vec<(f64, f64, u8)>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ReferenceLineJson {
    pub rho: f64,
    pub theta: f64,
    pub class: u8,
    /// The visible extent of the edge, `[[x1, y1], [x2, y2]]`.
    pub segment: [[f64; 2]; 2],
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RotationJson {
    pub image_angle_deg: f64,
    pub psi_deg: f64,
    pub yaw_correction_deg: f64,
    pub direction: Direction,
    pub reference_line: ReferenceLineJson,
    /// How sure the frame is that the reference line is a top-surface edge.
    #[serde(default)]
    pub confidence: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ManeuverJson {
    pub sway: Direction,
    pub sway_m: f64,
    pub turn_deg: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct PointJson {
    pub x: f64,
    pub y: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct TranslationJson {
    pub offset_px: f64,
    pub direction: Direction,
    /// The lateral target (midpoint of the reference edge) in pixels.
    pub target: PointJson,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<f64>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct LabelJson {
    pub bbox: [i32; 4],
    /// The plate's text; null where it was not read (`--read-text` off)
    /// or not read surely.
    #[serde(default)]
    pub text: Option<String>,
    #[serde(default)]
    pub text_confidence: Option<f64>,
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
                    confidence: a.reference.map_or(0.0, |c| round(c.confidence, 3)),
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
                .map(|l| LabelJson {
                    bbox: l.bbox(),
                    text: l.text.map(|t| t.as_str().to_string()),
                    text_confidence: l.text.map(|t| round(t.confidence, 3)),
                })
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

    fn full_line() -> GuidanceLine {
        GuidanceLine {
            frame: 8,
            pts_ms: 266.667,
            lines: LinesJson {
                hough: 12,
                merged: 2,
                by_class: [1, 1, 0, 0, 0, 0],
                items: vec![(101.25, 1.23457, 0), (-3.5, 0.01234, 1)],
            },
            rotation: Some(RotationJson {
                image_angle_deg: -2.5,
                psi_deg: 1.25,
                yaw_correction_deg: -1.25,
                direction: Direction::Left,
                reference_line: ReferenceLineJson {
                    rho: 101.25,
                    theta: 1.23457,
                    class: 0,
                    segment: [[0.0, 10.5], [639.0, 12.0]],
                },
                confidence: 0.875,
            }),
            maneuver: Some(ManeuverJson {
                sway: Direction::Right,
                sway_m: 0.125,
                turn_deg: -1.25,
            }),
            vanishing_point: Some(PointJson { x: 320.5, y: -40.0 }),
            translation: Some(TranslationJson {
                offset_px: 12.5,
                direction: Direction::Right,
                target: PointJson { x: 300.0, y: 11.2 },
                offset_m: Some(0.031),
            }),
            labels: vec![LabelJson {
                bbox: [10, 20, 30, 40],
                text: None,
                text_confidence: None,
            }],
            suggestion: Suggestion::RotateLeft,
            reference_from_track: true,
        }
    }

    #[test]
    fn a_written_line_reads_back_equal_and_rewrites_to_the_same_bytes() {
        let mut line = full_line();
        for _ in 0..2 {
            let text = serde_json::to_string(&line).unwrap();
            let back: GuidanceLine = serde_json::from_str(&text).unwrap();
            assert_eq!(back, line);
            assert_eq!(serde_json::to_string(&back).unwrap(), text);
            // The optional parts absent: skipped when written, absent when read.
            line.rotation = None;
            line.translation.as_mut().unwrap().offset_m = None;
            line.reference_from_track = false;
        }
        let text = serde_json::to_string(&line).unwrap();
        assert!(!text.contains("offset_m") && !text.contains("reference_from_track"));
        assert!(text.contains("\"rotation\":null"));
    }

    #[test]
    fn reading_is_lenient_about_extra_and_missing_fields() {
        let mut v = serde_json::to_value(full_line()).unwrap();
        v["from_a_newer_version"] = serde_json::json!({"x": 1});
        v["rotation"]["extra"] = serde_json::json!(true);
        v.as_object_mut().unwrap().remove("reference_from_track");
        let back: GuidanceLine = serde_json::from_value(v).unwrap();
        assert!(!back.reference_from_track);
        assert_eq!(back.rotation, full_line().rotation);

        let bare: GuidanceLine = serde_json::from_str(r#"{"frame": 3}"#).unwrap();
        assert_eq!(bare.frame, 3);
        assert_eq!(bare.suggestion, Suggestion::Search);
        assert!(bare.rotation.is_none() && bare.labels.is_empty());
        assert_eq!(bare.lines, LinesJson::default());

        assert!(serde_json::from_str::<GuidanceLine>(r#"{"pts_ms": 1.0}"#).is_err());
        assert!(
            serde_json::from_str::<GuidanceLine>(r#"{"frame": 1, "suggestion": "dive"}"#).is_err()
        );
    }
}

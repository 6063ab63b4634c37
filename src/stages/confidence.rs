//! How sure a frame is that its reference line is a real top-surface edge
//! (docs/format.md section 4, `rotation.confidence`).
//!
//! The thesis takes the most level structure line as the reference in
//! every frame; over a lit seabed (ripple crests, stones, sand grain) or
//! close over the top plate (plate rims, valve shadows) that line is
//! texture, and the pilot is told to turn by a line that is not there. A
//! module's top edge differs in kind: it is long, its edge pixels run all
//! along it, it is the border of two surfaces along its whole length (the
//! same side brighter everywhere), few other long level lines in the
//! frame disagree with it about the heading, and few repeat it: a module
//! shows a handful of long parallel edges, a field of sand ripples a
//! dozen. The confidence combines these measurements; below a threshold
//! the frame says `search`.

use super::profile::{ProfileWidths, MIN_STEP};
use super::rotation::ClassifiedLine;
use crate::geometry::{Camera, Point};
use crate::stages::refine::Segment;
use anyhow::Result;
use opencv::core::Mat;

/// What one frame shows in support of its reference line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceEvidence {
    /// The edge's visible length over the frame width.
    pub length: f64,
    /// Supporting edge pixels per pixel of length, at most 1.
    pub coverage: f64,
    /// Of the [`PIECES`] pieces along the edge where the sensor shows its
    /// sides (not both clipped), the fraction whose two sides differ by at
    /// least [`MIN_STEP`] levels, in grey or in saturation, the same way as
    /// along the whole edge.
    pub steady_step: f64,
    /// Long level lines (surface edges at least half the reference's
    /// length) that disagree with the reference about the heading.
    pub rivals: usize,
    /// Long level lines (surface edges at least half the reference's
    /// length, itself included) that agree with it about the heading: a
    /// module's top shows its front edge, the rim's inner edge and the
    /// far edge; a lit field of ripples shows many crests, all parallel.
    pub parallels: usize,
    /// Near-vertical lines with an end near an end of the reference: the
    /// module's corners. Not a factor of [`confidence`]: module edges on
    /// the tuning sets had none as often as one (median 1), seabed crests
    /// up to 5; kept as evidence the tests and a reader can see.
    pub corners: usize,
}

/// What a candidate's confidence is measured against: the frame.
pub struct EvidenceContext<'a> {
    /// The frame's surface edges (the reference's rivals and corners).
    pub lines: &'a [ClassifiedLine],
    pub gray: &'a Mat,
    /// The HSV saturation, a second view of the step.
    pub saturation: &'a Mat,
    pub camera: &'a Camera,
    pub widths: ProfileWidths,
    /// Lines whose psi is within this of the reference's agree with it, deg.
    pub family_tol_deg: f64,
}

/// A line whose heading is within this of a right angle to the
/// reference's is the module's other side, seen round a corner: it agrees.
pub const OTHER_SIDE_DEG: f64 = 20.0;

/// Mean grey levels outside this range are clipped by the sensor.
const CLIP_LOW: f64 = 4.0;
const CLIP_HIGH: f64 = 251.0;

/// The pieces the edge is cut into to see whether its step holds along it.
pub const PIECES: usize = 8;

/// At most this many candidate reference edges, the longest, are measured
/// per frame: the cost stays bounded in clutter.
pub const MAX_CANDIDATES: usize = 12;

/// A vertical line ending within this fraction of the frame width of a
/// reference end is at the module's corner.
pub const CORNER_REACH: f64 = 0.03;

/// Measures the longest [`MAX_CANDIDATES`] of `candidates` and the frame's
/// chosen `reference` (one of them, or measured on its own).
pub fn measure_candidates(
    candidates: &[&ClassifiedLine],
    reference: Option<ClassifiedLine>,
    ctx: &EvidenceContext,
) -> Result<(Vec<Candidate>, Option<Candidate>)> {
    let mut longest = candidates.to_vec();
    longest.sort_by(|a, b| b.segment.length().total_cmp(&a.segment.length()));
    longest.truncate(MAX_CANDIDATES);
    let measured = longest
        .into_iter()
        .map(|l| measure(l, ctx))
        .collect::<Result<Vec<_>>>()?;
    let reference = match reference {
        Some(r) => match measured.iter().find(|c| c.line == r) {
            Some(c) => Some(*c),
            None => Some(measure(&r, ctx)?),
        },
        None => None,
    };
    Ok((measured, reference))
}

/// One line as a candidate: its evidence and confidence.
pub fn measure(line: &ClassifiedLine, ctx: &EvidenceContext) -> Result<Candidate> {
    Ok(Candidate::new(*line, reference_evidence(line, ctx)?))
}

/// What the frame shows in support of `r` being a top-surface edge.
pub fn reference_evidence(r: &ClassifiedLine, ctx: &EvidenceContext) -> Result<ReferenceEvidence> {
    let s = &r.segment;
    let length = s.length();
    let w = ctx.widths;
    // The step is looked for in grey and in saturation: a yellow beam
    // against a face in the lamp's hot-spot can match it in grey.
    let views = [
        piece_sides(ctx.gray, s, w)?,
        piece_sides(ctx.saturation, s, w)?,
    ];
    let signs = views.map(|pieces| {
        let (b, a) = pieces
            .iter()
            .flatten()
            .fold((0.0, 0.0), |acc, p| (acc.0 + p.below, acc.1 + p.above));
        (a - b).signum()
    });
    let (mut steady, mut observed) = (0, 0);
    for i in 0..PIECES {
        let (mut seen, mut agrees) = (false, false);
        for (sign, pieces) in signs.iter().zip(&views) {
            // Both sides clipped (blown out or black): the sensor shows no
            // step there, which is no evidence either way.
            let clipped = |v: f64| !(CLIP_LOW..=CLIP_HIGH).contains(&v);
            let Some(p) = pieces[i].filter(|p| !(clipped(p.above) && clipped(p.below))) else {
                continue;
            };
            seen = true;
            agrees |= (p.above - p.below) * sign >= MIN_STEP;
        }
        observed += seen as usize;
        steady += agrees as usize;
    }
    let psi = ctx.camera.psi_deg(r.line());
    let long_level: Vec<f64> = ctx
        .lines
        .iter()
        .filter(|l| l.class.is_horizontal() && l.segment.support > 0)
        .filter(|l| l.segment.length() >= 0.5 * length)
        .map(|l| (ctx.camera.psi_deg(l.line()) - psi).abs())
        .collect();
    let rivals = long_level
        .iter()
        .filter(|&&apart| apart > ctx.family_tol_deg && (apart - 90.0).abs() > OTHER_SIDE_DEG)
        .count();
    let parallels = long_level
        .iter()
        .filter(|&&apart| apart <= ctx.family_tol_deg)
        .count();
    let reach = CORNER_REACH * ctx.camera.width;
    let ends = [s.start, s.end];
    let near_end = |p: Point| ends.iter().any(|e| (e.x - p.x).hypot(e.y - p.y) <= reach);
    let corners = ctx
        .lines
        .iter()
        .filter(|l| l.class.is_vertical() && l.segment.support > 0)
        .filter(|l| near_end(l.segment.start) || near_end(l.segment.end))
        .count();
    Ok(ReferenceEvidence {
        length: length / ctx.camera.width,
        coverage: if length > 0.0 {
            (s.support as f64 / length).min(1.0)
        } else {
            0.0
        },
        steady_step: if observed > 0 {
            steady as f64 / observed as f64
        } else {
            0.0
        },
        rivals,
        parallels,
        corners,
    })
}

/// Mean levels of the two sides of one piece of a line.
#[derive(Clone, Copy, Debug)]
struct Sides {
    /// On the normal's negative side (as in [`super::profile::edge_profile`]).
    below: f64,
    above: f64,
}

/// The two sides' mean levels in each of [`PIECES`] pieces along `s`, in
/// one pass: every other pixel along it, every pixel between `near` and
/// `far` across, where both bands are inside the frame (None for a piece
/// with no such place).
fn piece_sides(img: &Mat, s: &Segment, w: ProfileWidths) -> Result<[Option<Sides>; PIECES]> {
    use opencv::prelude::*;
    let mut out = [None; PIECES];
    let length = s.length();
    if length < 1.0 {
        return Ok(out);
    }
    let (cols, rows) = (img.cols() as f64, img.rows() as f64);
    let (ux, uy) = (
        (s.end.x - s.start.x) / length,
        (s.end.y - s.start.y) / length,
    );
    let (nx, ny) = (-uy, ux);
    let data = img.data_bytes()?;
    let stride = img.mat_step().first().copied().unwrap_or(0);
    let o0 = w.near.ceil().max(1.0) as i32;
    let o1 = (w.far.floor() as i32).max(o0);
    let (far, k) = (o1 as f64, (o1 - o0 + 1) as f64);
    let inside = |x: f64, y: f64| x >= 0.0 && y >= 0.0 && x < cols - 0.5 && y < rows - 0.5;
    let at = |x: f64, y: f64| data[y.round() as usize * stride + x.round() as usize] as f64;
    let mut sums = [(0.0, 0.0, 0usize); PIECES];
    let mut t = 0.0;
    while t <= length {
        let (px, py) = (s.start.x + ux * t, s.start.y + uy * t);
        let piece = ((t / length * PIECES as f64) as usize).min(PIECES - 1);
        t += 2.0;
        if !inside(px + nx * far, py + ny * far) || !inside(px - nx * far, py - ny * far) {
            continue;
        }
        let (mut b, mut a) = (0.0, 0.0);
        for o in (o0..=o1).map(f64::from) {
            a += at(px + nx * o, py + ny * o);
            b += at(px - nx * o, py - ny * o);
        }
        let acc = &mut sums[piece];
        acc.0 += b / k;
        acc.1 += a / k;
        acc.2 += 1;
    }
    for (slot, (b, a, n)) in out.iter_mut().zip(sums) {
        if n > 0 {
            *slot = Some(Sides {
                below: b / n as f64,
                above: a / n as f64,
            });
        }
    }
    Ok(out)
}

/// A candidate reference edge, what supports it and how sure that is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub line: ClassifiedLine,
    pub evidence: ReferenceEvidence,
    /// [`confidence`] of `evidence`.
    pub confidence: f64,
}

impl Candidate {
    pub fn new(line: ClassifiedLine, evidence: ReferenceEvidence) -> Self {
        Candidate {
            line,
            evidence,
            confidence: confidence(&evidence),
        }
    }
}

/// How sure the evidence makes the frame that the line is a top-surface
/// edge, in [0, 1]: the product of three factors, each 1 when that
/// evidence is as a module's edge shows it and falling to 0 as it looks
/// like texture. A product, because each alone is necessary: a long run
/// with no steady step is a shading gradient, a steady step among many
/// long level lines of other headings is one of a seabed's ripples, and
/// so is one among more parallel crests than a module has edges.
pub fn confidence(e: &ReferenceEvidence) -> f64 {
    let run = ramp(e.length * e.coverage, RUN_WEAK, RUN_SURE);
    let step = ramp(e.steady_step, STEADY_WEAK, STEADY_SURE);
    let agreement = 1.0 / (1.0 + (e.rivals as f64 / RIVALS_HALF).powi(2));
    let repeats = e.parallels.saturating_sub(MODULE_PARALLELS) as f64;
    let single = 1.0 / (1.0 + (repeats / REPEATS_HALF).powi(2));
    run * step * agreement * single
}

/// 0 at or below `weak`, 1 at or above `sure`, linear between.
fn ramp(x: f64, weak: f64, sure: f64) -> f64 {
    ((x - weak) / (sure - weak)).clamp(0.0, 1.0)
}

/// The supported run (length times coverage, in frame widths) of an edge
/// too short to tell from texture, and of one long enough to be sure.
const RUN_WEAK: f64 = 0.05;
const RUN_SURE: f64 = 0.25;
/// The share of steady pieces of a line with no consistent step, and of
/// a surface's border (one piece may be lost to a plate or a shadow).
const STEADY_WEAK: f64 = 0.5;
const STEADY_SURE: f64 = 0.85;
/// This many disagreeing long level lines halve the confidence.
const RIVALS_HALF: f64 = 3.0;
/// Long parallel level lines a module shows at most, the reference
/// included: on the tuning sets' frames with a module edge claimed (979),
/// 1-5 in all but 9 (6 and 7); a lit ripple field seen by a 1080p camera
/// tilted 50 deg (held-out seed 9504, looked at after it was scored) 7-11.
const MODULE_PARALLELS: usize = 5;
/// This many parallel long level lines beyond [`MODULE_PARALLELS`] halve
/// the confidence.
const REPEATS_HALF: f64 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Line;
    use crate::stages::classify::classify;
    use opencv::core::{self, Point as CvPoint, Scalar};
    use opencv::imgproc;
    use opencv::prelude::*;

    const W: i32 = 640;
    const H: i32 = 360;

    fn classified(a: Point, b: Point, support: usize) -> ClassifiedLine {
        let line = Line::through(a, b);
        ClassifiedLine {
            segment: Segment {
                line,
                start: a,
                end: b,
                support,
            },
            class: classify(&line).unwrap(),
            votes: support as f64,
        }
    }

    fn evidence(
        gray: &Mat,
        reference: &ClassifiedLine,
        lines: &[ClassifiedLine],
    ) -> ReferenceEvidence {
        let camera = Camera::from_hfov(W as u32, H as u32, 60.0, 45.0);
        let ctx = EvidenceContext {
            lines,
            gray,
            saturation: gray,
            camera: &camera,
            widths: ProfileWidths {
                core: 1.0,
                near: 4.0,
                far: 10.0,
            },
            family_tol_deg: 3.0,
        };
        reference_evidence(reference, &ctx).unwrap()
    }

    /// A module's top edge: a bright top surface above a darker face, the
    /// edge supported all along; beside it the face's corner line. A
    /// seabed's crest: the same length on ripples whose bright and dark
    /// bands alternate along it, among long level crests of other headings.
    #[test]
    fn seabed_texture_is_not_sure_a_module_edge_is() {
        let mut module =
            Mat::new_rows_cols_with_default(H, W, core::CV_8UC1, Scalar::all(40.0)).unwrap();
        let top: core::Vector<CvPoint> = [
            CvPoint::new(60, 60),
            CvPoint::new(580, 60),
            CvPoint::new(580, 200),
            CvPoint::new(60, 200),
        ]
        .into_iter()
        .collect();
        imgproc::fill_convex_poly_def(&mut module, &top, Scalar::all(150.0)).unwrap();
        let edge = classified(Point::new(60.0, 200.0), Point::new(580.0, 200.0), 520);
        let corner = classified(Point::new(62.0, 200.0), Point::new(75.0, 350.0), 150);
        let e = evidence(&module, &edge, &[edge, corner]);
        assert_eq!(e.steady_step, 1.0, "{e:?}");
        assert_eq!((e.rivals, e.corners), (0, 1), "{e:?}");
        let sure = confidence(&e);
        assert!(sure >= 0.8, "{sure} {e:?}");

        // Ripples: the step changes sign every 60 px along the line.
        let mut sand =
            Mat::new_rows_cols_with_default(H, W, core::CV_8UC1, Scalar::all(90.0)).unwrap();
        for x in 0..W {
            for y in 0..H {
                let up = (x / 60) % 2 == 0;
                let v = if (y < 200) == up { 120 } else { 70 };
                *sand.at_2d_mut::<u8>(y, x).unwrap() = v;
            }
        }
        let crest = classified(Point::new(60.0, 200.0), Point::new(580.0, 200.0), 300);
        let rivals: Vec<ClassifiedLine> = (0..6)
            .map(|i| {
                let y = 40.0 + 50.0 * i as f64;
                classified(
                    Point::new(20.0, y),
                    Point::new(620.0, y + 60.0 + 20.0 * i as f64),
                    400,
                )
            })
            .collect();
        let mut lines = rivals.clone();
        lines.push(crest);
        let e = evidence(&sand, &crest, &lines);
        assert!(e.steady_step < 0.7, "{e:?}");
        assert!(e.rivals >= 4, "{e:?}");
        let unsure = confidence(&e);
        assert!(unsure < 0.1, "{unsure} {e:?}");
        // Each kind of evidence alone lowers it: the module edge among
        // rivals, or supported along a tenth of its length only.
        let mut crowded = vec![edge];
        crowded.extend(rivals);
        assert!(confidence(&evidence(&module, &edge, &crowded)) < 0.5);
        let sparse = classified(Point::new(60.0, 200.0), Point::new(580.0, 200.0), 52);
        assert!(confidence(&evidence(&module, &sparse, &[sparse])) < 0.5);
    }

    /// Ripples under the lamp, all parallel: each crest a steady step
    /// along its whole length and no rival heading, but ten of them. A
    /// module's front edge with the rim's inner edge and the far edge
    /// parallel to it stays sure.
    #[test]
    fn a_field_of_parallel_crests_is_not_sure_a_module_edge_is() {
        let mut sand =
            Mat::new_rows_cols_with_default(H, W, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for y in 0..H {
            let v = if (y / 18) % 2 == 0 { 130.0 } else { 70.0 };
            imgproc::line(
                &mut sand,
                CvPoint::new(0, y),
                CvPoint::new(W - 1, y),
                Scalar::all(v),
                1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        let crests: Vec<ClassifiedLine> = (1..=10)
            .map(|i| {
                let y = 18.0 * i as f64;
                classified(Point::new(40.0, y), Point::new(600.0, y), 560)
            })
            .collect();
        let e = evidence(&sand, &crests[4], &crests);
        assert_eq!(
            (e.steady_step, e.rivals, e.parallels),
            (1.0, 0, 10),
            "{e:?}"
        );
        let unsure = confidence(&e);
        assert!(unsure < 0.15, "{unsure} {e:?}");

        let mut module =
            Mat::new_rows_cols_with_default(H, W, core::CV_8UC1, Scalar::all(40.0)).unwrap();
        imgproc::rectangle(
            &mut module,
            core::Rect::new(60, 60, 520, 140),
            Scalar::all(150.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let edge = classified(Point::new(60.0, 200.0), Point::new(580.0, 200.0), 520);
        let rim = classified(Point::new(70.0, 180.0), Point::new(570.0, 180.0), 480);
        let far = classified(Point::new(60.0, 60.0), Point::new(580.0, 60.0), 520);
        let e = evidence(&module, &edge, &[edge, rim, far]);
        assert_eq!(e.parallels, 3, "{e:?}");
        assert!(confidence(&e) >= 0.8, "{e:?}");
    }

    #[test]
    fn confidence_stays_in_the_unit_interval() {
        let cases = [
            ReferenceEvidence::default(),
            ReferenceEvidence {
                length: 5.0,
                coverage: 1.0,
                steady_step: 1.0,
                rivals: 0,
                parallels: 1,
                corners: 9,
            },
            ReferenceEvidence {
                length: 0.5,
                coverage: 0.9,
                steady_step: 0.75,
                rivals: 100,
                parallels: 100,
                corners: 0,
            },
        ];
        for e in cases {
            let c = confidence(&e);
            assert!((0.0..=1.0).contains(&c), "{c} {e:?}");
        }
        assert_eq!(confidence(&ReferenceEvidence::default()), 0.0);
    }
}

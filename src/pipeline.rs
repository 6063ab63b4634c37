//! The per-frame pipeline: chains the stages and yields one analysis.

use crate::geometry::{Camera, Line, PixelScale, Point};
use crate::params::Params;
use crate::stages::classify::classify;
use crate::stages::edges::edge_map;
use crate::stages::hough::hough_lines;
use crate::stages::interference::interference_mask;
use crate::stages::labels::{detect_labels, overlay_mask, LabelBox};
use crate::stages::merge::{merge_duplicates, MergeTolerance};
use crate::stages::preprocess::{preprocess, to_bgr8};
use crate::stages::profile::edge_profile;
use crate::stages::refine::{distinct, refine, RefineConfig, Segment};
use crate::stages::rotation::{
    estimate_rotation, maneuver, reference_candidates, reference_line, ClassifiedLine, Maneuver,
    Rotation,
};
use crate::stages::suggestion::{suggest, Suggestion};
use crate::stages::translation::{
    beam_extent, cornered_ends, estimate_translation, extend_faded_ends, extend_to_corners,
    open_end_side, Translation, CORNER_REACH,
};
use crate::stages::vanishing::{
    least_squares_intersection, refine_vertical_vanishing_point, vertical_vanishing_point,
    AnchoredLine,
};
use anyhow::Result;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use std::time::Instant;

/// Everything the pipeline found in one frame.
#[derive(Clone, Debug)]
pub struct FrameAnalysis {
    pub width: u32,
    pub height: u32,
    pub camera: Camera,
    pub hough_count: usize,
    /// Merged lines, strongest first. Lines whose normal no image line can
    /// have are dropped (they never cross the frame).
    pub lines: Vec<ClassifiedLine>,
    /// The lines that could be the reference edge (surface edges, level
    /// enough and long enough), for tracking it across video frames.
    pub candidates: Vec<ClassifiedLine>,
    /// The reference was taken from `candidates` to agree with the edge
    /// tracked over the previous frames, not by the single-frame rule.
    pub reference_from_track: bool,
    pub rotation: Option<Rotation>,
    pub maneuver: Option<Maneuver>,
    pub vanishing_point: Option<Point>,
    pub translation: Option<Translation>,
    pub labels: Vec<LabelBox>,
    pub suggestion: Suggestion,
    /// Wall time of each stage group, for the benchmark figures.
    pub timings: StageTimings,
}

/// Seconds spent per stage group on one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimings {
    pub preprocess: f64,
    pub line_mask: f64,
    pub edges: f64,
    pub hough: f64,
    pub merge_refine_classify: f64,
    pub guidance: f64,
    pub labels: f64,
}

impl StageTimings {
    pub const NAMES: [&'static str; 7] = [
        "preprocess",
        "line_mask",
        "edges",
        "hough",
        "merge_refine_classify",
        "guidance",
        "labels",
    ];

    pub fn values(&self) -> [f64; 7] {
        [
            self.preprocess,
            self.line_mask,
            self.edges,
            self.hough,
            self.merge_refine_classify,
            self.guidance,
            self.labels,
        ]
    }
}

impl FrameAnalysis {
    /// The same analysis in the pixels of an image `k` times the size.
    fn rescaled(mut self, k: PixelScale, params: &Params) -> Self {
        let width = (self.width as f64 * k.kx).round() as u32;
        let height = (self.height as f64 * k.ky).round() as u32;
        let segment = |s: &mut Segment| {
            s.line = k.line(&s.line);
            s.start = k.point(s.start);
            s.end = k.point(s.end);
        };
        for l in self.lines.iter_mut().chain(self.candidates.iter_mut()) {
            segment(&mut l.segment);
        }
        if let Some(r) = &mut self.rotation {
            segment(&mut r.reference.segment);
        }
        self.vanishing_point = self.vanishing_point.map(|p| k.point(p));
        if let Some(t) = &mut self.translation {
            t.target = k.point(t.target);
            t.offset_px *= k.kx;
        }
        for b in &mut self.labels {
            *b = b.rescaled(k, (width, height));
        }
        self.camera = Camera::from_hfov(
            width,
            height,
            params.camera.hfov_deg,
            params.camera.tilt_deg,
        );
        self.width = width;
        self.height = height;
        self
    }

    pub fn by_class(&self) -> [usize; 6] {
        let mut counts = [0; 6];
        for l in &self.lines {
            counts[(l.class.0 - 1) as usize] += 1;
        }
        counts
    }
}

pub struct Pipeline {
    params: Params,
}

impl Pipeline {
    /// `params` must have passed [`Params::validate`].
    pub fn new(params: Params) -> Self {
        Pipeline { params }
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Analyses one image of any size, depth and channel count. Frames
    /// taller than the analysis height are analysed downscaled (the label
    /// stage at its own height); every pixel quantity in the result is in
    /// the input's pixels.
    pub fn analyze(&self, image: &Mat) -> Result<FrameAnalysis> {
        let started = Instant::now();
        let p = &self.params;
        let converted;
        let bgr = if image.typ() == opencv::core::CV_8UC3 {
            image
        } else {
            converted = to_bgr8(image)?;
            &converted
        };
        let full = (bgr.cols() as u32, bgr.rows() as u32);
        let lines_size = scaled_size(full, p.analysis_height);
        let label_size = scaled_size(full, p.label_height.unwrap_or(p.analysis_height));
        // Labels at their own height are found first: no line inside a
        // label plate may be the reference edge.
        let own_labels = if label_size == lines_size {
            None
        } else {
            let clock = Instant::now();
            let labels = self.labels_at(bgr, full, label_size)?;
            Some((labels, clock.elapsed().as_secs_f64()))
        };
        let mut a = if lines_size == full {
            let given = own_labels.as_ref().map(|(l, _)| l.clone());
            self.analyze_native(bgr, started, given)?
        } else {
            let small = resize_area(bgr, lines_size)?;
            let to_small = PixelScale::between(full, lines_size);
            let given = own_labels
                .as_ref()
                .map(|(l, _)| l.iter().map(|b| b.rescaled(to_small, lines_size)).collect());
            self.analyze_native(&small, started, given)?
                .rescaled(PixelScale::between(lines_size, full), p)
        };
        if let Some((labels, seconds)) = own_labels {
            a.labels = labels;
            a.timings.labels += seconds;
        }
        Ok(a)
    }

    /// The label stage alone on the frame scaled to `size`, in the
    /// frame's pixels: small text needs more rows than lines do.
    fn labels_at(&self, bgr: &Mat, full: (u32, u32), size: (u32, u32)) -> Result<Vec<LabelBox>> {
        let p = &self.params;
        let resized;
        let img = if size == full {
            bgr
        } else {
            resized = resize_area(bgr, size)?;
            &resized
        };
        let pre = preprocess(img)?;
        let fp = p.for_frame(size.0, size.1);
        let keep = overlay_mask(&pre, p, &fp)?;
        let k = PixelScale::between(size, full);
        Ok(detect_labels(&pre, &keep, p, &fp)?
            .into_iter()
            .map(|b| b.rescaled(k, full))
            .collect())
    }

    /// The stages at the image's own resolution; `started` is when the
    /// frame's work began (conversions count as preprocessing). `labels`:
    /// the label boxes in this image's pixels when already found at
    /// another height, else they are found here.
    fn analyze_native(
        &self,
        bgr: &Mat,
        started: Instant,
        labels: Option<Vec<LabelBox>>,
    ) -> Result<FrameAnalysis> {
        let p = &self.params;
        let mut t = StageTimings::default();
        let mut clock = started;
        let mut lap = |slot: &mut f64| {
            let now = Instant::now();
            *slot = (now - clock).as_secs_f64();
            clock = now;
        };
        let pre = preprocess(bgr)?;
        lap(&mut t.preprocess);
        let (w, h) = (pre.width, pre.height);
        let fp = p.for_frame(w, h);
        let camera = Camera::from_hfov(w, h, p.camera.hfov_deg, p.camera.tilt_deg);

        // Burned-in overlay text is masked for the lines too: thin strokes
        // of small text can slip through the thesis mask's blob filters,
        // and a line of text is a long horizontal edge.
        let label_mask = overlay_mask(&pre, p, &fp)?;
        let mut line_mask = Mat::default();
        opencv::core::bitwise_and_def(
            &interference_mask(&pre, p, &fp)?,
            &label_mask,
            &mut line_mask,
        )?;
        lap(&mut t.line_mask);
        let edges = edge_map(&pre, &line_mask, p, &fp)?;
        lap(&mut t.edges);
        let hough = hough_lines(&edges.edges, p, &fp)?;
        lap(&mut t.hough);
        let merged = merge_duplicates(
            &hough,
            MergeTolerance {
                theta_rad: p.merge_theta_rad,
                rho_px: fp.merge_rho,
            },
        );

        let edge_points = if p.refine_lines {
            edges.points()?
        } else {
            Vec::new()
        };
        let refine_cfg = RefineConfig {
            tolerance_px: fp.refine_tolerance,
            max_gap_px: fp.refine_gap,
            min_support: (fp.hough_votes as usize / 2).max(10),
            max_turn_rad: 2f64.to_radians(),
        };
        let observed = |pt: Point| {
            let (x, y) = (pt.x.round(), pt.y.round());
            x >= 0.0
                && y >= 0.0
                && x < w as f64
                && y < h as f64
                && line_mask
                    .at_2d::<u8>(y as i32, x as i32)
                    .map_or(false, |v| *v > 0)
        };
        let lines: Vec<ClassifiedLine> = merged
            .iter()
            .filter_map(|m| {
                let segment = if p.refine_lines {
                    // Refine from the mean (the thesis's line), and from the
                    // strongest member when the mean lies between edges;
                    // a near-horizontal group (a reference candidate, whose
                    // extent is the lateral target) keeps the longer of the
                    // two runs: it can hold both edges of a beam and a
                    // broken line between them, where the mean finds a
                    // short run of that line and the member its whole edge.
                    let horizontal = classify(&m.line).map_or(false, |c| c.is_horizontal());
                    let s = refine(
                        &m.line,
                        &edge_points,
                        &refine_cfg,
                        w as f64,
                        h as f64,
                        &observed,
                    );
                    if m.members > 1 && (s.support == 0 || horizontal) {
                        let t = refine(
                            &m.seed,
                            &edge_points,
                            &refine_cfg,
                            w as f64,
                            h as f64,
                            &observed,
                        );
                        if t.support > s.support {
                            t
                        } else {
                            s
                        }
                    } else {
                        s
                    }
                } else {
                    let (a, b) = m.line.clip(w as f64, h as f64)?;
                    Segment {
                        line: m.line,
                        start: a,
                        end: b,
                        support: 0,
                    }
                };
                // A Hough peak without a run of edge pixels along it is
                // votes gathered across texture and snow, not an edge: with
                // refinement on, it is dropped (drawn, it would span the
                // frame; kept, it pulls the vanishing point and corners).
                if p.refine_lines && segment.support == 0 {
                    return None;
                }
                let class = classify(&segment.line)?;
                Some(ClassifiedLine {
                    segment,
                    class,
                    votes: m.votes,
                })
            })
            .collect();

        lap(&mut t.merge_refine_classify);
        let labels = match labels {
            Some(given) => given,
            None => detect_labels(&pre, &label_mask, p, &fp)?,
        };
        lap(&mut t.labels);
        // Departure: a reference edge bounds the top surface, so it is a
        // step in brightness; a thin line with the same surface on both
        // sides (a cable or pipe on the seabed, a crack, a seam) is not.
        // Nor is a line that lies within a label plate (its text, its
        // rim): the thesis's mask meant to erase plates, but a plate
        // whose colour falls short of the mask's threshold stays.
        let k = fp.scale;
        let surface_edges: Vec<ClassifiedLine> = lines
            .iter()
            .filter(|l| {
                if !l.class.is_horizontal() {
                    return true;
                }
                let ridge = p.reject_ridges
                    && edge_profile(&pre.gray, &l.segment, 1.5 * k, 6.0 * k, 15.0 * k)
                        .map_or(false, |pr| !pr.is_surface_edge());
                let on_label =
                    !p.thesis_method && labels.iter().any(|b| within_box(&l.segment, b, 3.0 * k));
                !ridge && !on_label
            })
            .copied()
            .collect();
        let min_length = p.refine_lines.then_some(p.reference_min_length * w as f64);
        let candidates: Vec<ClassifiedLine> = reference_candidates(&surface_edges, min_length)
            .into_iter()
            .copied()
            .collect();
        let rotation = reference_line(&surface_edges, min_length, &camera, 3.0)
            .map(|r| estimate_rotation(r, &camera, p.yaw_tolerance_deg));
        let maneuver = rotation.as_ref().map(|r| maneuver(r, p.maneuver_sway_m));
        let anchored = |s: &Segment| AnchoredLine {
            line: s.line,
            anchor: s.midpoint(),
            weight: s.length().max(1.0),
        };
        let verticals: Vec<AnchoredLine> = lines
            .iter()
            .filter(|l| l.class.is_vertical())
            .map(|l| anchored(&l.segment))
            .collect();
        let vanishing_point = if p.thesis_method {
            least_squares_intersection(verticals.iter().map(|v| &v.line))
        } else {
            vertical_vanishing_point(&verticals, &camera).map(|vp| {
                if !p.refine_lines {
                    return vp;
                }
                // Departure: the point is refined on every near-vertical
                // Hough line, each fitted to its own edge, not only the
                // merged groups: merging (within 40 px and 0.25 rad) keeps
                // one line of each bundle of converging verticals, and the
                // bundles fix the point. The merged lines still choose the
                // family (unmerged, the receding top edges outnumber the
                // verticals in a view down onto the module).
                let is_vertical = |l: &Line| classify(l).map_or(false, |c| c.is_vertical());
                let refined: Vec<Segment> = hough
                    .iter()
                    .filter(|v| is_vertical(&v.line))
                    .take(VP_REFINE_LINES)
                    .map(|v| {
                        refine(
                            &v.line,
                            &edge_points,
                            &refine_cfg,
                            w as f64,
                            h as f64,
                            &observed,
                        )
                    })
                    .filter(|s| s.support > 0 && is_vertical(&s.line))
                    .collect();
                let all: Vec<AnchoredLine> = distinct(refined, 0.5f64.to_radians(), 2.0)
                    .iter()
                    .map(anchored)
                    .collect();
                refine_vertical_vanishing_point(vp, &all, &camera)
            })
        };
        let translation = rotation
            .as_ref()
            .map(|r| translation_of(p, r, &lines, &camera, (w, h), fp.border));

        lap(&mut t.guidance);
        let suggestion = suggest(rotation.as_ref(), translation.as_ref());

        Ok(FrameAnalysis {
            width: w,
            height: h,
            camera,
            hough_count: hough.len(),
            lines,
            candidates,
            reference_from_track: false,
            rotation,
            maneuver,
            vanishing_point,
            translation,
            labels,
            suggestion,
            timings: t,
        })
    }
}

impl Pipeline {
    /// Redoes the guidance of `a` (rotation, manoeuvre, lateral target,
    /// suggestion) with `reference` as the reference edge: the temporal
    /// filter's choice among the frame's own candidates.
    pub fn guide_with_reference(&self, a: &mut FrameAnalysis, reference: ClassifiedLine) {
        let p = &self.params;
        let rotation = estimate_rotation(reference, &a.camera, p.yaw_tolerance_deg);
        let fp = p.for_frame(a.width, a.height);
        a.maneuver = Some(maneuver(&rotation, p.maneuver_sway_m));
        let translation = translation_of(
            p,
            &rotation,
            &a.lines,
            &a.camera,
            (a.width, a.height),
            fp.border,
        );
        a.suggestion = suggest(Some(&rotation), Some(&translation));
        a.translation = Some(translation);
        a.rotation = Some(rotation);
        a.reference_from_track = true;
    }
}

/// The lateral target of the reference edge (SPEC section 4), with its
/// clipped ends extended to corners where structure lines show them.
fn translation_of(
    p: &Params,
    rotation: &Rotation,
    lines: &[ClassifiedLine],
    camera: &Camera,
    (w, h): (u32, u32),
    border: i32,
) -> Translation {
    let (tolerance, height_m) = (p.offset_tolerance, p.camera.camera_height_m);
    if !p.refine_lines {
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

/// The vanishing point is refined on at most this many near-vertical
/// Hough lines, the strongest (Hough orders them by votes): the weak ones
/// add noise within the agreement tolerance and cost a refinement each.
/// York Urban median error with all of them 1.88 deg, the strongest 128
/// 1.88, 64 1.59, 32 1.46 (75th percentile 3.75, 3.75, 3.67, 3.90); the
/// rendered sets' vertical points unchanged by any of these.
const VP_REFINE_LINES: usize = 64;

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

/// Both ends of `segment` inside `b` grown by `margin` px.
fn within_box(segment: &Segment, b: &LabelBox, margin: f64) -> bool {
    let inside = |q: Point| {
        q.x >= b.x as f64 - margin
            && q.x <= (b.x + b.w) as f64 + margin
            && q.y >= b.y as f64 - margin
            && q.y <= (b.y + b.h) as f64 + margin
    };
    inside(segment.start) && inside(segment.end)
}

/// `full` scaled to `target` rows, keeping the aspect ratio; unchanged
/// when `target` is 0 or the frame is at most a quarter taller (960x540
/// against 480 rows): so little work is saved there that the resampling
/// blur is not worth it.
pub fn scaled_size(full: (u32, u32), target: u32) -> (u32, u32) {
    if target == 0 || full.1 as f64 <= target as f64 * 1.25 {
        return full;
    }
    let w = (full.0 as f64 * target as f64 / full.1 as f64)
        .round()
        .max(1.0) as u32;
    (w, target)
}

/// Area averaging: every source pixel counts, so thin edges fade rather
/// than alias away. OpenCV's area resize is fast only for whole-number
/// factors (1080 -> 360) and several times slower otherwise (1080 -> 480):
/// the whole-number part is done by area, the remaining factor (< 2) by
/// bilinear interpolation, which does not alias below a factor of 2.
fn resize_area(bgr: &Mat, size: (u32, u32)) -> Result<Mat> {
    let target = Size::new(size.0 as i32, size.1 as i32);
    let factor = bgr.rows() as f64 / size.1 as f64;
    let whole = factor.floor() as i32;
    let mut out = Mat::default();
    if (factor - whole as f64).abs() < 1e-9 || whole < 2 {
        let method = if whole >= 2 {
            imgproc::INTER_AREA
        } else {
            imgproc::INTER_LINEAR
        };
        imgproc::resize(bgr, &mut out, target, 0.0, 0.0, method)?;
        return Ok(out);
    }
    let mut coarse = Mat::default();
    imgproc::resize(
        bgr,
        &mut coarse,
        Size::new(bgr.cols() / whole, bgr.rows() / whole),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    imgproc::resize(&coarse, &mut out, target, 0.0, 0.0, imgproc::INTER_LINEAR)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Point as CvPoint, Rect, Scalar};

    #[test]
    fn lines_of_a_label_plate_cannot_be_the_reference() {
        // A dark top plate below a lighter seabed, its edge at a slant; on
        // it a wide light-grey plate (too dim for the line mask) with a
        // row of text, level: its rims are the most level long lines.
        let (w, h) = (640, 360);
        let mut img =
            Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC3, Scalar::all(150.0))
                .unwrap();
        let plate_pts: opencv::core::Vector<CvPoint> = [
            CvPoint::new(0, 120),
            CvPoint::new(w, 90),
            CvPoint::new(w, h),
            CvPoint::new(0, h),
        ]
        .into_iter()
        .collect();
        imgproc::fill_convex_poly_def(&mut img, &plate_pts, Scalar::all(60.0)).unwrap();
        let label = Rect::new(150, 200, 340, 70);
        imgproc::rectangle(&mut img, label, Scalar::all(185.0), -1, imgproc::LINE_8, 0).unwrap();
        imgproc::put_text(
            &mut img,
            "MV-575A  XV",
            CvPoint::new(165, 250),
            imgproc::FONT_HERSHEY_SIMPLEX,
            1.3,
            Scalar::all(20.0),
            3,
            imgproc::LINE_8,
            false,
        )
        .unwrap();
        let a = Pipeline::new(Params::default()).analyze(&img).unwrap();
        let inside = |s: &Segment| {
            let b = LabelBox {
                x: label.x,
                y: label.y,
                w: label.width,
                h: label.height,
                ink: 0.0,
            };
            within_box(s, &b, 4.0)
        };
        assert!(
            a.labels
                .iter()
                .any(|b| b.x < 200 && b.x + b.w > 440 && b.y < 230),
            "the plate is a label: {:?}",
            a.labels
        );
        assert!(
            a.lines.iter().any(|l| inside(&l.segment)),
            "the plate's rims are lines"
        );
        assert!(a.candidates.iter().all(|l| !inside(&l.segment)));
        let r = a.rotation.expect("the module edge is the reference");
        assert!(
            (r.reference.line().image_angle_deg().abs() - 2.7).abs() < 1.0,
            "reference at {} deg",
            r.reference.line().image_angle_deg()
        );
    }

    /// Dim green water (BGR 22, 30, 8) with heavy grain (+-22 levels per
    /// channel, measured grain 23, as FFmpeg's `noise=alls=22` leaves on a
    /// dark rendered frame) and a module beam 7 levels brighter, tilted by
    /// 8 deg: plain to see, but with the configured edge blur Canny's
    /// thresholds over the grain left no Hough line (departure 50).
    #[test]
    fn a_dim_beam_in_heavy_grain_is_the_reference() {
        let (w, h) = (853, 480);
        let mut img = Mat::new_rows_cols_with_default(
            h,
            w,
            opencv::core::CV_8UC3,
            Scalar::new(22.0, 30.0, 8.0, 0.0),
        )
        .unwrap();
        let rise = (w as f64 * 8f64.to_radians().tan()) as i32;
        let beam: opencv::core::Vector<CvPoint> = [
            CvPoint::new(0, 200),
            CvPoint::new(w, 200 - rise),
            CvPoint::new(w, 230 - rise),
            CvPoint::new(0, 230),
        ]
        .into_iter()
        .collect();
        imgproc::fill_convex_poly(
            &mut img,
            &beam,
            Scalar::new(10.0, 37.0, 27.0, 0.0),
            imgproc::LINE_AA,
            0,
        )
        .unwrap();
        let mut rng = crate::synth::noise::Rng::new(11);
        for y in 0..h {
            for x in 0..w {
                let px = img.at_2d_mut::<opencv::core::Vec3b>(y, x).unwrap();
                for c in 0..3 {
                    let grain = (rng.next_u64() % 45) as i32 - 22;
                    px[c] = (px[c] as i32 + grain).clamp(0, 255) as u8;
                }
            }
        }
        let a = Pipeline::new(Params::default()).analyze(&img).unwrap();
        let r = a.rotation.expect("the beam is the reference");
        assert!(
            (r.reference.line().image_angle_deg().abs() - 8.0).abs() < 1.0,
            "reference at {} deg",
            r.reference.line().image_angle_deg()
        );
    }
}

//! The per-frame pipeline: chains the stages and yields one analysis.

use crate::geometry::{Camera, PixelScale, Point};
use crate::imaging::edge_index::EdgeIndex;
use crate::imaging::segments::GradientSegment;
use crate::params::{Departure, FrameSizes, Params};
use crate::stages::classify::{classify_merged, EdgeEvidence};
use crate::stages::confidence::{measure_candidates, Candidate, EvidenceContext};
use crate::stages::edges::edge_map;
use crate::stages::hough::{hough_lines, VotedLine};
use crate::stages::interference::interference_mask;
use crate::stages::labels::{detect_labels, LabelBox, LabelConfig};
use crate::stages::merge::{merge_duplicates, MergeTolerance};
use crate::stages::overlay::overlay_mask;
use crate::stages::plate_text::read_plate;
use crate::stages::preprocess::{preprocess, to_bgr8, Preprocessed};
use crate::stages::refine::{RefineConfig, Segment};
use crate::stages::rotation::{
    edge_widths, estimate_rotation, maneuver, reference_candidates, reference_line, surface_edges,
    ClassifiedLine, Maneuver, Rotation, SurfaceRules,
};
use crate::stages::suggestion::{suggest, Suggestion};
use crate::stages::translation::{lateral_target, TargetFrame, Translation};
use crate::stages::vanishing::{vanishing_point, vertical_segments, VerticalSegmentRules};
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
    pub candidates: Vec<Candidate>,
    /// The reference was taken from `candidates` to agree with the edge
    /// tracked over the previous frames, not by the single-frame rule.
    pub reference_from_track: bool,
    pub rotation: Option<Rotation>,
    /// The reference line the frame's rule chose, what supports it and how
    /// sure it is; kept when it was not sure enough to give `rotation`
    /// (the frame then says search), for the video track to judge.
    pub reference: Option<Candidate>,
    pub maneuver: Option<Maneuver>,
    pub vanishing_point: Option<Point>,
    pub translation: Option<Translation>,
    pub labels: Vec<LabelBox>,
    /// The labels were carried from an earlier frame (video: departure
    /// 55), with its texts: not a reading of their own.
    pub labels_carried: bool,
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
        for l in self.lines.iter_mut() {
            segment(&mut l.segment);
        }
        for c in self.candidates.iter_mut().chain(self.reference.iter_mut()) {
            segment(&mut c.line.segment);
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

/// Observes one frame's analysis: the intermediate images the stages
/// pass on (to look at what each stage sees) and each stage group's wall
/// time. `bench`, `guide --debug-stages` and the examples use it; the
/// pipeline itself is the only chain of the stages.
pub trait Trace {
    /// Whether [`Trace::image`] is wanted (images are written only then).
    fn wants_images(&self) -> bool {
        false
    }
    /// An intermediate image, in the pixels the stage saw it.
    fn image(&mut self, _stage: &'static str, _image: &Mat) -> Result<()> {
        Ok(())
    }
    /// A stage group's wall time, seconds.
    fn timing(&mut self, _stage: &'static str, _seconds: f64) {}
}

/// A trace that records nothing.
pub struct NoTrace;

impl Trace for NoTrace {}

/// A trace that writes each image as `DIR/frame_NNNNNN/<stage>.png`.
pub struct StageImageDir {
    dir: std::path::PathBuf,
}

impl StageImageDir {
    pub fn new(root: &std::path::Path, frame: u64) -> Self {
        StageImageDir {
            dir: root.join(format!("frame_{frame:06}")),
        }
    }
}

impl Trace for StageImageDir {
    fn wants_images(&self) -> bool {
        true
    }

    fn image(&mut self, stage: &'static str, image: &Mat) -> Result<()> {
        use anyhow::Context;
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let path = self.dir.join(format!("{stage}.png"));
        let ok = opencv::imgcodecs::imwrite_def(path.as_os_str(), image)?;
        anyhow::ensure!(ok, "cannot write {}", path.display());
        Ok(())
    }
}

/// The names under which [`Trace::image`] receives the images.
pub mod trace_images {
    /// The frame the line stages analyse (after any downscaling), BGR.
    pub const ANALYSED: &str = "analysed";
    /// The overlay-text keep-mask (255 = visible), also the label stage's.
    pub const OVERLAY_MASK: &str = "overlay_mask";
    /// The line stages' keep-mask: interference and overlay masks.
    pub const LINE_MASK: &str = "line_mask";
    /// The masked Canny edges.
    pub const EDGES: &str = "edges";
}

pub struct Pipeline {
    params: Params,
    /// Plates are read by the video's consumer, in frame order, only
    /// while a plate's text is unresolved ([`crate::temporal::TextVote`]),
    /// not by each frame's analysis.
    defer_reading: bool,
}

impl Pipeline {
    /// `params` must have passed [`Params::validate`].
    pub fn new(params: Params) -> Self {
        Pipeline {
            params,
            defer_reading: false,
        }
    }

    /// The pipeline of a video run: with `--read-text` the frames' plates
    /// are read by [`crate::temporal::VideoFilter`], which follows each
    /// plate and reads it only until its text is agreed (issue 21: "read
    /// again only while unresolved"), instead of on every frame that
    /// finds it.
    pub fn deferring_reading(mut self) -> Self {
        self.defer_reading = true;
        self
    }

    /// Whether [`Pipeline::deferring_reading`] was asked for.
    pub fn defers_reading(&self) -> bool {
        self.defer_reading
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Analyses one image of any size, depth and channel count. Frames
    /// taller than the analysis height are analysed downscaled (the label
    /// stage at its own height); every pixel quantity in the result is in
    /// the input's pixels.
    pub fn analyze(&self, image: &Mat) -> Result<FrameAnalysis> {
        self.analyze_traced(image, None, &mut NoTrace)
    }

    /// [`Pipeline::analyze`], telling `trace` what each stage saw. With
    /// `labels` (boxes in the image's pixels, carried from another frame)
    /// the label stage does not run and the frame is analysed with them.
    pub fn analyze_traced(
        &self,
        image: &Mat,
        labels: Option<Vec<LabelBox>>,
        trace: &mut dyn Trace,
    ) -> Result<FrameAnalysis> {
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
        let lines_size = scaled_size(full, p.frame.analysis_height);
        let label_size = scaled_size(full, p.label_height());
        // Labels at their own height are found first: no line inside a
        // label plate may be the reference edge.
        let carried = labels.is_some();
        let own_labels = if let Some(given) = labels {
            Some((given, 0.0))
        } else if label_size == lines_size {
            None
        } else {
            let clock = Instant::now();
            let labels = self.labels_at(bgr, full, label_size)?;
            Some((labels, clock.elapsed().as_secs_f64()))
        };
        let mut a = if lines_size == full {
            let given = own_labels.as_ref().map(|(l, _)| l.clone());
            self.analyze_native(bgr, started, given, trace)?
        } else {
            let small = resize_area(bgr, lines_size)?;
            let to_small = PixelScale::between(full, lines_size);
            let given = own_labels
                .as_ref()
                .map(|(l, _)| l.iter().map(|b| b.rescaled(to_small, lines_size)).collect());
            self.analyze_native(&small, started, given, trace)?
                .rescaled(PixelScale::between(lines_size, full), p)
        };
        if let Some((labels, seconds)) = own_labels {
            a.labels = labels;
            a.timings.labels += seconds;
        }
        a.labels_carried = carried;
        if p.labels.read_text && !carried && !self.defer_reading {
            let clock = Instant::now();
            for label in &mut a.labels {
                label.text = read_plate(bgr, label)?;
            }
            a.timings.labels += clock.elapsed().as_secs_f64();
        }
        for (name, seconds) in StageTimings::NAMES.iter().zip(a.timings.values()) {
            trace.timing(name, seconds);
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
        let keep = overlay_mask(&pre, &p.overlay, &fp.overlay, p.departures)?;
        let k = PixelScale::between(size, full);
        Ok(detect_labels(&pre, &keep, self.label_config(&fp))?
            .into_iter()
            .map(|b| b.rescaled(k, full))
            .collect())
    }

    fn label_config<'a>(&'a self, fp: &'a FrameSizes) -> LabelConfig<'a> {
        LabelConfig {
            params: &self.params.labels,
            sizes: &fp.labels,
            departures: self.params.departures,
        }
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
        trace: &mut dyn Trace,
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

        let (overlay, line_mask) = self.masks(&pre, &fp)?;
        lap(&mut t.line_mask);
        let edges = edge_map(&pre, &line_mask, &p.edges, &fp.edges, p.departures)?;
        lap(&mut t.edges);
        if trace.wants_images() {
            trace.image(trace_images::ANALYSED, bgr)?;
            trace.image(trace_images::OVERLAY_MASK, &overlay)?;
            trace.image(trace_images::LINE_MASK, &line_mask)?;
            trace.image(trace_images::EDGES, &edges.edges)?;
        }
        let hough = hough_lines(&edges.edges, &p.lines, &fp.lines)?;
        lap(&mut t.hough);
        let merged = merge_duplicates(
            &hough,
            MergeTolerance {
                theta_rad: p.lines.merge_theta_rad,
                rho_px: fp.lines.merge_rho,
            },
        );
        let refined = p.departures.on(Departure::RefineLines);
        let edge_points = EdgeIndex::new(if refined { edges.points()? } else { Vec::new() });
        let mask_view = MaskView::of(&line_mask)?;
        let observed = |pt: Point| mask_view.visible(pt);
        let evidence = self.evidence(&edge_points, &fp, &observed);
        let evidence = refined.then_some(&evidence);
        let lines = classify_merged(&merged, evidence, (w as f64, h as f64));
        lap(&mut t.merge_refine_classify);

        let labels = match labels {
            Some(given) => given,
            None => detect_labels(&pre, &overlay, self.label_config(&fp))?,
        };
        lap(&mut t.labels);

        let vertical = if p.departures.on(Departure::RobustVanishingPoint)
            && p.departures.on(Departure::GradientVanishingPoint)
        {
            vertical_segments(
                &pre.gray,
                &overlay,
                VerticalSegmentRules {
                    min_gradient: p.lines.vp_gradient,
                    min_length: fp.lines.vp_segment,
                    max_segments: p.lines.vp_max_segments,
                },
            )?
        } else {
            Vec::new()
        };
        let g = self.guidance(
            &pre, &lines, &hough, &vertical, &labels, evidence, &camera, &fp,
        )?;
        lap(&mut t.guidance);
        let suggestion = suggest(g.rotation.as_ref(), g.translation.as_ref());
        Ok(FrameAnalysis {
            width: w,
            height: h,
            camera,
            hough_count: hough.len(),
            lines,
            candidates: g.candidates,
            reference_from_track: false,
            rotation: g.rotation,
            reference: g.reference,
            maneuver: g.maneuver,
            vanishing_point: g.vanishing_point,
            translation: g.translation,
            labels,
            labels_carried: false,
            suggestion,
            timings: t,
        })
    }

    /// The overlay-text keep-mask (also the label stage's) and the line
    /// stages' keep-mask: burned-in overlay text is masked for the lines
    /// too, as thin strokes of small text can slip through the thesis
    /// mask's blob filters, and a line of text is a long horizontal edge.
    fn masks(&self, pre: &Preprocessed, fp: &FrameSizes) -> Result<(Mat, Mat)> {
        let p = &self.params;
        let overlay = overlay_mask(pre, &p.overlay, &fp.overlay, p.departures)?;
        let mut line_mask = Mat::default();
        opencv::core::bitwise_and_def(
            &interference_mask(pre, &p.mask, &fp.mask, p.departures)?,
            &overlay,
            &mut line_mask,
        )?;
        Ok((overlay, line_mask))
    }

    /// What refinement fits lines to: the edge pixels and where the edge
    /// detector could see.
    fn evidence<'a>(
        &self,
        points: &'a EdgeIndex,
        fp: &FrameSizes,
        observed: &'a dyn Fn(Point) -> bool,
    ) -> EdgeEvidence<'a> {
        EdgeEvidence {
            points,
            config: RefineConfig {
                tolerance_px: fp.lines.refine_tolerance,
                max_gap_px: fp.lines.refine_gap,
                min_support: (fp.lines.hough_votes as usize / 2).max(MIN_REFINE_SUPPORT),
                max_turn_rad: MAX_REFINE_TURN_DEG.to_radians(),
            },
            size: (fp.width as f64, fp.height as f64),
            observed,
        }
    }

    /// The guidance stages: the reference edge among the surface edges,
    /// rotation and manoeuvre, the vanishing point, the lateral target.
    #[allow(clippy::too_many_arguments)]
    fn guidance(
        &self,
        pre: &Preprocessed,
        lines: &[ClassifiedLine],
        hough: &[VotedLine],
        vertical: &[GradientSegment],
        labels: &[LabelBox],
        evidence: Option<&EdgeEvidence>,
        camera: &Camera,
        fp: &FrameSizes,
    ) -> Result<Guidance> {
        let p = &self.params;
        let on = |d| p.departures.on(d);
        let surface = surface_edges(
            lines,
            &pre.gray,
            labels,
            SurfaceRules {
                ridges: on(Departure::Ridges),
                label_lines: on(Departure::LabelLines),
                scale: fp.scale,
            },
        );
        let min_length =
            on(Departure::RefineLines).then_some(p.guidance.reference_min_length * fp.width as f64);
        let chosen = reference_line(&surface, min_length, camera, REFERENCE_FAMILY_DEG);
        let (candidates, reference) = measure_candidates(
            &reference_candidates(&surface, min_length),
            chosen,
            &EvidenceContext {
                lines: &surface,
                gray: &pre.gray,
                saturation: &pre.s,
                camera,
                widths: edge_widths(fp.scale),
                family_tol_deg: REFERENCE_FAMILY_DEG,
            },
        )?;
        let rotation = reference
            .filter(|c| self.sure_enough(c, 1.0))
            .map(|c| estimate_rotation(c.line, camera, p.guidance.yaw_tolerance_deg));
        let robust = on(Departure::RobustVanishingPoint);
        Ok(Guidance {
            candidates,
            maneuver: rotation
                .as_ref()
                .map(|r| maneuver(r, p.guidance.maneuver_sway_m)),
            vanishing_point: vanishing_point(lines, hough, evidence, vertical, camera, robust),
            translation: rotation
                .as_ref()
                .map(|r| self.translation_of(r, lines, camera, fp)),
            rotation,
            reference,
        })
    }

    /// The lateral target of `rotation`'s reference edge (docs/format.md section 4).
    fn translation_of(
        &self,
        rotation: &Rotation,
        lines: &[ClassifiedLine],
        camera: &Camera,
        fp: &FrameSizes,
    ) -> Translation {
        let p = &self.params;
        let frame = TargetFrame {
            width: fp.width,
            height: fp.height,
            border: fp.mask.border,
            refined: p.departures.on(Departure::RefineLines),
        };
        lateral_target(
            rotation,
            lines,
            camera,
            &frame,
            p.guidance.offset_tolerance,
            p.camera.camera_height_m,
        )
    }

    /// Whether `c` is sure enough to guide by: its confidence at least
    /// `share` of --min-confidence (a track already followed may go on
    /// with less); always, with departure `reference-confidence` off.
    pub fn sure_enough(&self, c: &Candidate, share: f64) -> bool {
        !self.params.departures.on(Departure::ReferenceConfidence)
            || c.confidence >= share * self.params.guidance.min_confidence
    }

    /// Takes the guidance of `a` back: its reference is not to be guided
    /// by (the video track has not confirmed it), so the frame says search.
    pub fn withhold(&self, a: &mut FrameAnalysis) {
        a.rotation = None;
        a.maneuver = None;
        a.translation = None;
        a.suggestion = suggest(None, None);
    }

    /// Redoes the guidance of `a` (rotation, manoeuvre, lateral target,
    /// suggestion) with `reference` as the reference edge: the temporal
    /// filter's choice among the frame's own candidates.
    pub fn guide_with_reference(&self, a: &mut FrameAnalysis, reference: Candidate) {
        let g = &self.params.guidance;
        let rotation = estimate_rotation(reference.line, &a.camera, g.yaw_tolerance_deg);
        a.reference = Some(reference);
        let fp = self.params.for_frame(a.width, a.height);
        a.maneuver = Some(maneuver(&rotation, g.maneuver_sway_m));
        let translation = self.translation_of(&rotation, &a.lines, &a.camera, &fp);
        a.suggestion = suggest(Some(&rotation), Some(&translation));
        a.translation = Some(translation);
        a.rotation = Some(rotation);
        a.reference_from_track = true;
    }
}

/// What the guidance stages found in one frame.
struct Guidance {
    candidates: Vec<Candidate>,
    rotation: Option<Rotation>,
    reference: Option<Candidate>,
    maneuver: Option<Maneuver>,
    vanishing_point: Option<Point>,
    translation: Option<Translation>,
}

/// Whether `pt` lies in the frame where `mask` is set (visible to the
/// edge detector).
/// An 8-bit mask read in place: refinement asks it about every 2 px of
/// every gap along every line, and a bounds-checked call into OpenCV per
/// question was most of the line stages' cost on a textured seabed.
struct MaskView<'a> {
    bytes: &'a [u8],
    cols: usize,
    rows: usize,
}

impl<'a> MaskView<'a> {
    fn of(mask: &'a Mat) -> Result<MaskView<'a>> {
        anyhow::ensure!(
            mask.typ() == opencv::core::CV_8UC1 && mask.is_continuous(),
            "the line mask must be a continuous 8-bit image"
        );
        Ok(MaskView {
            bytes: mask.data_bytes()?,
            cols: mask.cols().max(0) as usize,
            rows: mask.rows().max(0) as usize,
        })
    }

    /// Whether the pixel nearest `pt` is set (false outside the mask).
    fn visible(&self, pt: Point) -> bool {
        let (x, y) = (pt.x.round(), pt.y.round());
        x >= 0.0
            && y >= 0.0
            && (x as usize) < self.cols
            && (y as usize) < self.rows
            && self.bytes[y as usize * self.cols + x as usize] > 0
    }
}

/// Refinement keeps Hough's line when fewer edge pixels than this (or half
/// the Hough threshold) support it: too few to fit.
const MIN_REFINE_SUPPORT: usize = 10;
/// A fit that turns a line by more than this is another edge's, degrees.
const MAX_REFINE_TURN_DEG: f64 = 2.0;
/// Candidates within this many degrees of psi of the most level one are
/// the same side of the module; the longest of them is the reference.
const REFERENCE_FAMILY_DEG: f64 = 3.0;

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
    use crate::stages::rotation::within_box;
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
                text: None,
                quad: None,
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
        assert!(a.candidates.iter().all(|l| !inside(&l.line.segment)));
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

//! Every tunable of the pipeline, declared once (name, default, unit, valid
//! range, scaling, group, help) in per-stage groups, the departures from the
//! thesis as named switches, and the resolution of pixel sizes for one
//! frame size.
//!
//! Each stage takes only its own group and its own resolved sizes. The
//! declarations feed the structs, their defaults, the clap arguments
//! (`AnalysisArgs` in the binary), validation and `rovvision params`.

pub mod declare;
pub mod departures;

use crate::param_group;
use declare::{ParamGroup, ParamSpec};
pub use departures::{Departure, Departures};
use serde::Serialize;

/// The frame height at which pixel sizes are stated. Sizes are scaled by
/// `frame height / REFERENCE_HEIGHT` so the same scene gives the same
/// answer at 720p and 1080p.
pub const REFERENCE_HEIGHT: f64 = 720.0;

param_group! {
    /// The camera model (docs/format.md section 2: pinhole, zero roll).
    pub struct CameraParams, heading "Camera" {
        /// Camera horizontal field of view, degrees. Sets f = (w/2)/tan(hfov/2).
        hfov_deg: f64 = 60.0, Check::Open(0.0, 180.0), Scaling::Fixed, "deg";
        /// Camera tilt below the horizontal, degrees.
        tilt_deg: f64 = 45.0, Check::Open(0.0, 90.0), Scaling::Fixed, "deg";
        /// Camera height above the module's top surface, metres; adds
        /// translation.offset_m.
        camera_height_m: Option<f64> = None, Check::Positive, Scaling::Fixed, "m";
    }
}

param_group! {
    /// The resolution frames are analysed at.
    pub struct FrameSizeParams, heading "Performance" {
        /// Analyse frames more than a quarter taller than this many rows
        /// downscaled to it (results are given in full-resolution pixels);
        /// 0 = native resolution. At 480 rows every eval metric is as good
        /// as at full resolution; 360 loses label F1 and vanishing-point
        /// accuracy.
        analysis_height: u32 = 480, Check::ZeroOrAtLeast(64.0), Scaling::Fixed, "rows";
        /// Rows for the label stage alone (small text reads better with
        /// more; 0 = native). Default: as --analysis-height.
        label_height: Option<u32> = None, Check::ZeroOrAtLeast(64.0), Scaling::Fixed, "rows";
        /// On video, find label plates afresh on every N-th analysed frame
        /// and carry them to the frames between by the image's shift
        /// (phase correlation); a frame whose shift is unsure finds them
        /// afresh. A plate that comes into view is found up to N-1 frames
        /// late. 1 = every frame (stills always).
        label_every: u32 = 3, Check::AtLeast(1.0), Scaling::Fixed, "frames";
        /// Use pixel sizes as given instead of scaling them with the frame
        /// height.
        no_scale: bool = false, Check::Flag, Scaling::Fixed, "";
    }
}

param_group! {
    /// The interference mask: what the line stages must not see.
    pub struct MaskParams, heading "Line mask" {
        /// Interference mask threshold on (S-H)+(V-S).
        mask_threshold: f64 = 200.0, Check::Closed(0.0, 255.0), Scaling::Fixed, "level";
        /// Interference mask dilation (square), px.
        mask_dilate_px: f64 = 80.0, Check::Positive, Scaling::Length, "px";
        /// Masked frame border, px.
        border_px: f64 = 10.0, Check::NonNegative, Scaling::Length, "px";
        /// Mask blobs are joined by this dilation before small ones are
        /// dropped: the letters of a word join, flecks of snow stay apart.
        mask_join_px: f64 = 15.0, Check::Positive, Scaling::Length, "px";
        /// Joined mask blobs smaller than this are dropped (marine snow,
        /// noise): about a word of plate text at 720 rows.
        mask_min_blob_px: f64 = 1600.0, Check::NonNegative, Scaling::Area, "px2";
    }
}

param_group! {
    /// Line-feature edges: V - S (and grey), blur, Canny.
    pub struct EdgeParams, heading "Edges" {
        /// Gaussian blur of V-S before Canny, px (made odd).
        blur_px: f64 = 15.0, Check::Positive, Scaling::OddLength, "px";
        /// Canny low threshold.
        canny_low: f64 = 3.0, Check::NonNegative, Scaling::Fixed, "level";
        /// Canny high threshold.
        canny_high: f64 = 40.0, Check::NonNegative, Scaling::Fixed, "level";
        /// Edge chains spanning fewer px than this in x and y, and about as
        /// tall as wide, are dropped: rings of marine snow, speckle (short
        /// straight fragments of weak edges stay). 0 = keep all.
        edge_min_extent_px: f64 = 15.0, Check::NonNegative, Scaling::Length, "px";
    }
}

param_group! {
    /// Hough lines, duplicate merging and refinement.
    pub struct LineParams, heading "Lines" {
        /// Hough distance resolution, px.
        hough_rho_px: f64 = 1.0, Check::Positive, Scaling::Fixed, "px";
        /// Hough angle resolution, degrees.
        hough_theta_deg: f64 = 1.0, Check::Positive, Scaling::Fixed, "deg";
        /// Hough accumulator threshold, votes (scaled like a length).
        hough_votes: f64 = 60.0, Check::Positive, Scaling::Length, "votes";
        /// At most this many Hough lines (strongest first) are merged.
        hough_max_lines: usize = 400, Check::AtLeast(1.0), Scaling::Fixed, "lines";
        /// Beyond --hough-max-lines, steep lines (normal within 45 degrees
        /// of the x axis) are kept until this many steep lines are kept
        /// (departure steep-lines).
        hough_min_steep_lines: usize = 100, Check::NonNegative, Scaling::Fixed, "lines";
        /// Duplicate lines: largest normal-angle difference, radians.
        merge_theta_rad: f64 = 0.25, Check::NonNegative, Scaling::Fixed, "rad";
        /// Duplicate lines: largest rho difference, px.
        merge_rho_px: f64 = 40.0, Check::Positive, Scaling::Length, "px";
        /// Refinement: edge pixels within this distance of a line are its
        /// own (Hough's bins are about a pixel wide at the frame's edge).
        refine_tolerance_px: f64 = 2.0, Check::Positive, Scaling::Length, "px";
        /// Refinement: a visible gap in the edge run longer than this ends
        /// the line's extent.
        refine_gap_px: f64 = 25.0, Check::Positive, Scaling::Length, "px";
        /// Vertical vanishing point (departure gradient-vp): least gradient
        /// of a segment's pixels, 3x3 Sobel units (8 per grey level per px).
        vp_gradient: f64 = 40.0, Check::Positive, Scaling::Fixed, "level";
        /// Vertical vanishing point: shortest gradient segment, px.
        vp_segment_px: f64 = 30.0, Check::Positive, Scaling::Length, "px";
        /// Vertical vanishing point: at most this many gradient segments,
        /// the longest.
        vp_max_segments: usize = 256, Check::AtLeast(2.0), Scaling::Fixed, "segments";
    }
}

param_group! {
    /// The reference edge and the suggestion.
    pub struct GuidanceParams, heading "Guidance" {
        /// A top-edge segment shorter than this fraction of the frame width
        /// cannot be the reference line.
        reference_min_length: f64 = 0.15, Check::NonNegative, Scaling::Fixed, "width";
        /// |yaw correction| below this many degrees is "hold".
        yaw_tolerance_deg: f64 = 1.0, Check::NonNegative, Scaling::Fixed, "deg";
        /// |lateral target offset| below this fraction of the frame width is
        /// "hold".
        offset_tolerance: f64 = 0.03, Check::NonNegative, Scaling::Fixed, "width";
        /// Thesis step-1 sway before each turn, metres (half the vehicle
        /// width).
        maneuver_sway_m: f64 = 0.85, Check::NonNegative, Scaling::Fixed, "m";
        /// A reference line less sure than this (rotation.confidence) gives
        /// no rotation: the frame says "search". On video a track already
        /// followed may go on down to half of it.
        min_confidence: f64 = 0.5, Check::Closed(0.0, 1.0), Scaling::Fixed, "fraction";
    }
}

param_group! {
    /// Label plates: shadow model, ink, text regions, plate boxes.
    pub struct LabelParams, heading "Labels" {
        /// Closing ("shadow model") kernel, px (made odd).
        label_close_px: f64 = 11.0, Check::Positive, Scaling::OddLength, "px";
        /// Gaussian blur before Otsu or the density threshold, px (made odd).
        label_blur_px: f64 = 47.0, Check::Positive, Scaling::OddLength, "px";
        /// Black-hat responses below this many grey levels are treated as
        /// sensor noise.
        label_noise_floor: f64 = 12.0, Check::NonNegative, Scaling::Fixed, "level";
        /// Weber contrast (closing - V) / closing, scaled to 0-255, that
        /// counts as text ink.
        label_ink_level: f64 = 35.0, Check::NonNegative, Scaling::Fixed, "level";
        /// Text regions are where the blurred ink covers at least this
        /// fraction.
        label_density: f64 = 0.06, Check::Open(0.0, 1.0), Scaling::Fixed, "fraction";
        /// Least fraction of ink pixels in a box.
        label_min_ink: f64 = 0.04, Check::Closed(0.0, 1.0), Scaling::Fixed, "fraction";
        /// Smallest label box, as a fraction of the frame area.
        label_min_area: f64 = 0.001, Check::Closed(0.0, 1.0), Scaling::Fixed, "area";
        /// Largest label box, as a fraction of the frame area.
        label_max_area: f64 = 0.12, Check::Closed(0.0, 1.0), Scaling::Fixed, "area";
        /// Smallest label box aspect (width / height); text lines are wide.
        label_min_aspect: f64 = 1.2, Check::NonNegative, Scaling::Fixed, "ratio";
        /// Largest label box aspect (width / height).
        label_max_aspect: f64 = 10.0, Check::NonNegative, Scaling::Fixed, "ratio";
        /// Read each label plate's text (Tesseract 5 through OpenCV; needs
        /// the Debian package tesseract-ocr-eng): labels[].text and
        /// text_confidence, null where the reading is not sure or not a
        /// tag (letters, an optional dash or space, digits). On video only
        /// the frames that find their plates read them; carried plates
        /// keep their text.
        read_text: bool = false, Check::Flag, Scaling::Fixed, "";
        /// Masked frame border of the label stage, px: the lines' 10 px
        /// erased the text of plates cut by the frame's edge; the closing
        /// needs no more than a pixel or two of margin.
        label_border_px: f64 = 2.0, Check::NonNegative, Scaling::Length, "px";
    }
}

param_group! {
    /// Burned-in overlay text (date, depth, heading), masked for every stage.
    pub struct OverlayParams, heading "Overlay text" {
        /// Overlay text is masked in bands this fraction of the height at
        /// the top and bottom.
        overlay_band: f64 = 0.12, Check::Closed(0.0, 0.5), Scaling::Fixed, "height";
        /// Overlay strokes are at least this bright on V-S (white): the
        /// anti-aliased strokes of small overlay text fall below the line
        /// mask's 200; in the bands any near-white stroke is overlay.
        overlay_threshold: f64 = 140.0, Check::Closed(0.0, 255.0), Scaling::Fixed, "level";
        /// Overlay text strokes are narrower than this, px (white top-hat
        /// kernel): wider bright areas are the scene.
        overlay_stroke_px: f64 = 9.0, Check::Positive, Scaling::Length, "px";
        /// Overlay strokes are grown by this square into the masked area, px
        /// (made odd): it covers a glyph's anti-aliased rim.
        overlay_dilate_px: f64 = 25.0, Check::Positive, Scaling::OddLength, "px";
    }
}

/// Everything that tunes an analysis: one group per stage and the
/// departures in force.
#[derive(Clone, Debug, PartialEq, Serialize, Default)]
pub struct Params {
    pub camera: CameraParams,
    pub frame: FrameSizeParams,
    pub mask: MaskParams,
    pub edges: EdgeParams,
    pub lines: LineParams,
    pub guidance: GuidanceParams,
    pub labels: LabelParams,
    pub overlay: OverlayParams,
    /// The departures turned off (serialised as their names).
    #[serde(rename = "departures_off")]
    pub departures: Departures,
}

macro_rules! each_group {
    ($m:ident) => {
        $m!(
            CameraParams,
            FrameSizeParams,
            MaskParams,
            EdgeParams,
            LineParams,
            GuidanceParams,
            LabelParams,
            OverlayParams
        )
    };
}

impl Params {
    /// Every declared parameter, group by group.
    pub fn specs() -> Vec<ParamSpec> {
        macro_rules! all {
            ($($g:ident),*) => { [$(<$g as ParamGroup>::specs()),*].concat() };
        }
        each_group!(all)
    }

    /// The clap arguments of every declared parameter.
    pub fn args() -> Vec<clap::Arg> {
        macro_rules! all {
            ($($g:ident),*) => { [$($g::args()),*].concat() };
        }
        each_group!(all)
    }

    /// The parameters parsed by the arguments of [`Params::args`], with
    /// every departure on.
    pub fn from_matches(m: &clap::ArgMatches) -> Params {
        Params {
            camera: ParamGroup::from_matches(m),
            frame: ParamGroup::from_matches(m),
            mask: ParamGroup::from_matches(m),
            edges: ParamGroup::from_matches(m),
            lines: ParamGroup::from_matches(m),
            guidance: ParamGroup::from_matches(m),
            labels: ParamGroup::from_matches(m),
            overlay: ParamGroup::from_matches(m),
            departures: Departures::all(),
        }
    }

    /// Checks option values a user can get wrong; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        self.camera.validate()?;
        self.frame.validate()?;
        self.mask.validate()?;
        self.edges.validate()?;
        self.lines.validate()?;
        self.guidance.validate()?;
        self.labels.validate()?;
        self.overlay.validate()?;
        let l = &self.labels;
        if l.label_min_area > l.label_max_area || l.label_min_aspect > l.label_max_aspect {
            return Err("label area/aspect limits: the minimum exceeds the maximum".into());
        }
        Ok(())
    }

    /// The thesis method: every departure off.
    pub fn thesis(mut self) -> Self {
        self.departures = Departures::none();
        self
    }

    /// The label stage's rows (`None` in the options: as the lines').
    pub fn label_height(&self) -> u32 {
        self.frame
            .label_height
            .unwrap_or(self.frame.analysis_height)
    }

    /// Pixel sizes for a frame of the given height.
    pub fn for_frame(&self, width: u32, height: u32) -> FrameSizes {
        let k = if self.frame.no_scale {
            1.0
        } else {
            height as f64 / REFERENCE_HEIGHT
        };
        let on = |d| self.departures.on(d);
        let size = Resolve { k };
        let (m, e, l, lb, o) = (
            &self.mask,
            &self.edges,
            &self.lines,
            &self.labels,
            &self.overlay,
        );
        let border = size.length_or_zero(m.border_px);
        FrameSizes {
            width,
            height,
            scale: k,
            mask: MaskSizes {
                dilate: size.length(m.mask_dilate_px),
                border,
                join: size.length(m.mask_join_px),
                min_blob: size.area(m.mask_min_blob_px),
            },
            edges: EdgeSizes {
                blur: size.odd(e.blur_px),
                min_extent: if on(Departure::SnowRings) {
                    size.length_or_zero(e.edge_min_extent_px)
                } else {
                    0
                },
            },
            lines: LineSizes {
                hough_votes: size.length(l.hough_votes),
                hough_min_steep: if on(Departure::SteepLines) {
                    l.hough_min_steep_lines
                } else {
                    0
                },
                merge_rho: l.merge_rho_px * k,
                refine_tolerance: (l.refine_tolerance_px * k).max(MIN_REFINE_TOLERANCE_PX),
                refine_gap: (l.refine_gap_px * k).max(MIN_REFINE_GAP_PX),
                vp_segment: (l.vp_segment_px * k).max(MIN_VP_SEGMENT_PX),
            },
            labels: LabelSizes {
                close: size.odd(lb.label_close_px),
                blur: size.odd(lb.label_blur_px),
            },
            overlay: OverlaySizes {
                stroke: size.length(o.overlay_stroke_px),
                dilate: size.odd(o.overlay_dilate_px),
                border: if on(Departure::LabelBorder) {
                    (lb.label_border_px * k).round().max(1.0) as i32
                } else {
                    border
                },
            },
        }
    }
}

/// Refinement's distance tolerance never drops below this at small frame
/// sizes: an anti-aliased edge is about 1.5 px wide whatever the frame.
const MIN_REFINE_TOLERANCE_PX: f64 = 1.5;
/// Nor its largest gap below this: a gap of a few pixels is compression or
/// a grain speck, not the end of an edge.
const MIN_REFINE_GAP_PX: f64 = 4.0;
/// Nor the shortest vanishing-point segment below this, px: shorter
/// regions of one gradient direction are texture and corners.
const MIN_VP_SEGMENT_PX: f64 = 10.0;
/// Nor the smallest mask blob below this area, px.
const MIN_BLOB_PX: f64 = 4.0;

/// Pixel sizes at a scale `k`: at least one pixel, kernels odd.
struct Resolve {
    k: f64,
}

impl Resolve {
    fn length(&self, v: f64) -> i32 {
        (v * self.k).round().max(1.0) as i32
    }
    fn length_or_zero(&self, v: f64) -> i32 {
        (v * self.k).round() as i32
    }
    fn odd(&self, v: f64) -> i32 {
        let n = self.length(v);
        if n % 2 == 0 {
            n + 1
        } else {
            n
        }
    }
    fn area(&self, v: f64) -> i32 {
        (v * self.k * self.k).round().max(MIN_BLOB_PX) as i32
    }
}

/// Pixel sizes resolved for one frame size, one part per stage.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSizes {
    pub width: u32,
    pub height: u32,
    /// Frame height over [`REFERENCE_HEIGHT`] (1 with `--no-scale`).
    pub scale: f64,
    pub mask: MaskSizes,
    pub edges: EdgeSizes,
    pub lines: LineSizes,
    pub labels: LabelSizes,
    pub overlay: OverlaySizes,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MaskSizes {
    pub dilate: i32,
    /// The masked frame border (the line stages').
    pub border: i32,
    /// Mask blobs are joined by this dilation, then those smaller than
    /// `min_blob` px are dropped (marine snow).
    pub join: i32,
    pub min_blob: i32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSizes {
    pub blur: i32,
    /// 0 when the `snow-rings` departure is off.
    pub min_extent: i32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LineSizes {
    pub hough_votes: i32,
    /// 0 when the `steep-lines` departure is off.
    pub hough_min_steep: usize,
    pub merge_rho: f64,
    pub refine_tolerance: f64,
    pub refine_gap: f64,
    /// The shortest gradient segment of the vertical vanishing point.
    pub vp_segment: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LabelSizes {
    pub close: i32,
    pub blur: i32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct OverlaySizes {
    pub stroke: i32,
    pub dilate: i32,
    /// The label stage's masked border (the lines' border without the
    /// `label-border` departure).
    pub border: i32,
}

/// The parameter table in Markdown (`rovvision params --markdown`,
/// `docs/parameters.md`).
pub fn markdown_table() -> String {
    declare::markdown_table(&Params::specs())
}

/// The parameter table as plain text, grouped, for a terminal.
pub fn plain_table() -> String {
    let mut out = String::new();
    let mut group = "";
    for s in Params::specs() {
        if s.group != group {
            group = s.group;
            out.push_str(&format!("\n{group}:\n"));
        }
        let default = match (&s.default, s.unit) {
            (None, _) => "no default".to_string(),
            (Some(d), "") => d.clone(),
            (Some(d), unit) => format!("{d} {unit}"),
        };
        let scales = match s.scaling {
            declare::Scaling::Fixed => String::new(),
            other => format!("; scales {}", other.describe()),
        };
        out.push_str(&format!(
            "  {}  [{default}; {}{scales}]\n      {}\n",
            s.flag,
            s.check.describe(),
            s.help
        ));
    }
    out.trim_start().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_scale_with_height_and_stay_odd() {
        let p = Params::default();
        let a = p.for_frame(1280, 720);
        assert_eq!(
            (a.edges.blur, a.labels.blur, a.mask.dilate, a.mask.border),
            (15, 47, 80, 10)
        );
        let b = p.for_frame(1920, 1080);
        assert_eq!(
            (b.edges.blur, b.labels.blur, b.mask.dilate, b.mask.border),
            (23, 71, 120, 15)
        );
        assert!((b.lines.merge_rho - 60.0).abs() < 1e-9);
        let tiny = p.for_frame(8, 8);
        assert!(tiny.edges.blur >= 1 && tiny.edges.blur % 2 == 1 && tiny.mask.dilate >= 1);
    }

    #[test]
    fn thesis_sizes_drop_the_departures() {
        let p = Params::default().thesis();
        let a = p.for_frame(1280, 720);
        assert_eq!(a.edges.min_extent, 0);
        assert_eq!(a.overlay.border, a.mask.border);
        let d = Params::default().for_frame(1280, 720);
        assert_eq!((d.edges.min_extent, d.overlay.border), (15, 2));
    }

    #[test]
    fn validation_names_the_bad_option() {
        let mut p = Params::default();
        assert!(p.validate().is_ok());
        p.camera.hfov_deg = 180.0;
        assert!(p.validate().unwrap_err().contains("--hfov-deg"));
        p.camera.hfov_deg = 60.0;
        p.camera.tilt_deg = 0.0;
        assert!(p.validate().unwrap_err().contains("--tilt-deg"));
        p.camera.tilt_deg = 45.0;
        p.edges.blur_px = f64::NAN;
        assert!(p.validate().unwrap_err().contains("--blur-px"));
        p.edges.blur_px = 15.0;
        p.frame.label_height = Some(10);
        assert!(p.validate().unwrap_err().contains("--label-height"));
    }

    #[test]
    fn every_parameter_is_declared_once_with_help() {
        let specs = Params::specs();
        let mut names: Vec<_> = specs.iter().map(|s| s.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), specs.len());
        assert!(
            specs.iter().all(|s| s.help.len() > 10),
            "help for every one"
        );
        assert_eq!(Params::args().len(), specs.len());
    }
}

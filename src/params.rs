//! Every tunable of the pipeline, with the thesis defaults, and their
//! resolution to pixel sizes for one frame size.

use serde::Serialize;

/// The frame height at which the thesis's pixel sizes are stated. Sizes are
/// scaled by `frame height / REFERENCE_HEIGHT` so the same scene gives the
/// same answer at 720p and 1080p.
pub const REFERENCE_HEIGHT: f64 = 720.0;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CameraParams {
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    /// Camera height above the module's top surface, for metric offsets.
    pub camera_height_m: Option<f64>,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams {
            hfov_deg: 60.0,
            tilt_deg: 45.0,
            camera_height_m: None,
        }
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Params {
    pub camera: CameraParams,
    /// Run the thesis method alone (with SPEC's fixes of the listing's
    /// bugs), without this tool's departures: for before/after figures.
    pub thesis_method: bool,
    /// Scale pixel sizes with the frame height (false: use them as given).
    pub scale_with_frame: bool,
    /// Interference mask: threshold on (S - H) + (V - S).
    pub mask_threshold: f64,
    /// Interference mask: square dilation, px at the reference height.
    pub mask_dilate_px: f64,
    /// Frame border masked out, px at the reference height.
    pub border_px: f64,
    /// Gaussian blur of the V - S image before Canny, px.
    pub blur_px: f64,
    pub canny_low: f64,
    pub canny_high: f64,
    /// Also take Canny edges of the blurred grey image (not only V - S).
    pub grey_edges: bool,
    /// Edge chains whose bounding box is smaller than this on both sides
    /// (px at the reference height) are dropped: the rings of marine snow
    /// and speckle, which Hough otherwise lines up into phantom edges.
    /// 0 = keep every edge pixel (the thesis).
    pub edge_min_extent_px: f64,
    /// A line whose centre stands out from both its sides more than the
    /// sides differ (a cable, a crack) cannot be the reference edge.
    pub reject_ridges: bool,
    /// Long thin coloured or white blobs (beams, pipes) stay visible to the
    /// line stages; the thesis's mask erases them with the labels.
    pub unmask_structure: bool,
    /// Video: track the reference edge across frames (see `temporal`).
    pub track_reference: bool,
    pub hough_rho_px: f64,
    pub hough_theta_deg: f64,
    /// Hough accumulator threshold at the reference height.
    pub hough_votes: f64,
    /// At most this many Hough lines (strongest first) enter merging.
    pub hough_max_lines: usize,
    pub merge_theta_rad: f64,
    pub merge_rho_px: f64,
    /// Fit each merged line to its edge pixels (sub-degree accuracy) and
    /// find its visible extent.
    pub refine_lines: bool,
    /// A refined top-edge segment shorter than this fraction of the frame
    /// width cannot be the reference line (clutter, insets, label edges).
    pub reference_min_length: f64,
    /// |yaw correction| below this is "hold".
    pub yaw_tolerance_deg: f64,
    /// |lateral target offset| below this fraction of the frame width is "hold".
    pub offset_tolerance: f64,
    /// Thesis step 1: sideways move before each turn (half the vehicle width).
    pub maneuver_sway_m: f64,
    /// Label stage: closing ("shadow model") kernel, px.
    pub label_close_px: f64,
    /// Label stage: Gaussian blur before Otsu, px.
    pub label_blur_px: f64,
    /// Label stage: black-hat responses below this are sensor noise.
    pub label_noise_floor: f64,
    /// Label stage: a black-hat response of at least this many grey levels
    /// counts as text ink.
    pub label_ink_level: f64,
    /// Label stage: text regions are where the blurred ink covers at least
    /// this fraction (the thesis's equalise + Otsu under `thesis_method`).
    pub label_density: f64,
    /// Label stage: a box must hold at least this fraction of ink pixels.
    pub label_min_ink: f64,
    /// Label box area limits, as fractions of the frame area.
    pub label_min_area: f64,
    pub label_max_area: f64,
    /// Label box aspect (width / height) limits.
    pub label_min_aspect: f64,
    pub label_max_aspect: f64,
    /// Overlay text is looked for in bands this fraction of the height at
    /// the top and bottom of the frame.
    pub overlay_band: f64,
    /// Frames taller than this are analysed downscaled to this height and
    /// the results mapped back to full-resolution pixels; 0 = analyse at
    /// the native resolution.
    pub analysis_height: u32,
    /// The same for the label stage, whose small text may need more rows
    /// than lines do; `None` = as `analysis_height`, 0 = native.
    pub label_height: Option<u32>,
}

/// Default analysis height, chosen from the issue-4 measurements (README,
/// "Performance"): at 480 rows every eval metric is as good as at full
/// resolution and SD video (the York Urban photographs) is untouched; 360
/// is faster but loses label F1 and vanishing-point accuracy.
pub const DEFAULT_ANALYSIS_HEIGHT: u32 = 480;

impl Default for Params {
    fn default() -> Self {
        Params {
            camera: CameraParams::default(),
            thesis_method: false,
            scale_with_frame: true,
            mask_threshold: 200.0,
            mask_dilate_px: 80.0,
            border_px: 10.0,
            blur_px: 15.0,
            canny_low: 3.0,
            canny_high: 40.0,
            grey_edges: true,
            edge_min_extent_px: 15.0,
            reject_ridges: true,
            unmask_structure: true,
            track_reference: true,
            hough_rho_px: 1.0,
            hough_theta_deg: 1.0,
            hough_votes: 60.0,
            hough_max_lines: 400,
            merge_theta_rad: 0.25,
            merge_rho_px: 40.0,
            refine_lines: true,
            reference_min_length: 0.15,
            yaw_tolerance_deg: 1.0,
            offset_tolerance: 0.03,
            maneuver_sway_m: 0.85,
            label_close_px: 11.0,
            label_blur_px: 47.0,
            label_noise_floor: 12.0,
            label_ink_level: 35.0,
            label_density: 0.06,
            label_min_ink: 0.04,
            label_min_area: 0.001,
            label_max_area: 0.12,
            label_min_aspect: 1.2,
            label_max_aspect: 10.0,
            overlay_band: 0.12,
            analysis_height: DEFAULT_ANALYSIS_HEIGHT,
            label_height: None,
        }
    }
}

impl Params {
    /// Checks option values a user can get wrong; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        let c = &self.camera;
        if !(c.hfov_deg > 0.0 && c.hfov_deg < 180.0) {
            return Err(format!(
                "--hfov-deg must be in (0, 180), got {}",
                c.hfov_deg
            ));
        }
        if !(c.tilt_deg > 0.0 && c.tilt_deg < 90.0) {
            return Err(format!("--tilt-deg must be in (0, 90), got {}", c.tilt_deg));
        }
        if let Some(h) = c.camera_height_m {
            if !(h > 0.0 && h.is_finite()) {
                return Err(format!("--camera-height-m must be positive, got {h}"));
            }
        }
        let positive = [
            ("--mask-dilate-px", self.mask_dilate_px),
            ("--blur-px", self.blur_px),
            ("--hough-rho-px", self.hough_rho_px),
            ("--hough-theta-deg", self.hough_theta_deg),
            ("--hough-votes", self.hough_votes),
            ("--merge-rho-px", self.merge_rho_px),
            ("--label-close-px", self.label_close_px),
            ("--label-blur-px", self.label_blur_px),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        let non_negative = [
            ("--border-px", self.border_px),
            ("--canny-low", self.canny_low),
            ("--canny-high", self.canny_high),
            ("--merge-theta-rad", self.merge_theta_rad),
            ("--yaw-tolerance-deg", self.yaw_tolerance_deg),
            ("--offset-tolerance", self.offset_tolerance),
            ("--reference-min-length", self.reference_min_length),
            ("--maneuver-sway-m", self.maneuver_sway_m),
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{name} must be zero or more, got {v}"));
            }
        }
        if !(0.0..=255.0).contains(&self.mask_threshold) {
            return Err(format!(
                "--mask-threshold must be in [0, 255], got {}",
                self.mask_threshold
            ));
        }
        if self.label_min_area > self.label_max_area
            || self.label_min_aspect > self.label_max_aspect
        {
            return Err("label area/aspect limits: the minimum exceeds the maximum".into());
        }
        if !(self.label_density > 0.0 && self.label_density < 1.0) {
            return Err(format!(
                "--label-density must be in (0, 1), got {}",
                self.label_density
            ));
        }
        for (name, v) in [
            ("--analysis-height", self.analysis_height),
            ("--label-height", self.label_height.unwrap_or(0)),
        ] {
            if v != 0 && v < 64 {
                return Err(format!("{name} must be 0 (native) or at least 64, got {v}"));
            }
        }
        if self.hough_max_lines == 0 {
            return Err("--hough-max-lines must be at least 1".into());
        }
        Ok(())
    }

    /// The thesis method: every departure that has a switch is off.
    pub fn thesis(mut self) -> Self {
        self.thesis_method = true;
        self.refine_lines = false;
        self.grey_edges = false;
        self.edge_min_extent_px = 0.0;
        self.reject_ridges = false;
        self.unmask_structure = false;
        self.track_reference = false;
        self.label_noise_floor = 0.0;
        self
    }

    /// Pixel sizes for a frame of the given height.
    pub fn for_frame(&self, width: u32, height: u32) -> FrameParams {
        let k = if self.scale_with_frame {
            height as f64 / REFERENCE_HEIGHT
        } else {
            1.0
        };
        let px = |v: f64| (v * k).round().max(1.0) as i32;
        let odd = |v: f64| {
            let n = px(v);
            if n % 2 == 0 {
                n + 1
            } else {
                n
            }
        };
        FrameParams {
            width,
            height,
            scale: k,
            mask_dilate: px(self.mask_dilate_px),
            border: (self.border_px * k).round() as i32,
            label_border: (LABEL_BORDER_PX * k).round().max(1.0) as i32,
            blur: odd(self.blur_px),
            edge_min_extent: (self.edge_min_extent_px * k).round() as i32,
            hough_votes: px(self.hough_votes),
            merge_rho: self.merge_rho_px * k,
            refine_tolerance: (2.0 * k).max(1.5),
            refine_gap: (25.0 * k).max(4.0),
            mask_join: px(15.0),
            mask_min_blob: (1600.0 * k * k).round().max(4.0) as i32,
            label_close: odd(self.label_close_px),
            label_blur: odd(self.label_blur_px),
            overlay_dilate: odd(25.0),
            overlay_stroke: px(9.0),
        }
    }
}

/// Masked frame border of the label stage, px at 720 rows: the lines'
/// 10 px border erased the text of plates cut by the frame's edge (the far
/// plate at the top of the view), often all of it that shows; the closing
/// needs no more than a pixel or two of margin.
pub const LABEL_BORDER_PX: f64 = 2.0;

/// Pixel sizes resolved for one frame size.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameParams {
    pub width: u32,
    pub height: u32,
    pub scale: f64,
    pub mask_dilate: i32,
    pub border: i32,
    /// The label stage's masked border (departure; the thesis masks
    /// `border` there too).
    pub label_border: i32,
    pub blur: i32,
    pub edge_min_extent: i32,
    pub hough_votes: i32,
    pub merge_rho: f64,
    pub refine_tolerance: f64,
    pub refine_gap: f64,
    /// Interference mask: blobs are joined by this dilation, then those
    /// smaller than `mask_min_blob` px are dropped (marine snow).
    pub mask_join: i32,
    pub mask_min_blob: i32,
    pub label_close: i32,
    pub label_blur: i32,
    pub overlay_dilate: i32,
    /// Overlay text strokes are narrower than this (white top-hat kernel).
    pub overlay_stroke: i32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_scale_with_height_and_stay_odd() {
        let p = Params::default();
        let a = p.for_frame(1280, 720);
        assert_eq!(
            (a.blur, a.label_blur, a.mask_dilate, a.border),
            (15, 47, 80, 10)
        );
        let b = p.for_frame(1920, 1080);
        assert_eq!(
            (b.blur, b.label_blur, b.mask_dilate, b.border),
            (23, 71, 120, 15)
        );
        assert!((b.merge_rho - 60.0).abs() < 1e-9);
        let tiny = p.for_frame(8, 8);
        assert!(tiny.blur >= 1 && tiny.blur % 2 == 1 && tiny.mask_dilate >= 1);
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
        p.blur_px = f64::NAN;
        assert!(p.validate().unwrap_err().contains("--blur-px"));
    }
}

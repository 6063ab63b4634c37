//! Line-feature edges (thesis "Image enhancement and lines extraction"):
//! V - S enhancement, Gaussian blur, Canny, then the interference mask;
//! optionally (default) also the Canny edges of the blurred grey image.

use super::preprocess::Preprocessed;
use crate::geometry::Point;
use crate::imaging::grain::grain;
use crate::imaging::histogram::{histogram, quantile_of};
use crate::params::{Departure, Departures, EdgeParams, EdgeSizes};
use anyhow::Result;
use opencv::core::{self, Mat, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

pub struct EdgeMap {
    /// The masked Canny edges (255 = edge).
    pub edges: Mat,
}

/// Stretches the 1st..97th percentile of a grey image to 0..255, so that
/// Canny's fixed thresholds see a dim, hazy frame as a well-lit one. A
/// global stretch, unlike CLAHE, does not lift local texture.
pub fn stretch_contrast(grey: &Mat) -> Result<Mat> {
    stretch_with(grey, &histogram(grey)?)
}

/// [`stretch_contrast`] with the image's histogram already made.
fn stretch_with(grey: &Mat, hist: &[u64; 256]) -> Result<Mat> {
    let (lo, alpha) = gain_of(hist);
    let mut out = Mat::default();
    grey.convert_to(&mut out, core::CV_8U, alpha, -lo * alpha)?;
    Ok(out)
}

/// A grey range narrower than this is stretched as if it were this wide
/// (gain at most about 4.6x): a flat frame stays flat rather than having
/// its noise amplified. Before the grain floor (departure 40), 32 levels
/// (8x) found the beams of a dark scene but made lines of seabed texture
/// in small noisy frames (CI gate set, 640x360: open-water false structure
/// 0% -> 42%) and 64 (4x) was taken. With the floor (departure 43), hazy
/// water (sets 4242/6464 through `eq=contrast=0.6:brightness=0.06:
/// gamma=1.3`) at 64/56/50/44 levels: turn 92.8/99.5/100/100%, sway
/// 87.5/92.9/98.2/100%; at CRF 40 sway 78.6/91.1/85.7/92.9%; but at 50
/// H.264's block edges in fresh set 8642's open water at CRF 40 became
/// guidance in 3 of 30 frames (0 at 56 and 64), below 50 the clean sets'
/// sway fell up to 3 points, and at 32 the gate set's false structure
/// came back (50%).
pub const MIN_STRETCH_RANGE: f64 = 56.0;

/// The 1st percentile and the gain that maps the 1st..97th percentile
/// range to 0..255 (see [`MIN_STRETCH_RANGE`]).
fn gain_of(hist: &[u64; 256]) -> (f64, f64) {
    let total: u64 = hist.iter().sum();
    let (lo, hi) = (
        quantile_of(hist, total, 0.01),
        quantile_of(hist, total, 0.97),
    );
    (lo, 255.0 / (hi - lo).max(MIN_STRETCH_RANGE))
}

pub fn edge_map(
    pre: &Preprocessed,
    keep_mask: &Mat,
    params: &EdgeParams,
    sizes: &EdgeSizes,
    departures: Departures,
) -> Result<EdgeMap> {
    let grain_rules = GrainRules {
        blur: departures.on(Departure::GrainBlur),
        thresholds: departures.on(Departure::CannyOverGrain),
    };
    let mut vs = Mat::default();
    core::subtract_def(&pre.v, &pre.s, &mut vs)?;
    let blur = if grain_rules.blur {
        blur_for_grain(sizes.blur, pre.gray_grain()?)
    } else {
        sizes.blur
    };
    let mut blurred = Mat::default();
    imgproc::gaussian_blur_def(&vs, &mut blurred, Size::new(blur, blur), 0.0)?;
    let mut canny = Mat::default();
    let (low, high) = above_grain(
        &vs,
        blur,
        (params.canny_low, params.canny_high),
        grain_rules,
    )?;
    imgproc::canny_def(&blurred, &mut canny, low, high)?;
    if departures.on(Departure::GreyEdges) {
        // Departure: V - S only shows grey structure against saturated water;
        // under a strong colour cast the module is saturated too and only
        // its brightness steps remain.
        let stretched = stretch_with(&pre.gray, pre.gray_histogram()?)?;
        let mut grey = Mat::default();
        imgproc::gaussian_blur_def(&stretched, &mut grey, Size::new(blur, blur), 0.0)?;
        let mut grey_edges = Mat::default();
        let (low, high) = above_grain(
            &stretched,
            blur,
            (
                params.canny_low.max(GREY_CANNY_LOW),
                params.canny_high.max(GREY_CANNY_HIGH),
            ),
            grain_rules,
        )?;
        imgproc::canny_def(&grey, &mut grey_edges, low, high)?;
        let mut both = Mat::default();
        core::bitwise_or_def(&canny, &grey_edges, &mut both)?;
        canny = both;
    }
    if sizes.min_extent > 1 {
        canny = drop_short_chains(&canny, sizes.min_extent)?;
    }
    let mut edges = Mat::default();
    core::bitwise_and_def(&canny, keep_mask, &mut edges)?;
    Ok(EdgeMap { edges })
}

/// The grain departures in force for one frame.
#[derive(Clone, Copy, Debug)]
struct GrainRules {
    /// `grain-blur`: the blur widens in heavy grain.
    blur: bool,
    /// `canny-over-grain`: Canny's thresholds stay above the grain.
    thresholds: bool,
}

/// Canny's least thresholds on the stretched grey image: grey holds
/// texture that V - S suppresses, so its hysteresis is less eager than
/// the thesis's (3, 40), which was tuned for V - S.
const GREY_CANNY_LOW: f64 = 8.0;
const GREY_CANNY_HIGH: f64 = 35.0;

/// Departure 50: the edge blur's kernel (px, odd) for a frame whose grey
/// image has `grain` (see [`grain`]). The grain's gradient after a blur
/// falls with the square of its width, a step's only with the width, so
/// in heavy grain a wider blur lifts a dim beam's edge above thresholds
/// that [`above_grain`] must keep over the grain. Above
/// [`GRAIN_BLUR_FROM`] the width grows with the square root of the grain,
/// which holds the grain's gradient after the blur where that much grain
/// left it, at most [`GRAIN_BLUR_MAX`] times.
pub fn blur_for_grain(blur: i32, grain: f64) -> i32 {
    if grain <= GRAIN_BLUR_FROM {
        return blur;
    }
    let k = (blur as f64 * (grain / GRAIN_BLUR_FROM).sqrt().min(GRAIN_BLUR_MAX)).round() as i32;
    k | 1
}

/// Grain (levels) up to which the edge blur stays as given: clean
/// rendered frames measure 0-1, the TRANSDEC pool frames 0-5, York Urban
/// 1-13 (texture), 14 levels of added grain 14-15 and 22 levels 21-24.
/// Turn accuracy with 22 levels of grain on sets 1357/2468 from 8, 12
/// and 16: 83.7, 96.2 and 90.9% (74.5% with the blur as given).
pub const GRAIN_BLUR_FROM: f64 = 12.0;

/// Widest edge blur in grain, as a multiple of the configured one: a
/// blur much wider than a beam's edges merges them. Turn accuracy with 22
/// levels of grain on sets 1357/2468 at 1.5 and 2: 94.2 and 96.2%.
pub const GRAIN_BLUR_MAX: f64 = 2.0;

/// Canny's hysteresis thresholds for `image` blurred by a Gaussian of
/// `blur` px, raised to [`GRAIN_LOW`] and [`GRAIN_HIGH`] times the
/// gradient its grain leaves after the blur (departure). With the fixed
/// thresholds the grain of a dim or grainy camera passes the low one
/// everywhere and its peaks the high one: chains traced from every
/// marine-snow particle and noise peak fill open water with "lines" (14
/// levels of grain on rendered open water: 400 Hough lines a frame and a
/// quarter of the frames with guidance). The thresholds of a clean frame
/// stay as they are.
fn above_grain(
    image: &Mat,
    blur: i32,
    (low, high): (f64, f64),
    rules: GrainRules,
) -> Result<(f64, f64)> {
    if !rules.thresholds {
        return Ok((low, high));
    }
    // OpenCV's sigma for a kernel size; the gradient of blurred white
    // noise falls with the square of sigma.
    let sigma = 0.3 * ((blur as f64 - 1.0) * 0.5 - 1.0) + 0.8;
    let gradient = GRAIN_GRADIENT * (2.0 / sigma.max(0.5)).powi(2) * grain(image)?;
    Ok((
        low.max(GRAIN_LOW * gradient),
        high.max(GRAIN_HIGH * gradient),
    ))
}

/// Median Canny gradient (3x3 Sobel, |gx| + |gy|) after a Gaussian blur of
/// sigma 2 px, per unit of [`grain`]: 0.17-0.20 measured on rendered
/// frames with grain of 8-22 levels added, where the blurred frame's
/// gradient is all grain.
pub const GRAIN_GRADIENT: f64 = 0.2;

/// Canny's low threshold is at least the grain's median gradient.
pub const GRAIN_LOW: f64 = 1.0;

/// Canny's high threshold is at least 4 times the grain's median
/// gradient, above its peaks. Rendered sets and the York Urban and
/// TRANSDEC photographs: grain 0-12 on the contrast-stretched grey image,
/// which leaves the thresholds as they were; 14 levels of added grain: 80.
pub const GRAIN_HIGH: f64 = 4.0;

/// Keeps the 8-connected edge chains whose bounding box spans at least
/// `min_extent` px in x or in y, or is at least twice as long as wide. Departure from the thesis: a drifting
/// particle leaves a closed ring a blur-width across, and a row of rings
/// collects enough Hough votes to become a "line" in open water; the
/// module's edges are chains many times longer.
pub fn drop_short_chains(edges: &Mat, min_extent: i32) -> Result<Mat> {
    // Contours rather than connected components: on a sparse edge map
    // tracing the chains is several times cheaper than labelling the frame.
    // Two levels: every chain's outer boundary at the top, including chains
    // inside the hole of another (snow on a top plate whose outline closes),
    // and the holes below, which are skipped.
    let mut contours: Vector<Vector<core::Point>> = Vector::new();
    let mut hierarchy: Vector<core::Vec4i> = Vector::new();
    imgproc::find_contours_with_hierarchy(
        edges,
        &mut contours,
        &mut hierarchy,
        imgproc::RETR_CCOMP,
        imgproc::CHAIN_APPROX_SIMPLE,
        core::Point::new(0, 0),
    )?;
    let mut out = edges.try_clone()?;
    for (i, c) in contours.iter().enumerate() {
        if hierarchy.get(i)?[3] >= 0 {
            continue;
        }
        let r = imgproc::bounding_rect(&c)?;
        let (w, h) = (r.width, r.height);
        // A short straight fragment (a weak edge broken up by noise) is
        // elongated and kept; a ring or speck is about as tall as wide.
        let keep = w.max(h) >= min_extent || 2 * w.min(h) < w.max(h);
        if !keep {
            // The chain's own pixels, found from one of its boundary
            // points by an 8-connected fill of its bounding box (a chain
            // lies inside its box). Cheaper than drawing the contour,
            // and exact: a chain inside a ring's hole is a chain of its
            // own, judged by itself.
            let seed = c.get(0)?;
            let mut roi = Mat::roi_mut(&mut out, r)?;
            imgproc::flood_fill(
                &mut roi,
                core::Point::new(seed.x - r.x, seed.y - r.y),
                core::Scalar::all(0.0),
                None,
                core::Scalar::all(0.0),
                core::Scalar::all(0.0),
                8,
            )?;
        }
    }
    Ok(out)
}

impl EdgeMap {
    /// Coordinates of all edge pixels.
    pub fn points(&self) -> Result<Vec<Point>> {
        let mut idx: Vector<core::Point> = Vector::new();
        if core::count_non_zero(&self.edges)? > 0 {
            core::find_non_zero(&self.edges, &mut idx)?;
        }
        Ok(idx
            .iter()
            .map(|p| Point::new(p.x as f64, p.y as f64))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::stages::preprocess::preprocess;
    use opencv::core::{Rect, Scalar};

    #[test]
    fn contrast_stretch_maps_percentiles_to_full_range() {
        let mut img =
            Mat::new_rows_cols_with_default(100, 100, core::CV_8UC1, Scalar::all(40.0)).unwrap();
        imgproc::rectangle(
            &mut img,
            Rect::new(0, 0, 50, 100),
            Scalar::all(200.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let out = stretch_contrast(&img).unwrap();
        assert_eq!(*out.at_2d::<u8>(10, 10).unwrap(), 255);
        assert_eq!(*out.at_2d::<u8>(10, 90).unwrap(), 0);
        // Nearly flat: the step of 8 levels is at most multiplied by the
        // gain limit (about 4.6x), not made 255.
        let mut flat =
            Mat::new_rows_cols_with_default(100, 100, core::CV_8UC1, Scalar::all(100.0)).unwrap();
        imgproc::rectangle(
            &mut flat,
            Rect::new(0, 0, 50, 100),
            Scalar::all(108.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let out = stretch_contrast(&flat).unwrap();
        let step =
            *out.at_2d::<u8>(10, 10).unwrap() as i32 - *out.at_2d::<u8>(10, 90).unwrap() as i32;
        let limit = 8.0 * 255.0 / MIN_STRETCH_RANGE;
        assert!((step as f64 - limit).abs() <= 1.5, "{step} against {limit}");
        assert!(step < 64, "{step}");
    }

    #[test]
    fn grey_face_on_blue_water_gives_edges_on_its_outline_only() {
        let mut img = Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap();
        imgproc::rectangle(
            &mut img,
            Rect::new(200, 150, 300, 300),
            Scalar::new(150.0, 170.0, 180.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let pre = preprocess(&img).unwrap();
        let params = Params::default();
        let fp = params.for_frame(640, 360);
        let keep =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC1, Scalar::all(255.0)).unwrap();
        let em = edge_map(&pre, &keep, &params.edges, &fp.edges, params.departures).unwrap();
        let pts = em.points().unwrap();
        assert!(pts.len() > 300, "{} edge pixels", pts.len());
        // Edges hug the top side (y = 150) or the vertical sides (x = 200, 500).
        for p in &pts {
            let near_top = (p.y - 150.0).abs() <= 4.0;
            let near_side = (p.x - 200.0).abs() <= 4.0 || (p.x - 500.0).abs() <= 4.0;
            assert!(near_top || near_side, "stray edge at {:?}", p);
        }
        let masked =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        assert!(
            edge_map(&pre, &masked, &params.edges, &fp.edges, params.departures)
                .unwrap()
                .points()
                .unwrap()
                .is_empty()
        );
    }

    /// Uniform grain of +-`amp` levels, seeded.
    fn grain_image(w: i32, h: i32, base: f64, amp: u64, seed: u64) -> Mat {
        let mut img =
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        let mut state = seed;
        for y in 0..h {
            for x in 0..w {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let g = ((state >> 33) % (2 * amp + 1)) as f64 - amp as f64;
                *img.at_2d_mut::<u8>(y, x).unwrap() = (base + g).clamp(0.0, 255.0) as u8;
            }
        }
        img
    }

    #[test]
    fn grain_ignores_ramps_and_steps_and_measures_noise() {
        let mut ramp =
            Mat::new_rows_cols_with_default(40, 60, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for y in 0..40 {
            for x in 0..60 {
                let step = if y >= 20 { 50 } else { 0 };
                *ramp.at_2d_mut::<u8>(y, x).unwrap() = (3 * x + step) as u8;
            }
        }
        assert_eq!(grain(&ramp).unwrap(), 0.0);
        // +-25 uniform: standard deviation 14.7, grain about 4 times that.
        let noisy = grain(&grain_image(200, 100, 128.0, 25, 3)).unwrap();
        assert!((50.0..=70.0).contains(&noisy), "{noisy}");
        let params = GrainRules {
            blur: true,
            thresholds: true,
        };
        assert_eq!(
            above_grain(&ramp, 11, (8.0, 35.0), params).unwrap(),
            (8.0, 35.0)
        );
        let (low, high) = above_grain(
            &grain_image(200, 100, 128.0, 25, 3),
            11,
            (8.0, 35.0),
            params,
        )
        .unwrap();
        assert!(
            low > 8.0 && high > 35.0 && (high - 4.0 * low).abs() < 1e-9,
            "{low} {high}"
        );
        let thesis = GrainRules {
            blur: false,
            thresholds: false,
        };
        assert_eq!(
            above_grain(
                &grain_image(200, 100, 128.0, 25, 3),
                11,
                (8.0, 35.0),
                thesis
            )
            .unwrap(),
            (8.0, 35.0)
        );
    }

    #[test]
    fn edge_blur_widens_only_in_heavy_grain_and_at_most_twice() {
        // Clean, textured and grain up to the threshold: as configured.
        for grain in [0.0, 5.0, GRAIN_BLUR_FROM] {
            assert_eq!(blur_for_grain(11, grain), 11);
        }
        // 22-24 levels: sqrt(2) wider, odd for OpenCV's kernel.
        assert_eq!(blur_for_grain(11, 24.0), 17);
        assert_eq!(blur_for_grain(10, 24.0), 15);
        // Never more than twice, however grainy.
        assert_eq!(blur_for_grain(11, 1000.0), 23);
    }

    #[test]
    fn grain_makes_no_edges_where_a_step_still_makes_one() {
        // Grey water with grain of +-25 levels and a lighter face from
        // x = 320; bright specks as marine snow.
        let (w, h) = (640, 360);
        let grey = grain_image(w, h, 0.0, 25, 7);
        let mut img =
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        for y in 0..h {
            for x in 0..w {
                let base = if x >= 320 { 150.0 } else { 70.0 };
                let v = (base + *grey.at_2d::<u8>(y, x).unwrap() as f64 - 12.0) as u8;
                *img.at_2d_mut::<core::Vec3b>(y, x).unwrap() = core::Vec3b::from([v, v, v]);
            }
        }
        for i in 0..40 {
            let c = core::Point::new(20 + (i * 97) % 280, 15 + (i * 53) % 330);
            imgproc::circle(&mut img, c, 2, Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        }
        let pre = preprocess(&img).unwrap();
        let params = Params::default();
        let fp = params.for_frame(w as u32, h as u32);
        let keep =
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(255.0)).unwrap();
        let pts = edge_map(&pre, &keep, &params.edges, &fp.edges, params.departures)
            .unwrap()
            .points()
            .unwrap();
        let on_step = pts.iter().filter(|p| (p.x - 320.0).abs() <= 4.0).count();
        let stray = pts.len() - on_step;
        assert!(
            on_step >= h as usize * 3 / 4,
            "{on_step} edge pixels on the step"
        );
        assert!(stray < 200, "{stray} edge pixels in the grain");
    }

    #[test]
    fn rings_are_dropped_long_chains_kept() {
        let mut e =
            Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for c in [(40, 40), (80, 40), (120, 40), (160, 40)] {
            imgproc::circle(
                &mut e,
                core::Point::new(c.0, c.1),
                6,
                Scalar::all(255.0),
                1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        imgproc::line(
            &mut e,
            core::Point::new(20, 150),
            core::Point::new(60, 170),
            Scalar::all(255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        // A short level fragment of a weak edge.
        imgproc::line(
            &mut e,
            core::Point::new(200, 180),
            core::Point::new(210, 181),
            Scalar::all(255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let kept = drop_short_chains(&e, 20).unwrap();
        // The 13-px rings are gone; the 40-px diagonal and the fragment
        // are whole.
        for y in 0..80 {
            assert!(kept.at_row::<u8>(y).unwrap().iter().all(|v| *v == 0));
        }
        let line_px = |m: &Mat| {
            core::count_non_zero(&Mat::roi(m, Rect::new(0, 140, 300, 60)).unwrap()).unwrap()
        };
        assert_eq!(line_px(&kept), line_px(&e));
        assert!(line_px(&e) >= 40);
    }
}

//! Interference mask for line extraction (thesis "Removal of interfere
//! information"): yellow (S - H) plus white (V - S), thresholded, dilated,
//! with the frame border, inverted so 255 means "keep". Departures: isolated
//! pixels and small blobs (marine snow) are dropped before dilating.

use super::preprocess::Preprocessed;
use crate::imaging::border::{drop_isolated_pixels, paint_border, paint_border_beyond};
use crate::imaging::components::components;
use crate::imaging::filters::{coarse_square, dilate_square, max_pool, upsample_nearest};
use crate::params::{Departure, Departures, MaskParams, MaskSizes};
use anyhow::Result;
use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

/// Which joined blobs of coloured or white pixels the line mask erases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlobRule {
    /// Blobs smaller than this many px are marine snow: kept visible.
    pub min_area: i32,
    /// Departure: a blob at least this long (bounding-box diagonal, px)
    /// and thin (length^2 / area >= [`STRUCTURE_ELONGATION`]) is a beam
    /// or pipe of the structure, not a label or text: kept visible.
    /// `i32::MAX` masks every large blob, as the thesis.
    pub structure_min_length: i32,
    /// Departure: a blob larger than this many px is the scene's own
    /// surface, not a label or a word: kept visible. `i64::MAX` masks
    /// every large blob, as the thesis.
    pub max_area: i64,
}

/// A joined blob covering more than this fraction of the frame is kept
/// visible: it is no label plate (at most `--label-max-area`, 12% of the
/// frame) nor overlay text, but sky, a white wall, a sunlit seabed or a
/// close yellow surface, and the thesis's mask erased the structure's
/// lines with it. York Urban photographs had 4-37% of the frame left for
/// lines (14 of 51 below 40%).
pub const MASK_MAX_BLOB: f64 = 0.2;

/// A structure blob spans at least this fraction of the frame width.
pub const STRUCTURE_MIN_LENGTH: f64 = 0.25;

/// Length^2 / area of a long thin blob: a straight band of length L and
/// thickness t gives L / t. Label plates are at most about 5:1 (and their
/// words, joined, less); a beam seen along the frame 10:1 and more.
pub const STRUCTURE_ELONGATION: f64 = 8.0;

/// Keeps only blobs that, joined by a `join`-px dilation, cover at least
/// `rule.min_area` px: words of overlay text and label plates, not specks of
/// marine snow, each of which would otherwise blank a whole dilation square;
/// and (departures) not long thin beams, whose edges are the lines sought,
/// nor blobs above `rule.max_area` px.
/// Returns the joined (dilated by `join`) mask of the kept blobs.
pub fn keep_large_blobs(binary: &Mat, join: i32, rule: BlobRule) -> Result<Mat> {
    let joined = dilate_square(binary, join)?;
    let blobs = components(&joined, 8, None)?;
    let keep: Vec<bool> = blobs
        .list
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if i == 0 || c.area < rule.min_area as i64 || c.area > rule.max_area {
                return false;
            }
            let r = c.rect();
            let length = (r.width as f64).hypot(r.height as f64);
            let structure = length >= rule.structure_min_length as f64
                && length * length / c.area as f64 >= STRUCTURE_ELONGATION;
            !structure
        })
        .collect();
    let mut out = Mat::new_rows_cols_with_default(
        joined.rows(),
        joined.cols(),
        core::CV_8UC1,
        Scalar::all(0.0),
    )?;
    for y in 0..joined.rows() {
        let lab = blobs.labels.at_row::<i32>(y)?;
        let row = out.at_row_mut::<u8>(y)?;
        for (o, l) in row.iter_mut().zip(lab) {
            if keep[*l as usize] {
                *o = 255;
            }
        }
    }
    Ok(out)
}

/// The grey image's grain (see [`crate::imaging::grain::grain`]) from which the
/// mask's threshold is taken on the 3x3 median of (S - H) + (V - S).
/// Clean rendered frames measure 0-1, the TRANSDEC pool frames 0-5, the
/// York Urban photographs 1-13 (texture: 5 of 51 at 8 or more), rendered
/// clips with `noise=alls=14` 14-15 and with `noise=alls=22` 21-24.
pub const MASK_GRAIN: f64 = 8.0;

/// The line stages' keep-mask (255 = visible): the thesis's interference
/// mask, as a list of passes. Each departure pass names its switch.
pub fn interference_mask(
    pre: &Preprocessed,
    params: &MaskParams,
    sizes: &MaskSizes,
    departures: Departures,
) -> Result<Mat> {
    let mut sum = yellow_plus_white(pre)?;
    if departures.on(Departure::GrainMaskMedian) && pre.gray_grain()? >= MASK_GRAIN {
        // Departure: in a dim, grainy frame the hue of dark pixels is
        // noise, and wherever it falls near red their saturation alone
        // passes the threshold: one or two percent of all pixels, in
        // clusters that the join dilation merges into one blob covering
        // the frame, so no line is seen. Such pixels are scattered, a
        // label or text blob is solid: a 3x3 median keeps the one.
        let mut steady = Mat::default();
        imgproc::median_blur(&sum, &mut steady, 3)?;
        sum = steady;
    }
    let mut raw = Mat::default();
    imgproc::threshold(
        &sum,
        &mut raw,
        params.mask_threshold,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    let mut mask = if departures.on(Departure::MaskSpeckFilter) {
        let structure = departures.on(Departure::BeamsVisible);
        dilate_large_blobs(&raw, sizes, (pre.width, pre.height), structure)?
    } else {
        dilate_square(&raw, sizes.dilate)?
    };
    if departures.on(Departure::BlackBands) {
        paint_border_beyond(&mut mask, sizes.border, pre.black_bands()?)?;
    } else {
        paint_border(&mut mask, sizes.border)?;
    }
    let mut keep = Mat::default();
    core::bitwise_not_def(&mask, &mut keep)?;
    Ok(keep)
}

/// The thesis's (S - H) + (V - S): high on yellow plates and white text.
fn yellow_plus_white(pre: &Preprocessed) -> Result<Mat> {
    let mut yellow = Mat::default();
    core::subtract_def(&pre.s, &pre.h, &mut yellow)?;
    let mut white = Mat::default();
    core::subtract_def(&pre.v, &pre.s, &mut white)?;
    let mut sum = Mat::default();
    core::add_def(&yellow, &white, &mut sum)?;
    Ok(sum)
}

/// Departure `mask-speck-filter`: the thresholded pixels without isolated
/// ones, joined into blobs, the blobs smaller than a word (marine snow)
/// and over a fifth of the frame dropped, then dilated to the thesis's
/// square. With `structure` (`beams-visible`) long thin blobs stay
/// visible too.
fn dilate_large_blobs(
    raw: &Mat,
    sizes: &MaskSizes,
    (width, height): (u32, u32),
    structure: bool,
) -> Result<Mat> {
    let labels = drop_isolated_pixels(raw)?;
    let join = sizes.join.min(sizes.dilate);
    // Rectangular dilations add: join + rest - 1 = the thesis's square.
    let rest = sizes.dilate - join + 1;
    let rule = BlobRule {
        min_area: sizes.min_blob,
        structure_min_length: if structure {
            (STRUCTURE_MIN_LENGTH * width as f64).round() as i32
        } else {
            i32::MAX
        },
        max_area: (MASK_MAX_BLOB * width as f64 * height as f64) as i64,
    };
    // On a level half the size when the square is large: the blobs'
    // joining, labelling and dilation only mark regions, and cost a
    // quarter there. The result covers the exact mask (and exceeds it
    // by at most 2 px per side).
    let f = if sizes.dilate >= 24 && raw.rows() >= 8 && raw.cols() >= 8 {
        2
    } else {
        1
    };
    if f == 1 {
        return dilate_square(&keep_large_blobs(&labels, join, rule)?, rest);
    }
    let pooled = max_pool(&labels, f)?;
    let coarse_rule = BlobRule {
        min_area: (rule.min_area + f * f - 1) / (f * f),
        structure_min_length: rule.structure_min_length.saturating_add(f - 1) / f,
        max_area: rule.max_area / (f * f) as i64,
    };
    let joined = keep_large_blobs(&pooled, coarse_square(join, f), coarse_rule)?;
    upsample_nearest(
        &dilate_square(&joined, coarse_square(rest, f))?,
        raw.size()?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imaging::border::black_bands;
    use crate::params::{FrameSizes, Params};
    use crate::stages::preprocess::preprocess;
    use opencv::core::Rect;
    use opencv::core::{Point, Size};

    /// Pillarboxed 492x360 frames (TRANSDEC): 5 black columns left, 6
    /// right, a half-dark column at each inner side. Dark water is not
    /// black from edge to edge, and a frame all black has no band to find
    /// beyond the limit.
    #[test]
    fn black_bands_are_found_and_masked_dark_water_is_not_a_band() {
        let mut img =
            Mat::new_rows_cols_with_default(360, 492, core::CV_8UC1, Scalar::all(84.0)).unwrap();
        for (x0, x1) in [(0, 5), (486, 492)] {
            imgproc::rectangle(
                &mut img,
                Rect::new(x0, 0, x1 - x0, 360),
                Scalar::all(1.0),
                imgproc::FILLED,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        for x in [5, 485] {
            for y in 0..360 {
                *img.at_2d_mut::<u8>(y, x).unwrap() = 43;
            }
        }
        assert_eq!(black_bands(&img).unwrap(), [5, 0, 6, 0]);
        let mut mask =
            Mat::new_rows_cols_with_default(360, 492, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        paint_border_beyond(&mut mask, 5, black_bands(&img).unwrap()).unwrap();
        // The half-dark columns, where Canny finds the band's step, are masked.
        assert_eq!(*mask.at_2d::<u8>(100, 5).unwrap(), 255);
        assert_eq!(*mask.at_2d::<u8>(100, 485).unwrap(), 255);
        assert_eq!(*mask.at_2d::<u8>(100, 20).unwrap(), 0);

        let dark =
            Mat::new_rows_cols_with_default(360, 492, core::CV_8UC1, Scalar::all(10.0)).unwrap();
        assert_eq!(black_bands(&dark).unwrap(), [0; 4]);
        let black =
            Mat::new_rows_cols_with_default(100, 200, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        assert_eq!(black_bands(&black).unwrap(), [20, 10, 20, 10]);
    }

    #[test]
    fn snow_specks_go_text_words_stay() {
        let mut m =
            Mat::new_rows_cols_with_default(200, 300, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        imgproc::circle(
            &mut m,
            Point::new(50, 50),
            5,
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::put_text(
            &mut m,
            "DEPTH 12",
            Point::new(100, 150),
            imgproc::FONT_HERSHEY_SIMPLEX,
            1.0,
            Scalar::all(255.0),
            2,
            imgproc::LINE_8,
            false,
        )
        .unwrap();
        let rule = BlobRule {
            min_area: 1600,
            structure_min_length: i32::MAX,
            max_area: i64::MAX,
        };
        let kept = keep_large_blobs(&m, 15, rule).unwrap();
        assert_eq!(*kept.at_2d::<u8>(50, 50).unwrap(), 0, "speck dropped");
        assert_eq!(*kept.at_2d::<u8>(140, 140).unwrap(), 255, "word kept");
    }

    /// The 3x3 box-filter count the scan replaces.
    fn isolated_by_box_filter(binary: &Mat) -> Mat {
        let mut ones = Mat::default();
        imgproc::threshold(binary, &mut ones, 0.0, 1.0, imgproc::THRESH_BINARY).unwrap();
        let mut count = Mat::default();
        imgproc::box_filter(
            &ones,
            &mut count,
            -1,
            Size::new(3, 3),
            Point::new(-1, -1),
            false,
            core::BORDER_CONSTANT,
        )
        .unwrap();
        let mut dense = Mat::default();
        imgproc::threshold(&count, &mut dense, 2.5, 255.0, imgproc::THRESH_BINARY).unwrap();
        let mut out = Mat::default();
        core::bitwise_and_def(&dense, binary, &mut out).unwrap();
        out
    }

    #[test]
    fn isolated_pixel_scan_equals_the_box_filter_count() {
        // Random masks of several densities and odd sizes, set pixels on
        // every border.
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for (w, h, density) in [
            (37, 23, 5),
            (64, 48, 30),
            (131, 7, 60),
            (1, 9, 50),
            (9, 1, 50),
        ] {
            let mut m =
                Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            for y in 0..h {
                for x in 0..w {
                    if next() % 100 < density {
                        *m.at_2d_mut::<u8>(y, x).unwrap() = 255;
                    }
                }
            }
            let mut diff = Mat::default();
            core::absdiff(
                &drop_isolated_pixels(&m).unwrap(),
                &isolated_by_box_filter(&m),
                &mut diff,
            )
            .unwrap();
            assert_eq!(
                core::count_non_zero(&diff).unwrap(),
                0,
                "{w}x{h} at {density}%"
            );
        }
    }

    #[test]
    fn isolated_pixels_go_thin_strokes_stay() {
        let mut m =
            Mat::new_rows_cols_with_default(40, 40, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        *m.at_2d_mut::<u8>(5, 5).unwrap() = 255;
        *m.at_2d_mut::<u8>(20, 30).unwrap() = 255;
        *m.at_2d_mut::<u8>(20, 31).unwrap() = 255;
        imgproc::line(
            &mut m,
            Point::new(10, 30),
            Point::new(30, 30),
            Scalar::all(255.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let out = drop_isolated_pixels(&m).unwrap();
        assert_eq!(*out.at_2d::<u8>(5, 5).unwrap(), 0);
        assert_eq!(*out.at_2d::<u8>(20, 30).unwrap(), 0);
        assert_eq!(*out.at_2d::<u8>(30, 20).unwrap(), 255);
        assert_eq!(
            core::count_non_zero(&out).unwrap(),
            19,
            "stroke minus its two end pixels"
        );
    }

    /// A 640x360 frame of blue-green water.
    fn blue_green_water() -> Mat {
        Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap()
    }

    fn fill(img: &mut Mat, r: Rect, colour: Scalar) {
        imgproc::rectangle(img, r, colour, -1, imgproc::LINE_8, 0).unwrap();
    }

    /// The default line mask of a 640x360 frame, and its pixel sizes.
    fn mask_with(pre: &Preprocessed, p: &Params) -> Mat {
        let fp = p.for_frame(pre.width, pre.height);
        interference_mask(pre, &p.mask, &fp.mask, p.departures).unwrap()
    }

    fn default_mask(pre: &Preprocessed) -> (Mat, FrameSizes) {
        let params = Params::default();
        (
            mask_with(pre, &params),
            params.for_frame(pre.width, pre.height),
        )
    }

    #[test]
    fn yellow_beams_stay_visible_yellow_plates_are_masked() {
        // Blue-green water, a long thin yellow beam across the frame at a
        // slant and a compact yellow plate.
        let mut img = blue_green_water();
        let yellow = Scalar::new(0.0, 220.0, 255.0, 0.0);
        imgproc::line(
            &mut img,
            Point::new(20, 250),
            Point::new(620, 200),
            yellow,
            18,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        fill(&mut img, Rect::new(300, 60, 70, 28), yellow);
        let pre = preprocess(&img).unwrap();
        let (keep, _) = default_mask(&pre);
        assert_eq!(*keep.at_2d::<u8>(225, 320).unwrap(), 255, "beam kept");
        assert_eq!(*keep.at_2d::<u8>(74, 335).unwrap(), 0, "plate masked");
        let thesis = Params::default().thesis();
        let keep = mask_with(&pre, &thesis);
        assert_eq!(
            *keep.at_2d::<u8>(225, 320).unwrap(),
            0,
            "the thesis masks the beam"
        );
    }

    #[test]
    fn white_text_and_border_are_masked_water_is_kept() {
        // Blue-green water with a word-sized white blob around (100, 100).
        let mut img = blue_green_water();
        fill(&mut img, Rect::new(80, 94, 40, 12), Scalar::all(250.0));
        let pre = preprocess(&img).unwrap();
        let (keep, fp) = default_mask(&pre);
        let at = |y: i32, x: i32| *keep.at_2d::<u8>(y, x).unwrap();
        assert_eq!(at(100, 100), 0, "white blob masked");
        assert_eq!(at(100, 100 + fp.mask.dilate / 2), 0, "dilated around it");
        assert_eq!(at(300, 500), 255, "water kept");
        assert_eq!(at(2, 300), 0, "border masked");
        assert_eq!(at(300, 637), 0, "border masked");
    }

    /// Dim green-blue water (RGB 12, 32, 30, as in the noisy variant's dark
    /// frames) with grain of about 30 levels, a white word in it: the
    /// scattered pixels whose blue the noise clips to 0 (saturation 255,
    /// hue yellow-green) must not mask the frame; the word still must be.
    #[test]
    fn grain_in_dim_water_does_not_mask_the_frame() {
        let mut rng = crate::synth::noise::Rng::new(777);
        let mut img = Mat::new_rows_cols_with_default(
            360,
            640,
            core::CV_8UC3,
            Scalar::new(30.0, 32.0, 12.0, 0.0),
        )
        .unwrap();
        // In 2x2 blocks, as 4:2:0 chroma leaves a codec's noise.
        for y in (0..360).step_by(2) {
            for x in (0..640).step_by(2) {
                let noise: [i32; 3] = [0, 1, 2].map(|_| (rng.next_u64() % 61) as i32 - 30);
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let px = img.at_2d_mut::<core::Vec3b>(y + dy, x + dx).unwrap();
                    for c in 0..3 {
                        px[c] = (px[c] as i32 + noise[c]).clamp(0, 255) as u8;
                    }
                }
            }
        }
        fill(&mut img, Rect::new(280, 170, 60, 16), Scalar::all(250.0));
        let pre = preprocess(&img).unwrap();
        assert!(pre.gray_grain().unwrap() >= MASK_GRAIN, "grainy");
        let (keep, _) = default_mask(&pre);
        let kept = core::count_non_zero(&keep).unwrap() as f64 / keep.total() as f64;
        assert!(kept > 0.6, "only {:.0}% of the frame kept", 100.0 * kept);
        assert_eq!(*keep.at_2d::<u8>(178, 310).unwrap(), 0, "word masked");
    }

    /// A white surface over 40% of the frame (sky, a white wall, a sunlit
    /// seabed) above water: it is no label, and its edge stays visible;
    /// a word-sized white blob beside it is still masked.
    #[test]
    fn a_frame_sized_white_surface_is_not_masked() {
        let mut img = blue_green_water();
        fill(&mut img, Rect::new(0, 0, 640, 144), Scalar::all(250.0));
        fill(&mut img, Rect::new(480, 280, 40, 12), Scalar::all(250.0));
        let pre = preprocess(&img).unwrap();
        let (keep, _) = default_mask(&pre);
        let at = |y: i32, x: i32| *keep.at_2d::<u8>(y, x).unwrap();
        assert_eq!(at(150, 320), 255, "edge below the surface visible");
        assert_eq!(at(100, 320), 255, "the surface itself visible");
        assert_eq!(at(286, 500), 0, "word masked");
        let thesis = Params::default().thesis();
        let keep = mask_with(&pre, &thesis);
        assert_eq!(
            *keep.at_2d::<u8>(150, 320).unwrap(),
            0,
            "the thesis masks it"
        );
    }
}

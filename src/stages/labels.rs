//! Label segmentation (thesis 3.2, "shadow model"): closing of the grey
//! image, minus V, histogram equalisation, a large Gaussian blur, Otsu and
//! external contours, filtered by area, aspect ratio and ink.
//!
//! closing(grey) - V is a black-hat on the grey image that stays zero on
//! saturated colours (grey < V there) and lights up dark strokes narrower
//! than the kernel on a light plate: black text on yellow or white labels.
//! This stage must not use the line-extraction mask, which erases exactly
//! those plates; it masks only overlay text and the frame border.

mod outline;

use super::preprocess::Preprocessed;
use crate::imaging::border::drop_isolated_pixels;
use crate::imaging::components::{components, Component};
use crate::imaging::filters::gaussian_blur_coarse;
use crate::imaging::histogram::{histogram, quantile_of};
use crate::params::{Departure, Departures, LabelParams, LabelSizes};
use anyhow::Result;
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;

/// An axis-aligned label box `[x, y, w, h]` in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LabelBox {
    pub x: i32,
    pub y: i32,
    pub w: i32,
    pub h: i32,
    /// Fraction of the box covered by text ink.
    pub ink: f64,
    /// The plate's text where it was read surely (`stages::plate_text`).
    #[serde(skip)]
    pub text: Option<PlateText>,
    /// The plate's own quadrilateral (corners round it, px), where it was
    /// found by its outline: the reader rectifies the plate by it.
    #[serde(skip)]
    pub quad: Option<[[f32; 2]; 4]>,
}

/// Longest text a plate may carry (issue 19's plates: 2-6 characters).
pub const MAX_TEXT_LEN: usize = 12;

/// A plate's text and how sure the reading is (0 to 1), stored inline so
/// that a label box stays a plain value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateText {
    bytes: [u8; MAX_TEXT_LEN],
    len: u8,
    pub confidence: f64,
}

impl PlateText {
    /// `None` for an empty, too long or non-ASCII text.
    pub fn new(text: &str, confidence: f64) -> Option<PlateText> {
        if text.is_empty() || text.len() > MAX_TEXT_LEN || !text.is_ascii() {
            return None;
        }
        let mut bytes = [0u8; MAX_TEXT_LEN];
        bytes[..text.len()].copy_from_slice(text.as_bytes());
        Some(PlateText {
            bytes,
            len: text.len() as u8,
            confidence,
        })
    }

    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl LabelBox {
    /// The box of `r` with its ink fraction.
    pub fn of(r: Rect, ink: f64) -> LabelBox {
        LabelBox {
            x: r.x,
            y: r.y,
            w: r.width,
            h: r.height,
            ink,
            text: None,
            quad: None,
        }
    }

    pub fn bbox(&self) -> [i32; 4] {
        [self.x, self.y, self.w, self.h]
    }

    /// The same box in an image `k` times the size, clipped to `frame`.
    pub fn rescaled(&self, k: crate::geometry::PixelScale, frame: (u32, u32)) -> LabelBox {
        let x0 = (self.x as f64 * k.kx).round() as i32;
        let y0 = (self.y as f64 * k.ky).round() as i32;
        let x1 = (((self.x + self.w) as f64 * k.kx).round() as i32).min(frame.0 as i32);
        let y1 = (((self.y + self.h) as f64 * k.ky).round() as i32).min(frame.1 as i32);
        LabelBox {
            x: x0,
            y: y0,
            w: (x1 - x0).max(1),
            h: (y1 - y0).max(1),
            ink: self.ink,
            text: self.text,
            quad: self
                .quad
                .map(|q| q.map(|[x, y]| [(x as f64 * k.kx) as f32, (y as f64 * k.ky) as f32])),
        }
    }
}

/// Which image the shadow model closes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// The thesis: closing(grey) - V. Zero on saturated colours (grey < V
    /// there), so yellow beams and coloured clutter stay dark; but under a
    /// colour cast V exceeds grey on every surface by the cast's strength
    /// (25 levels in green water), which swallows the 6-10 levels of text
    /// on a hazy plate.
    GreyMinusV,
    /// Departure: closing(V) - V, a black-hat on one channel, which measures
    /// the strokes whatever the cast. It also answers on gaps in beams and
    /// on texture, so only text on a plate that stands out is kept.
    BlackHatV,
}

/// The thesis's shadow model: the closing of the grey (or V) image, and
/// the closing minus V (dark strokes on light plates).
pub fn shadow_model(pre: &Preprocessed, fp: &LabelSizes, reading: Reading) -> Result<(Mat, Mat)> {
    let kernel =
        imgproc::get_structuring_element_def(imgproc::MORPH_RECT, Size::new(fp.close, fp.close))?;
    let source = match reading {
        Reading::GreyMinusV => &pre.gray,
        Reading::BlackHatV => &pre.v,
    };
    let mut closed = Mat::default();
    imgproc::morphology_ex_def(source, &mut closed, imgproc::MORPH_CLOSE, &kernel)?;
    let mut shadowless = Mat::default();
    core::subtract_def(&closed, &pre.v, &mut shadowless)?;
    Ok((closed, shadowless))
}

/// What the label stage is given besides the frame.
#[derive(Clone, Copy)]
pub struct LabelConfig<'a> {
    pub params: &'a LabelParams,
    pub sizes: &'a LabelSizes,
    pub departures: Departures,
}

impl LabelConfig<'_> {
    fn on(&self, d: Departure) -> bool {
        self.departures.on(d)
    }
}

/// Label boxes: the thesis's reading; and (departure `cast-proof-ink`)
/// the plates that the cast-proof reading finds where the thesis's found
/// nothing.
pub fn detect_labels(
    pre: &Preprocessed,
    keep_mask: &Mat,
    cfg: LabelConfig,
) -> Result<Vec<LabelBox>> {
    let grey_model = shadow_model(pre, cfg.sizes, Reading::GreyMinusV)?;
    let outlined = if cfg.on(Departure::PlateOutline) {
        let frame_area = (pre.width as f64) * (pre.height as f64);
        outline::outline_plates(&outline::OutlineInput {
            pre,
            keep: keep_mask,
            closed: &grey_model.0,
            close: cfg.sizes.close,
            min_area: cfg.params.label_min_area * frame_area,
            max_area: cfg.params.label_max_area * frame_area,
        })?
    } else {
        Vec::new()
    };
    let mut boxes = labels_of(
        pre,
        keep_mask,
        cfg,
        Reading::GreyMinusV,
        &grey_model,
        None,
        &outlined,
    )?;
    if cfg.on(Departure::CastProofInk) {
        let v_model = shadow_model(pre, cfg.sizes, Reading::BlackHatV)?;
        let grey_closed = Some(&grey_model.0);
        let known: Vec<LabelBox> = boxes.iter().chain(&outlined).copied().collect();
        for extra in labels_of(
            pre,
            keep_mask,
            cfg,
            Reading::BlackHatV,
            &v_model,
            grey_closed,
            &known,
        )? {
            if !boxes.iter().any(|b| overlaps(b, &extra)) {
                boxes.push(extra);
            }
        }
        boxes.sort_by_key(|b| (b.y, b.x));
    }
    if !outlined.is_empty() {
        // A plate found by its outline replaces what the text search
        // found on it.
        boxes.retain(|b| !outlined.iter().any(|p| overlaps(b, p)));
        boxes.extend(outlined);
        boxes.sort_by_key(|b| (b.y, b.x));
    }
    Ok(boxes)
}

fn overlaps(a: &LabelBox, b: &LabelBox) -> bool {
    let ix = (a.x + a.w).min(b.x + b.w) - a.x.max(b.x);
    let iy = (a.y + a.h).min(b.y + b.h) - a.y.max(b.y);
    ix > 0 && iy > 0
}

/// One reading's text ink.
struct Ink {
    /// The contrast above the noise floor (0 below it).
    cut: Mat,
    /// Pixels at or above `level` (255).
    ink: Mat,
    level: f64,
}

/// The label boxes of one reading, pass by pass: ink, text regions, word
/// blobs, plates around them, then the words without a plate. Words on a
/// `known` box are that box's: whatever this reading made of them would
/// overlap it and be dropped, so they are dropped first (the window
/// splits around words are most of the stage's cost).
fn labels_of(
    pre: &Preprocessed,
    keep_mask: &Mat,
    cfg: LabelConfig,
    reading: Reading,
    (closed, shadowless): &(Mat, Mat),
    grey_closed: Option<&Mat>,
    known: &[LabelBox],
) -> Result<Vec<LabelBox>> {
    let Some(ink) = ink_of(keep_mask, cfg, reading, closed, shadowless)? else {
        return Ok(Vec::new());
    };
    let regions = text_regions(&ink, keep_mask, cfg)?;
    let frame_area = (pre.width as f64) * (pre.height as f64);
    let mut words = word_blobs(&regions, &ink.ink, cfg.params, frame_area)?;
    words.retain(|w| {
        let word = LabelBox::of(*w, 0.0);
        !known.iter().any(|b| overlaps(b, &word))
    });
    let (mut out, words) = if cfg.on(Departure::PlateBox) {
        plates_around(
            pre,
            keep_mask,
            &ink.ink,
            &words,
            cfg,
            reading,
            closed,
            grey_closed,
        )?
    } else {
        (Vec::new(), words)
    };
    let plates = out.len();
    out.extend(text_boxes(pre, &ink, words, cfg)?);
    if cfg.on(Departure::PlateBox) {
        let loose = out.split_off(plates);
        out = absorb_loose(out, loose, &ink.ink)?;
    }
    out.sort_by_key(|b| (b.y, b.x));
    Ok(out)
}

/// Pass 1: the text ink of a reading; `None` where there is none.
fn ink_of(
    keep_mask: &Mat,
    cfg: LabelConfig,
    reading: Reading,
    closed: &Mat,
    shadowless: &Mat,
) -> Result<Option<Ink>> {
    // Text found this way must sit on a plate that stands out, which lets
    // fainter ink count.
    let sensitivity = match reading {
        Reading::GreyMinusV => 1.0,
        Reading::BlackHatV => PLATE_INK_SENSITIVITY,
    };
    let masked = masked_contrast(keep_mask, cfg, closed, shadowless)?;
    // Departure `label-noise-floor`: responses below the noise floor are
    // zeroed, or histogram equalisation turns sensor noise on flat
    // surfaces into blobs.
    let floor = if cfg.on(Departure::LabelNoiseFloor) {
        cfg.params.label_noise_floor
    } else {
        0.0
    };
    let mut cut = Mat::default();
    imgproc::threshold(
        &masked,
        &mut cut,
        floor * sensitivity,
        0.0,
        imgproc::THRESH_TOZERO,
    )?;
    let level = ink_level(&masked, keep_mask, cfg, sensitivity)?;
    let mut ink = Mat::default();
    imgproc::threshold(&cut, &mut ink, level, 255.0, imgproc::THRESH_BINARY)?;
    if cfg.on(Departure::InkSpecks) {
        // Strokes are connected; sensor-noise specks above the level are not.
        ink = drop_isolated_pixels(&ink)?;
    }
    if core::count_non_zero(&ink)? == 0 {
        // Equalising and Otsu would turn pure noise into blobs.
        return Ok(None);
    }
    Ok(Some(Ink { cut, ink, level }))
}

/// The reading's black-hat (`shadowless`) within the keep-mask. Departure
/// `weber-ink`: the black-hat scales with the light on the plate. As a
/// Weber contrast, (closing - V) / closing, ink on a hazy or
/// dim plate reads as it does on a bright one; the floor keeps noise on
/// dark surfaces from becoming "contrast".
fn masked_contrast(
    keep_mask: &Mat,
    cfg: LabelConfig,
    closed: &Mat,
    shadowless: &Mat,
) -> Result<Mat> {
    let mut weber = Mat::default();
    let scaled = if cfg.on(Departure::WeberInk) {
        let floored = core::max_mat_f64(closed, WEBER_FLOOR)?.to_mat()?;
        core::divide2(shadowless, &floored, &mut weber, 255.0, core::CV_8U)?;
        &weber
    } else {
        shadowless
    };
    let mut masked = Mat::default();
    core::bitwise_and_def(scaled, keep_mask, &mut masked)?;
    Ok(masked)
}

/// The contrast that counts as ink: `--label-ink-level`, scaled by the
/// reading's sensitivity, and where departure `ink-over-noise` is on at
/// least [`INK_OVER_NOISE`] times the contrast's 75th percentile. In dim,
/// noisy frames the Weber contrast of sensor noise on a dark surface
/// reaches the ink level over much of the frame, the ink density then
/// covers it, and the text's blob merges with all of it (set 7373's corner
/// orbit: a legible plate missed in every frame; the contrast's 75th
/// percentile 12 there, 5-6 in clean frames).
fn ink_level(masked: &Mat, keep_mask: &Mat, cfg: LabelConfig, sensitivity: f64) -> Result<f64> {
    let mut level = cfg.params.label_ink_level * sensitivity;
    if cfg.on(Departure::InkOverNoise) {
        if let Some(q) = kept_quantile(masked, keep_mask, 0.75)? {
            level = level.max(INK_OVER_NOISE * q);
        }
    }
    Ok(level)
}

/// Pass 2: the text regions (255), within the keep-mask.
fn text_regions(ink: &Ink, keep_mask: &Mat, cfg: LabelConfig) -> Result<Mat> {
    let blur = cfg.sizes.blur;
    let regions = if cfg.on(Departure::InkDensity) {
        // Departure: one global Otsu threshold keeps only the plates of the
        // strongest contrast in the frame. The density of ink, blurred by
        // the same kernel, marks each text region on its own.
        // On a pyramid level: the kernel is the stage's largest, and it
        // only needs to mark regions.
        let density = gaussian_blur_coarse(&ink.ink, blur)?;
        let mut dense = Mat::default();
        imgproc::threshold(
            &density,
            &mut dense,
            cfg.params.label_density * 255.0,
            255.0,
            imgproc::THRESH_BINARY,
        )?;
        dense
    } else {
        let mut equalised = Mat::default();
        imgproc::equalize_hist(&ink.cut, &mut equalised)?;
        let mut blurred = Mat::default();
        imgproc::gaussian_blur_def(&equalised, &mut blurred, Size::new(blur, blur), 0.0)?;
        let mut otsu = Mat::default();
        imgproc::threshold(
            &blurred,
            &mut otsu,
            0.0,
            255.0,
            imgproc::THRESH_BINARY | imgproc::THRESH_OTSU,
        )?;
        otsu
    };
    let mut blobs = Mat::default();
    core::bitwise_and_def(&regions, keep_mask, &mut blobs)?;
    Ok(blobs)
}

/// Pass 3: the boxes of the regions' external contours that can be words:
/// inked and of some size (merging noise specks would chain them into one
/// frame-wide box).
fn word_blobs(
    regions: &Mat,
    ink: &Mat,
    params: &LabelParams,
    frame_area: f64,
) -> Result<Vec<Rect>> {
    let mut contours: Vector<Vector<Point>> = Vector::new();
    imgproc::find_contours_def(
        regions,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
    )?;
    let mut words = Vec::new();
    for c in contours.iter() {
        let r = imgproc::bounding_rect(&c)?;
        let area = (r.width as f64) * (r.height as f64);
        if area >= WORD_MIN_AREA * params.label_min_area * frame_area
            && ink_fraction(ink, r)? >= params.label_min_ink
        {
            words.push(r);
        }
    }
    Ok(words)
}

/// Pass 4 (departure `plate-box`): the box is the plate, found around its
/// text; where no plate stands out (text on a large light surface), the
/// text box. Returns the plates and the words left without one.
#[allow(clippy::too_many_arguments)]
fn plates_around(
    pre: &Preprocessed,
    keep_mask: &Mat,
    ink: &Mat,
    words: &[Rect],
    cfg: LabelConfig,
    reading: Reading,
    closed: &Mat,
    grey_closed: Option<&Mat>,
) -> Result<(Vec<LabelBox>, Vec<Rect>)> {
    let (params, fp) = (cfg.params, cfg.sizes);
    let frame_area = (pre.width as f64) * (pre.height as f64);
    let rule = PlateRule {
        veil: veil(pre, reading, words)?,
        ..PLATE
    };
    let (mut plates, mut loose) = grow_plates(closed, keep_mask, ink, words, params, fp, rule)?;
    // Only the cast-proof reading is given grey's closing.
    if let Some(grey_closed) = grey_closed.filter(|_| !loose.is_empty()) {
        // Departure: V is the brightest channel, so a dim yellow or
        // green plate on a blue surface has the surface's V; in grey
        // (weighted to green and red) it stands out. The text found on
        // V is split again on the closing of grey, with a stricter
        // plate: bright patches of a real pool floor split this way.
        let (more, still) = grow_plates(
            grey_closed,
            keep_mask,
            ink,
            &loose,
            params,
            fp,
            PlateRule {
                veil: veil(pre, Reading::GreyMinusV, &loose)?,
                ..GREY_PLATE
            },
        )?;
        plates.extend(more);
        loose = still;
    }
    let mut out = Vec::new();
    for r in merge_overlapping(plates) {
        let area = (r.width as f64) * (r.height as f64);
        if area < params.label_min_area * frame_area || area > params.label_max_area * frame_area {
            continue;
        }
        out.push(LabelBox::of(r, ink_fraction(ink, r)?));
    }
    let words = match reading {
        Reading::GreyMinusV => merge_words(loose),
        Reading::BlackHatV => Vec::new(),
    };
    Ok((out, words))
}

/// Pass 5: the boxes of words without a plate that pass the thesis's
/// area, aspect and ink tests and the departures' text tests.
fn text_boxes(
    pre: &Preprocessed,
    ink: &Ink,
    words: Vec<Rect>,
    cfg: LabelConfig,
) -> Result<Vec<LabelBox>> {
    let params = cfg.params;
    let frame_area = (pre.width as f64) * (pre.height as f64);
    let mut out = Vec::new();
    for r in words {
        let area = (r.width as f64) * (r.height as f64);
        if area <= 0.0 {
            continue;
        }
        let aspect = r.width as f64 / r.height as f64;
        if area < params.label_min_area * frame_area
            || area > params.label_max_area * frame_area
            || aspect < params.label_min_aspect
            || aspect > params.label_max_aspect
        {
            continue;
        }
        let ink_fraction = ink_fraction(&ink.ink, r)?;
        if ink_fraction < params.label_min_ink {
            continue;
        }
        // Departure `letters`: text is a row of separate letters; a dark
        // bar or pipe on a light surface is one or two long strokes.
        if cfg.on(Departure::Letters) && letters_in(&ink.ink, r)? < MIN_LETTERS {
            continue;
        }
        // Without a plate, the ink must read as a line of text: letters of
        // one height on one line, most of the ink's blobs among them. The
        // dark holes a bright bar crosses, cut into pieces above and below
        // it, are not.
        if cfg.on(Departure::PlateOutline)
            && !outline::text_row(
                &Mat::roi(&ink.ink, r)?.try_clone()?,
                MIN_LETTERS,
                false,
                false,
            )?
        {
            continue;
        }
        // Departure `loose-text-contrast`: without a plate to vouch for
        // it, text must stand well above the ink level; grain's blobs
        // only just pass it.
        if cfg.on(Departure::LooseTextContrast)
            && core::mean(&Mat::roi(&ink.cut, r)?, &Mat::roi(&ink.ink, r)?)?[0]
                < LOOSE_TEXT_CONTRAST * ink.level
        {
            continue;
        }
        // The blob is the text; the plate around it has a margin of about
        // a third of the text height (clipped to the frame).
        let pad = if cfg.on(Departure::PlateBox) {
            (TEXT_MARGIN * r.height as f64).round() as i32
        } else {
            0
        };
        let (x0, y0) = ((r.x - pad).max(0), (r.y - pad).max(0));
        let x1 = (r.x + r.width + pad).min(pre.width as i32);
        let y1 = (r.y + r.height + pad).min(pre.height as i32);
        out.push(LabelBox {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
            ink: ink_fraction,
            text: None,
            quad: None,
        });
    }
    Ok(out)
}

/// The Weber contrast's least closing, grey levels: below it noise on a
/// dark surface would become "contrast".
const WEBER_FLOOR: f64 = 40.0;

/// A word blob may be a quarter of the smallest label box: a plate's
/// text is smaller than the plate.
const WORD_MIN_AREA: f64 = 0.25;

/// A plate's margin around text found without one, as a fraction of the
/// text height.
const TEXT_MARGIN: f64 = 0.3;

/// Fraction of `r` covered by ink.
fn ink_fraction(ink: &impl MatTraitConst, r: Rect) -> Result<f64> {
    let area = (r.width as f64) * (r.height as f64);
    Ok(core::count_non_zero(&Mat::roi(ink, r)?)? as f64 / area.max(1.0))
}

/// Text boxes found without a plate that touch a plate box are words of
/// that plate (dropped); those that touch each other are parts of one
/// turned line of text, which the word rule (side by side, level) missed
/// (joined).
fn absorb_loose(plates: Vec<LabelBox>, loose: Vec<LabelBox>, ink: &Mat) -> Result<Vec<LabelBox>> {
    let rect = |b: &LabelBox| Rect::new(b.x, b.y, b.w, b.h);
    let touching = |a: Rect, b: Rect| {
        a.x <= b.x + b.width
            && b.x <= a.x + a.width
            && a.y <= b.y + b.height
            && b.y <= a.y + a.height
    };
    let free: Vec<Rect> = loose
        .iter()
        .map(rect)
        .filter(|r| !plates.iter().any(|p| touching(rect(p), *r)))
        .collect();
    let mut joined: Vec<Rect> = Vec::new();
    for r in free {
        let mut r = r;
        while let Some(i) = joined.iter().position(|j| touching(*j, r)) {
            r = union(joined.swap_remove(i), r);
        }
        joined.push(r);
    }
    let mut out = plates;
    for r in joined {
        out.push(LabelBox::of(r, ink_fraction(ink, r)?));
    }
    Ok(out)
}

/// The light plates that carry the text blobs `words`: in a window around
/// each blob, the closing of the grey image (text strokes filled) split by
/// Otsu; each bright component that holds ink, stands out from the rest of
/// the window and lies inside it is a plate. Plates are found whatever
/// their rotation in the image, and two plates side by side stay two even
/// where the density blur joined their text. Blobs with no such plate are
/// returned as they are.
///
/// Three splits, in this order: each word's window by Otsu, then
/// ([`Seeded`]) the windows of the level lines of the words still without
/// a plate, then those of their tilted lines.
fn grow_plates(
    closed: &Mat,
    keep_mask: &Mat,
    ink: &Mat,
    words: &[Rect],
    params: &LabelParams,
    fp: &LabelSizes,
    rule: PlateRule,
) -> Result<(Vec<Rect>, Vec<Rect>)> {
    if words.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let split = Windows::new(closed, ink, params, fp, rule)?;
    let (mut plates, unplated) = split.word_plates(words)?;
    let seeded = Seeded { keep: keep_mask };
    let level_lines = merge_words(unplated.clone());
    let mut seeded_plates = split.level_line_plates(&plates, &level_lines, seeded)?;
    let unplated: Vec<Rect> = unplated
        .into_iter()
        .filter(|w| !seeded_plates.iter().any(|p| within(p, w)))
        .collect();
    split.tilted_line_plates(&unplated, &level_lines, &mut seeded_plates, seeded)?;
    let loose = unplated
        .into_iter()
        .filter(|word| !plates.iter().chain(&seeded_plates).any(|p| within(p, word)))
        .collect();
    plates.extend(seeded_plates);
    Ok((plates, loose))
}

/// Whether the box `p` holds the box `word` whole.
fn within(p: &Rect, word: &Rect) -> bool {
    p.x <= word.x
        && p.y <= word.y
        && p.x + p.width >= word.x + word.width
        && p.y + p.height >= word.y + word.height
}

/// The most window pixels one reading's splits may cover, in frame areas:
/// the worst case of the window splits, the label stage's costliest
/// part, whatever the clutter. Words come first, then level lines, then
/// tilted ones, so the words' own windows are the last to go. The splits
/// of a cluttered random walk (bench-555) cover 0.9 frame areas on average.
const WINDOW_BUDGET: f64 = 2.0;

/// One frame's image to split and what its plates must show, for the
/// windows of [`grow_plates`]'s splits.
struct Windows<'a> {
    opened: Mat,
    /// Window pixels still to split (see [`WINDOW_BUDGET`]).
    budget: std::cell::Cell<f64>,
    ink: &'a Mat,
    params: &'a LabelParams,
    close: i32,
    /// The frame's width and height.
    frame: (i32, i32),
    rule: PlateRule,
}

impl<'a> Windows<'a> {
    /// Opens `closed` with the closing's kernel: particles of marine snow,
    /// brighter than any plate, would take Otsu's bright class for
    /// themselves. Once for the frame: the words' windows overlap.
    fn new(
        closed: &Mat,
        ink: &'a Mat,
        params: &'a LabelParams,
        fp: &LabelSizes,
        rule: PlateRule,
    ) -> Result<Self> {
        let kernel = imgproc::get_structuring_element_def(
            imgproc::MORPH_RECT,
            Size::new(fp.close, fp.close),
        )?;
        let mut opened = Mat::default();
        imgproc::morphology_ex_def(closed, &mut opened, imgproc::MORPH_OPEN, &kernel)?;
        let (w, h) = (closed.cols() as f64, closed.rows() as f64);
        Ok(Windows {
            opened,
            budget: std::cell::Cell::new(WINDOW_BUDGET * w * h),
            ink,
            params,
            close: fp.close,
            frame: (closed.cols(), closed.rows()),
            rule,
        })
    }

    /// The window around `word`: half its longer side and the closing's
    /// size beyond it on every side, within the frame.
    fn window_of(&self, word: Rect) -> Rect {
        let (w, h) = self.frame;
        let margin = word.width.max(word.height) / 2 + self.close;
        let x0 = (word.x - margin).max(0);
        let y0 = (word.y - margin).max(0);
        let x1 = (word.x + word.width + margin).min(w);
        let y1 = (word.y + word.height + margin).min(h);
        Rect::new(x0, y0, x1 - x0, y1 - y0)
    }

    fn plates(&self, word: Rect, seeded: Option<Seeded>) -> Result<Vec<Rect>> {
        if !self.could_hold_plate(word) {
            return Ok(Vec::new());
        }
        let window = self.window_of(word);
        let cost = (window.width as f64) * (window.height as f64);
        if cost > self.budget.get() {
            return Ok(Vec::new());
        }
        self.budget.set(self.budget.get() - cost);
        plates_in_window(
            &self.opened,
            self.ink,
            window,
            word,
            self.params,
            seeded,
            self.rule,
        )
    }

    /// Whether a plate of at most `--label-max-area` could hold the share
    /// [`PLATE_MIN_WORD_SHARE`] of `word` that [`WindowTest::holds_word`]
    /// asks for. Blobs of clutter joined into a line across the frame
    /// cannot, and their windows (the whole frame) were half the label
    /// stage's window splitting in a cluttered random walk.
    fn could_hold_plate(&self, word: Rect) -> bool {
        let (w, h) = self.frame;
        let word_area = (word.width as f64) * (word.height as f64);
        PLATE_MIN_WORD_SHARE * word_area <= self.params.label_max_area * (w as f64) * (h as f64)
    }

    /// The first split, by Otsu in each word's window: the plates, and the
    /// words that none was found for.
    fn word_plates(&self, words: &[Rect]) -> Result<(Vec<Rect>, Vec<Rect>)> {
        let mut plates: Vec<Rect> = Vec::new();
        let mut unplated = Vec::new();
        for &word in words {
            // A word inside a plate already found is that plate's.
            if plates.iter().any(|p| within(p, &word)) {
                continue;
            }
            let found = self.plates(word, None)?;
            if found.is_empty() {
                unplated.push(word);
            } else {
                plates.extend(found);
            }
        }
        Ok((plates, unplated))
    }

    /// The second split, on whole lines of text: a plate is larger than
    /// the window of one of its words. Lines inside a plate of the first
    /// split are that plate's.
    fn level_line_plates(
        &self,
        plates: &[Rect],
        level_lines: &[Rect],
        seeded: Seeded,
    ) -> Result<Vec<Rect>> {
        let mut seeded_plates = Vec::new();
        for &line in level_lines {
            if plates.iter().any(|p| within(p, &line)) {
                continue;
            }
            seeded_plates.extend(self.plates(line, Some(seeded))?);
        }
        Ok(seeded_plates)
    }

    /// The third split, on tilted lines of the words still without a
    /// plate: only lines the level join did not make (their windows were
    /// split already), and last, so that words of two level lines are not
    /// joined across them.
    fn tilted_line_plates(
        &self,
        unplated: &[Rect],
        level_lines: &[Rect],
        seeded_plates: &mut Vec<Rect>,
        seeded: Seeded,
    ) -> Result<()> {
        for line in merge_lines(unplated.to_vec(), MAX_LINE_TILT_DEG) {
            if level_lines.contains(&line) || seeded_plates.iter().any(|p| within(p, &line)) {
                continue;
            }
            let found = self.plates(line, Some(seeded))?;
            seeded_plates.extend(found);
        }
        Ok(())
    }
}

/// Least difference, in grey levels, between a plate and the rest of its
/// window: below it, Otsu split texture, not a plate from its surface.
/// 5 levels missed plates in dark water (set 9191's corner orbit) that 3
/// finds; the TRANSDEC pool frames' false labels did not rise (28 of 234).
const PLATE_CONTRAST: f64 = 3.0;

/// The second way to split a word's window into plate and surface
/// (departure): halfway between the plate's level under the word and the
/// surface's around it, masked pixels (overlay text, the frame border) left
/// out. Otsu's split goes to whatever is brightest in the window, overlay
/// text, water beyond the module, a beam, and leaves a hazy plate or one
/// cut by the frame in the dark class with its surface.
#[derive(Clone, Copy)]
struct Seeded<'a> {
    keep: &'a Mat,
}

/// The veiling light of hazy water in the image `reading` splits: the
/// frame's darkest percentile above [`VEIL_BASE`], light that every
/// surface carries whatever its own shade (backscatter between camera and
/// scene). A plate's least contrast is a tenth of the light it stands in
/// above this veil (departure 45): in haze both plate and surface rise by
/// it, and their difference shrinks. Only measured where there are words
/// to find plates for.
fn veil(pre: &Preprocessed, reading: Reading, words: &[Rect]) -> Result<f64> {
    if words.is_empty() {
        return Ok(0.0);
    }
    let (hist, n) = match reading {
        Reading::GreyMinusV => (pre.gray_histogram()?, pre.gray.total()),
        Reading::BlackHatV => (pre.v_histogram()?, pre.v.total()),
    };
    Ok((quantile_of(hist, n as u64, 0.01) - VEIL_BASE).max(0.0))
}

/// Dark levels up to this are the scene's own shades (shadows, dark
/// seabed, the label stage's floor of 40 for contrast on dark surfaces):
/// the darkest percentile of the rendered sets' clean frames is 8-36, of
/// the hazy variant and of the TRANSDEC pool 101-124. Counted from 0, the
/// veil let grain's blobs pass as plates (14 levels of grain on four sets:
/// false labels 27 -> 54) and cost a false label on the CI gate set.
const VEIL_BASE: f64 = 40.0;

/// The `q` quantile of `masked` over the pixels `keep` sets, where
/// `masked` is zero elsewhere (so the others are taken out of bin 0): one
/// fast histogram of the frame instead of a masked scan.
fn kept_quantile(masked: &Mat, keep: &Mat, q: f64) -> Result<Option<f64>> {
    let mut hist = histogram(masked)?;
    let total = masked.total() as u64;
    let kept = core::count_non_zero(keep)? as u64;
    hist[0] = hist[0].saturating_sub(total - kept);
    Ok((kept >= 16).then(|| quantile_of(&hist, kept, q)))
}

/// The `q` quantile of the values of `img` where `mask` is set and
/// `inside(x, y)` holds; `None` with too few such pixels to tell.
fn masked_quantile(
    img: &Mat,
    mask: &impl MatTraitConst,
    q: f64,
    inside: impl Fn(i32, i32) -> bool,
) -> Result<Option<f64>> {
    let mut hist = [0u64; 256];
    for y in 0..img.rows() {
        let (row, keep) = (img.at_row::<u8>(y)?, mask.at_row::<u8>(y)?);
        for (x, (v, k)) in row.iter().zip(keep).enumerate() {
            if *k != 0 && inside(x as i32, y) {
                hist[*v as usize] += 1;
            }
        }
    }
    let total: u64 = hist.iter().sum();
    Ok((total >= 16).then(|| quantile_of(&hist, total, q)))
}

/// Least share of its bounding box a plate's component fills: plates are
/// compact (a plate turned 45 deg fills a third of its box), and a thin or
/// ragged component is a beam edge or texture that Otsu caught.
const PLATE_MIN_FILL_OF_BOX: f64 = 0.25;

/// Least share of the text blob's box that a plate's box covers: a plate
/// carries a good part of the text blob it was split around.
const PLATE_MIN_WORD_SHARE: f64 = 0.2;

/// A plate's least contrast as a share of the light it stands in above
/// the veil (departure 45, see [`veil`]).
const PLATE_VEIL_CONTRAST: f64 = 0.1;

/// The plates in `window` around the text blob `word`: the window split
/// into a bright and a dark class (by Otsu, or [`Seeded`]), then each
/// bright component tested as a plate by [`WindowTest::plate`].
fn plates_in_window(
    opened: &Mat,
    ink: &Mat,
    window: Rect,
    word: Rect,
    params: &LabelParams,
    seeded: Option<Seeded>,
    rule: PlateRule,
) -> Result<Vec<Rect>> {
    let sub = Mat::roi(opened, window)?.try_clone()?;
    let split = match seeded {
        None => otsu_split(&sub)?,
        Some(seed) => match seeded_split(&sub, seed, window, word)? {
            Some(split) => split,
            None => return Ok(Vec::new()),
        },
    };
    let parts = components(&split.bright, 4, Some(&sub))?;
    let test = WindowTest {
        window,
        word,
        frame: (opened.cols(), opened.rows()),
        // The background of the labelling is the dark class.
        dark_mean: split.masked_dark_mean.unwrap_or(parts.list[0].mean()),
        level: split.level,
        min_ink: if seeded.is_some() {
            SPLIT_PLATE_INK * params.label_min_ink
        } else {
            params.label_min_ink
        },
        min_aspect: params.label_min_aspect,
        rule,
    };
    let ink_window = Mat::roi(ink, window)?;
    let mut found = Vec::new();
    for (i, part) in parts.list.iter().enumerate().skip(1) {
        if let Some(plate) = test.plate(i, part, &parts.labels, ink, &ink_window)? {
            found.push(plate);
        }
    }
    Ok(found)
}

/// A word's window split into a bright class (255 in `bright`) and a dark
/// one at the grey level `level`.
struct WindowSplit {
    bright: Mat,
    level: f64,
    /// The dark class's mean over the kept pixels, where a mask steered
    /// the split; else the dark component's mean is the dark class's.
    masked_dark_mean: Option<f64>,
}

/// The thesis-like split: Otsu over the whole window.
fn otsu_split(sub: &Mat) -> Result<WindowSplit> {
    let mut bright = Mat::default();
    let level = imgproc::threshold(
        sub,
        &mut bright,
        0.0,
        255.0,
        imgproc::THRESH_BINARY | imgproc::THRESH_OTSU,
    )?;
    Ok(WindowSplit {
        bright,
        level,
        masked_dark_mean: None,
    })
}

/// The [`Seeded`] split: halfway between the medians of the kept pixels
/// under the word and around it; `None` where there are too few of either
/// or they differ by less than [`PLATE_CONTRAST`] (no plate to split).
fn seeded_split(sub: &Mat, seed: Seeded, window: Rect, word: Rect) -> Result<Option<WindowSplit>> {
    let keep = Mat::roi(seed.keep, window)?;
    let w = Rect::new(
        word.x - window.x,
        word.y - window.y,
        word.width,
        word.height,
    );
    let in_word = |x: i32, y: i32| x >= w.x && y >= w.y && x < w.x + w.width && y < w.y + w.height;
    let plate = masked_quantile(sub, &keep, 0.5, in_word)?;
    let surface = masked_quantile(sub, &keep, 0.5, |x, y| !in_word(x, y))?;
    let (Some(plate), Some(surface)) = (plate, surface) else {
        return Ok(None);
    };
    if plate - surface < PLATE_CONTRAST {
        return Ok(None);
    }
    let level = 0.5 * (plate + surface);
    // The mask only steers the levels: marine snow in the overlay
    // bands is masked as overlay strokes, in holes that would cut
    // a plate apart.
    let mut bright = Mat::default();
    imgproc::threshold(sub, &mut bright, level, 255.0, imgproc::THRESH_BINARY)?;
    let mut dark = Mat::default();
    core::bitwise_not_def(&bright, &mut dark)?;
    let mut kept_dark = Mat::default();
    core::bitwise_and_def(&dark, &keep, &mut kept_dark)?;
    Ok(Some(WindowSplit {
        bright,
        level,
        masked_dark_mean: Some(core::mean(sub, &kept_dark)?[0]),
    }))
}

/// What the bright components of one split window are tested against.
struct WindowTest {
    window: Rect,
    word: Rect,
    /// The frame's width and height.
    frame: (i32, i32),
    dark_mean: f64,
    level: f64,
    min_ink: f64,
    min_aspect: f64,
    rule: PlateRule,
}

impl WindowTest {
    /// The plate (frame coordinates) that bright component `i` is, or
    /// `None`; the tests run cheapest first, the outline's last.
    fn plate(
        &self,
        i: usize,
        part: &Component,
        labels: &Mat,
        ink: &Mat,
        ink_window: &impl MatTraitConst,
    ) -> Result<Option<Rect>> {
        let (window, rule) = (self.window, self.rule);
        let r = part.rect();
        let Some(frame_sides) = self.frame_sides(r) else {
            return Ok(None);
        };
        if !self.holds_word(part, r) {
            return Ok(None);
        }
        let contrast = PLATE_CONTRAST.max(PLATE_VEIL_CONTRAST * (self.level - rule.veil).max(0.0));
        if part.mean() - self.dark_mean < contrast {
            return Ok(None);
        }
        if ink_fraction(ink_window, r)? < self.min_ink {
            return Ok(None);
        }
        let plate = Rect::new(window.x + r.x, window.y + r.y, r.width, r.height);
        // Cut by the frame, part of the outline is the frame's: the text
        // must vouch for it as for a text box without a plate (dark
        // patches at the edge of real pool frames have two or three
        // strokes, the far plate cut at the top of the view 7 to 15).
        let letters = if frame_sides > 0 {
            MIN_LETTERS
        } else {
            rule.min_letters
        };
        let mut component = Mat::default();
        core::compare(labels, &Scalar::all(i as f64), &mut component, core::CMP_EQ)?;
        // The letters are the plate's own: inside its outline, where the
        // closing filled them. Counted in its box alone, the dark things
        // a bright bar crosses (valve holes, shadows) beside it were text.
        // Cut by the frame, the plate's outline there is the closing's
        // border, which its letters reach: its box vouches for them.
        let counted = if frame_sides > 0 {
            letters_in(ink, plate)?
        } else {
            letters_within(ink, plate, &filled_outline(&component)?, window.tl())?
        };
        if counted < letters {
            return Ok(None);
        }
        let shape = plate_shape(&component)?;
        if !shape.is_plate(self.min_aspect) || shape.fill < rule.min_fill {
            return Ok(None);
        }
        Ok(Some(plate))
    }

    /// How many sides of the frame the component box `r` (window
    /// coordinates) touches; `None` where it is no plate by where it lies.
    /// A component reaching the window's edge continues beyond it: a
    /// light surface, not a plate. At the frame's edge the frame cuts the
    /// plate, which is still one; cut by the frame on two sides, it is the
    /// corner of some surface.
    fn frame_sides(&self, r: Rect) -> Option<usize> {
        let (window, (frame_w, frame_h)) = (self.window, self.frame);
        let inside_x = (r.x > 0 || window.x == 0)
            && (r.x + r.width < window.width || window.x + window.width == frame_w);
        let inside_y = (r.y > 0 || window.y == 0)
            && (r.y + r.height < window.height || window.y + window.height == frame_h);
        let frame_sides = [
            window.x + r.x == 0,
            window.y + r.y == 0,
            window.x + r.x + r.width == frame_w,
            window.y + r.y + r.height == frame_h,
        ]
        .iter()
        .filter(|t| **t)
        .count();
        (inside_x && inside_y && frame_sides <= 1).then_some(frame_sides)
    }

    /// Whether the component is compact and covers a good part of the
    /// word (see [`PLATE_MIN_FILL_OF_BOX`], [`PLATE_MIN_WORD_SHARE`]).
    fn holds_word(&self, part: &Component, r: Rect) -> bool {
        let (window, word) = (self.window, self.word);
        let word_area = (word.width as f64) * (word.height as f64);
        let area = part.area as f64;
        let box_area = (r.width as f64) * (r.height as f64);
        let overlap =
            (r.x + r.width).min(word.x - window.x + word.width) - r.x.max(word.x - window.x);
        let overlap_y =
            (r.y + r.height).min(word.y - window.y + word.height) - r.y.max(word.y - window.y);
        let shared = (overlap.max(0) as f64) * (overlap_y.max(0) as f64);
        box_area > 0.0
            && area >= PLATE_MIN_FILL_OF_BOX * box_area
            && shared >= PLATE_MIN_WORD_SHARE * word_area
    }
}

/// Departure 49: a plate split around a whole line of words (the seeded
/// splits of [`grow_plates`]) needs only this fraction of
/// `--label-min-ink`. Its words passed the ink test as blobs, and dim text
/// marks only its strokes' cores as ink: a legible far plate of set
/// 6464's random walk, plate 10 grey levels over its surface and text 8
/// under it, had 1.8% of its box as ink, where lit plates have 5-15%.
/// Visible-label F1 of sets 3838/6464 with 0.25, 0.4, 0.6 and 1: 92.3,
/// 92.4, 90.6 and 88.4%; TRANSDEC frames with a false label 26, 26, 25
/// and 25 of 234.
const SPLIT_PLATE_INK: f64 = 0.4;

/// The ink level is at least this many times the 75th percentile of the
/// frame's Weber black-hat (mostly noise and texture: text covers a small
/// part of a frame). Visible-label F1 on the tuning sets with 2, 3, 4, 5
/// and 6: 91.9, 92.0, 93.5, 92.4, 91.1% (without: 91.8%).
const INK_OVER_NOISE: f64 = 4.0;

/// What a bright component around text must show to be a plate.
#[derive(Clone, Copy, Debug)]
struct PlateRule {
    /// Separate strokes inside it (a plate the frame cuts needs
    /// [`MIN_LETTERS`] whatever the rule).
    min_letters: usize,
    /// Least fill of its turned rectangle (see [`MIN_RECTANGULARITY`]).
    min_fill: f64,
    /// The frame's veiling light in the split image's levels (see
    /// [`veil`]); 0 in the constants, set per frame.
    veil: f64,
}

const PLATE: PlateRule = PlateRule {
    min_letters: MIN_PLATE_LETTERS,
    min_fill: MIN_RECTANGULARITY,
    veil: 0.0,
};

/// The second split on grey (departure 37). As lenient as [`PLATE`], it
/// found bright patches on 5 more of the 234 TRANSDEC pool frames; with
/// these, 1 more (rendered sets: the same plates within 1 point of F1).
const GREY_PLATE: PlateRule = PlateRule {
    min_letters: MIN_PLATE_LETTERS + 1,
    min_fill: 0.7,
    veil: 0.0,
};

/// Ink and noise levels of the plate-only reading, relative to the
/// thesis reading's.
const PLATE_INK_SENSITIVITY: f64 = 0.5;

/// A plate's outline fills at least this much of its smallest enclosing
/// (turned) rectangle: plates are rectangles, seen in perspective (0.61 to
/// 0.99 on rendered plates, turned plates in dim light lowest); sunlit
/// patches on a pool floor are ragged (0.38 to 0.63 on TRANSDEC frames, 3
/// of 23 above 0.7).
const MIN_RECTANGULARITY: f64 = 0.6;

/// A plate's long side lies within this of the image horizontal: text on
/// the top surface turns with the vehicle's heading (up to 35 deg) and
/// perspective; upright bars (gate posts, pipes) are not plates.
const MAX_PLATE_TILT_DEG: f64 = 50.0;

/// The outline of a bright component, by its smallest enclosing turned
/// rectangle.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PlateShape {
    /// Area inside the largest outline over the rectangle's area (holes,
    /// such as unfilled text, count as inside).
    fill: f64,
    /// Long side over short side.
    elongation: f64,
    /// Angle of the long side from the image horizontal, 0 to 90 degrees.
    tilt_deg: f64,
}

impl PlateShape {
    fn is_plate(&self, min_aspect: f64) -> bool {
        self.fill >= MIN_RECTANGULARITY
            && self.elongation >= min_aspect
            && self.tilt_deg <= MAX_PLATE_TILT_DEG
    }
}

fn plate_shape(mask: &Mat) -> Result<PlateShape> {
    let mut contours: Vector<Vector<Point>> = Vector::new();
    imgproc::find_contours_def(
        mask,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
    )?;
    let mut best: Option<(f64, core::RotatedRect)> = None;
    for c in contours.iter() {
        let area = imgproc::contour_area_def(&c)?;
        if best.is_none_or(|(a, _)| area > a) {
            best = Some((area, imgproc::min_area_rect(&c)?));
        }
    }
    let Some((area, rect)) = best else {
        return Ok(PlateShape {
            fill: 0.0,
            elongation: 0.0,
            tilt_deg: 90.0,
        });
    };
    let (w, h) = (rect.size.width as f64, rect.size.height as f64);
    let box_area = w * h;
    // OpenCV gives the angle of the `width` side; the long side is that or
    // the one at right angles to it.
    let side = if w >= h {
        rect.angle as f64
    } else {
        rect.angle as f64 + 90.0
    };
    let tilt = side.rem_euclid(180.0);
    Ok(PlateShape {
        fill: if box_area > 0.0 { area / box_area } else { 0.0 },
        elongation: if w.min(h) > 0.0 {
            w.max(h) / w.min(h)
        } else {
            0.0
        },
        tilt_deg: tilt.min(180.0 - tilt),
    })
}

/// Text found without a plate is kept only where the mean contrast of
/// its ink is at least this many times the ink level (departure 41). The
/// blobs that the grain of a dim camera makes reach 1.45-1.6 times it and
/// chain into "text lines" (14 levels of added grain: label precision
/// 22%); a line of text on a light surface stands well above.
const LOOSE_TEXT_CONTRAST: f64 = 2.0;

/// A text box without a plate holds at least this many separate strokes.
const MIN_LETTERS: usize = 4;

/// A plate carries text of at least this many separate strokes (its
/// outline and the plate's contrast vouch for the rest).
const MIN_PLATE_LETTERS: usize = 2;

/// Separate ink strokes of a few pixels or more in `r`.
fn letters_in(ink: &Mat, r: Rect) -> Result<usize> {
    let roi = Mat::roi(ink, r)?.try_clone()?;
    let strokes = components(&roi, 8, None)?;
    Ok(strokes.list.iter().skip(1).filter(|c| c.area >= 4).count())
}

/// The separate strokes of `ink` in the box `r` whose centre lies in
/// `region` (255; its pixel (0, 0) is the frame's `origin`): a dim
/// letter's ink may reach past its plate's outline, its centre does not.
fn letters_within(ink: &Mat, r: Rect, region: &Mat, origin: Point) -> Result<usize> {
    let roi = Mat::roi(ink, r)?.try_clone()?;
    let strokes = components(&roi, 8, None)?;
    let mut n = 0;
    for c in strokes.list.iter().skip(1).filter(|c| c.area >= 4) {
        let b = c.rect();
        let (x, y) = (
            r.x - origin.x + b.x + b.width / 2,
            r.y - origin.y + b.y + b.height / 2,
        );
        if *region.at_2d::<u8>(y, x)? > 0 {
            n += 1;
        }
    }
    Ok(n)
}

/// The component `mask` (255) with its holes filled: letters the closing
/// did not fill are holes in their plate.
fn filled_outline(mask: &Mat) -> Result<Mat> {
    let mut outer: Vector<Vector<Point>> = Vector::new();
    imgproc::find_contours_def(
        mask,
        &mut outer,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
    )?;
    let mut filled = Mat::zeros(mask.rows(), mask.cols(), core::CV_8UC1)?.to_mat()?;
    imgproc::draw_contours(
        &mut filled,
        &outer,
        -1,
        Scalar::all(255.0),
        imgproc::FILLED,
        imgproc::LINE_8,
        &core::no_array(),
        i32::MAX,
        Point::default(),
    )?;
    Ok(filled)
}

/// Unions boxes that overlap by more than half of the smaller one: the
/// same plate found from two of its words.
pub fn merge_overlapping(rects: Vec<Rect>) -> Vec<Rect> {
    merge_while(rects, |a, b| {
        let ix = (a.x + a.width).min(b.x + b.width) - a.x.max(b.x);
        let iy = (a.y + a.height).min(b.y + b.height) - a.y.max(b.y);
        let smaller = (a.width * a.height).min(b.width * b.height);
        ix > 0 && iy > 0 && 2 * ix * iy > smaller
    })
}

/// Joins blobs that are words of one text line: they overlap vertically by
/// at least half the smaller height and the gap between them is at most
/// 2.5 times the taller height (blobs are about the x-height, a space
/// between words often more). The 47 px blur joins letters, not words.
pub fn merge_words(rects: Vec<Rect>) -> Vec<Rect> {
    merge_lines(rects, 0.0)
}

/// [`merge_words`], also joining blobs without vertical overlap whose
/// centres lie on a line tilted by at most `max_tilt_deg`: a plate on a
/// module seen turned shows its words stepped, each blob's box clear of
/// the next one's rows.
pub fn merge_lines(rects: Vec<Rect>, max_tilt_deg: f64) -> Vec<Rect> {
    let tilt = max_tilt_deg.to_radians().tan();
    merge_while(rects, |a, b| {
        let overlap = (a.y + a.height).min(b.y + b.height) - a.y.max(b.y);
        let gap = (a.x.max(b.x) - (a.x + a.width).min(b.x + b.width)).max(0);
        // Twice the centres' offsets, in whole pixels.
        let dx = ((2 * a.x + a.width) - (2 * b.x + b.width)).abs() as f64;
        let dy = ((2 * a.y + a.height) - (2 * b.y + b.height)).abs() as f64;
        let level = overlap * 2 >= a.height.min(b.height);
        (level || (dx > 0.0 && dy <= tilt * dx)) && 2 * gap <= 5 * a.height.max(b.height)
    })
}

/// Steepest text line whose stepped words the plate search joins (see
/// [`merge_lines`]).
pub const MAX_LINE_TILT_DEG: f64 = 30.0;

/// The smallest box holding both.
fn union(a: Rect, b: Rect) -> Rect {
    let (x0, y0) = (a.x.min(b.x), a.y.min(b.y));
    let x1 = (a.x + a.width).max(b.x + b.width);
    let y1 = (a.y + a.height).max(b.y + b.height);
    Rect::new(x0, y0, x1 - x0, y1 - y0)
}

/// Replaces joinable pairs by their union until no pair is joinable.
fn merge_while(mut rects: Vec<Rect>, joinable: impl Fn(&Rect, &Rect) -> bool) -> Vec<Rect> {
    loop {
        let pair = (0..rects.len())
            .flat_map(|i| (i + 1..rects.len()).map(move |j| (i, j)))
            .find(|&(i, j)| joinable(&rects[i], &rects[j]));
        let Some((i, j)) = pair else {
            return rects;
        };
        rects[i] = union(rects[i], rects[j]);
        rects.swap_remove(j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::stages::overlay::overlay_mask;
    use crate::stages::preprocess::preprocess;

    /// The label stage as the pipeline runs it, with `p`.
    fn labels_with(pre: &Preprocessed, p: &Params) -> Vec<LabelBox> {
        let fp = p.for_frame(pre.width, pre.height);
        let keep = overlay_mask(pre, &p.overlay, &fp.overlay, p.departures).unwrap();
        let cfg = LabelConfig {
            params: &p.labels,
            sizes: &fp.labels,
            departures: p.departures,
        };
        detect_labels(pre, &keep, cfg).unwrap()
    }

    /// Dark top plate lit from one side, with a yellow label carrying text.
    fn plate_scene(with_label: bool) -> Mat {
        let (w, h) = (640, 360);
        let mut img =
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        for x in 0..w {
            // Uneven light: bright on the left, dim on the right.
            let g = 110.0 - 80.0 * x as f64 / w as f64;
            imgproc::line(
                &mut img,
                Point::new(x, 0),
                Point::new(x, h - 1),
                Scalar::new(g, g + 5.0, g + 8.0, 0.0),
                1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        if with_label {
            let plate = Rect::new(380, 150, 150, 50);
            imgproc::rectangle(
                &mut img,
                plate,
                Scalar::new(10.0, 150.0, 170.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
            imgproc::put_text(
                &mut img,
                "V-101",
                Point::new(392, 187),
                imgproc::FONT_HERSHEY_SIMPLEX,
                1.0,
                Scalar::all(10.0),
                3,
                imgproc::LINE_8,
                false,
            )
            .unwrap();
        }
        img
    }

    fn run(img: &Mat) -> Vec<LabelBox> {
        let pre = preprocess(img).unwrap();
        labels_with(&pre, &Params::default())
    }

    /// A 640x360 surface of one colour with a plate of another.
    fn plate_on(surface: Scalar, plate: Rect, colour: Scalar) -> Mat {
        let mut img = Mat::new_rows_cols_with_default(360, 640, core::CV_8UC3, surface).unwrap();
        imgproc::rectangle(&mut img, plate, colour, -1, imgproc::LINE_8, 0).unwrap();
        img
    }

    /// Anti-aliased Hershey text, as the renderer draws plates' text.
    fn write(img: &mut Mat, text: &str, at: Point, scale: f64, colour: Scalar, thickness: i32) {
        imgproc::put_text(
            img,
            text,
            at,
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            colour,
            thickness,
            imgproc::LINE_AA,
            false,
        )
        .unwrap();
    }

    /// IoU of a found box with a true one.
    fn iou(b: &LabelBox, t: Rect) -> f64 {
        let ix = ((b.x + b.w).min(t.x + t.width) - b.x.max(t.x)).max(0);
        let iy = ((b.y + b.h).min(t.y + t.height) - b.y.max(t.y)).max(0);
        let inter = (ix * iy) as f64;
        inter / ((b.w * b.h + t.width * t.height) as f64 - inter)
    }

    /// A level plate of `size` centred at `centre` on a uniform surface,
    /// with `text` centred on it, then the whole view warped by the
    /// homography `h` (3x3, row-major). Returns the image and the warped
    /// plate's bounding box (the truth's whole-plate box).
    #[allow(clippy::too_many_arguments)]
    fn warped_plate(
        surface: Scalar,
        colour: Scalar,
        ink: Scalar,
        centre: (i32, i32),
        size: (i32, i32),
        text: &str,
        scale: f64,
        h: [f64; 9],
    ) -> (Mat, Rect) {
        let plate = Rect::new(centre.0 - size.0 / 2, centre.1 - size.1 / 2, size.0, size.1);
        let mut level = plate_on(surface, plate, colour);
        let mut base = 0;
        let t = imgproc::get_text_size(text, imgproc::FONT_HERSHEY_SIMPLEX, scale, 2, &mut base)
            .unwrap();
        let at = Point::new(centre.0 - t.width / 2, centre.1 + t.height / 2);
        write(&mut level, text, at, scale, ink, 2);
        let m = Mat::from_slice_2d(&[&h[0..3], &h[3..6], &h[6..9]]).unwrap();
        let mut img = Mat::default();
        imgproc::warp_perspective(
            &level,
            &mut img,
            &m,
            level.size().unwrap(),
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )
        .unwrap();
        let corners = Vector::<core::Point2f>::from_iter(
            [
                (plate.x, plate.y),
                (plate.x + plate.width, plate.y),
                (plate.x + plate.width, plate.y + plate.height),
                (plate.x, plate.y + plate.height),
            ]
            .map(|(x, y)| core::Point2f::new(x as f32, y as f32)),
        );
        let mut warped = Vector::<core::Point2f>::new();
        core::perspective_transform(&corners, &mut warped, &m).unwrap();
        let truth = imgproc::bounding_rect(&warped).unwrap();
        (img, truth)
    }

    /// The homography turning the view by `deg` about `(cx, cy)`.
    fn turn(deg: f64, (cx, cy): (f64, f64)) -> [f64; 9] {
        let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
        [
            c,
            s,
            cx - c * cx - s * cy,
            -s,
            c,
            cy + s * cx - c * cy,
            0.0,
            0.0,
            1.0,
        ]
    }

    /// The plate's box covers the whole drawn plate.
    fn boxed_whole(found: &[LabelBox], truth: Rect) {
        assert!(
            found.iter().any(|b| iou(b, truth) >= 0.7),
            "{found:?} vs {truth:?}"
        );
    }

    #[test]
    fn turned_white_plate_is_boxed_edge_to_edge() {
        // Turned 35 deg in the image: its words alone would give a box of
        // a third of the plate's.
        let (img, truth) = warped_plate(
            Scalar::new(62.0, 60.0, 55.0, 0.0),
            Scalar::new(215.0, 220.0, 222.0, 0.0),
            Scalar::all(25.0),
            (320, 180),
            (190, 64),
            "HV-07",
            1.0,
            turn(35.0, (320.0, 180.0)),
        );
        boxed_whole(&run(&img), truth);
    }

    #[test]
    fn yellow_plate_with_a_wide_margin_is_boxed_whole() {
        // The text spans 60% of the plate's length and a quarter of its
        // width: a margin of 40% (its words alone: a quarter of its box).
        let (img, truth) = warped_plate(
            Scalar::new(48.0, 52.0, 50.0, 0.0),
            Scalar::new(20.0, 190.0, 215.0, 0.0),
            Scalar::all(18.0),
            (300, 190),
            (220, 90),
            "PV 01",
            1.0,
            turn(-12.0, (300.0, 190.0)),
        );
        boxed_whole(&run(&img), truth);
    }

    #[test]
    fn plate_in_perspective_is_boxed_whole() {
        // Seen obliquely: the far side shorter than the near one, the view
        // turned too.
        let (cx, cy) = (320.0, 180.0);
        let t = turn(20.0, (cx, cy));
        let k = 0.0012;
        // Perspective about the centre: rows above it shrink.
        let p = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, k, 1.0 - k * cy];
        let mut h = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                h[3 * r + c] = (0..3).map(|i| p[3 * r + i] * t[3 * i + c]).sum();
            }
        }
        let (img, truth) = warped_plate(
            Scalar::new(55.0, 58.0, 50.0, 0.0),
            Scalar::new(30.0, 185.0, 205.0, 0.0),
            Scalar::all(20.0),
            (320, 180),
            (200, 70),
            "XV 21",
            0.9,
            h,
        );
        boxed_whole(&run(&img), truth);
    }

    #[test]
    fn dim_turned_white_plate_is_boxed_whole() {
        // Under a lamp turned low: plate 46 grey levels, surface 24, text 22.
        let (mut img, truth) = warped_plate(
            Scalar::all(24.0),
            Scalar::new(44.0, 46.0, 47.0, 0.0),
            Scalar::all(22.0),
            (330, 200),
            (170, 58),
            "CV-5",
            0.9,
            turn(-28.0, (330.0, 200.0)),
        );
        let mut noise = Mat::new_rows_cols_with_default(
            img.rows(),
            img.cols(),
            core::CV_16SC3,
            Scalar::all(0.0),
        )
        .unwrap();
        core::set_rng_seed(7).unwrap();
        core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(1.5)).unwrap();
        let mut wide = Mat::default();
        img.convert_to(&mut wide, core::CV_16SC3, 1.0, 0.0).unwrap();
        let mut sum = Mat::default();
        core::add_def(&wide, &noise, &mut sum).unwrap();
        sum.convert_to(&mut img, core::CV_8UC3, 1.0, 0.0).unwrap();
        boxed_whole(&run(&img), truth);
    }

    #[test]
    fn plate_with_two_letters_and_a_dash_is_boxed_whole() {
        // `P-2`: two letters and a dash, small on a dim white plate with a
        // wide margin (tuning seed 132's random walk).
        let (img, truth) = warped_plate(
            Scalar::new(45.0, 60.0, 40.0, 0.0),
            Scalar::new(120.0, 128.0, 110.0, 0.0),
            Scalar::all(30.0),
            (320, 180),
            (200, 56),
            "P-2",
            0.9,
            turn(4.0, (320.0, 180.0)),
        );
        boxed_whole(&run(&img), truth);
    }

    #[test]
    fn stones_texture_and_plain_patches_without_text_give_no_plate() {
        // A lit seabed: sand grain, pale stones, a bright plain rectangle
        // and a turned one, none with text.
        let mut img =
            Mat::new_rows_cols_with_default(360, 640, core::CV_8UC3, Scalar::all(70.0)).unwrap();
        let mut noise =
            Mat::new_rows_cols_with_default(360, 640, core::CV_16SC3, Scalar::all(0.0)).unwrap();
        core::set_rng_seed(11).unwrap();
        core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(6.0)).unwrap();
        let mut wide = Mat::default();
        img.convert_to(&mut wide, core::CV_16SC3, 1.0, 0.0).unwrap();
        let mut sum = Mat::default();
        core::add_def(&wide, &noise, &mut sum).unwrap();
        sum.convert_to(&mut img, core::CV_8UC3, 1.0, 0.0).unwrap();
        let mut grain = Mat::default();
        imgproc::gaussian_blur_def(&img, &mut grain, Size::new(0, 0), 1.5).unwrap();
        img = grain;
        for (i, (x, y, a, b, g)) in [
            (80, 90, 30, 18, 150.0),
            (200, 260, 22, 14, 170.0),
            (420, 80, 40, 24, 140.0),
            (520, 250, 26, 20, 160.0),
            (300, 150, 18, 12, 180.0),
        ]
        .into_iter()
        .enumerate()
        {
            imgproc::ellipse(
                &mut img,
                Point::new(x, y),
                Size::new(a, b),
                (i * 37) as f64,
                0.0,
                360.0,
                Scalar::all(g),
                -1,
                imgproc::LINE_AA,
                0,
            )
            .unwrap();
            // Each stone's shadow side.
            imgproc::ellipse(
                &mut img,
                Point::new(x + a / 3, y + b / 3),
                Size::new(a / 3, b / 4),
                (i * 37) as f64,
                0.0,
                360.0,
                Scalar::all(g - 50.0),
                -1,
                imgproc::LINE_AA,
                0,
            )
            .unwrap();
        }
        imgproc::rectangle(
            &mut img,
            Rect::new(380, 170, 150, 50),
            Scalar::new(30.0, 190.0, 210.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let turned = Vector::<Point>::from_iter([
            Point::new(60, 250),
            Point::new(170, 210),
            Point::new(185, 250),
            Point::new(75, 290),
        ]);
        imgproc::fill_convex_poly_def(&mut img, &turned, Scalar::all(220.0)).unwrap();
        let found = run(&img);
        assert!(found.is_empty(), "{found:?}");
    }

    #[test]
    fn dim_plate_cut_by_the_frame_beside_overlay_text_is_found() {
        // The far plate at the top of the view: dim, cut by the frame's
        // top edge, white overlay text beside it in the same window (Otsu
        // takes the text for the bright class).
        let plate = Rect::new(195, 0, 180, 28);
        let mut img = plate_on(
            Scalar::new(30.0, 28.0, 12.0, 0.0),
            plate,
            Scalar::new(12.0, 52.0, 46.0, 0.0),
        );
        // The overlay ends a few px short of the plate.
        let mut baseline = 0;
        let overlay = imgproc::get_text_size(
            "HDG 066",
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.8,
            2,
            &mut baseline,
        )
        .unwrap();
        let overlay_x = plate.x - 6 - overlay.width;
        for (text, at, colour, thickness) in [
            (
                "CV-567",
                Point::new(230, 20),
                Scalar::new(4.0, 16.0, 14.0, 0.0),
                2,
            ),
            ("HDG 066", Point::new(overlay_x, 24), Scalar::all(250.0), 2),
        ] {
            write(&mut img, text, at, 0.8, colour, thickness);
        }
        let found = run(&img);
        assert!(found.iter().any(|b| iou(b, plate) >= 0.7), "{found:?}");
    }

    #[test]
    fn dim_green_plate_on_a_blue_surface_of_the_same_value_is_found() {
        // Measured on a rendered frame (set 8111's random walk): V, the
        // brightest channel, is 46 on both; grey 21 on the surface, 37 on
        // the plate, 17 on the text (V 32): too little under grey's
        // closing for the thesis reading's ink.
        let plate = Rect::new(300, 60, 190, 42);
        let mut img = plate_on(
            Scalar::new(46.0, 21.0, 12.0, 0.0),
            plate,
            Scalar::new(46.0, 42.0, 25.0, 0.0),
        );
        write(
            &mut img,
            "HV-588A",
            Point::new(312, 92),
            0.9,
            Scalar::new(32.0, 20.0, 6.0, 0.0),
            2,
        );
        let found = run(&img);
        assert!(found.iter().any(|b| iou(b, plate) >= 0.7), "{found:?}");
    }

    /// Hazy water adds a veil of light: plate and surface both rise and
    /// their difference shrinks. Measured on set 4242's close-up through
    /// `eq=contrast=0.6:brightness=0.06:gamma=1.3` (legible, missed):
    /// plate 125, surface 114.5, the frame's darkest 1% at 106; the plate
    /// stood less than a tenth of its light above the surface, but well
    /// above it measured from the veil.
    #[test]
    fn plate_in_hazy_water_is_found() {
        let plate = Rect::new(300, 120, 190, 50);
        let mut img = plate_on(Scalar::all(114.0), plate, Scalar::all(125.0));
        // The darkest corner of the frame, at the veil.
        imgproc::rectangle(
            &mut img,
            Rect::new(0, 300, 100, 60),
            Scalar::all(106.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        write(
            &mut img,
            "CV-624",
            Point::new(318, 158),
            1.0,
            Scalar::all(98.0),
            3,
        );
        let found = run(&img);
        assert!(found.iter().any(|b| iou(b, plate) >= 0.7), "{found:?}");
    }

    #[test]
    fn label_under_uneven_light_is_found() {
        let boxes = run(&plate_scene(true));
        assert_eq!(boxes.len(), 1, "{boxes:?}");
        let b = boxes[0];
        // Overlaps the plate [380, 150, 150, 50] substantially.
        let ix = (b.x + b.w).min(530) - b.x.max(380);
        let iy = (b.y + b.h).min(200) - b.y.max(150);
        assert!(ix > 80 && iy > 25, "{b:?}");
    }

    #[test]
    fn text_without_a_plate_must_stand_well_above_the_ink_level() {
        // Text on a light surface that fills the frame: no plate to find.
        // Strokes 40 levels below it are 1.5 times the ink level in Weber
        // contrast, as grain's blobs; 170 below, a plain text box.
        let text_on_light = |ink: f64| {
            let mut img =
                Mat::new_rows_cols_with_default(360, 640, core::CV_8UC3, Scalar::all(190.0))
                    .unwrap();
            imgproc::put_text(
                &mut img,
                "PV-224",
                Point::new(220, 190),
                imgproc::FONT_HERSHEY_SIMPLEX,
                1.2,
                Scalar::all(ink),
                3,
                imgproc::LINE_8,
                false,
            )
            .unwrap();
            run(&img)
        };
        assert!(
            text_on_light(150.0).is_empty(),
            "{:?}",
            text_on_light(150.0)
        );
        let boxes = text_on_light(20.0);
        assert_eq!(boxes.len(), 1, "{boxes:?}");
        assert!(
            boxes[0].x <= 225 && boxes[0].x + boxes[0].w >= 330,
            "{boxes:?}"
        );
    }

    #[test]
    fn words_of_one_line_merge_other_lines_do_not() {
        let words = vec![
            Rect::new(100, 100, 80, 40),
            Rect::new(200, 104, 90, 40),
            Rect::new(100, 300, 80, 40),
        ];
        let mut m = merge_words(words);
        m.sort_by_key(|r| r.y);
        assert_eq!(
            m,
            vec![Rect::new(100, 100, 190, 44), Rect::new(100, 300, 80, 40)]
        );
    }

    #[test]
    fn stepped_words_of_a_tilted_line_merge_stacked_lines_do_not() {
        // Set 6464's far plate "HV-578" turned by 18 deg, at 480 rows: the
        // two word blobs share no row.
        let words = vec![Rect::new(229, 116, 32, 18), Rect::new(296, 96, 28, 17)];
        assert_eq!(merge_words(words.clone()).len(), 2);
        assert_eq!(
            merge_lines(words, MAX_LINE_TILT_DEG),
            vec![Rect::new(229, 96, 95, 38)]
        );
        // Two lines of one plate, the second indented: 51 deg apart.
        let stacked = vec![Rect::new(100, 100, 80, 40), Rect::new(140, 150, 80, 40)];
        assert_eq!(merge_lines(stacked, MAX_LINE_TILT_DEG).len(), 2);
    }

    #[test]
    fn dim_turned_plate_with_faint_text_is_found() {
        // Set 6464's far plate "HV-578" (random walk, frame 5), measured
        // in BGR: surface (30, 27, 9), plate (33, 42, 14), text
        // (23, 24, 5), soft from the codec, its dash too faint to join
        // the words. Turned by 18 deg its word blobs share no row, and its
        // text marked 1.8% of the plate's box as ink.
        let plate = Rect::new(250, 160, 150, 42);
        let mut level = plate_on(
            Scalar::new(30.0, 27.0, 9.0, 0.0),
            plate,
            Scalar::new(33.0, 42.0, 14.0, 0.0),
        );
        for (word, x) in [("HV", 262), ("578", 312)] {
            write(
                &mut level,
                word,
                Point::new(x, 192),
                0.6,
                Scalar::new(23.0, 24.0, 5.0, 0.0),
                1,
            );
        }
        let centre = core::Point2f::new(325.0, 181.0);
        let turn = imgproc::get_rotation_matrix_2d(centre, 18.0, 1.0).unwrap();
        let mut turned = Mat::default();
        imgproc::warp_affine(
            &level,
            &mut turned,
            &turn,
            level.size().unwrap(),
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )
        .unwrap();
        let mut img = Mat::default();
        imgproc::gaussian_blur_def(&turned, &mut img, Size::new(0, 0), 1.2).unwrap();
        // The turned plate's bounding box.
        let (c, s) = (18f64.to_radians().cos(), 18f64.to_radians().sin());
        let (hw, hh) = (75.0 * c + 21.0 * s, 75.0 * s + 21.0 * c);
        let truth = Rect::new(
            (325.0 - hw) as i32,
            (181.0 - hh) as i32,
            (2.0 * hw) as i32,
            (2.0 * hh) as i32,
        );
        let found = run(&img);
        assert!(
            found.iter().any(|b| iou(b, truth) >= 0.5),
            "{found:?} {truth:?}"
        );
    }

    #[test]
    fn turned_plates_are_level_rectangles_patches_and_posts_are_not() {
        let mut plate =
            Mat::new_rows_cols_with_default(200, 200, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        let corners = Vector::<Point>::from_iter([
            Point::new(40, 60),
            Point::new(150, 20),
            Point::new(170, 70),
            Point::new(60, 110),
        ]);
        imgproc::fill_convex_poly_def(&mut plate, &corners, Scalar::all(255.0)).unwrap();
        let shape = plate_shape(&plate).unwrap();
        assert!(shape.fill > 0.9 && shape.is_plate(1.2), "{shape:?}");
        // Its long side rises about 20 deg.
        assert!((shape.tilt_deg - 20.0).abs() < 3.0, "{shape:?}");
        // An L of two bars and a star of thin rays: light patches, not plates.
        let mut ell =
            Mat::new_rows_cols_with_default(200, 200, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for r in [Rect::new(20, 20, 30, 150), Rect::new(20, 140, 150, 30)] {
            imgproc::rectangle(&mut ell, r, Scalar::all(255.0), -1, imgproc::LINE_8, 0).unwrap();
        }
        assert!(!plate_shape(&ell).unwrap().is_plate(1.2));
        let mut star =
            Mat::new_rows_cols_with_default(200, 200, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for a in 0..6 {
            let t = a as f64 * std::f64::consts::PI / 3.0;
            let tip = Point::new(100 + (80.0 * t.cos()) as i32, 100 + (80.0 * t.sin()) as i32);
            imgproc::line(
                &mut star,
                Point::new(100, 100),
                tip,
                Scalar::all(255.0),
                9,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        assert!(!plate_shape(&star).unwrap().is_plate(1.2));
        // An upright bar (a gate post) is a rectangle, but not a plate.
        let mut post =
            Mat::new_rows_cols_with_default(200, 200, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        imgproc::rectangle(
            &mut post,
            Rect::new(90, 10, 25, 170),
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let upright = plate_shape(&post).unwrap();
        assert!(
            upright.fill > 0.95 && upright.tilt_deg > 80.0,
            "{upright:?}"
        );
        assert!(!upright.is_plate(1.2));
    }

    #[test]
    fn plain_plate_has_no_labels() {
        assert!(run(&plate_scene(false)).is_empty());
    }

    #[test]
    fn overlay_text_in_the_top_band_is_no_label() {
        let mut img = plate_scene(false);
        imgproc::put_text(
            &mut img,
            "DEPTH 123.4 m",
            Point::new(20, 30),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.8,
            Scalar::all(255.0),
            2,
            imgproc::LINE_8,
            false,
        )
        .unwrap();
        let pre = preprocess(&img).unwrap();
        let params = Params::default();
        let fp = params.for_frame(640, 360);
        let keep = overlay_mask(&pre, &params.overlay, &fp.overlay, params.departures).unwrap();
        let cfg = LabelConfig {
            params: &params.labels,
            sizes: &fp.labels,
            departures: params.departures,
        };
        assert!(detect_labels(&pre, &keep, cfg).unwrap().is_empty());
    }
}

//! The text of a label plate (issue 21): the plate's crop from the full
//! frame, levelled, scaled to a fixed text height and binarised, read as
//! one line by Tesseract 5 (OpenCV's `text` module, LSTM engine, a
//! whitelist of capitals, digits, dash and space), and kept only where it
//! is a tag (letters, an optional dash or space, digits) read surely.
//! Not sure means no text: a wrong valve name is worse than none.

use super::labels::{LabelBox, PlateText};
use anyhow::{anyhow, Result};
use opencv::core::{self, Mat, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::text::OCRTesseract;
use std::cell::RefCell;

/// What Tesseract may answer: the tags' letters (capitals and small:
/// see [`read_plate`]), digits and space. The dash is found by its shape
/// instead ([`take_dash`]): Tesseract's LSTM
/// model read dashed tags right at line confidences of 0-0.7, below any
/// level that keeps its wrong reads out.
const WHITELIST: &str = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 ";

/// Tesseract's page segmentation "one line of text".
const SINGLE_LINE: i32 = 7;

/// OpenCV's component level "text line": the word level answered 0 for
/// some lines read right.
const TEXT_LINE: i32 = 1;

/// Tesseract's LSTM engine (the Debian model is the fast LSTM one).
const LSTM_ONLY: i32 = 1;

/// Height the plate's crop is scaled to, px: text about half of it,
/// where Tesseract reads drawn tags without fail (16 px text and up).
pub const PLATE_HEIGHT_PX: f64 = 64.0;

/// Least confidence (Tesseract's line confidence over 100) for a text to
/// be given. On drawn tags, level and turned 3-20 deg, correct reads
/// scored 0.90-0.96 and the wrong ones 0.43-0.73 (`HV07` read `HVO7`);
/// tags with a dash often score under 0.7 even when read right, and are
/// given up.
pub const MIN_TEXT_CONFIDENCE: f64 = 0.8;

/// A plate shorter than this in the frame is not read, px: its text is
/// under 8 px, where Tesseract guesses.
pub const MIN_PLATE_PX: i32 = 16;

/// Whether `text` is a tag: 1-4 letters, an optional `-` or space, 1-4
/// digits (`HV-07`, `PV 01`, `CV88`, `P-2`).
pub fn is_tag(text: &str) -> bool {
    let b = text.as_bytes();
    let letters = b.iter().take_while(|c| c.is_ascii_uppercase()).count();
    let rest = &b[letters..];
    let rest = match rest.first() {
        Some(b'-') | Some(b' ') => &rest[1..],
        _ => rest,
    };
    (1..=4).contains(&letters)
        && (1..=4).contains(&rest.len())
        && rest.iter().all(|c| c.is_ascii_digit())
}

/// The English model Tesseract needs, where Debian's `tesseract-ocr-eng`
/// puts it; `TESSDATA_PREFIX` overrides.
pub fn model_path() -> std::path::PathBuf {
    match std::env::var_os("TESSDATA_PREFIX") {
        Some(dir) => std::path::Path::new(&dir).join("eng.traineddata"),
        None => std::path::PathBuf::from("/usr/share/tesseract-ocr/5/tessdata/eng.traineddata"),
    }
}

/// Why plates cannot be read on this machine, or `None` when they can.
pub fn unavailable() -> Option<String> {
    let model = model_path();
    (!model.is_file()).then(|| {
        format!(
            "plate text is not read: Tesseract's English model {} is missing (install the Debian package tesseract-ocr-eng)",
            model.display()
        )
    })
}

thread_local! {
    /// One Tesseract per thread: an instance is not shared between
    /// workers, and creating one costs ~50 ms.
    static READER: RefCell<Option<core::Ptr<OCRTesseract>>> = const { RefCell::new(None) };
}

/// Reads `plate` (frame px) in `frame` (BGR 8-bit, full resolution).
pub fn read_plate(frame: &Mat, plate: &LabelBox) -> Result<Option<PlateText>> {
    let r =
        Rect::new(plate.x, plate.y, plate.w, plate.h) & Rect::new(0, 0, frame.cols(), frame.rows());
    if r.height < MIN_PLATE_PX || r.width < MIN_PLATE_PX {
        return Ok(None);
    }
    // A plate the frame cuts may have lost letters with its edge: what is
    // left can be a tag, and another valve's ("MV 7" cut to "V7").
    if r.x <= 0 || r.y <= 0 || r.x + r.width >= frame.cols() || r.y + r.height >= frame.rows() {
        return Ok(None);
    }
    let line = match plate.quad {
        Some(quad) => rectified_text(frame, quad)?,
        None => levelled_text(&Mat::roi(frame, r)?.try_clone()?)?,
    };
    let Some(mut line) = line else {
        return Ok(None);
    };
    let dashed = take_dash(&mut line)?;
    let (text, confidence) = tesseract(&mut line)?;
    // Plates are printed in capitals, but the model often takes a capital
    // for its small letter (V for v, in a font whose two are alike): held
    // to capitals by the whitelist, it then reads the line right at a
    // confidence of 0 (the fixture's V-101), so small letters are allowed
    // and made capitals here.
    let text = text.to_ascii_uppercase();
    let mut text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if dashed {
        // The letters and digits either side of the dash taken out.
        let joined: String = text.chars().filter(|c| *c != ' ').collect();
        let letters = joined.chars().take_while(char::is_ascii_uppercase).count();
        text = format!("{}-{}", &joined[..letters], &joined[letters..]);
    }
    if confidence < MIN_TEXT_CONFIDENCE || !is_tag(&text) {
        return Ok(None);
    }
    if !accounts_for_glyphs(&text, &glyphs(&line)?) {
        return Ok(None);
    }
    // A second opinion, on strokes a pixel thicker, must read the same
    // letters and digits: a letter misread on one stroke width (`BV395`
    // as `RV395` at 0.86, while right readings scored from 0.84) is
    // seldom misread the same way on another. Thicker, not thinner: a
    // thin font's strokes (the fixture's) break when thinned. Asked last,
    // of a reading that passed every other test.
    let kernel = imgproc::get_structuring_element_def(imgproc::MORPH_RECT, Size::new(3, 3))?;
    let mut thicker = Mat::default();
    imgproc::erode_def(&line, &mut thicker, &kernel)?;
    let (again, _) = tesseract(&mut thicker)?;
    if bare(&again) != bare(&text) {
        return Ok(None);
    }
    Ok(PlateText::new(&text, confidence))
}

/// One line read by Tesseract: its text and the least of its
/// confidences (0 to 1).
fn tesseract(line: &mut Mat) -> Result<(String, f64)> {
    READER.with(|cell| -> Result<(String, f64)> {
        let mut cell = cell.borrow_mut();
        if cell.is_none() {
            if let Some(why) = unavailable() {
                return Err(anyhow!(why));
            }
            let dir = model_path();
            let dir = dir.parent().map(|d| d.to_path_buf());
            *cell = Some(OCRTesseract::create(
                dir,
                Some("eng"),
                Some(WHITELIST),
                LSTM_ONLY,
                SINGLE_LINE,
            )?);
        }
        let ocr = cell.as_mut().expect("created above");
        let mut text = String::new();
        let mut confidences: Vector<f32> = Vector::new();
        ocr.run_multiple(
            line,
            &mut text,
            None,
            None,
            Some(&mut confidences),
            TEXT_LINE,
        )?;
        let least = confidences
            .iter()
            .fold(f64::INFINITY, |m, c| m.min(c as f64));
        Ok((
            text,
            if least.is_finite() {
                least / 100.0
            } else {
                0.0
            },
        ))
    })
}

/// A reading's letters and digits, as capitals.
fn bare(text: &str) -> String {
    text.chars()
        .filter(char::is_ascii_alphanumeric)
        .map(|c| c.to_ascii_uppercase())
        .collect()
}

/// Whether a reading accounts for the plate's glyph blobs, and the blobs
/// for the reading. A confident "V7" on a plate whose ink holds three
/// ("MV 7", its M in the plate's shadow) is a letter lost, not a tag.
/// More letters than blobs is glyphs the blur merged ("MV" as one blob,
/// held-out 9201-9204: 101 -> 126 of 621 exact, none wrong, against
/// requiring as many letters as blobs), but only as many as the blobs
/// are wide enough for ([`Glyphs::room`]): the LSTM's decoder may repeat
/// a letter it sees ("V 20" read "VV 20" on all 9 reads of a held-out
/// 1080p plate, its V one glyph wide).
fn accounts_for_glyphs(text: &str, glyphs: &Glyphs) -> bool {
    let letters = text.chars().filter(char::is_ascii_alphanumeric).count();
    letters >= glyphs.count && letters <= glyphs.room
}

/// The plate inside its own quadrilateral `quad` (frame px, corners round
/// it) warped to a rectangle [`PLATE_HEIGHT_PX`] tall, long side level:
/// turn, shear and perspective undone by the plate's outline. Then split
/// as [`levelled_text`] splits its plate.
fn rectified_text(frame: &Mat, quad: [[f32; 2]; 4]) -> Result<Option<Mat>> {
    let q: Vec<core::Point2f> = quad
        .iter()
        .map(|[x, y]| core::Point2f::new(*x, *y))
        .collect();
    let d = |a: core::Point2f, b: core::Point2f| ((a.x - b.x) as f64).hypot((a.y - b.y) as f64);
    let (s01, s12) = (
        0.5 * (d(q[0], q[1]) + d(q[2], q[3])),
        0.5 * (d(q[1], q[2]) + d(q[3], q[0])),
    );
    // Corners 0-1 along the plate's length, the text's top first (the
    // side higher in the frame), left to right.
    let mut q = if s01 >= s12 {
        q
    } else {
        vec![q[1], q[2], q[3], q[0]]
    };
    if q[0].y + q[1].y > q[2].y + q[3].y {
        q = vec![q[2], q[3], q[0], q[1]];
    }
    if q[0].x > q[1].x {
        q = vec![q[1], q[0], q[3], q[2]];
    }
    let (long, short) = (s01.max(s12), s01.min(s12));
    if short < MIN_PLATE_PX as f64 {
        return Ok(None);
    }
    let scale = PLATE_HEIGHT_PX / short;
    let out = Size::new((long * scale).round() as i32, PLATE_HEIGHT_PX as i32);
    let (w, h) = (out.width as f32, out.height as f32);
    // Only the plate's part of the frame is made grey: the warp samples
    // no pixel outside the quadrilateral's box (and one beyond it).
    let (x0, y0, x1, y1) = q.iter().fold(
        (f32::MAX, f32::MAX, f32::MIN, f32::MIN),
        |(a, b, c, d), p| (a.min(p.x), b.min(p.y), c.max(p.x), d.max(p.y)),
    );
    let part = Rect::new(
        x0.floor() as i32 - 2,
        y0.floor() as i32 - 2,
        (x1 - x0).ceil() as i32 + 5,
        (y1 - y0).ceil() as i32 + 5,
    ) & Rect::new(0, 0, frame.cols(), frame.rows());
    if part.width <= 0 || part.height <= 0 {
        return Ok(None);
    }
    let origin = core::Point2f::new(part.x as f32, part.y as f32);
    let src = Vector::<core::Point2f>::from_iter(q.into_iter().map(|p| p - origin));
    let dst = Vector::<core::Point2f>::from_iter([
        core::Point2f::new(0.0, 0.0),
        core::Point2f::new(w, 0.0),
        core::Point2f::new(w, h),
        core::Point2f::new(0.0, h),
    ]);
    let m = imgproc::get_perspective_transform(&src, &dst, core::DECOMP_LU)?;
    let mut grey = Mat::default();
    imgproc::cvt_color_def(&Mat::roi(frame, part)?, &mut grey, imgproc::COLOR_BGR2GRAY)?;
    let mut level = Mat::default();
    imgproc::warp_perspective(
        &grey,
        &mut level,
        &m,
        out,
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut inside =
        Mat::new_rows_cols_with_default(out.height, out.width, core::CV_8UC1, Scalar::all(255.0))?;
    let rim = ((0.1 * PLATE_HEIGHT_PX) as i32).max(1);
    imgproc::rectangle(
        &mut inside,
        Rect::new(0, 0, out.width, out.height),
        Scalar::all(0.0),
        2 * rim,
        imgproc::LINE_8,
        0,
    )?;
    split_plate(&level, &inside)
}

/// The plate's crop made a level, black-on-white line of text
/// [`PLATE_HEIGHT_PX`] tall with a white margin: the bright plate (Otsu's
/// bright class, its largest part, filled) is rotated level by its turned
/// rectangle and cut out; everything outside it and a rim inside its
/// outline is white, and its own pixels are split by Otsu. `None` where
/// no plate stands out in the crop.
fn levelled_text(crop: &Mat) -> Result<Option<Mat>> {
    let mut grey = Mat::default();
    imgproc::cvt_color_def(crop, &mut grey, imgproc::COLOR_BGR2GRAY)?;
    let mut bright = Mat::default();
    imgproc::threshold(
        &grey,
        &mut bright,
        0.0,
        255.0,
        imgproc::THRESH_BINARY | imgproc::THRESH_OTSU,
    )?;
    let mut contours: Vector<Vector<core::Point>> = Vector::new();
    imgproc::find_contours_def(
        &bright,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
    )?;
    let Some((index, area)) = contours
        .iter()
        .enumerate()
        .map(|(i, c)| (i, imgproc::contour_area_def(&c).unwrap_or(0.0)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
    else {
        return Ok(None);
    };
    if area < 0.3 * (crop.cols() * crop.rows()) as f64 {
        return Ok(None);
    }
    let plate = contours.get(index)?;
    let mut mask = Mat::zeros(grey.rows(), grey.cols(), core::CV_8UC1)?.to_mat()?;
    imgproc::draw_contours(
        &mut mask,
        &contours,
        index as i32,
        Scalar::all(255.0),
        -1,
        imgproc::LINE_8,
        &core::no_array(),
        i32::MAX,
        core::Point::default(),
    )?;
    let turned = imgproc::min_area_rect(&plate)?;
    let (mut w, mut h, mut angle) = (turned.size.width, turned.size.height, turned.angle);
    if w < h {
        std::mem::swap(&mut w, &mut h);
        angle += 90.0;
    }
    if angle > 45.0 {
        angle -= 180.0;
    }
    let scale = PLATE_HEIGHT_PX / (h.max(1.0) as f64);
    let mut rotation = imgproc::get_rotation_matrix_2d(turned.center, angle as f64, scale)?;
    // Centre the plate in the output.
    let out = Size::new((w as f64 * scale).round() as i32, PLATE_HEIGHT_PX as i32);
    *rotation.at_2d_mut::<f64>(0, 2)? += out.width as f64 / 2.0 - turned.center.x as f64;
    *rotation.at_2d_mut::<f64>(1, 2)? += out.height as f64 / 2.0 - turned.center.y as f64;
    let warp = |src: &Mat, interpolation: i32| -> Result<Mat> {
        let mut dst = Mat::default();
        imgproc::warp_affine(
            src,
            &mut dst,
            &rotation,
            out,
            interpolation,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        Ok(dst)
    };
    let level = warp(&grey, imgproc::INTER_LINEAR)?;
    // The rim: a tenth of the height inside the outline, where the edge's
    // blur and the surface's last pixels would become black strokes.
    let rim = ((0.1 * PLATE_HEIGHT_PX) as i32).max(1);
    let kernel = imgproc::get_structuring_element_def(
        imgproc::MORPH_RECT,
        Size::new(2 * rim + 1, 2 * rim + 1),
    )?;
    let mut inside = Mat::default();
    imgproc::erode_def(&warp(&mask, imgproc::INTER_NEAREST)?, &mut inside, &kernel)?;
    split_plate(&level, &inside)
}

/// The levelled plate `level` split by Otsu over `inside` (its pixels
/// clear of its rim): ink black, the rest and everything outside white,
/// with a white margin.
fn split_plate(level: &Mat, inside: &Mat) -> Result<Option<Mat>> {
    let Some(level_cut) = otsu_inside(level, inside)? else {
        return Ok(None);
    };
    let mut ink = Mat::default();
    imgproc::threshold(&level, &mut ink, level_cut, 255.0, imgproc::THRESH_BINARY)?;
    let mut outside = Mat::default();
    core::bitwise_not_def(&inside, &mut outside)?;
    ink.set_to(&Scalar::all(255.0), &outside)?;
    let mut padded = Mat::default();
    let pad = (0.25 * PLATE_HEIGHT_PX) as i32;
    core::copy_make_border(
        &ink,
        &mut padded,
        pad,
        pad,
        pad,
        pad,
        core::BORDER_CONSTANT,
        Scalar::all(255.0),
    )?;
    Ok(Some(padded))
}

/// A dash is at most this share of the tallest glyph's height tall, at
/// least [`DASH_MIN_ELONGATION`] times as wide as tall, and its middle
/// lies within the middle [`DASH_BAND`] of the glyphs' band.
const DASH_MAX_HEIGHT_SHARE: f64 = 0.35;
const DASH_MIN_ELONGATION: f64 = 1.5;
const DASH_BAND: f64 = 0.4;

/// Finds one dash between glyphs of a black-on-white line and paints it
/// white; whether there was one.
fn take_dash(line: &mut Mat) -> Result<bool> {
    let mut ink = Mat::default();
    imgproc::threshold(&*line, &mut ink, 127.0, 255.0, imgproc::THRESH_BINARY_INV)?;
    let parts = crate::imaging::components::components(&ink, 8, None)?;
    let blobs: Vec<_> = parts.list.iter().skip(1).copied().collect();
    let tallest = blobs.iter().map(|c| c.bottom - c.top).max().unwrap_or(0) as f64;
    let tall: Vec<_> = blobs
        .iter()
        .filter(|c| (c.bottom - c.top) as f64 >= GLYPH_HEIGHT_SHARE * tallest)
        .collect();
    let (Some(top), Some(bottom)) = (
        tall.iter().map(|c| c.top).min(),
        tall.iter().map(|c| c.bottom).max(),
    ) else {
        return Ok(false);
    };
    let band = (bottom - top) as f64;
    let middle = 0.5 * (top + bottom) as f64;
    let dash = blobs.iter().find(|c| {
        let (w, h) = ((c.right - c.left) as f64, (c.bottom - c.top).max(1) as f64);
        let centre = 0.5 * (c.top + c.bottom) as f64;
        h <= DASH_MAX_HEIGHT_SHARE * tallest
            && w >= DASH_MIN_ELONGATION * h
            && w <= 2.0 * tallest
            && (centre - middle).abs() <= 0.5 * DASH_BAND * band
            && tall.iter().any(|g| g.right <= c.left + 1)
            && tall.iter().any(|g| g.left >= c.right - 1)
    });
    let Some(d) = dash else {
        return Ok(false);
    };
    let r = Rect::new(
        d.left - 1,
        d.top - 1,
        d.right - d.left + 2,
        d.bottom - d.top + 2,
    ) & Rect::new(0, 0, line.cols(), line.rows());
    imgproc::rectangle(line, r, Scalar::all(255.0), -1, imgproc::LINE_8, 0)?;
    Ok(true)
}

/// Least height of a glyph, as a share of the line's tallest ink blob:
/// a dash, a dot of dust or a stroke of the rim is shorter.
const GLYPH_HEIGHT_SHARE: f64 = 0.6;

/// The glyph blobs of a line of text and how many glyphs they can hold.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Glyphs {
    /// Ink blobs at least [`GLYPH_HEIGHT_SHARE`] as tall as the tallest.
    count: usize,
    /// Glyphs the blobs hold at most: each blob as many as it is wide in
    /// units of the line's narrowest glyph (one at least), rounded.
    room: usize,
}

/// The width unit, in glyph heights: the narrowest glyph blob's width
/// held within these. Narrower is a thin glyph (`1`, `I`), not the unit;
/// wider is glyphs merged (a line of only `PV` merged and a `1`). The
/// drawn fonts' capitals are 0.9-1.5 heights wide after the blur, two
/// merged 1.7 and more; a narrow font's capitals 0.55-0.7.
const UNIT_HEIGHTS: (f64, f64) = (0.5, 1.1);

/// The glyphs of a black-on-white line (8-connected ink blobs).
fn glyphs(line: &Mat) -> Result<Glyphs> {
    let mut ink = Mat::default();
    imgproc::threshold(line, &mut ink, 127.0, 255.0, imgproc::THRESH_BINARY_INV)?;
    let parts = crate::imaging::components::components(&ink, 8, None)?;
    let blobs: Vec<(f64, f64)> = parts
        .list
        .iter()
        .skip(1)
        .map(|c| ((c.right - c.left) as f64, (c.bottom - c.top) as f64))
        .collect();
    Ok(glyph_room(&blobs))
}

/// [`Glyphs`] of blobs given as (width, height) px.
fn glyph_room(blobs: &[(f64, f64)]) -> Glyphs {
    let tallest = blobs.iter().map(|b| b.1).fold(0.0, f64::max);
    let mut widths: Vec<f64> = blobs
        .iter()
        .filter(|b| b.1 >= GLYPH_HEIGHT_SHARE * tallest)
        .map(|b| b.0.max(1.0))
        .collect();
    if widths.is_empty() {
        return Glyphs { count: 0, room: 0 };
    }
    widths.sort_by(f64::total_cmp);
    let (thin, merged) = (UNIT_HEIGHTS.0 * tallest, UNIT_HEIGHTS.1 * tallest);
    let unit = widths
        .iter()
        .copied()
        .find(|w| *w >= thin)
        .unwrap_or(thin)
        .min(merged);
    Glyphs {
        count: widths.len(),
        room: widths
            .iter()
            .map(|w| ((w / unit).round() as usize).max(1))
            .sum(),
    }
}

/// Otsu's level over the pixels of `grey` that `mask` sets; `None` with
/// too few of them.
fn otsu_inside(grey: &Mat, mask: &Mat) -> Result<Option<f64>> {
    let mut hist = [0u64; 256];
    for y in 0..grey.rows() {
        let (g, m) = (grey.at_row::<u8>(y)?, mask.at_row::<u8>(y)?);
        for (v, k) in g.iter().zip(m) {
            if *k != 0 {
                hist[*v as usize] += 1;
            }
        }
    }
    let n: u64 = hist.iter().sum();
    if n < 64 {
        return Ok(None);
    }
    let total: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, c)| i as f64 * *c as f64)
        .sum();
    let (mut w0, mut sum0, mut best, mut level) = (0.0, 0.0, -1.0, 0.0);
    for (i, c) in hist.iter().enumerate() {
        w0 += *c as f64;
        sum0 += i as f64 * *c as f64;
        let w1 = n as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0, (total - sum0) / w1);
        let between = w0 * w1 * (m0 - m1).powi(2);
        if between > best {
            best = between;
            level = i as f64;
        }
    }
    Ok(Some(level))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark surface with a light plate carrying `text`, turned by
    /// `turn_deg`, `text_px` tall.
    fn plate_frame(text: &str, turn_deg: f64, text_px: f64) -> (Mat, LabelBox) {
        let scale = text_px / 22.0;
        let (tw, th) = (
            (text.len() as f64 * 20.0 * scale) as i32 + 40,
            (text_px * 2.0) as i32,
        );
        let mut plate = Mat::new_rows_cols_with_default(
            th,
            tw,
            core::CV_8UC3,
            Scalar::new(40.0, 200.0, 220.0, 0.0),
        )
        .unwrap();
        imgproc::put_text(
            &mut plate,
            text,
            core::Point::new(20, (th as f64 * 0.5 + text_px * 0.5) as i32),
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            Scalar::all(20.0),
            (2.0 * scale).max(1.0) as i32,
            imgproc::LINE_AA,
            false,
        )
        .unwrap();
        let side = tw.max(th) * 2;
        let mut frame =
            Mat::new_rows_cols_with_default(side, side, core::CV_8UC3, Scalar::all(60.0)).unwrap();
        let at = Rect::new((side - tw) / 2, (side - th) / 2, tw, th);
        plate
            .copy_to(&mut Mat::roi_mut(&mut frame, at).unwrap())
            .unwrap();
        let centre = core::Point2f::new(side as f32 / 2.0, side as f32 / 2.0);
        let m = imgproc::get_rotation_matrix_2d(centre, turn_deg, 1.0).unwrap();
        let mut turned = Mat::default();
        imgproc::warp_affine(
            &frame,
            &mut turned,
            &m,
            Size::new(side, side),
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::default(),
        )
        .unwrap();
        let (c, s) = (
            turn_deg.to_radians().cos().abs(),
            turn_deg.to_radians().sin().abs(),
        );
        let (bw, bh) = (
            (tw as f64 * c + th as f64 * s) as i32,
            (tw as f64 * s + th as f64 * c) as i32,
        );
        let b = LabelBox {
            x: (side - bw) / 2 - 2,
            y: (side - bh) / 2 - 2,
            w: bw + 4,
            h: bh + 4,
            ink: 0.1,
            text: None,
            quad: None,
        };
        (turned, b)
    }

    #[test]
    fn a_plate_seen_sheared_is_read_by_its_own_corners() {
        // A plate turned on the top plate and seen obliquely: its letters
        // sheared, which levelling by rotation does not undo (read so,
        // `PV161` came out as `PvIGt`). Its quadrilateral undoes it.
        let tags = ["PV161", "HV368", "BV10", "LV425"];
        let mut exact = 0;
        for tag in tags {
            let (level, b) = plate_frame(tag, 0.0, 24.0);
            let cy = b.y as f64 + b.h as f64 / 2.0;
            let k = 0.35;
            let m = Mat::from_slice_2d(&[&[1.0, k, -k * cy], &[0.0, 1.0, 0.0]]).unwrap();
            let mut frame = Mat::default();
            imgproc::warp_affine(
                &level,
                &mut frame,
                &m,
                level.size().unwrap(),
                imgproc::INTER_LINEAR,
                core::BORDER_REPLICATE,
                Scalar::default(),
            )
            .unwrap();
            // The plate's corners (the box less its 2 px margin), sheared.
            let (x0, y0) = (b.x as f64 + 2.0, b.y as f64 + 2.0);
            let (x1, y1) = (x0 + b.w as f64 - 4.0, y0 + b.h as f64 - 4.0);
            let shear = |x: f64, y: f64| [(x + k * (y - cy)) as f32, y as f32];
            let quad = [shear(x0, y0), shear(x1, y0), shear(x1, y1), shear(x0, y1)];
            let grow = (k * b.h as f64 / 2.0).ceil() as i32 + 2;
            let boxed = LabelBox {
                x: b.x - grow,
                w: b.w + 2 * grow,
                quad: Some(quad),
                ..b
            };
            let got = read_plate(&frame, &boxed)
                .unwrap()
                .map(|t| t.as_str().to_string());
            assert!(
                got.is_none() || got.as_deref() == Some(tag),
                "{tag} read as {got:?}"
            );
            exact += usize::from(got.as_deref() == Some(tag));
        }
        assert!(exact >= 3, "{exact} of {} sheared plates read", tags.len());
    }

    fn read(text: &str, turn: f64, px: f64) -> Option<String> {
        let (frame, b) = plate_frame(text, turn, px);
        read_plate(&frame, &b)
            .unwrap()
            .map(|t| t.as_str().to_string())
    }

    #[test]
    fn tags_are_letters_a_dash_or_space_and_digits() {
        for ok in ["HV-07", "PV 01", "CV88", "P-2", "XV 21"] {
            assert!(is_tag(ok), "{ok}");
        }
        for bad in [
            "", "HV-", "07", "H V 07", "HV--07", "HVXYZ-1", "HV-07A", "hv-07",
        ] {
            assert!(!is_tag(bad), "{bad}");
        }
    }

    #[test]
    fn level_and_turned_plates_are_read() {
        if unavailable().is_some() {
            eprintln!("skipped: no Tesseract model (tesseract-ocr-eng)");
            return;
        }
        assert_eq!(read("HV 07", 0.0, 24.0).as_deref(), Some("HV 07"));
        assert_eq!(read("PV 31", 25.0, 24.0).as_deref(), Some("PV 31"));
        assert_eq!(read("CV88", 3.0, 24.0).as_deref(), Some("CV88"));
    }

    #[test]
    fn a_plate_is_read_right_or_not_at_all() {
        if unavailable().is_some() {
            return;
        }
        let mut read_right = 0;
        for tag in [
            "HV-07", "HV 07", "HV07", "PV-31", "PV 31", "XV 21", "CV88", "P-2", "MV 7", "AB-123",
        ] {
            for turn in [0.0, 3.0, 20.0, -15.0] {
                if let Some(t) = read(tag, turn, 24.0) {
                    assert_eq!(t, tag, "a wrong text at {turn} deg");
                    read_right += 1;
                }
            }
        }
        assert!(read_right >= 20, "only {read_right} of 40 read");
    }

    #[test]
    fn a_reading_must_account_for_every_glyph_blob_but_merged_glyphs_pass() {
        let g = |count, room| Glyphs { count, room };
        assert!(!accounts_for_glyphs("V7", &g(3, 3)), "a letter lost");
        assert!(!accounts_for_glyphs("HV-0", &g(4, 4)));
        assert!(accounts_for_glyphs("MV 7", &g(3, 3)));
        assert!(accounts_for_glyphs("MV 7", &g(2, 3)), "M and V merged");
        assert!(accounts_for_glyphs("PV-161", &g(4, 6)));
        assert!(!accounts_for_glyphs("VV 20", &g(3, 3)), "a letter repeated");
    }

    /// Widths and heights of glyph blobs as on the held-out 1080p plate
    /// `V 20` (its V 1.47 heights wide, the 2 and 0 1.22 and 1.25) and a
    /// plate whose `FV` merged (2.0, then 1.03 and 0.94).
    #[test]
    fn a_blob_holds_as_many_glyphs_as_it_is_wide() {
        let h = 32.0;
        let v20 = [
            (1.47 * h, h),
            (1.22 * h, h),
            (1.25 * h, h),
            (0.3 * h, 0.2 * h),
        ];
        assert_eq!(glyph_room(&v20), Glyphs { count: 3, room: 3 });
        let fv59 = [(2.0 * h, h), (1.03 * h, h), (0.94 * h, h)];
        assert_eq!(glyph_room(&fv59), Glyphs { count: 3, room: 4 });
        // `PV-385` as `PV`, `38` and `5`: the 5 is the unit.
        let pv385 = [(2.27 * h, h), (2.08 * h, h), (0.96 * h, h)];
        assert_eq!(glyph_room(&pv385), Glyphs { count: 3, room: 5 });
        // A thin 1 is not the unit: `PV 1` with `PV` merged has no glyph of
        // ordinary width, and the widest a glyph is is the unit.
        let pv1 = [(2.2 * h, h), (0.35 * h, h)];
        assert_eq!(glyph_room(&pv1), Glyphs { count: 2, room: 3 });
        assert_eq!(glyph_room(&[]), Glyphs { count: 0, room: 0 });
    }

    #[test]
    fn a_plain_plate_has_no_text() {
        if unavailable().is_some() {
            return;
        }
        assert_eq!(read("", 0.0, 24.0), None);
    }
}

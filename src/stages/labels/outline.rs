//! Plates found from their own outline (departure `plate-outline`): a
//! plate is a bright, compact quadrilateral against the surface around it,
//! whatever its colour, turn or perspective, and it carries dark text.
//!
//! The closing of the grey image (text strokes filled), opened with the
//! same kernel (marine snow removed), is cut at a ladder of levels
//! ([`levels`]); each level's external contours that are plate-sized,
//! convex and close to a quadrilateral are candidates. Each candidate is
//! rectified through the homography of its quadrilateral (turn and
//! perspective undone) and confirmed by what a plate shows there: it
//! stands above the ring of surface around it, and inside it a row of
//! separate dark strokes, clear of the plate's edges, much darker than
//! the plate ([`read_patch`]). The box is the outline's: the whole plate.
//! Levels run from dark to bright, so a plate's first confirmed outline
//! is its widest; outlines within it at brighter levels are skipped.

use super::LabelBox;
use crate::imaging::components::components;
use crate::imaging::histogram::quantile_of;
use crate::stages::preprocess::Preprocessed;
use anyhow::Result;
use opencv::core::{self, Mat, Point, Point2f, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

/// What the outline search is given.
pub(super) struct OutlineInput<'a> {
    pub pre: &'a Preprocessed,
    /// The overlay mask (0 on the overlay's strokes and the border).
    pub keep: &'a Mat,
    /// The grey image's closing (the shadow model's).
    pub closed: &'a Mat,
    /// The closing kernel, px.
    pub close: i32,
    /// Plate box area limits, px.
    pub min_area: f64,
    pub max_area: f64,
}

/// Darkest level cut: below it a plate is noise on black.
const FIRST_LEVEL: f64 = 14.0;

/// Ratio between successive levels: a plate whose light is at least
/// 1.3 times its surface's has a level strictly between the two.
const LEVEL_STEP: f64 = 1.15;

/// Candidates rectified and read per frame, at most: the worst case's
/// cost is bounded (a frame of texture has hundreds of blobs).
const MAX_READS: usize = 48;

/// Least share of its smallest turned rectangle a plate's outline fills:
/// a rectangle seen in perspective is a trapezoid (0.8 and more at the
/// views the tool is specified for).
const MIN_RECT_FILL: f64 = 0.78;

/// An outline that fills its turned rectangle less than the above may
/// still be a plate: it fills at least this share of the polygon its hull
/// simplifies to (four corners, or three to six for a plate cut by the
/// frame), and a cut one at least [`MIN_CUT_POLYGON_RECT_FILL`] of its
/// turned rectangle.
const POLYGON_FILL: f64 = 0.9;
const MIN_CUT_POLYGON_RECT_FILL: f64 = 0.55;

/// The same for a plate cut by the frame: a turned plate's cut part is a
/// slanted quadrilateral or pentagon.
const MIN_CUT_RECT_FILL: f64 = 0.7;

/// Least share of its convex hull the outline fills (snow, dust and
/// codec nick its edges; ragged patches fill less).
const MIN_SOLIDITY: f64 = 0.9;

/// Longest over shortest side of the turned rectangle.
const ASPECT: (f64, f64) = (1.15, 9.0);

/// The ring of surface read around a plate, as a share of its short side
/// (at least [`MIN_RING_PX`]).
const RING: f64 = 0.35;
const MIN_RING_PX: i32 = 3;

/// The ring's brighter part ([`RING_HIGH_Q`] quantile) still lies this
/// share of the plate's step to the surface below the plate.
const RING_HIGH_Q: f64 = 0.85;
const RING_HIGH_STEP: f64 = 0.5;

/// ... and this much more per unit of elongation beyond 4:1: the longer
/// a strip, the likelier it is part of a longer band (the crests of sand
/// ripples under the lamp, 7-9:1 with 0.52-0.59 on set 7373's seabed;
/// plates longer than 6.5:1 on the tuning sets 0.88 and more).
const RING_HIGH_PER_ASPECT: f64 = 0.05;

/// Longest side of the rectified plate, px: larger plates are read
/// downscaled.
const MAX_PATCH: f64 = 160.0;

/// The plate stands above its ring by at least this share of its light
/// above the veil, and by [`MIN_PLATE_STEP`] grey levels.
const PLATE_WEBER: f64 = 0.2;
const MIN_PLATE_STEP: f64 = 4.0;

/// Its text lies at least this share of the plate's light below it (above
/// the veil), and [`MIN_INK_STEP`] grey levels.
const INK_WEBER: f64 = 0.15;
const MIN_INK_STEP: f64 = 6.0;

/// Its text is about as dark as the surface around the plate, or darker:
/// the plate's step down to its ink is at least this share of its step
/// down to the surface (printed ink is darker than a painted top plate;
/// the wear, gaps and snow that a bright beam or patch shows are not).
const INK_BELOW_SURFACE: f64 = 0.75;

/// Letters a plate's text shows at least (a dash is not one): two
/// letters of texture in a sunlit patch are common (the TRANSDEC pool
/// frames: 25 frames with a false plate at two, none at three), and a
/// plate's text mostly has three or more.
const MIN_STROKES: usize = 3;

/// A whole plate may carry just two letters (`P-2`, `V 7`) when they are
/// all its ink shows besides a dash, and stand as one centred word:
/// texture's pairs of dark blobs lie anywhere on a lit patch, a plate's
/// text is set in its middle.
const PAIR_LETTERS: usize = 2;
/// The pair's middle lies within this share of the plate's length of the
/// plate's centre, and its centre line within this share of the plate's
/// width of the plate's middle.
const PAIR_CENTRED: (f64, f64) = (0.12, 0.15);
/// The gap between the two letters, in letter heights, at most (one word).
const PAIR_GAP: f64 = 2.5;
/// Blobs a two-letter plate shows at most: the letters and a dash.
const PAIR_MAX_BLOBS: usize = 3;

/// Steepest line of letters (rise over run) in a word's box found
/// without a plate: a plate turned by up to 30 degrees in the image.
const LOOSE_TILT: f64 = 0.58;
/// Letters beyond which no tilted line is looked for (the search is over
/// pairs of them): twice the longest text a plate carries. Clutter's
/// blobs by the hundred keep to the level line, at a bounded cost.
const LOOSE_MAX_LETTERS: usize = 2 * super::MAX_TEXT_LEN;

/// A letter is at least this share of the plate's width tall (a plate
/// with a 40% margin carries letters of a quarter of its width; specks of
/// noise and dust are smaller).
const LETTER_HEIGHT: f64 = 0.18;

/// Letters of one line differ in height by at most this share of the
/// median letter's, and their centres by this share of its height.
const LETTER_HEIGHT_SPREAD: f64 = 0.45;
const LETTER_LINE_SPREAD: f64 = 0.5;

/// Least share of the ink's blobs that are letters of the line.
const LETTER_SHARE: f64 = 0.4;

/// A plate the frame cuts shows at least this many letters (part of its
/// outline is the frame's).
const MIN_CUT_LETTERS: usize = 3;

/// Share of the plate's inside that its ink covers.
const INK_SHARE: (f64, f64) = (0.03, 0.45);

/// Least share of a plate's inside off the overlay's strokes (and in the
/// frame): the overlay's own text, closed into a block, is mostly strokes.
const MIN_SEEN: f64 = 0.6;

/// Where a frame's veil of backscatter starts (see the label stage's veil).
const VEIL_BASE: f64 = 40.0;

/// The plates of a frame found from their outline, widest first per plate.
pub(super) fn outline_plates(input: &OutlineInput) -> Result<Vec<LabelBox>> {
    let (w, h) = (input.closed.cols(), input.closed.rows());
    let kernel = imgproc::get_structuring_element_def(
        imgproc::MORPH_RECT,
        Size::new(input.close, input.close),
    )?;
    // The overlay's strokes give way to the darkest of their neighbours
    // first: closed, overlay text becomes a solid bright block that would
    // join any plate beside or under it.
    let mut masked = Mat::default();
    core::bitwise_not_def(input.keep, &mut masked)?;
    let closed = if core::count_non_zero(&masked)? > 0 {
        let mut eroded = Mat::default();
        imgproc::erode_def(&input.pre.gray, &mut eroded, &kernel)?;
        let mut clean = input.pre.gray.try_clone()?;
        eroded.copy_to_masked(&mut clean, &masked)?;
        let mut closed = Mat::default();
        imgproc::morphology_ex_def(&clean, &mut closed, imgproc::MORPH_CLOSE, &kernel)?;
        closed
    } else {
        input.closed.try_clone()?
    };
    let mut opened = Mat::default();
    imgproc::morphology_ex_def(&closed, &mut opened, imgproc::MORPH_OPEN, &kernel)?;
    // Not masked by the keep-mask: zeroing the overlay's strokes would cut
    // a plate under the overlay apart.
    let kept = opened;
    let hist = input.pre.gray_histogram()?;
    let veil = (quantile_of(hist, input.pre.gray.total() as u64, 0.01) - VEIL_BASE).max(0.0);
    let top = quantile_of(hist, input.pre.gray.total() as u64, 0.999);
    // Where the rectified patches see the scene: inside the frame, off
    // the overlay's strokes.
    let ones = input.keep;
    let mut found: Vec<(Rect, LabelBox)> = Vec::new();
    let mut reads = 0;
    for level in levels(top) {
        let mut bin = Mat::default();
        imgproc::threshold(&kept, &mut bin, level, 255.0, imgproc::THRESH_BINARY)?;
        let mut contours: Vector<Vector<Point>> = Vector::new();
        imgproc::find_contours_def(
            &bin,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_SIMPLE,
        )?;
        // Strongest first: the largest outlines of this level.
        let mut cands: Vec<(f64, Rect, Vector<Point>)> = Vec::new();
        for c in contours.iter() {
            let r = imgproc::bounding_rect(&c)?;
            // The box's area for the least (as the text search's boxes),
            // the plate's own for the most: a turned plate's box is much
            // larger than the plate.
            let box_area = (r.width as f64) * (r.height as f64);
            if box_area < input.min_area || c.len() < 4 {
                continue;
            }
            if found.iter().any(|(p, _)| inside(r, *p)) {
                continue;
            }
            let area = imgproc::contour_area_def(&c)?;
            if area > input.max_area {
                continue;
            }
            cands.push((area, r, c));
        }
        cands.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (area, r, c) in cands {
            if reads >= MAX_READS {
                break;
            }
            if found.iter().any(|(p, _)| inside(r, *p)) {
                continue;
            }
            let q = plate_quad(&c, area, r, (w, h))?;
            let Some(quad) = q else {
                continue;
            };
            reads += 1;
            let got = read_patch(&input.pre.gray, ones, quad, veil)?;

            if let Some(ink) = got {
                let mut plate = LabelBox::of(r, ink);
                plate.quad = fitted_quad(&c, &quad.0)?.map(|q| q.map(|p| [p.x, p.y]));
                found.push((r, plate));
            }
        }
    }
    Ok(found.into_iter().map(|(_, b)| b).collect())
}

/// The ladder of levels from [`FIRST_LEVEL`] up to the frame's brightest
/// (its 99.9th percentile grey), [`LEVEL_STEP`] apart.
fn levels(top: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut l = FIRST_LEVEL;
    while l < top.min(250.0) {
        out.push(l);
        l *= LEVEL_STEP;
    }
    out
}

/// Whether `r` lies mostly (three quarters of its area) within `p`: an
/// outline of a plate already found, cut at a brighter level.
fn inside(r: Rect, p: Rect) -> bool {
    let i = r & p;
    let a = (r.width as f64) * (r.height as f64);
    a > 0.0 && (i.width as f64) * (i.height as f64) >= 0.75 * a
}

/// The plate's quadrilateral (corners in order round it) where the
/// outline `c` is plate-shaped: convex, filling its turned rectangle (or,
/// sheared or cut by the frame, the polygon its hull simplifies to),
/// elongated within [`ASPECT`]. A plate cut by the frame keeps the cut
/// part's turned rectangle.
fn plate_quad(
    c: &Vector<Point>,
    area: f64,
    r: Rect,
    (w, h): (i32, i32),
) -> Result<Option<([Point2f; 4], bool)>> {
    let rect = imgproc::min_area_rect(c)?;
    let (rw, rh) = (rect.size.width as f64, rect.size.height as f64);
    if rw.min(rh) < 4.0 {
        return Ok(None);
    }
    let aspect = rw.max(rh) / rw.min(rh);
    // Cut by the frame, a plate may show a squat part of itself.
    let cut = r.x <= 3 || r.y <= 3 || r.x + r.width >= w - 3 || r.y + r.height >= h - 3;
    let (least, fill) = if cut {
        (1.0, MIN_CUT_RECT_FILL)
    } else {
        (ASPECT.0, MIN_RECT_FILL)
    };
    if aspect < least || aspect > ASPECT.1 {
        return Ok(None);
    }
    let mut hull: Vector<Point> = Vector::new();
    imgproc::convex_hull(c, &mut hull, false, true)?;
    let hull_area = imgproc::contour_area_def(&hull)?;
    if hull_area <= 0.0 || area < MIN_SOLIDITY * hull_area {
        return Ok(None);
    }
    // The hull simplified to its corners: four for a plate, seen in
    // perspective a trapezoid.
    let perimeter = imgproc::arc_length(&hull, true)?;
    let mut approx: Vector<Point> = Vector::new();
    imgproc::approx_poly_dp(&hull, &mut approx, 0.04 * perimeter, true)?;
    let approx_area = imgproc::contour_area_def(&approx)?;
    if area < fill * rw * rh {
        // A plate turned and seen obliquely is a sheared quadrilateral
        // that fills its turned rectangle poorly, but its own four
        // corners well; cut by the frame, the part in view is a polygon
        // of three to six corners (a corner of the plate cut off, or two).
        let corners = if cut { 3..=6 } else { 4..=4 };
        let polygon = corners.contains(&approx.len())
            && area >= POLYGON_FILL * approx_area
            && (!cut || area >= MIN_CUT_POLYGON_RECT_FILL * rw * rh);
        if !polygon {
            return Ok(None);
        }
    }
    // The plate's corners: the hull's four where it has them; else, and
    // for a plate cut by the frame, the turned rectangle's.
    let mut quad = [Point2f::default(); 4];
    if approx.len() == 4 && !cut {
        for (q, p) in quad.iter_mut().zip(approx.iter()) {
            *q = Point2f::new(p.x as f32, p.y as f32);
        }
        if approx_area < 0.9 * hull_area {
            rect.points(&mut quad)?;
        }
    } else {
        rect.points(&mut quad)?;
    }
    Ok(Some((quad, cut)))
}

/// The plate's own four sides fitted to its outline `c`, from the turned
/// rectangle `rect` (corners round it): each side a line through the
/// outline's points nearest that side of the rectangle, each corner where
/// two sides meet. A plate seen obliquely and turned is a general
/// quadrilateral; its turned rectangle leaves its letters sheared. `None`
/// where a side has too few points or a corner lands far from the
/// rectangle's (a quarter of its short side).
fn fitted_quad(c: &Vector<Point>, rect: &[Point2f; 4]) -> Result<Option<[Point2f; 4]>> {
    // The outline's runs, a point a pixel (contours keep only the ends of
    // straight runs).
    let vertices: Vec<(f64, f64)> = c.iter().map(|p| (p.x as f64, p.y as f64)).collect();
    let mut pts = Vec::new();
    for (i, a) in vertices.iter().enumerate() {
        let b = vertices[(i + 1) % vertices.len()];
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
        for k in 0..steps {
            let t = k as f64 / steps as f64;
            pts.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
        }
    }
    let corner = |i: usize| (rect[i % 4].x as f64, rect[i % 4].y as f64);
    let side_len = |i: usize| {
        let (a, b) = (corner(i), corner(i + 1));
        (b.0 - a.0).hypot(b.1 - a.1)
    };
    let short = side_len(0).min(side_len(1));
    if short < 4.0 {
        return Ok(None);
    }
    // Each side's line as (point, unit direction), fitted by least squares
    // (principal axis) to the outline points nearest to it.
    let mut lines = Vec::with_capacity(4);
    for i in 0..4 {
        let (a, b) = (corner(i), corner(i + 1));
        let len = side_len(i);
        let (ux, uy) = ((b.0 - a.0) / len, (b.1 - a.1) / len);
        let near: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|p| {
                let (dx, dy) = (p.0 - a.0, p.1 - a.1);
                let along = dx * ux + dy * uy;
                let across = (dx * uy - dy * ux).abs();
                along > 0.15 * len && along < 0.85 * len && across < 0.25 * short
            })
            .collect();
        if near.len() < 3 {
            return Ok(None);
        }
        let n = near.len() as f64;
        let (mx, my) = near
            .iter()
            .fold((0.0, 0.0), |m, p| (m.0 + p.0 / n, m.1 + p.1 / n));
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in &near {
            let (dx, dy) = (p.0 - mx, p.1 - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        lines.push(((mx, my), (theta.cos(), theta.sin())));
    }
    let mut out = [Point2f::default(); 4];
    for i in 0..4 {
        // Corner i+1 is where side i meets side i+1.
        let ((px, py), (dx, dy)) = lines[i];
        let ((qx, qy), (ex, ey)) = lines[(i + 1) % 4];
        let det = dx * (-ey) - dy * (-ex);
        if det.abs() < 1e-6 {
            return Ok(None);
        }
        let t = ((qx - px) * (-ey) - (qy - py) * (-ex)) / det;
        let (x, y) = (px + t * dx, py + t * dy);
        let want = corner(i + 1);
        if (x - want.0).hypot(y - want.1) > 0.25 * short {
            return Ok(None);
        }
        out[(i + 1) % 4] = Point2f::new(x as f32, y as f32);
    }
    Ok(Some(out))
}

/// Reads the plate `quad` on the grey image: rectified with a ring of
/// surface around it, it must stand above the ring and carry a row of dark
/// strokes. Returns the share of the plate its ink covers, or `None`.
fn read_patch(
    gray: &Mat,
    ones: &Mat,
    (quad, cut): ([Point2f; 4], bool),
    veil: f64,
) -> Result<Option<f64>> {
    // Long side first: corners 0-1 along the plate's length.
    let d = |a: Point2f, b: Point2f| ((a.x - b.x) as f64).hypot((a.y - b.y) as f64);
    let (s01, s12) = (
        0.5 * (d(quad[0], quad[1]) + d(quad[2], quad[3])),
        0.5 * (d(quad[1], quad[2]) + d(quad[3], quad[0])),
    );
    let q = if s01 >= s12 {
        quad
    } else {
        [quad[1], quad[2], quad[3], quad[0]]
    };
    let (long, short) = (s01.max(s12), s01.min(s12));
    let k = (MAX_PATCH / long).min(1.0);
    let (pw, ph) = (
        (long * k).round().max(8.0) as i32,
        (short * k).round().max(4.0) as i32,
    );
    let ring = ((RING * ph as f64).round() as i32).max(MIN_RING_PX);
    let (tw, th) = (pw + 2 * ring, ph + 2 * ring);
    let (r0, r1) = (ring as f32, ring as f32);
    let dst = Vector::<Point2f>::from_iter([
        Point2f::new(r0, r1),
        Point2f::new(r0 + pw as f32, r1),
        Point2f::new(r0 + pw as f32, r1 + ph as f32),
        Point2f::new(r0, r1 + ph as f32),
    ]);
    let src = Vector::<Point2f>::from_iter(q);
    let m = imgproc::get_perspective_transform(&src, &dst, core::DECOMP_LU)?;
    let mut patch = Mat::default();
    imgproc::warp_perspective(
        gray,
        &mut patch,
        &m,
        Size::new(tw, th),
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    // The valid part of the patch (inside the frame).
    let mut valid = Mat::default();
    imgproc::warp_perspective(
        ones,
        &mut valid,
        &m,
        Size::new(tw, th),
        imgproc::INTER_NEAREST,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let inner = Rect::new(ring, ring, pw, ph);
    // The plate inset a little (its edge is blurred), and the ring.
    let inset = ((0.08 * ph as f64).round() as i32).max(1);
    let core_r = Rect::new(
        ring + inset,
        ring + inset,
        (pw - 2 * inset).max(1),
        (ph - 2 * inset).max(1),
    );
    let mut h_in = [0u64; 256];
    let mut h_ring = [0u64; 256];
    for y in 0..th {
        let (row, ok) = (patch.at_row::<u8>(y)?, valid.at_row::<u8>(y)?);
        for (x, (v, o)) in row.iter().zip(ok).enumerate() {
            if *o == 0 {
                continue;
            }
            let p = Point::new(x as i32, y);
            if core_r.contains(p) {
                h_in[*v as usize] += 1;
            } else if !inner.contains(p) {
                h_ring[*v as usize] += 1;
            }
        }
    }
    let (n_in, n_ring): (u64, u64) = (h_in.iter().sum(), h_ring.iter().sum());
    if n_in < 32 || n_ring < 16 {
        return Ok(None);
    }
    // Overlay text, filled by the closing, is a bright block with dark
    // gaps: where much of an outline is the overlay's strokes, it is no
    // plate (a plate under the overlay's text is hidden anyway).
    let seen = n_in as f64 / ((core_r.width * core_r.height) as f64);
    if seen < MIN_SEEN {
        return Ok(None);
    }
    let plate = quantile_of(&h_in, n_in, 0.8);
    let ink = quantile_of(&h_in, n_in, 0.01);
    let surface = quantile_of(&h_ring, n_ring, 0.5);
    let ring_high = quantile_of(&h_ring, n_ring, RING_HIGH_Q);
    let light = (plate - veil).max(1.0);
    // Darker all round: a ripple's crest or a lit band continues past the
    // ends of the outline that a level cut it at.
    let elongation = pw as f64 / ph as f64;
    let clear = RING_HIGH_STEP + RING_HIGH_PER_ASPECT * (elongation - 4.0).max(0.0);
    if plate - ring_high < clear * (plate - surface) {
        return Ok(None);
    }
    let weak = plate - surface < MIN_PLATE_STEP.max(PLATE_WEBER * light)
        || plate - ink < MIN_INK_STEP.max(INK_WEBER * light)
        || plate - ink < INK_BELOW_SURFACE * (plate - surface);
    if weak {
        return Ok(None);
    }
    // Ink: below halfway between the plate and its darkest.
    let ink_cut = 0.5 * (plate + ink);
    let sub = Mat::roi(&patch, core_r)?.try_clone()?;
    let sub_valid = Mat::roi(&valid, core_r)?;
    let mut dark = Mat::default();
    imgproc::threshold(&sub, &mut dark, ink_cut, 255.0, imgproc::THRESH_BINARY_INV)?;
    let mut dark_valid = Mat::default();
    core::bitwise_and_def(&dark, &sub_valid, &mut dark_valid)?;
    let n_core = core::count_non_zero(&sub_valid)? as f64;
    let inked = core::count_non_zero(&dark_valid)? as f64 / n_core.max(1.0);
    if inked < INK_SHARE.0 || inked > INK_SHARE.1 {
        return Ok(None);
    }
    // The text is clear of the plate's edges; ink touching them is the
    // surface, where the outline's corners miss the plate's (corners of
    // dark surface in the patch gave a two-letter plate more blobs than
    // it may show).
    if !cut {
        clear_edge_blobs(&mut dark_valid)?;
    }
    let row = text_row(
        &dark_valid,
        if cut { MIN_CUT_LETTERS } else { MIN_STROKES },
        !cut,
        true,
    )?;
    Ok(row.then_some(inked))
}

/// Ink blobs that touch the edge of `dark` (the plate's inside) taken
/// out: a plate's text is clear of its edges; what touches them is the
/// surface where the outline's corners miss the plate's.
fn clear_edge_blobs(dark: &mut Mat) -> Result<()> {
    let parts = components(dark, 8, None)?;
    let (w, h) = (dark.cols(), dark.rows());
    let edge: Vec<bool> = parts
        .list
        .iter()
        .map(|c| c.left <= 0 || c.top <= 0 || c.right >= w || c.bottom >= h)
        .collect();
    if !edge.iter().skip(1).any(|e| *e) {
        return Ok(());
    }
    for y in 0..h {
        let labels = parts.labels.at_row::<i32>(y)?;
        let row = dark.at_row_mut::<u8>(y)?;
        for (v, &l) in row.iter_mut().zip(labels) {
            if l > 0 && edge[l as usize] {
                *v = 0;
            }
        }
    }
    Ok(())
}

/// Whether the ink `dark` (the rectified plate's inside, long side along
/// x) is a row of text: at least `min_letters` separate strokes of a
/// letter's height, of one height and on one line (a common cap height
/// and baseline), spanning a good part of the plate, and most of the
/// ink's blobs among them (texture's dark blobs come in every size and
/// place). Either way along the plate: a squat plate may carry its text
/// across. With `pair`, two letters do where they are a centred word
/// ([`PAIR_LETTERS`]). With `centred`, the line is level and runs along
/// the middle (a rectified plate's text); without, it may be tilted up to
/// [`LOOSE_TILT`] and lie anywhere (a word's box found without a plate,
/// axis-aligned, may hold a turned line and other ink beside it).
pub(super) fn text_row(dark: &Mat, min_letters: usize, pair: bool, centred: bool) -> Result<bool> {
    let parts = components(dark, 8, None)?;
    let (w, h) = (dark.cols() as f64, dark.rows() as f64);
    let strokes: Vec<(f64, f64, f64, f64)> = parts
        .list
        .iter()
        .skip(1)
        .filter(|c| c.area >= 4)
        .map(|c| {
            let r = c.rect();
            (
                r.x as f64 + 0.5 * r.width as f64,
                r.y as f64 + 0.5 * r.height as f64,
                r.width as f64,
                r.height as f64,
            )
        })
        .collect();
    let along = |strokes: &[(f64, f64, f64, f64)], w: f64, h: f64| {
        // Letters: of a letter's height, not the plate's whole width.
        let mut letters: Vec<_> = strokes
            .iter()
            .filter(|s| s.3 >= LETTER_HEIGHT * h && s.3 <= 0.97 * h && s.2 <= 0.6 * w)
            .collect();
        let least = if pair { PAIR_LETTERS } else { min_letters };
        if letters.len() < least {
            return false;
        }
        letters.sort_by(|a, b| a.3.total_cmp(&b.3));
        let height = letters[letters.len() / 2].3;
        // The line: through the median letter, level on a rectified plate;
        // for a word found without a plate, the tilted line through two of
        // its letters that holds the most of them.
        let level = letters[letters.len() / 2].1;
        let mut best: (Vec<&&(f64, f64, f64, f64)>, f64) = (Vec::new(), level);
        let mut try_line = |y0: f64, x0: f64, slope: f64| {
            let on: Vec<_> = letters
                .iter()
                .filter(|s| {
                    (s.3 - height).abs() <= LETTER_HEIGHT_SPREAD * height
                        && (s.1 - (y0 + slope * (s.0 - x0))).abs() <= LETTER_LINE_SPREAD * height
                })
                .collect();
            if on.len() > best.0.len() {
                best = (on, y0 + slope * (0.5 * w - x0));
            }
        };
        try_line(level, 0.0, 0.0);
        if !centred && letters.len() <= LOOSE_MAX_LETTERS {
            for (i, a) in letters.iter().enumerate() {
                for b in &letters[i + 1..] {
                    let dx = b.0 - a.0;
                    if dx.abs() >= 0.5 * height && ((b.1 - a.1) / dx).abs() <= LOOSE_TILT {
                        try_line(a.1, a.0, (b.1 - a.1) / dx);
                    }
                }
            }
        }
        let (line, centre) = best;
        // Blobs that count against it: those of a fifth of a letter's
        // height or more (specks of noise and dust are left out; a dash
        // is on the line, between letters).
        let blobs = strokes
            .iter()
            .filter(|s| s.3.max(s.2) >= 0.2 * height)
            .count();
        let x0 = line
            .iter()
            .map(|s| s.0 - 0.5 * s.2)
            .fold(f64::MAX, f64::min);
        let x1 = line
            .iter()
            .map(|s| s.0 + 0.5 * s.2)
            .fold(f64::MIN, f64::max);
        let row = line.len() >= min_letters
            && line.len() as f64 >= LETTER_SHARE * blobs as f64
            && x1 - x0 >= 0.2 * w
            && (!centred || (centre - 0.5 * h).abs() <= 0.25 * h);
        row || (pair
            && line.len() == PAIR_LETTERS
            && pair_word(&line, blobs, height, centre, (x0, x1), (w, h)))
    };
    if along(&strokes, w, h) {
        return Ok(true);
    }
    let across: Vec<_> = strokes.iter().map(|s| (s.1, s.0, s.3, s.2)).collect();
    Ok(along(&across, h, w))
}

/// Whether two letters of one line (`line`, centre x, centre y, width,
/// height) are a plate's whole text: no other ink than a dash, close as
/// one word, and set in the plate's middle.
fn pair_word(
    line: &[&&(f64, f64, f64, f64)],
    blobs: usize,
    height: f64,
    centre: f64,
    (x0, x1): (f64, f64),
    (w, h): (f64, f64),
) -> bool {
    let (a, b) = if line[0].0 <= line[1].0 {
        (line[0], line[1])
    } else {
        (line[1], line[0])
    };
    let gap = (b.0 - 0.5 * b.2) - (a.0 + 0.5 * a.2);
    blobs <= PAIR_MAX_BLOBS
        && gap <= PAIR_GAP * height
        && x1 - x0 >= 0.2 * w
        && (0.5 * (x0 + x1) - 0.5 * w).abs() <= PAIR_CENTRED.0 * w
        && (centre - 0.5 * h).abs() <= PAIR_CENTRED.1 * h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A binary ink mask `w` x `h` with filled boxes `(x, y, w, h)`.
    fn ink(w: i32, h: i32, blobs: &[(i32, i32, i32, i32)]) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for &(x, y, bw, bh) in blobs {
            imgproc::rectangle(
                &mut m,
                Rect::new(x, y, bw, bh),
                Scalar::all(255.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        m
    }

    #[test]
    fn a_sheared_plate_gets_its_own_corners_not_its_turned_rectangle() {
        // A parallelogram: a plate turned and seen obliquely.
        let corners = [(60, 40), (260, 40), (275, 110), (75, 110)];
        let mut m =
            Mat::new_rows_cols_with_default(160, 360, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        let poly = Vector::<Point>::from_iter(corners.map(|(x, y)| Point::new(x, y)));
        imgproc::fill_convex_poly_def(&mut m, &poly, Scalar::all(255.0)).unwrap();
        let mut contours: Vector<Vector<Point>> = Vector::new();
        imgproc::find_contours_def(
            &m,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_SIMPLE,
        )
        .unwrap();
        let c = contours.get(0).unwrap();
        let mut rect = [Point2f::default(); 4];
        imgproc::min_area_rect(&c)
            .unwrap()
            .points(&mut rect)
            .unwrap();
        let quad = fitted_quad(&c, &rect).unwrap().expect("four sides");
        for (x, y) in corners {
            let d = quad
                .iter()
                .map(|q| (q.x as f64 - x as f64).hypot(q.y as f64 - y as f64))
                .fold(f64::MAX, f64::min);
            assert!(d <= 2.0, "corner ({x}, {y}) found {d:.1} px away: {quad:?}");
        }
    }

    /// The outer outline of the blob in `mask`, with its area and box, as
    /// the level cuts give it.
    fn outline_of(mask: &Mat) -> (Vector<Point>, f64, Rect) {
        let mut contours: Vector<Vector<Point>> = Vector::new();
        imgproc::find_contours_def(
            mask,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_SIMPLE,
        )
        .unwrap();
        let c = contours.get(0).unwrap();
        let area = imgproc::contour_area_def(&c).unwrap();
        let r = imgproc::bounding_rect(&c).unwrap();
        (c, area, r)
    }

    #[test]
    fn a_sheared_plate_and_a_cut_one_are_plate_shaped_a_blob_is_not() {
        let (w, h) = (400, 300);
        let shaped = |mask: &Mat| {
            let (c, area, r) = outline_of(mask);
            plate_quad(&c, area, r, (w, h)).unwrap().is_some()
        };
        let polygon = |corners: &[(i32, i32)]| {
            let mut m =
                Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            let poly = Vector::<Point>::from_iter(corners.iter().map(|&(x, y)| Point::new(x, y)));
            imgproc::fill_convex_poly_def(&mut m, &poly, Scalar::all(255.0)).unwrap();
            m
        };
        // A parallelogram sheared by 45 deg fills about 0.7 of its turned
        // rectangle; a level rectangle is plainly a plate.
        assert!(shaped(&polygon(&[
            (100, 100),
            (220, 100),
            (300, 160),
            (180, 160)
        ])));
        assert!(shaped(&polygon(&[
            (100, 100),
            (260, 100),
            (260, 150),
            (100, 150)
        ])));
        assert!(shaped(&polygon(&[
            (100, 100),
            (260, 100),
            (260, 140),
            (100, 140)
        ])));
        // A plate turned 35 deg and cut by the frame's bottom: a pentagon.
        assert!(shaped(&polygon(&[
            (150, 230),
            (260, 160),
            (300, 220),
            (290, 299),
            (190, 299)
        ])));
        // A cross-shaped blob of about the same size is not.
        assert!(!shaped(&ink(
            w,
            h,
            &[(100, 100, 200, 20), (190, 40, 20, 140)]
        )));
    }

    #[test]
    fn ink_touching_the_plates_edge_is_not_its_text() {
        // Two letters in the middle, and dark surface along two ends where
        // the outline's corners missed the plate's: blobs that are no
        // letters, too many for a two-letter plate.
        let letters = [(40, 6, 12, 18), (68, 6, 12, 18)];
        let mut m = ink(
            120,
            30,
            &[letters[0], letters[1], (108, 0, 12, 30), (0, 0, 6, 30)],
        );
        assert!(!text_row(&m, MIN_STROKES, true, true).unwrap());
        clear_edge_blobs(&mut m).unwrap();
        assert_eq!(core::count_non_zero(&m).unwrap(), 2 * 12 * 18);
        assert!(text_row(&m, MIN_STROKES, true, true).unwrap());
    }

    #[test]
    fn a_tilted_row_of_letters_is_text_without_a_plate_only() {
        // Five letters stepping down 6 px each (a line turned about 17 deg).
        let letters: Vec<_> = (0..5).map(|i| (10 + 22 * i, 10 + 6 * i, 12, 20)).collect();
        let m = ink(130, 60, &letters);
        assert!(text_row(&m, 4, false, false).unwrap());
        // On a rectified plate the line must be level.
        assert!(!text_row(&m, 4, false, true).unwrap());
    }

    #[test]
    fn dark_pieces_above_and_below_a_bar_are_no_text() {
        // Two holes a bright bar crosses: each leaves a piece above the bar
        // and one below it, of one height, but on no one line.
        let m = ink(
            200,
            80,
            &[
                (20, 5, 30, 25),
                (20, 50, 30, 25),
                (120, 5, 30, 25),
                (120, 50, 30, 25),
            ],
        );
        assert!(!text_row(&m, 3, false, false).unwrap());
    }

    #[test]
    fn two_centred_letters_and_a_dash_are_a_plate_text_off_centre_they_are_not() {
        // `P-2` on a plate 120 x 40.
        let centred = ink(
            120,
            40,
            &[(40, 10, 12, 20), (56, 19, 8, 3), (68, 10, 12, 20)],
        );
        assert!(text_row(&centred, 3, true, true).unwrap());
        assert!(!text_row(&centred, 3, false, true).unwrap());
        let aside = ink(
            120,
            40,
            &[(4, 10, 12, 20), (20, 19, 8, 3), (32, 10, 12, 20)],
        );
        assert!(!text_row(&aside, 3, true, true).unwrap());
    }
}

//! Draws an analysis on its frame, as the thesis draws it: all merged lines,
//! the reference line, the image horizontal and centre lines, the angle
//! text, the vanishing point, label boxes and the suggestion arrow.

use crate::geometry::Point as P;
use crate::pipeline::FrameAnalysis;
use crate::stages::classify::ClassifiedLine;
use crate::stages::labels::LabelBox;
use crate::stages::rotation::Rotation;
use crate::stages::suggestion::Suggestion;
use crate::stages::translation::Translation;
use anyhow::Result;
use opencv::core::{Mat, Point, Rect, Scalar, Vector};
use opencv::imgproc;

const WHITE: (f64, f64, f64) = (255.0, 255.0, 255.0);
const YELLOW: (f64, f64, f64) = (0.0, 255.0, 255.0);
const GREEN: (f64, f64, f64) = (0.0, 230.0, 0.0);
const RED: (f64, f64, f64) = (0.0, 0.0, 255.0);
const ORANGE: (f64, f64, f64) = (0.0, 140.0, 255.0);
const HORIZONTAL: (f64, f64, f64) = (255.0, 160.0, 0.0);
const VERTICAL: (f64, f64, f64) = (255.0, 0.0, 255.0);

fn colour(c: (f64, f64, f64)) -> Scalar {
    Scalar::new(c.0, c.1, c.2, 0.0)
}

fn pt(p: P) -> Point {
    // Clamp far-away points so integer conversion cannot overflow.
    let c = |v: f64| v.clamp(-1e6, 1e6).round() as i32;
    Point::new(c(p.x), c(p.y))
}

/// The frame's size, its centre and the strokes every part is drawn with.
/// Sizes scale with the frame's rows (the thesis drew at 720), so that an
/// annotation reads the same at any resolution; strokes keep a least width
/// so that they stay visible on small frames.
#[derive(Clone, Copy, Debug)]
struct Layout {
    w: f64,
    h: f64,
    cx: f64,
    cy: f64,
    /// Scale against 720 rows, at least 0.3.
    k: f64,
    thin: i32,
    thick: i32,
}

impl Layout {
    fn of(a: &FrameAnalysis) -> Self {
        let (w, h) = (a.width as f64, a.height as f64);
        let k = (h / 720.0).max(0.3);
        Layout {
            w,
            h,
            cx: a.camera.cx,
            cy: a.camera.cy,
            k,
            thin: ((1.0 * k).round() as i32).max(1),
            thick: ((3.0 * k).round() as i32).max(2),
        }
    }
}

const AA: i32 = imgproc::LINE_AA;

/// Draws onto `image` (8-bit BGR, the analysed frame) in place. The parts
/// go on in this order, later ones over earlier ones: the guides, the
/// merged lines, the reference, the target, the vanishing point, the label
/// boxes, the suggestion and the caption.
pub fn draw(image: &mut Mat, a: &FrameAnalysis, caption: &str) -> Result<()> {
    let l = Layout::of(a);
    draw_guides(image, &l)?;
    draw_lines(image, &a.lines, &l)?;
    if let Some(r) = &a.rotation {
        draw_reference(image, r, &l)?;
    }
    if let Some(t) = &a.translation {
        draw_target(image, t, &l)?;
    }
    if let Some(vp) = a.vanishing_point {
        draw_vanishing_point(image, vp, caption, &l)?;
    }
    draw_labels(image, &a.labels, &l)?;
    draw_suggestion(image, a.suggestion, l.w, l.h, l.cx, l.k)?;
    caption_spot(caption, l.w, l.h, l.k)?.put(image, caption, WHITE)?;
    Ok(())
}

/// The image horizontal and centre lines, and the thesis's circle: the
/// marks the reference line's angle and the target's offset are read
/// against.
fn draw_guides(image: &mut Mat, l: &Layout) -> Result<()> {
    let (w, h, cx, cy) = (l.w, l.h, l.cx, l.cy);
    imgproc::line(
        image,
        pt(P::new(0.0, cy)),
        pt(P::new(w, cy)),
        colour(WHITE),
        l.thin,
        AA,
        0,
    )?;
    imgproc::line(
        image,
        pt(P::new(cx, 0.0)),
        pt(P::new(cx, h)),
        colour(WHITE),
        l.thin,
        AA,
        0,
    )?;
    imgproc::circle(
        image,
        pt(P::new(cx, cy)),
        (w / 6.0) as i32,
        colour(WHITE),
        l.thin,
        AA,
        0,
    )?;
    Ok(())
}

/// All merged lines, as the thesis draws them, coloured by class
/// (horizontal or vertical).
fn draw_lines(image: &mut Mat, lines: &[ClassifiedLine], l: &Layout) -> Result<()> {
    for line in lines {
        let c = if line.class.is_horizontal() {
            HORIZONTAL
        } else {
            VERTICAL
        };
        // A refined line is drawn where its edge is: drawn across the
        // frame, a short run on texture would look like structure. Hough
        // lines without a refined extent (thesis method) span the frame.
        let ends = if line.segment.support > 0 {
            Some((line.segment.start, line.segment.end))
        } else {
            line.line().clip(l.w, l.h)
        };
        if let Some((p1, p2)) = ends {
            imgproc::line(image, pt(p1), pt(p2), colour(c), l.thin, AA, 0)?;
        }
    }
    Ok(())
}

/// The reference line, thin across the frame and thick over its segment
/// (where its edge is), and the angle and turn texts beside the circle.
fn draw_reference(image: &mut Mat, r: &Rotation, l: &Layout) -> Result<()> {
    let seg = &r.reference.segment;
    if let Some((p1, p2)) = seg.line.clip(l.w, l.h) {
        imgproc::line(image, pt(p1), pt(p2), colour(YELLOW), l.thin, AA, 0)?;
    }
    imgproc::line(
        image,
        pt(seg.start),
        pt(seg.end),
        colour(YELLOW),
        l.thick,
        AA,
        0,
    )?;
    let angle = format!("angle {} deg", signed(r.image_angle_deg, 1));
    let turn = format!(
        "psi {}  turn {} deg",
        signed(r.psi_deg, 1),
        signed(r.yaw_correction_deg, 1)
    );
    let texts = [angle.as_str(), turn.as_str()];
    for (text, spot) in texts
        .into_iter()
        .zip(angle_block(l.w, l.cx, l.cy, l.k, texts)?)
    {
        spot.put(image, text, GREEN)?;
    }
    Ok(())
}

/// The lateral target as a cross, with its offset from the centre line
/// written at its top right.
fn draw_target(image: &mut Mat, t: &Translation, l: &Layout) -> Result<()> {
    let s = 12.0 * l.k;
    let c = t.target;
    imgproc::line(
        image,
        pt(P::new(c.x - s, c.y)),
        pt(P::new(c.x + s, c.y)),
        colour(GREEN),
        l.thick,
        AA,
        0,
    )?;
    imgproc::line(
        image,
        pt(P::new(c.x, c.y - s)),
        pt(P::new(c.x, c.y + s)),
        colour(GREEN),
        l.thick,
        AA,
        0,
    )?;
    let text = format!("offset {} px", signed(t.offset_px, 0));
    imgproc::put_text(
        image,
        &text,
        pt(P::new(c.x + s, c.y - s)),
        FONT,
        0.6 * l.k,
        colour(GREEN),
        l.thin,
        AA,
        false,
    )?;
    Ok(())
}

/// The vanishing point: a circle where it lies in the frame, else an
/// arrow at the edge towards it; its coordinates at the bottom, beside
/// the arrow when that is in the lower half so that they do not cover it.
fn draw_vanishing_point(image: &mut Mat, vp: P, caption: &str, l: &Layout) -> Result<()> {
    let (w, h, cx, cy, k) = (l.w, l.h, l.cx, l.cy, l.k);
    let inside = vp.x >= 0.0 && vp.x < w && vp.y >= 0.0 && vp.y < h;
    let mut marker_x = None;
    if inside {
        imgproc::circle(image, pt(vp), (8.0 * k) as i32, colour(RED), l.thick, AA, 0)?;
    } else {
        let (back, edge) = vp_marker(vp, w, h, cx, cy);
        imgproc::arrowed_line(image, pt(back), pt(edge), colour(RED), l.thick, AA, 0, 0.4)?;
        marker_x = (edge.y > h / 2.0).then_some((back.x.min(edge.x), back.x.max(edge.x)));
    }
    let text = format!("VP ({:.0}, {:.0})", vp.x, vp.y);
    let spot = vp_spot(&text, caption, w, h, marker_x.unwrap_or((cx, cx)), k)?;
    spot.put(image, &text, RED)
}

/// The label boxes found on the frame, as axis-aligned rectangles, and
/// each plate's text where it was read, above its box (below it where
/// the box touches the top of the frame).
fn draw_labels(image: &mut Mat, labels: &[LabelBox], l: &Layout) -> Result<()> {
    for b in labels {
        imgproc::rectangle(
            image,
            Rect::new(b.x, b.y, b.w, b.h),
            colour(RED),
            l.thick,
            AA,
            0,
        )?;
        if let Some(text) = b.text {
            let scale = 0.7 * l.k;
            let probe = TextSpot::new(P::new(0.0, 0.0), scale, l.thick);
            let height = probe.area(text.as_str())?.height as f64;
            let above = b.y as f64 - 0.3 * height;
            let y = if above - height >= 0.0 {
                above
            } else {
                (b.y + b.h) as f64 + 1.1 * height
            };
            TextSpot::new(P::new(b.x as f64, y), scale, l.thick).put(image, text.as_str(), RED)?;
        }
    }
    Ok(())
}

/// `v` with its sign and `decimals` decimals; a value that rounds to zero
/// is "+0" ("-0.0" beside "+0.0" read as two different angles).
fn signed(v: f64, decimals: usize) -> String {
    let scale = 10f64.powi(decimals as i32);
    let rounded = (v * scale).round() / scale;
    let v = if rounded == 0.0 { 0.0 } else { rounded };
    format!("{v:+.decimals$}")
}

/// Where one text goes: baseline origin, font scale and stroke.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TextSpot {
    origin: P,
    scale: f64,
    thickness: i32,
}

const FONT: i32 = imgproc::FONT_HERSHEY_SIMPLEX;

impl TextSpot {
    fn new(origin: P, scale: f64, thickness: i32) -> Self {
        TextSpot {
            origin,
            scale,
            thickness,
        }
    }

    /// The pixels `text` covers here, descenders included.
    fn area(&self, text: &str) -> Result<Rect> {
        let mut base = 0;
        let size = imgproc::get_text_size(text, FONT, self.scale, self.thickness, &mut base)?;
        let o = pt(self.origin);
        Ok(Rect::new(
            o.x,
            o.y - size.height - self.thickness,
            size.width + self.thickness,
            size.height + base + 2 * self.thickness,
        ))
    }

    fn put(&self, image: &mut Mat, text: &str, c: (f64, f64, f64)) -> Result<()> {
        imgproc::put_text(
            image,
            text,
            pt(self.origin),
            FONT,
            self.scale,
            colour(c),
            self.thickness,
            imgproc::LINE_AA,
            false,
        )?;
        Ok(())
    }
}

fn stroke(k: f64, px: f64) -> i32 {
    ((px * k).round() as i32).max(1)
}

/// Width of the rotate arrows at the frame's sides (their shape's 125 px
/// at 720 rows, and a margin): texts beside the circle stay clear of it.
const ARROW_ZONE: f64 = 135.0;

/// The angle and turn texts beside the thesis's circle, right of it and
/// clear of the rotate arrow: on narrow frames (4:3, portrait) the font
/// shrinks to fit, down to half size, and then the block moves left.
fn angle_block(w: f64, cx: f64, cy: f64, k: f64, texts: [&str; 2]) -> Result<[TextSpot; 2]> {
    let x0 = cx + w / 6.0 + 10.0 * k;
    let limit = w - ARROW_ZONE * k;
    let spots = |fit: f64, x: f64| {
        [
            TextSpot::new(
                P::new(x, cy - 10.0 * k),
                0.7 * k * fit,
                stroke(k, 3.0).max(2) - 1,
            ),
            TextSpot::new(P::new(x, cy), 0.55 * k * fit, stroke(k, 1.0)),
        ]
    };
    let widest = |s: &[TextSpot; 2]| -> Result<f64> {
        Ok(s.iter()
            .zip(texts)
            .map(|(spot, t)| spot.area(t).map(|r| r.width))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .max()
            .unwrap_or(0) as f64)
    };
    let room = (limit - x0).max(1.0);
    let fit = (room / widest(&spots(1.0, x0))?).clamp(0.5, 1.0);
    let needed = widest(&spots(fit, x0))?;
    let x = if needed > room {
        (limit - needed).max(0.0)
    } else {
        x0
    };
    // The second line just below the first's descenders, at any size.
    let [first, mut second] = spots(fit, x);
    let above = first.area(texts[0])?;
    let own = TextSpot::new(P::new(0.0, 0.0), second.scale, second.thickness).area(texts[1])?;
    second.origin.y = (above.y + above.height + 2 * stroke(k, 1.0) - own.y) as f64;
    Ok([first, second])
}

/// The caption (frame number and time, or file name) in the bottom-right
/// corner.
fn caption_spot(caption: &str, w: f64, h: f64, k: f64) -> Result<TextSpot> {
    let probe = TextSpot::new(P::new(0.0, 0.0), 0.6 * k, stroke(k, 1.0));
    let width = probe.area(caption)?.width as f64;
    Ok(TextSpot::new(
        P::new((w - width - 14.0 * k).max(0.0), h - 16.0 * k),
        probe.scale,
        probe.thickness,
    ))
}

/// The arrow that marks a vanishing point outside the frame: from the
/// centre towards the point, where that direction leaves the frame (tail,
/// head).
fn vp_marker(vp: P, w: f64, h: f64, cx: f64, cy: f64) -> (P, P) {
    let (dx, dy) = (vp.x - cx, vp.y - cy);
    let t = [
        (w / 2.0 - 4.0) / dx.abs().max(1e-9),
        (h / 2.0 - 4.0) / dy.abs().max(1e-9),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
    .min(1.0);
    (
        P::new(cx + dx * t * 0.93, cy + dy * t * 0.93),
        P::new(cx + dx * t, cy + dy * t),
    )
}

/// The vanishing point's coordinates at the bottom, right of the columns
/// `left..right` (a marker arrow in the lower half, or the centre line),
/// or left of them where the frame ends; a line higher where the caption
/// would cover them.
fn vp_spot(
    text: &str,
    caption: &str,
    w: f64,
    h: f64,
    (left, right): (f64, f64),
    k: f64,
) -> Result<TextSpot> {
    let mut low = TextSpot::new(
        P::new(right + 24.0 * k, h - 16.0 * k),
        0.6 * k,
        stroke(k, 1.0),
    );
    let width = low.area(text)?.width as f64;
    if low.origin.x + width > w - 4.0 * k {
        low.origin.x = left - 24.0 * k - width;
    }
    low.origin.x = low.origin.x.min(w - width - 4.0 * k).max(0.0);
    let cap = caption_spot(caption, w, h, k)?.area(caption)?;
    if (low.area(text)? & cap).area() == 0 {
        return Ok(low);
    }
    Ok(TextSpot {
        origin: P::new(low.origin.x, h - 44.0 * k),
        ..low
    })
}

fn draw_suggestion(image: &mut Mat, s: Suggestion, w: f64, h: f64, cx: f64, k: f64) -> Result<()> {
    let (arrow, text, spot) = suggestion_layout(s, w, h, cx, k)?;
    let c = if s == Suggestion::Search {
        ORANGE
    } else {
        GREEN
    };
    if let Some(points) = arrow {
        let mut polys: Vector<Vector<Point>> = Vector::new();
        polys.push(points);
        imgproc::fill_poly(
            image,
            &polys,
            colour(c),
            imgproc::LINE_AA,
            0,
            Point::new(0, 0),
        )?;
    }
    spot.put(image, &text, c)
}

/// The suggestion's arrow (the thesis's turn arrow at the side, or a
/// sideways one lower down) and its word: above a turn arrow, beside a
/// move arrow, at the top right of the centre line for hold and search
/// (clear of the angle texts and of a vanishing-point marker).
fn suggestion_layout(
    s: Suggestion,
    w: f64,
    h: f64,
    cx: f64,
    k: f64,
) -> Result<(Option<Vector<Point>>, String, TextSpot)> {
    let ym = h / 2.0;
    // The thesis's side arrow, pointing up at the frame edge: mirrored for right.
    let left_arrow = [
        (125.0, -22.0),
        (125.0, 0.0),
        (27.0, 0.0),
        (27.0, -81.0),
        (5.0, -81.0),
        (38.0, -124.0),
        (71.0, -81.0),
        (49.0, -81.0),
        (49.0, -22.0),
    ];
    // A plain sideways arrow for moves, lower in the frame.
    let side_arrow = [
        (10.0, 0.0),
        (35.0, 33.0),
        (35.0, 11.0),
        (75.0, 11.0),
        (75.0, -11.0),
        (35.0, -11.0),
        (35.0, -33.0),
    ];
    let poly = |shape: &[(f64, f64)], right: bool, y0: f64| -> Vector<Point> {
        shape
            .iter()
            .map(|(x, y)| {
                let x = x * k;
                pt(P::new(if right { w - x } else { x }, y0 + y * k))
            })
            .collect()
    };
    let text = s.as_str().to_uppercase().replace('_', " ");
    let probe = TextSpot::new(P::new(0.0, 0.0), 0.9 * k, stroke(k, 2.0));
    let width = probe.area(&text)?.width as f64;
    let at = |x: f64, y: f64| TextSpot {
        origin: P::new(x, y),
        ..probe
    };
    let right_aligned = (w - width - 10.0 * k).max(0.0);
    Ok(match s {
        Suggestion::RotateLeft => (
            Some(poly(&left_arrow, false, ym)),
            text,
            at(10.0 * k, ym - 142.0 * k),
        ),
        Suggestion::RotateRight => (
            Some(poly(&left_arrow, true, ym)),
            text,
            at(right_aligned, ym - 142.0 * k),
        ),
        Suggestion::MoveLeft => (
            Some(poly(&side_arrow, false, h * 0.8)),
            text,
            at(10.0 * k, h * 0.8 + 60.0 * k),
        ),
        Suggestion::MoveRight => (
            Some(poly(&side_arrow, true, h * 0.8)),
            text,
            at(right_aligned, h * 0.8 + 60.0 * k),
        ),
        Suggestion::Hold | Suggestion::Search => (None, text, at(cx + 24.0 * k, 40.0 * k)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(points: &Vector<Point>) -> Rect {
        imgproc::bounding_rect(points).unwrap()
    }

    #[test]
    fn a_read_plate_has_its_text_above_its_box_and_an_unread_one_none() {
        use crate::stages::labels::PlateText;
        let blank = || {
            Mat::new_rows_cols_with_default(360, 640, opencv::core::CV_8UC3, Scalar::all(0.0))
                .unwrap()
        };
        let layout = Layout {
            w: 640.0,
            h: 360.0,
            cx: 320.0,
            cy: 180.0,
            k: 0.5,
            thin: 1,
            thick: 2,
        };
        let plate = LabelBox {
            x: 200,
            y: 150,
            w: 120,
            h: 40,
            ink: 0.1,
            text: None,
            quad: None,
        };
        let above = Rect::new(200, 110, 200, 38);
        let lit = |m: &Mat| {
            let mut grey = Mat::default();
            imgproc::cvt_color_def(
                &Mat::roi(m, above).unwrap(),
                &mut grey,
                imgproc::COLOR_BGR2GRAY,
            )
            .unwrap();
            opencv::core::count_non_zero(&grey).unwrap()
        };
        let mut unread = blank();
        draw_labels(&mut unread, &[plate], &layout).unwrap();
        assert_eq!(lit(&unread), 0);
        let mut read = blank();
        let named = LabelBox {
            text: PlateText::new("HV-07", 0.9),
            ..plate
        };
        draw_labels(&mut read, &[named], &layout).unwrap();
        assert!(lit(&read) > 50, "no text above the box");
    }

    #[test]
    fn a_value_that_rounds_to_zero_has_no_minus_sign() {
        assert_eq!(signed(-0.04, 1), "+0.0");
        assert_eq!(signed(-0.0, 0), "+0");
        assert_eq!(signed(-0.06, 1), "-0.1");
        assert_eq!(signed(12.345, 1), "+12.3");
        assert_eq!(signed(-48.6, 0), "-49");
    }

    /// Every text and arrow drawn at fixed places stays inside the frame
    /// and clear of the others, for every suggestion and the longest texts
    /// (a rotate-right word once covered the turn text on 720p frames).
    #[test]
    fn fixed_texts_and_arrows_never_overlap() {
        let angle = "angle -88.8 deg";
        let turn = "psi -88.8  turn +88.8 deg";
        let vp = "VP (-123456, -123456)";
        let caption = "frame 123456  12345.67 s";
        let sizes = [
            (1920.0, 1080.0),
            (1280.0, 720.0),
            (853.0, 480.0),
            (640.0, 480.0),
            (640.0, 360.0),
            (492.0, 360.0),
            (320.0, 240.0),
            (720.0, 1280.0),
        ];
        for (w, h) in sizes {
            let k = (h / 720.0f64).max(0.3);
            let (cx, cy) = (w / 2.0, h / 2.0);
            for s in Suggestion::ALL {
                let mut boxes: Vec<(String, Rect)> = Vec::new();
                let texts = [angle, turn];
                for (text, spot) in texts
                    .into_iter()
                    .zip(angle_block(w, cx, cy, k, texts).unwrap())
                {
                    boxes.push((text.to_string(), spot.area(text).unwrap()));
                }
                let (arrow, word, spot) = suggestion_layout(s, w, h, cx, k).unwrap();
                boxes.push((word.clone(), spot.area(&word).unwrap()));
                if let Some(a) = arrow {
                    boxes.push(("arrow".into(), bounds(&a)));
                }
                let cap = caption_spot(caption, w, h, k).unwrap();
                boxes.push((caption.into(), cap.area(caption).unwrap()));
                let frame = Rect::new(0, 0, w as i32, h as i32);
                // The VP text beside each kind of marker below the frame
                // (straight down, far to either side) clears the marker and
                // every fixed text and arrow.
                for target in [
                    P::new(cx, 5.0 * h),
                    P::new(cx + 3.0 * w, 4.0 * h),
                    P::new(cx - 3.0 * w, 4.0 * h),
                    P::new(cx + 0.4 * w, 2.0 * h),
                ] {
                    let (back, edge) = vp_marker(target, w, h, cx, cy);
                    let reach = (8.0 * k).max(4.0) as i32;
                    let marker = Rect::new(
                        back.x.min(edge.x) as i32 - reach,
                        back.y.min(edge.y) as i32 - reach,
                        (back.x - edge.x).abs() as i32 + 2 * reach,
                        (back.y - edge.y).abs() as i32 + 2 * reach,
                    );
                    let beside = if edge.y > h / 2.0 {
                        (back.x.min(edge.x), back.x.max(edge.x))
                    } else {
                        (cx, cx)
                    };
                    let text = vp_spot(vp, caption, w, h, beside, k)
                        .unwrap()
                        .area(vp)
                        .unwrap();
                    assert_eq!(
                        text & frame,
                        text,
                        "VP text leaves the {w}x{h} frame: {text:?}"
                    );
                    for (other, q) in boxes.iter().chain([&("VP marker".to_string(), marker)]) {
                        assert_eq!(
                            (text & *q).area(),
                            0,
                            "VP text {text:?} overlaps {other} {q:?} at {w}x{h} ({s:?}, {target:?})"
                        );
                    }
                }
                for (i, (name, r)) in boxes.iter().enumerate() {
                    assert_eq!(
                        (*r & frame),
                        *r,
                        "{name} leaves the {w}x{h} frame ({s:?}): {r:?}"
                    );
                    for (other, q) in &boxes[i + 1..] {
                        assert_eq!(
                            (*r & *q).area(),
                            0,
                            "{name} {r:?} overlaps {other} {q:?} at {w}x{h} ({s:?})"
                        );
                    }
                }
            }
        }
    }
}

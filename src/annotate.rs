//! Draws an analysis on its frame, as the thesis draws it: all merged lines,
//! the reference line, the image horizontal and centre lines, the angle
//! text, the vanishing point, label boxes and the suggestion arrow.

use crate::geometry::Point as P;
use crate::pipeline::FrameAnalysis;
use crate::stages::suggestion::Suggestion;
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

/// Draws onto `image` (8-bit BGR, the analysed frame) in place.
pub fn draw(image: &mut Mat, a: &FrameAnalysis, caption: &str) -> Result<()> {
    let (w, h) = (a.width as f64, a.height as f64);
    let k = (h / 720.0).max(0.3);
    let thin = ((1.0 * k).round() as i32).max(1);
    let thick = ((3.0 * k).round() as i32).max(2);
    let font = imgproc::FONT_HERSHEY_SIMPLEX;
    let aa = imgproc::LINE_AA;
    let (cx, cy) = (a.camera.cx, a.camera.cy);

    // Image horizontal and centre lines, and the thesis's circle.
    imgproc::line(
        image,
        pt(P::new(0.0, cy)),
        pt(P::new(w, cy)),
        colour(WHITE),
        thin,
        aa,
        0,
    )?;
    imgproc::line(
        image,
        pt(P::new(cx, 0.0)),
        pt(P::new(cx, h)),
        colour(WHITE),
        thin,
        aa,
        0,
    )?;
    imgproc::circle(
        image,
        pt(P::new(cx, cy)),
        (w / 6.0) as i32,
        colour(WHITE),
        thin,
        aa,
        0,
    )?;

    for l in &a.lines {
        let c = if l.class.is_horizontal() {
            HORIZONTAL
        } else {
            VERTICAL
        };
        // A refined line is drawn where its edge is: drawn across the
        // frame, a short run on texture would look like structure. Hough
        // lines without a refined extent (thesis method) span the frame.
        let ends = if l.segment.support > 0 {
            Some((l.segment.start, l.segment.end))
        } else {
            l.line().clip(w, h)
        };
        if let Some((p1, p2)) = ends {
            imgproc::line(image, pt(p1), pt(p2), colour(c), thin, aa, 0)?;
        }
    }

    if let Some(r) = &a.rotation {
        let seg = &r.reference.segment;
        if let Some((p1, p2)) = seg.line.clip(w, h) {
            imgproc::line(image, pt(p1), pt(p2), colour(YELLOW), thin, aa, 0)?;
        }
        imgproc::line(
            image,
            pt(seg.start),
            pt(seg.end),
            colour(YELLOW),
            thick,
            aa,
            0,
        )?;
        let text = format!(
            "psi {:+.1}  turn {:+.1} deg",
            r.psi_deg, r.yaw_correction_deg
        );
        // Beside the thesis's circle, clear of the side arrows.
        let at = P::new(cx + w / 6.0 + 10.0 * k, cy - 10.0 * k);
        imgproc::put_text(
            image,
            &format!("angle {:+.1} deg", r.image_angle_deg),
            pt(at),
            font,
            0.7 * k,
            colour(GREEN),
            thick - 1,
            aa,
            false,
        )?;
        let at2 = P::new(at.x, at.y + 28.0 * k);
        imgproc::put_text(
            image,
            &text,
            pt(at2),
            font,
            0.55 * k,
            colour(GREEN),
            thin,
            aa,
            false,
        )?;
    }

    if let Some(t) = &a.translation {
        let s = 12.0 * k;
        let c = t.target;
        imgproc::line(
            image,
            pt(P::new(c.x - s, c.y)),
            pt(P::new(c.x + s, c.y)),
            colour(GREEN),
            thick,
            aa,
            0,
        )?;
        imgproc::line(
            image,
            pt(P::new(c.x, c.y - s)),
            pt(P::new(c.x, c.y + s)),
            colour(GREEN),
            thick,
            aa,
            0,
        )?;
        let text = format!("offset {:+.0} px", t.offset_px);
        imgproc::put_text(
            image,
            &text,
            pt(P::new(c.x + s, c.y - s)),
            font,
            0.6 * k,
            colour(GREEN),
            thin,
            aa,
            false,
        )?;
    }

    if let Some(vp) = a.vanishing_point {
        let inside = vp.x >= 0.0 && vp.x < w && vp.y >= 0.0 && vp.y < h;
        if inside {
            imgproc::circle(image, pt(vp), (8.0 * k) as i32, colour(RED), thick, aa, 0)?;
        } else {
            // Mark where the direction to the point leaves the frame.
            let (dx, dy) = (vp.x - cx, vp.y - cy);
            let t = [
                (w / 2.0 - 4.0) / dx.abs().max(1e-9),
                (h / 2.0 - 4.0) / dy.abs().max(1e-9),
            ]
            .into_iter()
            .fold(f64::INFINITY, f64::min)
            .min(1.0);
            let edge = P::new(cx + dx * t, cy + dy * t);
            let back = P::new(cx + dx * t * 0.93, cy + dy * t * 0.93);
            imgproc::arrowed_line(image, pt(back), pt(edge), colour(RED), thick, aa, 0, 0.4)?;
        }
        let text = format!("VP ({:.0}, {:.0})", vp.x, vp.y);
        imgproc::put_text(
            image,
            &text,
            pt(P::new(cx + 8.0 * k, h - 16.0 * k)),
            font,
            0.6 * k,
            colour(RED),
            thin,
            aa,
            false,
        )?;
    }

    for b in &a.labels {
        imgproc::rectangle(
            image,
            Rect::new(b.x, b.y, b.w, b.h),
            colour(RED),
            thick,
            aa,
            0,
        )?;
    }

    draw_suggestion(image, a.suggestion, w, h, k)?;
    let mut base = 0;
    let size = imgproc::get_text_size(caption, font, 0.6 * k, thin, &mut base)?;
    let at = P::new(w - size.width as f64 - 14.0 * k, h - 16.0 * k);
    imgproc::put_text(
        image,
        caption,
        pt(at),
        font,
        0.6 * k,
        colour(WHITE),
        thin,
        aa,
        false,
    )?;
    Ok(())
}

fn draw_suggestion(image: &mut Mat, s: Suggestion, w: f64, h: f64, k: f64) -> Result<()> {
    let font = imgproc::FONT_HERSHEY_SIMPLEX;
    let aa = imgproc::LINE_AA;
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
    let (points, text_at) = match s {
        Suggestion::RotateLeft => (
            Some(poly(&left_arrow, false, ym)),
            P::new(10.0 * k, ym + 30.0 * k),
        ),
        Suggestion::RotateRight => (
            Some(poly(&left_arrow, true, ym)),
            P::new(w - 240.0 * k, ym + 30.0 * k),
        ),
        Suggestion::MoveLeft => (
            Some(poly(&side_arrow, false, h * 0.8)),
            P::new(10.0 * k, h * 0.8 + 60.0 * k),
        ),
        Suggestion::MoveRight => (
            Some(poly(&side_arrow, true, h * 0.8)),
            P::new(w - 200.0 * k, h * 0.8 + 60.0 * k),
        ),
        Suggestion::Hold | Suggestion::Search => (None, P::new(w / 2.0 - 60.0 * k, 40.0 * k)),
    };
    let c = if s == Suggestion::Search {
        ORANGE
    } else {
        GREEN
    };
    if let Some(points) = points {
        let mut polys: Vector<Vector<Point>> = Vector::new();
        polys.push(points);
        imgproc::fill_poly(image, &polys, colour(c), aa, 0, Point::new(0, 0))?;
    }
    let thickness = ((2.0 * k).round() as i32).max(1);
    imgproc::put_text(
        image,
        &s.as_str().to_uppercase().replace('_', " "),
        pt(text_at),
        font,
        0.9 * k,
        colour(c),
        thickness,
        aa,
        false,
    )?;
    Ok(())
}

//! The frame's border and black bands, and the isolated-pixel filter of
//! binary masks.

use anyhow::Result;
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

/// Widths of the black bands along the frame's left, top, right and bottom
/// sides (pillar- and letterboxing, an analog capture's blanking): rows or
/// columns that are black from end to end, up to [`MAX_BAND`] of the
/// frame. Departure 46: the band's inner side is a long, exactly straight
/// step, a "line" on every frame (TRANSDEC's 492x360 frames: 5 black
/// columns each side, and a vertical line at x = 5 and x = 486 fed the
/// vanishing point).
pub fn black_bands(grey: &Mat) -> Result<[i32; 4]> {
    let (w, h) = (grey.cols(), grey.rows());
    if w < 8 || h < 8 {
        return Ok([0; 4]);
    }
    let black_row =
        |y: i32| -> Result<bool> { Ok(grey.at_row::<u8>(y)?.iter().all(|v| *v <= BLACK_LEVEL)) };
    let black_col = |x: i32| -> Result<bool> {
        for y in 0..h {
            if *grey.at_2d::<u8>(y, x)? > BLACK_LEVEL {
                return Ok(false);
            }
        }
        Ok(true)
    };
    let run = |n: i32, black: &dyn Fn(i32) -> Result<bool>| -> Result<i32> {
        let limit = (n as f64 * MAX_BAND) as i32;
        let mut k = 0;
        while k < limit && black(k)? {
            k += 1;
        }
        Ok(k)
    };
    Ok([
        run(w, &black_col)?,
        run(h, &black_row)?,
        run(w, &|i| black_col(w - 1 - i))?,
        run(h, &|i| black_row(h - 1 - i))?,
    ])
}

/// A band pixel is at most this grey level: black, with a codec's noise.
/// Dark water is not this dark from edge to edge (rendered sets: the
/// darkest 1% of a frame at 8 levels or more).
pub const BLACK_LEVEL: u8 = 6;

/// Black bands are looked for over at most this fraction of the frame.
pub const MAX_BAND: f64 = 0.1;

/// [`paint_border`], widened on each side by the black band there
/// (left, top, right, bottom; see [`black_bands`]).
pub fn paint_border_beyond(mask: &mut Mat, border: i32, bands: [i32; 4]) -> Result<()> {
    paint_border(mask, border)?;
    let (w, h) = (mask.cols(), mask.rows());
    let [l, t, r, b] = bands.map(|band| if band > 0 { band + border.max(1) } else { 0 });
    let white = Scalar::all(255.0);
    for rect in [
        Rect::new(0, 0, l.min(w), h),
        Rect::new(0, 0, w, t.min(h)),
        Rect::new(w - r.min(w), 0, r.min(w), h),
        Rect::new(0, h - b.min(h), w, b.min(h)),
    ] {
        if rect.width > 0 && rect.height > 0 {
            imgproc::rectangle(mask, rect, white, imgproc::FILLED, imgproc::LINE_8, 0)?;
        }
    }
    Ok(())
}

/// Paints a `border`-pixel frame of 255 into a single-channel mask.
pub fn paint_border(mask: &mut Mat, border: i32) -> Result<()> {
    if border <= 0 {
        return Ok(());
    }
    let (w, h) = (mask.cols(), mask.rows());
    let b = border.min(w).min(h);
    let white = Scalar::all(255.0);
    for r in [
        Rect::new(0, 0, w, b),
        Rect::new(0, h - b, w, b),
        Rect::new(0, 0, b, h),
        Rect::new(w - b, 0, b, h),
    ] {
        imgproc::rectangle(mask, r, white, imgproc::FILLED, imgproc::LINE_8, 0)?;
    }
    Ok(())
}

/// Keeps set pixels with at least two set 8-neighbours. Without this every
/// noise pixel above the threshold blanks a whole dilation square, cutting
/// real edges into pieces; a 1-px text stroke still has two neighbours.
/// Column counts of the three rows, then a 3-wide sum of them: branch-free
/// loops the compiler vectorises (a tenth of a pixel-by-pixel neighbour
/// scan's time on a dense mask), and empty rows are skipped.
pub fn drop_isolated_pixels(binary: &Mat) -> Result<Mat> {
    let (w, h) = (binary.cols() as usize, binary.rows() as usize);
    let mut out =
        Mat::new_rows_cols_with_default(h as i32, w as i32, core::CV_8UC1, Scalar::all(0.0))?;
    if w == 0 || h == 0 {
        return Ok(out);
    }
    let empty = vec![0u8; w];
    // Set pixels in each column of rows y-1..=y+1, one zero column each side.
    let mut column = vec![0u8; w + 2];
    let row = |y: usize| -> Result<&[u8]> { Ok(binary.at_row::<u8>(y as i32)?) };
    for y in 0..h {
        let cur = row(y)?;
        if cur.iter().all(|v| *v == 0) {
            continue;
        }
        let up = if y > 0 { row(y - 1)? } else { &empty[..] };
        let down = if y + 1 < h { row(y + 1)? } else { &empty[..] };
        for (((c, u), m), d) in column[1..=w].iter_mut().zip(up).zip(cur).zip(down) {
            *c = (*u != 0) as u8 + (*m != 0) as u8 + (*d != 0) as u8;
        }
        let dst = out.at_row_mut::<u8>(y as i32)?;
        for (x, (o, m)) in dst.iter_mut().zip(cur).enumerate() {
            let set = (*m != 0) as u8;
            let neighbours = column[x] + column[x + 1] + column[x + 2] - set;
            *o = if set == 1 && neighbours >= 2 { *m } else { 0 };
        }
    }
    Ok(out)
}

//! How grainy a frame is: the noise a dim camera adds, told apart from
//! edges and texture.

use super::histogram::quantile_of;
use anyhow::Result;
use opencv::core::Mat;
use opencv::prelude::*;

/// The grain of an 8-bit image: the median absolute response of the 3x3
/// kernel [1 -2 1; -2 4 -2; 1 -2 1] (Immerkaer's noise estimate, with a
/// median so that edges and texture, which cover less than half of a
/// frame, do not count) on every 2nd row and column. Zero on flat and
/// linear ramps; 4 times the standard deviation of white noise.
pub fn grain(img: &Mat) -> Result<f64> {
    let (w, h) = (img.cols() as usize, img.rows() as usize);
    if w < 3 || h < 3 {
        return Ok(0.0);
    }
    // The kernel is the outer product of [1 -2 1] with itself: one
    // vectorisable pass of [1 -2 1] along each row, then [1 -2 1] down the
    // three rows' results. Two tables: runs of equal responses (0 on flat
    // water) would serialise on one counter.
    let across = |y: usize, out: &mut [i16]| -> Result<()> {
        let r = &img.at_row::<u8>(y as i32)?[..w];
        let (l, m, rr) = (&r[..w - 2], &r[1..w - 1], &r[2..]);
        for i in 0..w - 2 {
            out[i] = l[i] as i16 - 2 * m[i] as i16 + rr[i] as i16;
        }
        Ok(())
    };
    let mut hist = [[0u32; 4081]; 2];
    let (mut above, mut middle, mut below) =
        (vec![0i16; w - 2], vec![0i16; w - 2], vec![0i16; w - 2]);
    across(0, &mut above)?;
    let mut n = 0u64;
    for y in (1..h - 1).step_by(2) {
        across(y, &mut middle)?;
        across(y + 1, &mut below)?;
        // Columns 1, 3, 5, ... of the image: entries 0, 2, 4, ... here.
        let response = |i: usize| {
            (above[i] as i32 - 2 * middle[i] as i32 + below[i] as i32).unsigned_abs() as usize
        };
        for (k, i) in (0..w - 2).step_by(2).enumerate() {
            hist[k & 1][response(i)] += 1;
            n += 1;
        }
        std::mem::swap(&mut above, &mut below);
    }
    let merged: [u64; 4081] = std::array::from_fn(|i| hist[0][i] as u64 + hist[1][i] as u64);
    Ok(quantile_of(&merged, n, 0.5))
}

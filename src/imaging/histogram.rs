//! Histograms and quantiles of 8-bit images.

use anyhow::Result;
use opencv::core::Mat;
use opencv::prelude::*;

/// The `q` quantile of the `total` values a histogram counts (bin = value).
pub fn quantile_of(hist: &[u64], total: u64, q: f64) -> f64 {
    let target = (q * total as f64) as u64;
    let mut acc = 0;
    for (i, n) in hist.iter().enumerate() {
        acc += n;
        if acc > target {
            return i as f64;
        }
    }
    hist.len().saturating_sub(1) as f64
}

/// The 256-bin histogram of an 8-bit one-channel image.
pub fn histogram(grey: &Mat) -> Result<[u64; 256]> {
    // Four interleaved counts: one table serialises on repeated values.
    let mut counts = [[0u32; 256]; 4];
    for y in 0..grey.rows() {
        let row = grey.at_row::<u8>(y)?;
        let mut quads = row.chunks_exact(4);
        for q in &mut quads {
            counts[0][q[0] as usize] += 1;
            counts[1][q[1] as usize] += 1;
            counts[2][q[2] as usize] += 1;
            counts[3][q[3] as usize] += 1;
        }
        for v in quads.remainder() {
            counts[0][*v as usize] += 1;
        }
    }
    let mut hist = [0u64; 256];
    for (i, h) in hist.iter_mut().enumerate() {
        *h = counts.iter().map(|c| c[i] as u64).sum();
    }
    Ok(hist)
}

//! Straight segments of the grey image's gradient: pixels grown into
//! regions of one gradient direction (after Grompone von Gioi et al.'s LSD,
//! without its a-contrario test) and each region fitted by its
//! gradient-weighted principal axis. The fit uses every pixel across the
//! edge's blurred profile with its own weight, so a segment's direction is
//! more precise than a line fitted to a one-pixel Canny chain after a wide
//! blur.

use crate::geometry::Point;
use anyhow::Result;
use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// A gradient segment: its ends, its pixels and its summed gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientSegment {
    pub start: Point,
    pub end: Point,
    /// Pixels of the region.
    pub pixels: usize,
    /// Root-mean-square distance of the region's pixels from the fitted
    /// line, gradient-weighted, px.
    pub spread: f64,
}

impl GradientSegment {
    pub fn length(&self) -> f64 {
        (self.end.x - self.start.x).hypot(self.end.y - self.start.y)
    }
}

/// What [`gradient_segments`] keeps.
#[derive(Clone, Copy, Debug)]
pub struct SegmentConfig {
    /// Gaussian sigma before the 3x3 Sobel gradient, px.
    pub sigma: f64,
    /// Least gradient magnitude (3x3 Sobel units: 8 per grey level per
    /// pixel of a ramp) of a region's pixel.
    pub min_gradient: f64,
    /// A pixel joins a region when its gradient direction is within this
    /// angle (rad) of the region's mean direction.
    pub angle_tol_rad: f64,
    /// Shortest segment kept, px.
    pub min_length: f64,
    /// Only pixels of steep edges (gradient within 45 degrees of the
    /// image's x axis) are grown into regions.
    pub steep_only: bool,
    /// At most this many segments, the longest.
    pub max_segments: usize,
}

/// The gradient segments of `gray` (8-bit, one channel), longest first.
/// `keep`: an 8-bit mask (0 = not observed) or `None`. Worst case one
/// pass over the pixels to seed, each pixel grown into one region once.
pub fn gradient_segments(
    gray: &Mat,
    keep: Option<&Mat>,
    cfg: &SegmentConfig,
) -> Result<Vec<GradientSegment>> {
    let (w, h) = (gray.cols() as usize, gray.rows() as usize);
    if w < 3 || h < 3 {
        return Ok(Vec::new());
    }
    let mut blurred = Mat::default();
    let k = ((cfg.sigma * 3.0).ceil() as i32 * 2 + 1).max(3);
    imgproc::gaussian_blur_def(gray, &mut blurred, Size::new(k, k), cfg.sigma)?;
    let (mut gx, mut gy) = (Mat::default(), Mat::default());
    imgproc::spatial_gradient(&blurred, &mut gx, &mut gy, 3, core::BORDER_REPLICATE)?;
    // Per pixel: unit gradient direction and magnitude; 0 magnitude =
    // not a candidate (below the threshold, masked, or the frame's rim).
    let n = w * h;
    let mut ux = vec![0f32; n];
    let mut uy = vec![0f32; n];
    let mut mag = vec![0f32; n];
    let mut candidates: Vec<u32> = Vec::new();
    let min2 = (cfg.min_gradient * cfg.min_gradient).ceil() as i32;
    let (all_x, all_y) = (gx.data_typed::<i16>()?, gy.data_typed::<i16>()?);
    let all_k = match keep {
        Some(m) => Some(m.data_typed::<u8>()?),
        None => None,
    };
    for y in 1..h - 1 {
        let rx = &all_x[y * w..(y + 1) * w];
        let ry = &all_y[y * w..(y + 1) * w];
        let rk = all_k.map(|k| &k[y * w..(y + 1) * w]);
        for x in 1..w - 1 {
            let (a, b) = (rx[x] as i32, ry[x] as i32);
            // Only steep edges (gradient within 45 degrees of the x axis)
            // when asked: half the pixels of a textured frame.
            if a * a + b * b < min2
                || (cfg.steep_only && a.abs() < b.abs())
                || rk.is_some_and(|r| r[x] == 0)
            {
                continue;
            }
            let (a, b) = (a as f32, b as f32);
            let m = (a * a + b * b).sqrt();
            let i = y * w + x;
            ux[i] = a / m;
            uy[i] = b / m;
            mag[i] = m;
            candidates.push(i as u32);
        }
    }
    // Seeds strongest first: a counting sort on the magnitude in steps of
    // a grey level per pixel (LSD's pseudo-ordering), linear in the
    // candidates.
    const BINS: usize = 1024;
    let lo = cfg.min_gradient as f32;
    let bin_of = |m: f32| BINS - 1 - (((m - lo) / 8.0) as usize).min(BINS - 1);
    let mut start = vec![0usize; BINS + 1];
    for &i in &candidates {
        start[bin_of(mag[i as usize]) + 1] += 1;
    }
    for b in 1..=BINS {
        start[b] += start[b - 1];
    }
    let mut seeds = vec![0u32; candidates.len()];
    for &i in &candidates {
        let b = bin_of(mag[i as usize]);
        seeds[start[b]] = i;
        start[b] += 1;
    }
    let cos_tol = cfg.angle_tol_rad.cos() as f32;
    let wi = w as isize;
    let neighbours = [-wi - 1, -wi, -wi + 1, -1, 1, wi - 1, wi, wi + 1];
    let mut used = vec![false; n];
    let mut region: Vec<u32> = Vec::new();
    let mut out = Vec::new();
    for &seed in &seeds {
        let seed = seed as usize;
        if used[seed] {
            continue;
        }
        region.clear();
        region.push(seed as u32);
        used[seed] = true;
        let (mut sx, mut sy) = (ux[seed], uy[seed]);
        let (mut dx, mut dy) = (sx, sy);
        let mut next = 0;
        while next < region.len() {
            let i = region[next] as usize;
            next += 1;
            // Candidates are never on the frame's rim, so every neighbour
            // lies in the frame.
            for o in neighbours {
                let j = (i as isize + o) as usize;
                if used[j] || mag[j] <= 0.0 || ux[j] * dx + uy[j] * dy < cos_tol {
                    continue;
                }
                used[j] = true;
                region.push(j as u32);
                sx += ux[j];
                sy += uy[j];
                let norm = sx.hypot(sy).max(1e-6);
                dx = sx / norm;
                dy = sy / norm;
            }
        }
        if (region.len() as f64) < cfg.min_length {
            continue;
        }
        if let Some(s) = fit_region(&region, w, &mag) {
            if s.length() >= cfg.min_length {
                out.push(s);
            }
        }
    }
    out.sort_by(|a, b| b.length().total_cmp(&a.length()));
    out.truncate(cfg.max_segments);
    Ok(out)
}

/// The gradient-weighted principal axis of a region and its extent along
/// it; `None` for a region about as wide as long.
fn fit_region(region: &[u32], w: usize, mag: &[f32]) -> Option<GradientSegment> {
    let (mut sw, mut mx, mut my) = (0f64, 0f64, 0f64);
    for &i in region {
        let i = i as usize;
        let m = mag[i] as f64;
        sw += m;
        mx += m * (i % w) as f64;
        my += m * (i / w) as f64;
    }
    let (mx, my) = (mx / sw, my / sw);
    let (mut sxx, mut syy, mut sxy) = (0f64, 0f64, 0f64);
    for &i in region {
        let i = i as usize;
        let m = mag[i] as f64;
        let (dx, dy) = ((i % w) as f64 - mx, (i / w) as f64 - my);
        sxx += m * dx * dx;
        syy += m * dy * dy;
        sxy += m * dx * dy;
    }
    let dir = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, c) = dir.sin_cos();
    let (mut t0, mut t1, mut across) = (f64::INFINITY, f64::NEG_INFINITY, 0f64);
    for &i in region {
        let i = i as usize;
        let (dx, dy) = ((i % w) as f64 - mx, (i / w) as f64 - my);
        let t = dx * c + dy * s;
        t0 = t0.min(t);
        t1 = t1.max(t);
        let d = -dx * s + dy * c;
        across += mag[i] as f64 * d * d;
    }
    let spread = (across / sw).sqrt();
    // About as wide as long (or a degenerate fit): no segment.
    if !spread.is_finite() || t1 - t0 <= 4.0 * spread.max(0.5) {
        return None;
    }
    Some(GradientSegment {
        start: Point::new(mx + t0 * c, my + t0 * s),
        end: Point::new(mx + t1 * c, my + t1 * s),
        pixels: region.len(),
        spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    #[test]
    fn a_tilted_step_is_one_segment_along_it() {
        let mut img =
            Mat::new_rows_cols_with_default(240, 320, core::CV_8UC1, Scalar::all(60.0)).unwrap();
        // A dark-to-bright step leaning 3 degrees from vertical, drawn
        // anti-aliased as a filled polygon.
        let lean = 3f64.to_radians().tan();
        let pts: Vec<core::Point> = [
            (160.0, 20.0),
            (160.0 + 200.0 * lean, 220.0),
            (320.0, 220.0),
            (320.0, 20.0),
        ]
        .iter()
        .map(|(x, y)| core::Point::new((*x * 16.0) as i32, (*y * 16.0) as i32))
        .collect();
        imgproc::fill_poly(
            &mut img,
            &core::Vector::<core::Vector<core::Point>>::from(vec![core::Vector::from(pts)]),
            Scalar::all(180.0),
            imgproc::LINE_AA,
            4,
            core::Point::new(0, 0),
        )
        .unwrap();
        let cfg = SegmentConfig {
            sigma: 1.0,
            min_gradient: 40.0,
            angle_tol_rad: 22.5f64.to_radians(),
            min_length: 20.0,
            steep_only: true,
            max_segments: 16,
        };
        let segs = gradient_segments(&img, None, &cfg).unwrap();
        assert_eq!(segs.len(), 1, "{segs:?}");
        let s = segs[0];
        let (dx, dy) = (s.end.x - s.start.x, s.end.y - s.start.y);
        let angle = (dx / dy).atan().to_degrees();
        assert!((angle - 3.0).abs() < 0.1, "{angle}");
        assert!(s.length() > 180.0, "{s:?}");
        // A level step seeds nothing when only steep edges are asked for.
        let mut level =
            Mat::new_rows_cols_with_default(240, 320, core::CV_8UC1, Scalar::all(60.0)).unwrap();
        imgproc::rectangle(
            &mut level,
            core::Rect::new(0, 120, 320, 120),
            Scalar::all(180.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        assert!(gradient_segments(&level, None, &cfg).unwrap().is_empty());
    }
}

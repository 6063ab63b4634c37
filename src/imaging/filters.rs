//! Large filters computed on a pyramid level: the same result to within a
//! pixel or two at the edges of regions, at a fraction of the cost. The
//! label stage's 47 px density blur and the line mask's 80 px dilation are
//! the largest kernels of the pipeline; both only mark coarse regions.

use anyhow::Result;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// Sigma OpenCV derives for a Gaussian kernel of `ksize` with sigma 0.
pub fn gaussian_sigma(ksize: i32) -> f64 {
    0.3 * ((ksize as f64 - 1.0) * 0.5 - 1.0) + 0.8
}

/// Downscale factor that keeps at least 1.6 px of sigma on the coarse
/// level (at most 4): the blur's result then differs from the full one by
/// a few grey levels (tested), and its cost falls with the factor squared.
fn factor_for_sigma(sigma: f64) -> i32 {
    ((sigma / 1.6).floor() as i32).clamp(1, 4)
}

fn odd_at_least_3(v: f64) -> i32 {
    let n = (v.round() as i32).max(3);
    if n % 2 == 0 {
        n + 1
    } else {
        n
    }
}

/// A Gaussian blur of `ksize` (OpenCV's sigma for it) of an 8-bit image:
/// area-averaged down by 2 or 4, blurred there with the scaled sigma,
/// brought back up bilinearly. The mean is linear, so the coarse blur is
/// the full blur sampled, up to the interpolation.
pub fn gaussian_blur_coarse(src: &Mat, ksize: i32) -> Result<Mat> {
    let sigma = gaussian_sigma(ksize);
    let f = factor_for_sigma(sigma);
    let mut out = Mat::default();
    if f == 1 || src.cols() < 4 * f || src.rows() < 4 * f {
        imgproc::gaussian_blur_def(src, &mut out, Size::new(ksize, ksize), 0.0)?;
        return Ok(out);
    }
    let padded = pad_to_multiple(src, f, core::BORDER_REPLICATE)?;
    let small = area_down(&padded, f)?;
    let s = sigma / f as f64;
    let k = odd_at_least_3(6.0 * s + 1.0);
    let mut blurred = Mat::default();
    imgproc::gaussian_blur(
        &small,
        &mut blurred,
        Size::new(k, k),
        s,
        s,
        core::BORDER_DEFAULT,
    )?;
    imgproc::resize(
        &blurred,
        &mut out,
        padded.size()?,
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )?;
    if out.size()? == src.size()? {
        return Ok(out);
    }
    Ok(Mat::roi(&out, core::Rect::new(0, 0, src.cols(), src.rows()))?.try_clone()?)
}

/// `src` extended at the right and bottom to whole multiples of `f`
/// (unchanged, shared, when it already is one).
fn pad_to_multiple(src: &Mat, f: i32, border: i32) -> Result<Mat> {
    let (right, bottom) = ((f - src.cols() % f) % f, (f - src.rows() % f) % f);
    if right == 0 && bottom == 0 {
        return Ok(src.clone());
    }
    let mut out = Mat::default();
    core::copy_make_border(src, &mut out, 0, bottom, 0, right, border, Scalar::all(0.0))?;
    Ok(out)
}

/// Area averaging by a whole factor of an image whose sides are
/// multiples of it. OpenCV's area resize has a fast path only for whole
/// factors: 852 -> 426 columns takes 0.02 ms, 853 -> 427 0.5 ms.
fn area_down(src: &Mat, f: i32) -> Result<Mat> {
    let mut out = Mat::default();
    imgproc::resize(
        src,
        &mut out,
        Size::new(src.cols() / f, src.rows() / f),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    Ok(out)
}

/// Dilation of a mask by a `k` x `k` square (zero outside the image).
pub fn dilate_square(src: &Mat, k: i32) -> Result<Mat> {
    let kernel = imgproc::get_structuring_element_def(imgproc::MORPH_RECT, Size::new(k, k))?;
    let mut out = Mat::default();
    imgproc::dilate(
        src,
        &mut out,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(out)
}

/// Max-pools a binary mask by `f`: any set pixel in an `f` x `f` cell
/// sets the coarse cell (the area mean of a 0/255 mask is non-zero
/// exactly then). The last cells of a size not divisible by `f` are
/// partial.
pub fn max_pool(src: &Mat, f: i32) -> Result<Mat> {
    let mean = area_down(&pad_to_multiple(src, f, core::BORDER_CONSTANT)?, f)?;
    let mut pooled = Mat::default();
    imgproc::threshold(&mean, &mut pooled, 0.0, 255.0, imgproc::THRESH_BINARY)?;
    Ok(pooled)
}

/// The square, on a level `f` times coarser, that covers a `k` x `k`
/// square's reach from every pixel of a cell. A pixel's k-square reaches
/// r = k / 2 px (rounded up, for even k's off-centre anchor) beyond it;
/// the coarse square must reach r px from every pixel of the cell:
/// ceil(r / f) cells.
pub fn coarse_square(k: i32, f: i32) -> i32 {
    let r = k / 2;
    2 * ((r + f - 1) / f) + 1
}

/// A coarse mask brought back to `size` by nearest neighbour.
pub fn upsample_nearest(coarse: &Mat, size: Size) -> Result<Mat> {
    let mut out = Mat::default();
    imgproc::resize(coarse, &mut out, size, 0.0, 0.0, imgproc::INTER_NEAREST)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Rect;

    fn blobs(w: i32, h: i32) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for (x, y, rw, rh) in [
            (50, 40, 3, 3),
            (300, 200, 40, 6),
            (600, 300, 1, 1),
            (5, 5, 2, 2),
        ] {
            imgproc::rectangle(
                &mut m,
                Rect::new(x, y, rw, rh),
                Scalar::all(255.0),
                imgproc::FILLED,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        m
    }

    fn exact_dilate(src: &Mat, k: i32) -> Mat {
        dilate_square(src, k).unwrap()
    }

    #[test]
    fn pooled_dilation_covers_the_exact_one_and_little_more() {
        for (k, (w, h)) in [(41, (640, 360)), (80, (641, 359)), (120, (640, 360))] {
            let src = blobs(w, h);
            let exact = exact_dilate(&src, k);
            let coarse = upsample_nearest(
                &dilate_square(&max_pool(&src, 2).unwrap(), coarse_square(k, 2)).unwrap(),
                src.size().unwrap(),
            )
            .unwrap();
            let mut missed = Mat::default();
            core::subtract_def(&exact, &coarse, &mut missed).unwrap();
            assert_eq!(
                core::count_non_zero(&missed).unwrap(),
                0,
                "k={k}: misses pixels"
            );
            // No more than what a dilation by k + 2f covers.
            let loose = exact_dilate(&src, k + 4);
            let mut extra = Mat::default();
            core::subtract_def(&coarse, &loose, &mut extra).unwrap();
            assert_eq!(core::count_non_zero(&extra).unwrap(), 0, "k={k}: too wide");
        }
    }

    #[test]
    fn coarse_blur_matches_the_full_gaussian() {
        for (k, (w, h)) in [
            (23, (640, 360)),
            (47, (640, 360)),
            (71, (640, 360)),
            (47, (853, 481)),
        ] {
            let src = blobs(w, h);
            let mut exact = Mat::default();
            imgproc::gaussian_blur_def(&src, &mut exact, Size::new(k, k), 0.0).unwrap();
            let coarse = gaussian_blur_coarse(&src, k).unwrap();
            let mut diff = Mat::default();
            core::absdiff(&exact, &coarse, &mut diff).unwrap();
            let mut max = 0.0;
            core::min_max_loc(&diff, None, Some(&mut max), None, None, &core::no_array()).unwrap();
            // The densest blob peaks near 255 * erf-weighted area; a few
            // grey levels of difference move a threshold by a pixel.
            assert!(max <= 6.0, "k={k}: max difference {max}");
        }
    }
}

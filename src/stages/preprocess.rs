//! Pre-processing (thesis 3.1.3): HSV split and grey image.

use anyhow::{bail, Result};
use opencv::core::{self, Mat, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use std::cell::OnceCell;

/// The HSV channels and grey image every later stage reads.
pub struct Preprocessed {
    pub h: Mat,
    pub s: Mat,
    pub v: Mat,
    pub gray: Mat,
    pub width: u32,
    pub height: u32,
    /// Made once per frame for the stages that read them.
    gray_hist: OnceCell<[u64; 256]>,
    v_hist: OnceCell<[u64; 256]>,
    bands: OnceCell<[i32; 4]>,
    gray_grain: OnceCell<f64>,
}

impl Preprocessed {
    /// The 256-bin histogram of [`Preprocessed::gray`].
    pub fn gray_histogram(&self) -> Result<&[u64; 256]> {
        once(&self.gray_hist, || {
            crate::imaging::histogram::histogram(&self.gray)
        })
    }

    /// The 256-bin histogram of [`Preprocessed::v`].
    pub fn v_histogram(&self) -> Result<&[u64; 256]> {
        once(&self.v_hist, || {
            crate::imaging::histogram::histogram(&self.v)
        })
    }

    /// The grain of [`Preprocessed::gray`] (see [`crate::imaging::grain::grain`]).
    pub fn gray_grain(&self) -> Result<f64> {
        once(&self.gray_grain, || {
            crate::imaging::grain::grain(&self.gray)
        })
        .copied()
    }

    /// The black bands along the frame's sides, from the grey image (see
    /// [`crate::imaging::border::black_bands`]).
    pub fn black_bands(&self) -> Result<[i32; 4]> {
        once(&self.bands, || {
            crate::imaging::border::black_bands(&self.gray)
        })
        .copied()
    }
}

/// `cell`'s value, made by `make` the first time.
fn once<T>(cell: &OnceCell<T>, make: impl FnOnce() -> Result<T>) -> Result<&T> {
    if let Some(v) = cell.get() {
        return Ok(v);
    }
    let v = make()?;
    Ok(cell.get_or_init(|| v))
}

/// Converts any 8- or 16-bit, 1-, 3- or 4-channel image to 8-bit BGR.
pub fn to_bgr8(image: &Mat) -> Result<Mat> {
    if image.empty() {
        bail!("empty image");
    }
    let depth = image.depth();
    let eight = if depth == core::CV_8U {
        image.try_clone()?
    } else {
        let scale = match depth {
            core::CV_16U => 1.0 / 257.0,
            core::CV_16S => 1.0 / 128.0,
            core::CV_32F | core::CV_64F => 255.0,
            _ => 1.0,
        };
        let mut out = Mat::default();
        image.convert_to(&mut out, core::CV_8U, scale, 0.0)?;
        out
    };
    let code = match eight.channels() {
        1 => imgproc::COLOR_GRAY2BGR,
        3 => return Ok(eight),
        4 => imgproc::COLOR_BGRA2BGR,
        n => bail!("unsupported channel count {n}"),
    };
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&eight, &mut bgr, code)?;
    Ok(bgr)
}

/// `bgr` must be 8-bit, 3-channel (see [`to_bgr8`]).
pub fn preprocess(bgr: &Mat) -> Result<Preprocessed> {
    if bgr.typ() != core::CV_8UC3 {
        bail!("pre-processing needs an 8-bit BGR image");
    }
    let mut hsv = Mat::default();
    imgproc::cvt_color_def(bgr, &mut hsv, imgproc::COLOR_BGR2HSV)?;
    let mut chans: Vector<Mat> = Vector::new();
    core::split(&hsv, &mut chans)?;
    let mut gray = Mat::default();
    imgproc::cvt_color_def(bgr, &mut gray, imgproc::COLOR_BGR2GRAY)?;
    Ok(Preprocessed {
        h: chans.get(0)?,
        s: chans.get(1)?,
        v: chans.get(2)?,
        gray,
        width: bgr.cols() as u32,
        height: bgr.rows() as u32,
        gray_hist: OnceCell::new(),
        v_hist: OnceCell::new(),
        bands: OnceCell::new(),
        gray_grain: OnceCell::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    #[test]
    fn yellow_pixel_has_expected_hsv() {
        let img = Mat::new_rows_cols_with_default(
            4,
            6,
            core::CV_8UC3,
            Scalar::new(0.0, 200.0, 230.0, 0.0),
        )
        .unwrap();
        let p = preprocess(&img).unwrap();
        assert_eq!((p.width, p.height), (6, 4));
        assert_eq!(*p.v.at_2d::<u8>(1, 1).unwrap(), 230);
        assert_eq!(*p.s.at_2d::<u8>(1, 1).unwrap(), 255);
        let h = *p.h.at_2d::<u8>(1, 1).unwrap();
        assert!((25..=28).contains(&h), "hue {h}");
    }

    #[test]
    fn sixteen_bit_and_four_channel_inputs_convert() {
        let img = Mat::new_rows_cols_with_default(
            3,
            3,
            core::CV_16UC4,
            Scalar::new(65535.0, 0.0, 0.0, 65535.0),
        )
        .unwrap();
        let bgr = to_bgr8(&img).unwrap();
        assert_eq!(bgr.typ(), core::CV_8UC3);
        assert_eq!(bgr.at_2d::<core::Vec3b>(0, 0).unwrap()[0], 255);
        let grey = Mat::new_rows_cols_with_default(3, 3, core::CV_8UC1, Scalar::all(7.0)).unwrap();
        assert_eq!(to_bgr8(&grey).unwrap().typ(), core::CV_8UC3);
        assert!(to_bgr8(&Mat::default()).is_err());
    }
}

//! Connected components with their boxes, areas and value sums. OpenCV
//! 4.6's statistics make its labelling four times as slow (2.0 ms against
//! 0.5 ms on a dense 853x480 mask); here they are gathered from the label
//! image run by run, in one pass.

use anyhow::{bail, Result};
use opencv::core::{self, Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

/// One component: its bounding box, pixel count and the sum of a value
/// image over its pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Component {
    pub left: i32,
    pub top: i32,
    /// One past the last column.
    pub right: i32,
    /// One past the last row.
    pub bottom: i32,
    pub area: i64,
    pub sum: u64,
}

impl Component {
    pub fn rect(&self) -> Rect {
        Rect::new(
            self.left,
            self.top,
            self.right - self.left,
            self.bottom - self.top,
        )
    }

    /// Mean of the value image over the component.
    pub fn mean(&self) -> f64 {
        self.sum as f64 / (self.area.max(1)) as f64
    }
}

/// The label image (CV_32S, 0 = background) and, by label, the
/// components; entry 0 is the background's.
pub struct Components {
    pub labels: Mat,
    pub list: Vec<Component>,
}

/// Labels the non-zero pixels of an 8-bit image by `connectivity` (4 or 8)
/// as OpenCV does, and measures each component; `values` (8-bit, same
/// size) is summed over each, or nothing when `None`.
pub fn components(binary: &Mat, connectivity: i32, values: Option<&Mat>) -> Result<Components> {
    if let Some(v) = values {
        if v.size()? != binary.size()? || v.typ() != core::CV_8UC1 {
            bail!("component values must be an 8-bit image of the mask's size");
        }
    }
    let mut labels = Mat::default();
    let n = imgproc::connected_components_with_algorithm(
        binary,
        &mut labels,
        connectivity,
        core::CV_32S,
        imgproc::CCL_DEFAULT,
    )?;
    let empty = Component {
        left: i32::MAX,
        top: i32::MAX,
        right: i32::MIN,
        bottom: i32::MIN,
        area: 0,
        sum: 0,
    };
    let mut list = vec![empty; n.max(0) as usize];
    for y in 0..labels.rows() {
        let row = labels.at_row::<i32>(y)?;
        let vals = match values {
            Some(v) => Some(v.at_row::<u8>(y)?),
            None => None,
        };
        let mut x0 = 0;
        while x0 < row.len() {
            let label = row[x0];
            let mut x1 = x0 + 1;
            while x1 < row.len() && row[x1] == label {
                x1 += 1;
            }
            let c = &mut list[label as usize];
            c.left = c.left.min(x0 as i32);
            c.right = c.right.max(x1 as i32);
            c.top = c.top.min(y);
            c.bottom = y + 1;
            c.area += (x1 - x0) as i64;
            if let Some(v) = vals {
                c.sum += v[x0..x1].iter().map(|p| *p as u64).sum::<u64>();
            }
            x0 = x1;
        }
    }
    Ok(Components { labels, list })
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    #[test]
    fn boxes_areas_and_means_equal_opencvs_statistics() {
        let mut state = 99u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        for (w, h, density, connectivity) in [(53, 31, 40, 4), (80, 60, 55, 8), (7, 90, 70, 4)] {
            let mut mask =
                Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            let mut values = mask.clone();
            for y in 0..h {
                for x in 0..w {
                    if next() % 100 < density {
                        *mask.at_2d_mut::<u8>(y, x).unwrap() = 255;
                    }
                    *values.at_2d_mut::<u8>(y, x).unwrap() = (next() % 256) as u8;
                }
            }
            let got = components(&mask, connectivity, Some(&values)).unwrap();
            let (mut labels, mut stats, mut centroids) =
                (Mat::default(), Mat::default(), Mat::default());
            let n = imgproc::connected_components_with_stats(
                &mask,
                &mut labels,
                &mut stats,
                &mut centroids,
                connectivity,
                core::CV_32S,
            )
            .unwrap();
            assert_eq!(got.list.len(), n as usize);
            assert!(n > 3, "{n} components");
            let mut diff = Mat::default();
            core::compare(&labels, &got.labels, &mut diff, core::CMP_NE).unwrap();
            assert_eq!(core::count_non_zero(&diff).unwrap(), 0);
            for i in 0..n {
                let stat = |k: i32| *stats.at_2d::<i32>(i, k).unwrap();
                let c = got.list[i as usize];
                let r = c.rect();
                assert_eq!(
                    (r.x, r.y, r.width, r.height, c.area),
                    (
                        stat(imgproc::CC_STAT_LEFT),
                        stat(imgproc::CC_STAT_TOP),
                        stat(imgproc::CC_STAT_WIDTH),
                        stat(imgproc::CC_STAT_HEIGHT),
                        stat(imgproc::CC_STAT_AREA) as i64
                    ),
                    "component {i} of {w}x{h}"
                );
                let mut member = Mat::default();
                core::compare(&labels, &Scalar::all(i as f64), &mut member, core::CMP_EQ).unwrap();
                let mean = core::mean(&values, &member).unwrap()[0];
                assert!((c.mean() - mean).abs() < 1e-9, "{} vs {mean}", c.mean());
            }
        }
    }
}

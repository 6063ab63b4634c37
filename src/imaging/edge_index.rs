//! Edge pixels binned in square cells, for the pixels near a line without
//! a scan of them all.
//!
//! Refinement asks, for each of up to a few hundred lines, which edge
//! pixels lie within a band of it. Scanning every edge pixel per line
//! grew with clutter as lines times pixels (a seabed's texture: 4-5 ms a
//! frame); the cells a band crosses hold a small share of them.

use crate::geometry::{Line, Point};

/// Cell side, px: a band a few px wide crosses about one cell per cell
/// length of the line, and a frame at 480 rows has about 1,600 cells to
/// test per line.
pub const CELL_PX: f64 = 16.0;

/// Edge pixels in the order given, and by cell.
pub struct EdgeIndex {
    points: Vec<Point>,
    cols: usize,
    rows: usize,
    /// `order[starts[c]..starts[c + 1]]`: indices into `points` of the
    /// pixels of cell `c` (row-major), in increasing order.
    starts: Vec<u32>,
    order: Vec<u32>,
}

impl EdgeIndex {
    /// Bins `points` (non-negative pixel coordinates).
    pub fn new(points: Vec<Point>) -> EdgeIndex {
        let cell_of = |v: f64| (v.max(0.0) / CELL_PX) as usize;
        let cols = points
            .iter()
            .map(|p| cell_of(p.x))
            .max()
            .map_or(0, |c| c + 1);
        let rows = points
            .iter()
            .map(|p| cell_of(p.y))
            .max()
            .map_or(0, |r| r + 1);
        let cell = |p: &Point| cell_of(p.y) * cols + cell_of(p.x);
        let mut starts = vec![0u32; cols * rows + 1];
        for p in &points {
            starts[cell(p) + 1] += 1;
        }
        for c in 0..cols * rows {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; points.len()];
        for (i, p) in points.iter().enumerate() {
            let c = cell(p);
            order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        EdgeIndex {
            points,
            cols,
            rows,
            starts,
            order,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The pixels within `band` of `line` (distance to the infinite
    /// line), cell by cell (row-major), each cell's in the order given.
    pub fn near_line(&self, line: &Line, band: f64) -> Vec<Point> {
        let (c, s) = line.normal();
        // A cell whose centre is farther than this from the line holds no
        // pixel within the band.
        let reach = band + CELL_PX * std::f64::consts::FRAC_1_SQRT_2;
        let mut picked = Vec::new();
        for row in 0..self.rows {
            let cy = (row as f64 + 0.5) * CELL_PX;
            for col in 0..self.cols {
                let cx = (col as f64 + 0.5) * CELL_PX;
                if (cx * c + cy * s - line.rho).abs() > reach {
                    continue;
                }
                let k = row * self.cols + col;
                for &i in &self.order[self.starts[k] as usize..self.starts[k + 1] as usize] {
                    let p = self.points[i as usize];
                    if (p.x * c + p.y * s - line.rho).abs() <= band {
                        picked.push(p);
                    }
                }
            }
        }
        picked
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scattered field of pixels, as a cluttered frame's edges.
    fn scatter(n: usize) -> Vec<Point> {
        let mut state = 12345u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) % 10_000) as f64 / 10_000.0
        };
        (0..n)
            .map(|_| Point::new((next() * 853.0).floor(), (next() * 480.0).floor()))
            .collect()
    }

    #[test]
    fn pixels_near_a_line_are_those_a_full_scan_finds() {
        let points = scatter(20_000);
        let index = EdgeIndex::new(points.clone());
        for (theta_deg, rho, band) in [
            (90.0, 240.0, 4.0),
            (3.0, 400.0, 8.0),
            (47.0, 500.0, 30.0),
            (135.0, -100.0, 6.0),
        ] {
            let line = Line::new(rho, f64::to_radians(theta_deg));
            let (c, s) = line.normal();
            let mut scan: Vec<Point> = points
                .iter()
                .filter(|p| (p.x * c + p.y * s - line.rho).abs() <= band)
                .copied()
                .collect();
            let mut near = index.near_line(&line, band);
            let key = |p: &Point| (p.y as i64, p.x as i64);
            scan.sort_by_key(key);
            near.sort_by_key(key);
            assert_eq!(near, scan, "theta {theta_deg} rho {rho}");
        }
    }

    #[test]
    fn no_pixels_no_cells() {
        let index = EdgeIndex::new(Vec::new());
        assert!(index.is_empty());
        assert!(index.near_line(&Line::new(10.0, 0.5), 5.0).is_empty());
    }
}

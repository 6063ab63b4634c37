//! Lines in Hough normal form and the pinhole camera of docs/format.md section 2.

use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A point in image pixels (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }

    pub fn midpoint(self, other: Point) -> Point {
        Point::new(0.5 * (self.x + other.x), 0.5 * (self.y + other.y))
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// Maps pixel coordinates of a resized image back to the original: x
/// scaled by `kx`, y by `ky` (they differ slightly when the resized width
/// was rounded).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelScale {
    pub kx: f64,
    pub ky: f64,
}

impl PixelScale {
    /// From an image of `from` (w, h) pixels to one of `to` pixels.
    pub fn between(from: (u32, u32), to: (u32, u32)) -> Self {
        PixelScale {
            kx: to.0 as f64 / from.0.max(1) as f64,
            ky: to.1 as f64 / from.1.max(1) as f64,
        }
    }

    pub fn point(&self, p: Point) -> Point {
        Point::new(p.x * self.kx, p.y * self.ky)
    }

    /// The same line in the other image: `x cos + y sin = rho` becomes
    /// `X cos/kx + Y sin/ky = rho`, renormalised.
    pub fn line(&self, l: &Line) -> Line {
        let (c, s) = l.normal();
        let (nx, ny) = (c / self.kx, s / self.ky);
        let n = nx.hypot(ny);
        Line::new(l.rho / n, ny.atan2(nx))
    }
}

/// A line `x cos(theta) + y sin(theta) = rho`, kept normalised to
/// `rho >= 0`, `theta in [0, 2 pi)` (docs/format.md section 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub rho: f64,
    pub theta: f64,
}

impl Line {
    /// Normalises any `(rho, theta)` pair to the normal form of docs/format.md.
    pub fn new(rho: f64, theta: f64) -> Self {
        let (mut rho, mut theta) = (rho, theta);
        if rho < 0.0 {
            rho = -rho;
            theta += PI;
        }
        theta = theta.rem_euclid(TAU);
        // rem_euclid can round up to exactly TAU for tiny negative inputs.
        if theta >= TAU {
            theta = 0.0;
        }
        Line { rho, theta }
    }

    /// The line through two distinct points.
    pub fn through(a: Point, b: Point) -> Self {
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        // Normal is the direction rotated by +90 degrees.
        let theta = dx.atan2(-dy);
        let (s, c) = theta.sin_cos();
        Line::new(a.x * c + a.y * s, theta)
    }

    /// Unit normal `(cos theta, sin theta)`.
    pub fn normal(&self) -> (f64, f64) {
        let (s, c) = self.theta.sin_cos();
        (c, s)
    }

    /// Unit direction `(-sin theta, cos theta)`.
    pub fn direction(&self) -> (f64, f64) {
        let (c, s) = self.normal();
        (-s, c)
    }

    /// The foot of the perpendicular from the origin.
    pub fn foot(&self) -> Point {
        let (c, s) = self.normal();
        Point::new(self.rho * c, self.rho * s)
    }

    /// Signed distance of a point from the line.
    pub fn signed_distance(&self, p: Point) -> f64 {
        let (c, s) = self.normal();
        p.x * c + p.y * s - self.rho
    }

    /// Position of a point's projection along the line's direction.
    pub fn along(&self, p: Point) -> f64 {
        let (dx, dy) = self.direction();
        p.x * dx + p.y * dy
    }

    pub fn point_at(&self, t: f64) -> Point {
        let f = self.foot();
        let (dx, dy) = self.direction();
        Point::new(f.x + t * dx, f.y + t * dy)
    }

    /// `theta` folded into `[0, pi)`: the orientation of the undirected line.
    pub fn orientation(&self) -> f64 {
        let t = self.theta.rem_euclid(PI);
        if t >= PI {
            0.0
        } else {
            t
        }
    }

    /// The `image_angle_deg` of docs/format.md: `90 - theta` (theta in `[0, 180)`), in
    /// `(-90, 90]`, positive when the line rises to the right.
    pub fn image_angle_deg(&self) -> f64 {
        let a = 90.0 - self.orientation().to_degrees();
        if a <= -90.0 {
            a + 180.0
        } else {
            a
        }
    }

    /// The segment of the line inside the `width x height` image, if any.
    pub fn clip(&self, width: f64, height: f64) -> Option<(Point, Point)> {
        let (c, s) = self.normal();
        let mut pts: Vec<Point> = Vec::with_capacity(4);
        let eps = 1e-9;
        if s.abs() > eps {
            for x in [0.0, width] {
                let y = (self.rho - x * c) / s;
                if (-eps..=height + eps).contains(&y) {
                    pts.push(Point::new(x, y));
                }
            }
        }
        if c.abs() > eps {
            for y in [0.0, height] {
                let x = (self.rho - y * s) / c;
                if (-eps..=width + eps).contains(&x) {
                    pts.push(Point::new(x, y));
                }
            }
        }
        let mut best: Option<(Point, Point, f64)> = None;
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let d = (pts[i].x - pts[j].x).hypot(pts[i].y - pts[j].y);
                if best.is_none_or(|b| d > b.2) {
                    best = Some((pts[i], pts[j], d));
                }
            }
        }
        best.filter(|b| b.2 > 0.5).map(|b| (b.0, b.1))
    }
}

/// An axis-aligned box `(x0, y0, x1, y1)`.
pub type BoxCorners = (f64, f64, f64, f64);

/// Axis-aligned box `(x0, y0, x1, y1)` of points, and the same clipped to
/// a `width x height` frame (`None` when nothing of it is inside).
pub fn bounding_box(points: &[Point], width: f64, height: f64) -> (BoxCorners, Option<BoxCorners>) {
    let (x0, y0) = points
        .iter()
        .fold((f64::MAX, f64::MAX), |m, p| (m.0.min(p.x), m.1.min(p.y)));
    let (x1, y1) = points
        .iter()
        .fold((f64::MIN, f64::MIN), |m, p| (m.0.max(p.x), m.1.max(p.y)));
    let (cx0, cy0, cx1, cy1) = (x0.max(0.0), y0.max(0.0), x1.min(width), y1.min(height));
    let clipped = (cx1 > cx0 && cy1 > cy0).then_some((cx0, cy0, cx1, cy1));
    ((x0, y0, x1, y1), clipped)
}

/// Smallest angle between two undirected orientations in `[0, pi)`.
pub fn orientation_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// Pinhole camera tilted down by `tilt` with zero roll (docs/format.md section 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub width: f64,
    pub height: f64,
    pub f: f64,
    pub cx: f64,
    pub cy: f64,
    pub tilt_rad: f64,
}

impl Camera {
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64, tilt_deg: f64) -> Self {
        let (w, h) = (width as f64, height as f64);
        let f = (w / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Camera {
            width: w,
            height: h,
            f,
            cx: w / 2.0,
            cy: h / 2.0,
            tilt_rad: tilt_deg.to_radians(),
        }
    }

    /// Image row of the horizon, `cy - f tan(tilt)` (above the image for
    /// downward-looking cameras).
    pub fn horizon_row(&self) -> f64 {
        self.cy - self.f * self.tilt_rad.tan()
    }

    /// Yaw error (degrees) of a line that is the image of a horizontal world
    /// edge, by docs/format.md section 2: where the line meets the horizon row fixes the
    /// edge's direction in the horizontal plane.
    pub fn psi_deg(&self, line: &Line) -> f64 {
        let p0 = line.foot();
        let (dx, dy) = line.direction();
        let n = (p0.x - self.cx) * dy + (self.horizon_row() - p0.y) * dx;
        // atan2 keeps the result finite for N = 0; folding into (-90, 90]
        // makes it independent of the direction's sign, as the format's atan is.
        let mut psi = (self.f * dy).atan2(n * self.tilt_rad.cos());
        if psi > FRAC_PI_2 {
            psi -= PI;
        } else if psi <= -FRAC_PI_2 {
            psi += PI;
        }
        psi.to_degrees()
    }

    /// Ray through a pixel in the vehicle frame (right, forward, up).
    pub fn ray(&self, p: Point) -> [f64; 3] {
        let (u, v) = (p.x - self.cx, p.y - self.cy);
        let (st, ct) = self.tilt_rad.sin_cos();
        [u, -v * st + self.f * ct, -v * ct - self.f * st]
    }

    /// Where a pixel's ray meets the horizontal plane `depth_m` below the
    /// camera, as (right, forward) metres; `None` at or above the horizon.
    pub fn ground_point(&self, p: Point, depth_m: f64) -> Option<(f64, f64)> {
        let r = self.ray(p);
        if r[2] >= -1e-9 || depth_m <= 0.0 {
            return None;
        }
        let t = depth_m / -r[2];
        Some((r[0] * t, r[1] * t))
    }

    /// Projects a vehicle-frame point (right, forward, up) to pixels;
    /// `None` when it is behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<Point> {
        let (st, ct) = self.tilt_rad.sin_cos();
        let xc = p[0];
        let yc = -p[1] * st - p[2] * ct;
        let zc = p[1] * ct - p[2] * st;
        if zc <= 1e-6 {
            return None;
        }
        Some(Point::new(
            self.cx + self.f * xc / zc,
            self.cy + self.f * yc / zc,
        ))
    }
}

/// The angle, degrees in [0, 90], between the direction through image
/// point `p` of a pinhole camera (focal length `f`, principal point
/// (`cx`, `cy`), x right, y down, z forward) and the 3-D direction `dir`,
/// either way along it: how far a vanishing point is from a true one.
pub fn direction_error_deg(p: Point, f: f64, (cx, cy): (f64, f64), dir: [f64; 3]) -> f64 {
    let d = [p.x - cx, p.y - cy, f];
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let cos = ((d[0] * dir[0] + d[1] * dir[1] + d[2] * dir[2]) / (norm(d) * norm(dir)))
        .abs()
        .min(1.0);
    cos.acos().to_degrees()
}

#[cfg(test)]
mod tests {
    #[test]
    fn direction_error_is_the_angle_either_way_along_the_direction() {
        let (f, c) = (500.0, (320.0, 240.0));
        // The principal point looks straight ahead.
        assert!(direction_error_deg(Point::new(320.0, 240.0), f, c, [0.0, 0.0, 2.0]) < 1e-9);
        assert!(direction_error_deg(Point::new(320.0, 240.0), f, c, [0.0, 0.0, -1.0]) < 1e-9);
        // A point f px below the centre is 45 deg from straight ahead.
        let e = direction_error_deg(Point::new(320.0, 740.0), f, c, [0.0, 0.0, 1.0]);
        assert!((e - 45.0).abs() < 1e-9, "{e}");
    }

    use super::*;

    fn camera_800() -> Camera {
        // f = 800 px at 1280 wide: hfov = 2 atan(640 / 800).
        let hfov = 2.0 * (640.0f64 / 800.0).atan().to_degrees();
        Camera::from_hfov(1280, 720, hfov, 45.0)
    }

    #[test]
    fn pixel_scale_keeps_points_on_their_line() {
        let k = PixelScale::between((639, 360), (1920, 1080));
        let (a, b) = (Point::new(10.0, 300.0), Point::new(600.0, 40.0));
        let small = Line::through(a, b);
        let big = k.line(&small);
        for p in [a, b, a.midpoint(b)] {
            let q = k.point(p);
            assert!(big.signed_distance(q).abs() < 1e-9, "{q:?} off {big:?}");
        }
        // A uniform scale keeps the angle and scales rho.
        let u = PixelScale::between((640, 360), (1920, 1080));
        let l = u.line(&Line::new(100.0, 1.0));
        assert!((l.theta - 1.0).abs() < 1e-12 && (l.rho - 300.0).abs() < 1e-9);
    }

    #[test]
    fn normalisation_makes_rho_non_negative() {
        let l = Line::new(-100.0, 0.5);
        assert!((l.rho - 100.0).abs() < 1e-12);
        assert!((l.theta - (0.5 + PI)).abs() < 1e-12);
        let l = Line::new(5.0, -0.1);
        assert!((l.theta - (TAU - 0.1)).abs() < 1e-12);
    }

    #[test]
    fn line_through_points_contains_them() {
        let (a, b) = (Point::new(101.0, 132.0), Point::new(869.0, 69.0));
        let l = Line::through(a, b);
        assert!(l.signed_distance(a).abs() < 1e-9);
        assert!(l.signed_distance(b).abs() < 1e-9);
        assert!(l.rho >= 0.0);
        assert!(l.image_angle_deg() > 4.0 && l.image_angle_deg() < 5.0);
    }

    #[test]
    fn spec_worked_example_psi() {
        let cam = camera_800();
        assert!((cam.f - 800.0).abs() < 1e-9);
        let l = Line::through(Point::new(101.0, 132.0), Point::new(869.0, 69.0));
        assert!((cam.psi_deg(&l) - 10.0).abs() < 0.05, "{}", cam.psi_deg(&l));
        let m = Line::through(Point::new(411.0, 69.0), Point::new(1179.0, 132.0));
        assert!((cam.psi_deg(&m) + 10.0).abs() < 0.05, "{}", cam.psi_deg(&m));
    }

    #[test]
    fn projected_world_edge_gives_its_yaw() {
        // A horizontal edge seen from a vehicle turned clockwise by psi runs
        // along (cos psi, sin psi) in the vehicle's (right, forward) plane.
        let cam = camera_800();
        for psi_deg in [-30.0f64, -10.0, -2.0, 0.5, 7.0, 25.0] {
            let psi = psi_deg.to_radians();
            let m0 = [0.3, 2.5, -1.2];
            let a = cam
                .project([m0[0] - psi.cos(), m0[1] - psi.sin(), m0[2]])
                .unwrap();
            let b = cam
                .project([m0[0] + psi.cos(), m0[1] + psi.sin(), m0[2]])
                .unwrap();
            let l = Line::through(a, b);
            assert!(
                (cam.psi_deg(&l) - psi_deg).abs() < 1e-6,
                "{psi_deg}: {}",
                cam.psi_deg(&l)
            );
        }
    }

    #[test]
    fn ground_point_inverts_projection() {
        let cam = camera_800();
        let p = cam.project([0.7, 2.0, -1.5]).unwrap();
        let (x, y) = cam.ground_point(p, 1.5).unwrap();
        assert!((x - 0.7).abs() < 1e-9 && (y - 2.0).abs() < 1e-9);
        assert!(cam
            .ground_point(Point::new(640.0, cam.horizon_row() - 1.0), 1.5)
            .is_none());
    }

    #[test]
    fn clip_returns_border_crossings() {
        let l = Line::new(100.0, 0.0); // x = 100
        let (a, b) = l.clip(640.0, 480.0).unwrap();
        assert!((a.x - 100.0).abs() < 1e-9 && (b.x - 100.0).abs() < 1e-9);
        assert!(((a.y - b.y).abs() - 480.0).abs() < 1e-9);
        assert!(Line::new(1000.0, 0.0).clip(640.0, 480.0).is_none());
    }

    #[test]
    fn bounding_box_clips_to_the_frame() {
        let pts = [Point::new(-10.0, 5.0), Point::new(50.0, 40.0)];
        let (full, clipped) = bounding_box(&pts, 30.0, 100.0);
        assert_eq!(full, (-10.0, 5.0, 50.0, 40.0));
        assert_eq!(clipped, Some((0.0, 5.0, 30.0, 40.0)));
        assert_eq!(bounding_box(&pts, 30.0, 4.0).1, None);
    }

    #[test]
    fn orientation_difference_wraps() {
        assert!((orientation_difference(0.01, PI - 0.01) - 0.02).abs() < 1e-12);
    }
}

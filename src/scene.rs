//! Synthetic subsea-module scenes with known geometry, for the fixture
//! clip and the tests. The camera follows docs/format.md section 2; the vehicle
//! frame is (right, forward, up) with the camera at its origin.

use crate::geometry::{bounding_box, Camera, Point as P};
use anyhow::Result;
use opencv::core::{self, Mat, Point, Point2f, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;

#[derive(Clone, Debug)]
pub struct SceneSpec {
    pub width: u32,
    pub height: u32,
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    /// Vehicle heading minus the square-on heading, degrees, clockwise positive.
    pub psi_deg: f64,
    /// The facing top edge's midpoint along the vehicle's starboard axis, m.
    pub lateral_m: f64,
    /// That midpoint's distance ahead of the camera, m.
    pub standoff_m: f64,
    /// Camera height above the module's top surface, m.
    pub camera_height_m: f64,
    /// Module size: along the facing side, depth, height (m).
    pub module_m: [f64; 3],
    /// Text of a yellow label plate on the top surface (None: no label).
    pub label_text: Option<String>,
    /// White overlay text burned into the top and bottom of the frame.
    pub overlay_text: Option<String>,
    /// Sensor noise standard deviation, grey levels.
    pub noise: f64,
    pub seed: u64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        SceneSpec {
            width: 1280,
            height: 720,
            hfov_deg: 60.0,
            tilt_deg: 45.0,
            psi_deg: 0.0,
            lateral_m: 0.0,
            standoff_m: 2.0,
            camera_height_m: 2.5,
            module_m: [3.0, 3.0, 3.02],
            label_text: Some("V-101".into()),
            overlay_text: Some("ROV-1  DEPTH 112.4 m  HDG 271".into()),
            noise: 3.0,
            seed: 1,
        }
    }
}

/// What the renderer knows about the frame it drew.
#[derive(Clone, Debug, Serialize)]
pub struct SceneTruth {
    pub psi_deg: f64,
    pub lateral_m: f64,
    pub structure_visible: bool,
    /// Label plate boxes `[x, y, w, h]`, clipped to the frame.
    pub labels: Vec<[i32; 4]>,
    /// The facing top edge's end points in pixels.
    pub top_edge: [[f64; 2]; 2],
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    pub width: u32,
    pub height: u32,
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        // SplitMix64: deterministic across platforms.
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn bgr(b: f64, g: f64, r: f64) -> Scalar {
    Scalar::new(b, g, r, 0.0)
}

fn ipt(p: P) -> Point {
    Point::new(
        p.x.clamp(-1e5, 1e5).round() as i32,
        p.y.clamp(-1e5, 1e5).round() as i32,
    )
}

struct Projector {
    cam: Camera,
    origin: [f64; 3],
    along: [f64; 3],
    into: [f64; 3],
}

impl Projector {
    /// Module coordinates (a along the facing edge, b into the module,
    /// c up from the top surface) to the vehicle frame.
    fn world(&self, a: f64, b: f64, c: f64) -> [f64; 3] {
        [
            self.origin[0] + a * self.along[0] + b * self.into[0],
            self.origin[1] + a * self.along[1] + b * self.into[1],
            self.origin[2] + c,
        ]
    }

    fn px(&self, a: f64, b: f64, c: f64) -> Option<P> {
        self.cam.project(self.world(a, b, c))
    }

    fn quad(&self, corners: [(f64, f64, f64); 4]) -> Option<Vector<Point>> {
        let mut v = Vector::new();
        for (a, b, c) in corners {
            v.push(ipt(self.px(a, b, c)?));
        }
        Some(v)
    }
}

fn fill(img: &mut Mat, poly: &Vector<Point>, colour: Scalar) -> Result<()> {
    let mut polys: Vector<Vector<Point>> = Vector::new();
    polys.push(poly.clone());
    imgproc::fill_poly(img, &polys, colour, imgproc::LINE_AA, 0, Point::new(0, 0))?;
    Ok(())
}

/// The module's extent in module coordinates: `a` in `[a0, a1]` along the
/// facing edge, `b` in `[0, depth]`, `c` in `[-height, 0]`. Every layer
/// drawn on the module works from these four numbers.
#[derive(Clone, Copy, Debug)]
struct ModuleBox {
    a0: f64,
    a1: f64,
    depth: f64,
    height: f64,
}

impl ModuleBox {
    fn new(spec: &SceneSpec) -> Self {
        let [mw, md, mh] = spec.module_m;
        ModuleBox {
            a0: -mw / 2.0,
            a1: mw / 2.0,
            depth: md,
            height: mh,
        }
    }
}

/// The vehicle's spotlight: brighter in the middle, darker at the corners.
/// Its gain falls off as `peak / (1 + d^2 / r2)` with the distance `d`
/// from its centre, a little below the image centre where a tilted lamp
/// points.
#[derive(Clone, Copy, Debug)]
struct Spotlight {
    cx: f64,
    cy: f64,
    r2: f64,
    peak: f64,
}

impl Spotlight {
    fn new(w: i32, h: i32) -> Self {
        Spotlight {
            cx: w as f64 / 2.0,
            cy: h as f64 * 0.55,
            r2: (w as f64).powi(2) * 0.45,
            peak: 1.15,
        }
    }

    /// The lamp's gain per pixel, three equal channels (CV_32FC3), to
    /// multiply the unlit frame with.
    fn gain_map(&self, w: i32, h: i32) -> Result<Mat> {
        let mut gain = Mat::new_rows_cols_with_default(h, w, core::CV_32FC3, Scalar::all(0.0))?;
        for y in 0..h {
            let row = gain.at_row_mut::<core::Vec3f>(y)?;
            for (x, px) in row.iter_mut().enumerate() {
                let d2 = (x as f64 - self.cx).powi(2) + (y as f64 - self.cy).powi(2);
                let g = (self.peak / (1.0 + d2 / self.r2)) as f32;
                *px = core::Vec3f::from([g, g, g]);
            }
        }
        Ok(gain)
    }
}

/// Renders one frame and its ground truth.
///
/// The layers are painted back to front (water, module faces, top plate
/// and beams, valves, label), then lit, noised and overlaid; each step is
/// its own function below. The order of the steps, and of the random draws
/// inside them, is part of the output: a seed gives the same frame, bit for
/// bit, so keep both when changing a step.
pub fn render(spec: &SceneSpec) -> Result<(Mat, SceneTruth)> {
    let (w, h) = (spec.width as i32, spec.height as i32);
    // Sizes in pixels are given at 720 rows and scaled with the frame.
    let k = spec.height as f64 / 720.0;
    let mut rng = Rng(spec.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x5DEE_CE66);
    let pr = projector(spec);
    let mb = ModuleBox::new(spec);

    let mut img = water_background(w, h, k, &mut rng)?;
    draw_faces(&mut img, &pr, mb)?;
    draw_top_plate(&mut img, &pr, mb)?;
    draw_valves(&mut img, &pr)?;
    let mut labels = Vec::new();
    if let Some(text) = &spec.label_text {
        labels.extend(draw_label(&mut img, &pr, text, w, h)?);
    }
    let mut out = light_and_expose(&img, spec)?;
    if let Some(text) = &spec.overlay_text {
        draw_overlay(&mut out, text, k, h)?;
    }
    let truth = scene_truth(spec, &pr, mb, labels);
    Ok((out, truth))
}

/// The camera of docs/format.md section 2, placed so that the facing top edge's
/// midpoint lies `lateral_m` to starboard and `standoff_m` ahead, and the
/// module turned by `psi_deg`.
fn projector(spec: &SceneSpec) -> Projector {
    let cam = Camera::from_hfov(spec.width, spec.height, spec.hfov_deg, spec.tilt_deg);
    let psi = spec.psi_deg.to_radians();
    Projector {
        cam,
        origin: [spec.lateral_m, spec.standoff_m, -spec.camera_height_m],
        along: [psi.cos(), psi.sin(), 0.0],
        into: [-psi.sin(), psi.cos(), 0.0],
    }
}

/// Blue-green water fading into a darker seabed, with soft blotches, so
/// the background has texture but no straight edges of its own. This is
/// the only layer that draws from `rng`: 40 blotches of four draws each
/// (centre x, centre y, radius, shade), in that order.
fn water_background(w: i32, h: i32, k: f64, rng: &mut Rng) -> Result<Mat> {
    let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0))?;
    for y in 0..h {
        let t = y as f64 / h as f64;
        let c = bgr(105.0 - 35.0 * t, 95.0 - 20.0 * t, 25.0 + 20.0 * t);
        imgproc::line(
            &mut img,
            Point::new(0, y),
            Point::new(w - 1, y),
            c,
            1,
            imgproc::LINE_8,
            0,
        )?;
    }
    for _ in 0..40 {
        let c = Point::new(
            (rng.next() * w as f64) as i32,
            (rng.next() * h as f64) as i32,
        );
        let r = ((10.0 + rng.next() * 60.0) * k) as i32;
        let d = rng.next() * 16.0 - 8.0;
        imgproc::circle(
            &mut img,
            c,
            r.max(1),
            bgr(70.0 + d, 80.0 + d, 40.0 + d),
            -1,
            imgproc::LINE_AA,
            0,
        )?;
    }
    let mut soft = Mat::default();
    let kb = ((31.0 * k) as i32) | 1;
    imgproc::gaussian_blur_def(&img, &mut soft, Size::new(kb, kb), 0.0)?;
    Ok(soft)
}

/// Faces facing the camera: the front (b = 0) always; a side when the
/// camera is beyond its plane (no depth test: only faces the camera sees
/// are drawn, and the top plate goes over them).
fn draw_faces(img: &mut Mat, pr: &Projector, mb: ModuleBox) -> Result<()> {
    let ModuleBox {
        a0,
        a1,
        depth: md,
        height: mh,
    } = mb;
    // Camera position in module coordinates (a, b).
    let cam_in_module = {
        let o = pr.origin;
        (
            -(o[0] * pr.along[0] + o[1] * pr.along[1]),
            -(o[0] * pr.into[0] + o[1] * pr.into[1]),
        )
    };
    let face = bgr(112.0, 122.0, 126.0);
    let side = bgr(92.0, 100.0, 104.0);
    if let Some(q) = pr.quad([
        (a0, 0.0, 0.0),
        (a1, 0.0, 0.0),
        (a1, 0.0, -mh),
        (a0, 0.0, -mh),
    ]) {
        fill(img, &q, face)?;
    }
    if cam_in_module.0 < a0 {
        if let Some(q) = pr.quad([(a0, 0.0, 0.0), (a0, md, 0.0), (a0, md, -mh), (a0, 0.0, -mh)]) {
            fill(img, &q, side)?;
        }
    }
    if cam_in_module.0 > a1 {
        if let Some(q) = pr.quad([(a1, 0.0, 0.0), (a1, md, 0.0), (a1, md, -mh), (a1, 0.0, -mh)]) {
            fill(img, &q, side)?;
        }
    }
    Ok(())
}

/// Top plate, then ochre edge beams (desaturated by the water) along its
/// four sides: the beams give the top edges the contrast the line stages
/// look for.
fn draw_top_plate(img: &mut Mat, pr: &Projector, mb: ModuleBox) -> Result<()> {
    let ModuleBox {
        a0, a1, depth: md, ..
    } = mb;
    if let Some(q) = pr.quad([(a0, 0.0, 0.0), (a1, 0.0, 0.0), (a1, md, 0.0), (a0, md, 0.0)]) {
        fill(img, &q, bgr(58.0, 62.0, 66.0))?;
    }
    let beam = 0.12;
    let ochre = bgr(70.0, 140.0, 175.0);
    for q in [
        [
            (a0, 0.0, 0.0),
            (a1, 0.0, 0.0),
            (a1, beam, 0.0),
            (a0, beam, 0.0),
        ],
        [
            (a0, md - beam, 0.0),
            (a1, md - beam, 0.0),
            (a1, md, 0.0),
            (a0, md, 0.0),
        ],
        [
            (a0, 0.0, 0.0),
            (a0 + beam, 0.0, 0.0),
            (a0 + beam, md, 0.0),
            (a0, md, 0.0),
        ],
        [
            (a1 - beam, 0.0, 0.0),
            (a1, 0.0, 0.0),
            (a1, md, 0.0),
            (a1 - beam, md, 0.0),
        ],
    ] {
        if let Some(q) = pr.quad(q) {
            fill(img, &q, ochre)?;
        }
    }
    Ok(())
}

/// Valve handles: dark discs on the plate, clutter that is neither an
/// edge nor a label. Their radius is the projected 0.12 m.
fn draw_valves(img: &mut Mat, pr: &Projector) -> Result<()> {
    for (a, b) in [(-0.8, 1.6), (0.0, 1.9), (0.8, 1.6)] {
        if let Some(c) = pr.px(a, b, 0.0) {
            let r = pr.px(a + 0.12, b, 0.0).map_or(4.0, |e| (e.x - c.x).abs());
            imgproc::circle(
                img,
                ipt(c),
                r.max(2.0) as i32,
                bgr(30.0, 32.0, 34.0),
                -1,
                imgproc::LINE_AA,
                0,
            )?;
        }
    }
    Ok(())
}

/// Width and height, px, of the label texture warped onto the plate.
const LABEL_TEXTURE: (i32, i32) = (360, 140);

/// A yellow plate 0.9 m x 0.35 m in front of the valves, with `text` on
/// it: drawn flat as a texture, then warped into the frame, so the text is
/// foreshortened as a real label would be. Returns the plate's box
/// `[x, y, w, h]` clipped to the frame, or None when a corner does not
/// project or the box lies outside the frame.
fn draw_label(
    img: &mut Mat,
    pr: &Projector,
    text: &str,
    w: i32,
    h: i32,
) -> Result<Option<[i32; 4]>> {
    let (la0, la1, lb0, lb1) = (-0.45, 0.45, 0.55, 0.9);
    let corners = [(la0, lb1), (la1, lb1), (la1, lb0), (la0, lb0)];
    let pts: Option<Vec<P>> = corners.iter().map(|(a, b)| pr.px(*a, *b, 0.0)).collect();
    let Some(pts) = pts else {
        return Ok(None);
    };
    let plate = label_texture(text)?;
    warp_plate(img, &plate, &pts, w, h)?;
    Ok(bounding_box(&pts, w as f64, h as f64)
        .1
        .map(|(cx0, cy0, cx1, cy1)| {
            [
                cx0 as i32,
                cy0 as i32,
                (cx1 - cx0) as i32,
                (cy1 - cy0) as i32,
            ]
        }))
}

/// The flat label: dark text on yellow, `LABEL_TEXTURE` px.
fn label_texture(text: &str) -> Result<Mat> {
    let (pw, ph) = LABEL_TEXTURE;
    let mut plate =
        Mat::new_rows_cols_with_default(ph, pw, core::CV_8UC3, bgr(20.0, 190.0, 230.0))?;
    imgproc::put_text(
        &mut plate,
        text,
        Point::new(22, 100),
        imgproc::FONT_HERSHEY_SIMPLEX,
        2.6,
        bgr(15.0, 15.0, 15.0),
        9,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(plate)
}

/// Warps `plate` (its corners top-left first, clockwise) onto the frame
/// quad `pts` and pastes it there. The paste goes through a mask warped
/// with nearest-neighbour sampling, so the plate's edge is as sharp as the
/// warp and nothing outside the quad changes.
fn warp_plate(img: &mut Mat, plate: &Mat, pts: &[P], w: i32, h: i32) -> Result<()> {
    let (pw, ph) = (plate.cols(), plate.rows());
    let src: Vector<Point2f> = [
        (0.0, 0.0),
        (pw as f32, 0.0),
        (pw as f32, ph as f32),
        (0.0, ph as f32),
    ]
    .iter()
    .map(|(x, y)| Point2f::new(*x, *y))
    .collect();
    let dst: Vector<Point2f> = pts
        .iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect();
    let hmat = imgproc::get_perspective_transform_def(&src, &dst)?;
    let mut warped = Mat::default();
    imgproc::warp_perspective(
        plate,
        &mut warped,
        &hmat,
        Size::new(w, h),
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let white = Mat::new_rows_cols_with_default(ph, pw, core::CV_8UC1, Scalar::all(255.0))?;
    let mut mask = Mat::default();
    imgproc::warp_perspective(
        &white,
        &mut mask,
        &hmat,
        Size::new(w, h),
        imgproc::INTER_NEAREST,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    warped.copy_to_masked(img, &mask)?;
    Ok(())
}

/// Lights the painted frame with the [`Spotlight`] and adds Gaussian
/// sensor noise (OpenCV's RNG, seeded from `spec.seed`), in float so
/// neither step clips early; the 8-bit result saturates once, at the end.
fn light_and_expose(img: &Mat, spec: &SceneSpec) -> Result<Mat> {
    let (w, h) = (img.cols(), img.rows());
    let gain = Spotlight::new(w, h).gain_map(w, h)?;
    let mut f = Mat::default();
    img.convert_to(&mut f, core::CV_32FC3, 1.0, 0.0)?;
    let mut lit = Mat::default();
    core::multiply_def(&f, &gain, &mut lit)?;
    if spec.noise > 0.0 {
        let mut noise = Mat::new_rows_cols_with_default(h, w, core::CV_32FC3, Scalar::all(0.0))?;
        core::set_rng_seed(spec.seed as i32)?;
        core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(spec.noise))?;
        let mut noisy = Mat::default();
        core::add_def(&lit, &noise, &mut noisy)?;
        lit = noisy;
    }
    let mut out = Mat::default();
    lit.convert_to(&mut out, core::CV_8UC3, 1.0, 0.0)?;
    Ok(out)
}

/// White overlay text burned into the top and bottom of the frame, as a
/// ROV's video overlay is: drawn after lighting and noise, so it stays
/// pure white like the real one.
fn draw_overlay(out: &mut Mat, text: &str, k: f64, h: i32) -> Result<()> {
    let scale = 0.8 * k;
    let th = ((2.0 * k).round() as i32).max(1);
    for (line, y) in [
        (text, (38.0 * k) as i32),
        ("2026-12-14 04:12:09", h - (24.0 * k) as i32),
    ] {
        imgproc::put_text(
            out,
            line,
            Point::new((20.0 * k) as i32, y),
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            Scalar::all(255.0),
            th,
            imgproc::LINE_AA,
            false,
        )?;
    }
    Ok(())
}

/// The truth of the frame: the facing top edge's ends in pixels (NaN where
/// one does not project), and the structure counts as visible when either
/// end or the midpoint lies in the frame.
fn scene_truth(
    spec: &SceneSpec,
    pr: &Projector,
    mb: ModuleBox,
    labels: Vec<[i32; 4]>,
) -> SceneTruth {
    let (w, h) = (spec.width as f64, spec.height as f64);
    let e0 = pr.px(mb.a0, 0.0, 0.0).unwrap_or(P::new(f64::NAN, f64::NAN));
    let e1 = pr.px(mb.a1, 0.0, 0.0).unwrap_or(P::new(f64::NAN, f64::NAN));
    let inside = |p: P| p.x >= 0.0 && p.x < w && p.y >= 0.0 && p.y < h;
    SceneTruth {
        psi_deg: spec.psi_deg,
        lateral_m: spec.lateral_m,
        structure_visible: inside(e0) || inside(e1) || inside(e0.midpoint(e1)),
        labels,
        top_edge: [[e0.x, e0.y], [e1.x, e1.y]],
        hfov_deg: spec.hfov_deg,
        tilt_deg: spec.tilt_deg,
        width: spec.width,
        height: spec.height,
    }
}

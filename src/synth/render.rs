//! A small ray caster for subsea-module scenes with known pose.
//!
//! Module frame: `a` along the facing side (to the right when square on),
//! `b` into the module, `c` up from the top surface; the module spans
//! a in [-W/2, W/2], b in [0, D], c in [-H, 0] and stands on the seabed.
//! Vehicle frame: (right, forward, up), camera at its origin, as in
//! `geometry::Camera`.

use super::noise::{fbm, value_noise, Rng};
use crate::geometry::{bounding_box, Camera, Point};
use anyhow::Result;
use opencv::core::{self, Mat, Point as CvPoint, Scalar, Size, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;
use serde::Serialize;

pub type Rgb = [f64; 3]; // stored B, G, R like OpenCV, albedo in 0..1

/// Grey value of a label's text.
const LABEL_INK_GREY: f64 = 18.0;

/// A label whose text stands fewer grey levels above its plate than this
/// (see [`text_contrast`]) is not visible: it goes into `faint_labels`.
/// The ground truth holds visible labels only; in view alone was too loose: a
/// plate beyond the spotlight, deep in the haze, was a label to find. On
/// the tuning sets (1038 labels in view) the tool found 0 of 27 below 4
/// levels, 29 of 123 at 4-6, 11 of 31 at 6-8, 88 of 110 at 8-12 and 99%
/// above 24; by eye, under the rendered noise, blur and codec, text at
/// 4-6 levels is at best a shape, at 7 a dim but legible word.
pub const VISIBLE_TEXT_CONTRAST: f64 = 6.0;

/// Text strokes at least this wide (px, in the rendered frame) keep their
/// contrast through blur and codec; a narrower stroke keeps its share of
/// it (plates with a wide margin and a thin face carry text of a pixel's
/// stroke when far).
pub const FULL_STROKE_PX: f64 = 2.0;

/// How a label plate looks, drawn by `synth` from the plate's own stream
/// (see `synth::random_labels`): colour, font, margin and wear.
#[derive(Clone, Debug)]
pub struct PlateLook {
    /// Plate colour, BGR albedo.
    pub background: Rgb,
    /// Hershey face (`imgproc::FONT_HERSHEY_*`).
    pub font: i32,
    /// Stroke thickness per unit of font scale.
    pub weight: f64,
    /// Share of the plate left free of text in its tighter direction
    /// (0.1-0.4): the margin around the text.
    pub margin: f64,
    /// Share of the plate under dust patches (0: clean).
    pub dust: f64,
    /// Thin scratches across the plate.
    pub scratches: usize,
    /// How far the text fades towards the plate's right end (0: not at
    /// all, 1: to the plate's colour).
    pub fade: f64,
    pub seed: u64,
}

impl PlateLook {
    /// A clean plate of `background` in the renderer's first font.
    pub fn plain(background: Rgb) -> PlateLook {
        PlateLook {
            background,
            font: imgproc::FONT_HERSHEY_SIMPLEX,
            weight: 2.6,
            margin: 0.2,
            dust: 0.0,
            scratches: 0,
            fade: 0.0,
            seed: 0,
        }
    }
}

/// Dust on plates: the top plate's sediment colour (BGR albedo).
const DUST: Rgb = [0.42, 0.55, 0.58];

/// A text plate lying on the top surface, turned about the vertical by
/// `yaw` (rad, counter-clockwise seen from above).
#[derive(Clone)]
pub struct LabelPlate {
    /// Centre (a, b) on the top surface, m.
    pub centre: [f64; 2],
    /// Half the plate's length (along its text) and width, m.
    pub half: [f64; 2],
    pub yaw: f64,
    pub text: String,
    /// The plate's colour and its ink's at the plate's centre (albedo, BGR),
    /// for the truth's text contrast.
    pub background: Rgb,
    pub ink: Rgb,
    /// The text's stroke width, m.
    pub stroke_m: f64,
    /// BGR texture; row 0 is the plate's far edge (+half[1]).
    pub texture: Vec<[u8; 3]>,
    pub tex_w: usize,
    pub tex_h: usize,
}

impl LabelPlate {
    /// A level plate spanning a in [a0, a1], b in [b0, b1].
    pub fn new(a0: f64, a1: f64, b0: f64, b1: f64, text: &str, background: Rgb) -> Result<Self> {
        LabelPlate::turned(
            [0.5 * (a0 + a1), 0.5 * (b0 + b1)],
            [a1 - a0, b1 - b0],
            0.0,
            text,
            &PlateLook::plain(background),
        )
    }

    /// A plate of `size` (length, width; m) at `centre`, turned by `yaw`.
    pub fn turned(
        centre: [f64; 2],
        size: [f64; 2],
        yaw: f64,
        text: &str,
        look: &PlateLook,
    ) -> Result<Self> {
        let (tw, th) = ((size[0] * 400.0) as i32, (size[1] * 400.0) as i32);
        let (tw, th) = (tw.max(8), th.max(8));
        let background = look.background;
        let font = look.font;
        let mut base = 0;
        let probe = imgproc::get_text_size(text, font, 1.0, 2, &mut base)?;
        let free = 1.0 - look.margin;
        let font_scale = (free * tw as f64 / probe.width as f64)
            .min(0.8 * free * th as f64 / (probe.height + base) as f64);
        let thick = ((font_scale * look.weight).round() as i32).max(1);
        let size_px = imgproc::get_text_size(text, font, font_scale, thick, &mut base)?;
        let org = CvPoint::new((tw - size_px.width) / 2, (th + size_px.height) / 2);
        // The text on its own layer (255 = ink), faded and dusted below.
        let mut layer = Mat::new_rows_cols_with_default(th, tw, core::CV_8UC1, Scalar::all(0.0))?;
        imgproc::put_text(
            &mut layer,
            text,
            org,
            font,
            font_scale,
            Scalar::all(255.0),
            thick,
            imgproc::LINE_AA,
            false,
        )?;
        let ink_albedo = LABEL_INK_GREY / 255.0;
        let fade_at = |x: f64| look.fade * (x / tw as f64);
        let mut texture = Vec::with_capacity((tw * th) as usize);
        let mut rng = Rng::new(look.seed ^ 0x5C2A);
        let scratches: Vec<(f64, f64, f64, f64, f64)> = (0..look.scratches)
            .map(|_| {
                let (x0, y0) = (rng.range(0.0, tw as f64), rng.range(0.0, th as f64));
                let ang = rng.range(0.0, std::f64::consts::PI);
                let len = rng.range(0.2, 0.7) * tw as f64;
                let shade = if rng.unit() < 0.5 { 0.75 } else { 1.15 };
                (x0, y0, ang, len, shade)
            })
            .collect();
        for y in 0..th {
            let row = layer.at_row::<u8>(y)?;
            for (x, k) in row.iter().enumerate() {
                let (xf, yf) = (x as f64, y as f64);
                let ink = mix([ink_albedo; 3], background, fade_at(xf));
                let mut col = mix(background, ink, *k as f64 / 255.0);
                for &(x0, y0, ang, len, shade) in &scratches {
                    let (dx, dy) = (xf - x0, yf - y0);
                    let along = dx * ang.cos() + dy * ang.sin();
                    let across = -dx * ang.sin() + dy * ang.cos();
                    if along.abs() < 0.5 * len && across.abs() < 1.0 {
                        col = scale(col, shade);
                    }
                }
                if look.dust > 0.0 {
                    let n = fbm(xf / 60.0, yf / 60.0, look.seed ^ 0xD057);
                    if n < look.dust {
                        let k = ((look.dust - n) * 5.0).min(0.85);
                        col = mix(col, DUST, k);
                    }
                }
                texture.push(col.map(|c| (c * 255.0).clamp(0.0, 255.0) as u8));
            }
        }
        Ok(LabelPlate {
            centre,
            half: [0.5 * size[0], 0.5 * size[1]],
            yaw,
            text: text.to_string(),
            background,
            ink: mix([ink_albedo; 3], background, fade_at(0.5 * tw as f64)),
            stroke_m: thick as f64 / 400.0,
            tex_w: tw as usize,
            tex_h: th as usize,
            texture,
        })
    }

    /// The plate's four corners on the top surface (a, b).
    pub fn corners(&self) -> [(f64, f64); 4] {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let [hu, hv] = self.half;
        [(-hu, -hv), (hu, -hv), (hu, hv), (-hu, hv)].map(|(u, v)| {
            (
                self.centre[0] + u * c - v * s,
                self.centre[1] + u * s + v * c,
            )
        })
    }

    fn sample(&self, a: f64, b: f64) -> Option<Rgb> {
        let (da, db) = (a - self.centre[0], b - self.centre[1]);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        let (u, v) = (da * c + db * s, -da * s + db * c);
        let [hu, hv] = self.half;
        if u.abs() > hu || v.abs() > hv {
            return None;
        }
        let x = ((u + hu) / (2.0 * hu) * (self.tex_w - 1) as f64) as usize;
        let y = ((hv - v) / (2.0 * hv) * (self.tex_h - 1) as f64) as usize;
        let p = self.texture[y.min(self.tex_h - 1) * self.tex_w + x.min(self.tex_w - 1)];
        Some([
            p[0] as f64 / 255.0,
            p[1] as f64 / 255.0,
            p[2] as f64 / 255.0,
        ])
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    Front,
    Back,
    Left,
    Right,
}

/// A dark rectangle (pipe, bracket, panel) on a side face, in face
/// coordinates: `u` horizontal along the face, `v` = c (height, <= 0).
#[derive(Clone, Copy, Debug)]
pub struct Clutter {
    pub face: Face,
    pub u0: f64,
    pub u1: f64,
    pub v0: f64,
    pub v1: f64,
    pub colour: Rgb,
}

/// A bar on the top plate: from (a0, b0) to (a1, b1), module frame, m.
#[derive(Clone, Copy, Debug)]
pub struct TopBar {
    pub from: [f64; 2],
    pub to: [f64; 2],
    pub half_width: f64,
    pub colour: Rgb,
}

impl TopBar {
    /// Whether top-plate point (a, b) lies on the bar.
    fn covers(&self, a: f64, b: f64) -> bool {
        let (dx, dy) = (self.to[0] - self.from[0], self.to[1] - self.from[1]);
        let len2 = (dx * dx + dy * dy).max(1e-12);
        let t = (((a - self.from[0]) * dx + (b - self.from[1]) * dy) / len2).clamp(0.0, 1.0);
        let (ex, ey) = (a - self.from[0] - t * dx, b - self.from[1] - t * dy);
        ex * ex + ey * ey < self.half_width * self.half_width
    }
}

#[derive(Clone)]
pub struct Module {
    /// Along the facing side, depth, height (m).
    pub size: [f64; 3],
    pub beam_width: f64,
    pub beam_colour: Rgb,
    pub plate_colour: Rgb,
    pub face_colour: Rgb,
    pub valves: Vec<(f64, f64, f64)>,
    pub labels: Vec<LabelPlate>,
    pub clutter: Vec<Clutter>,
    /// Straight bars lying on the top plate (pipes, cable trays, hatch
    /// seams): level lines in a view over the plate that are no edge.
    pub top_bars: Vec<TopBar>,
    /// 0..1: how much of the top plate is under sediment.
    pub sediment: f64,
    pub seed: u64,
}

#[derive(Clone, Debug)]
pub struct Environment {
    pub seabed_colour: Rgb,
    /// Per-channel attenuation, 1/m (B, G, R).
    pub attenuation: Rgb,
    /// Colour that scattered light tends to with range (B, G, R, 0..1).
    pub backscatter: Rgb,
    pub light_power: f64,
    pub cone_deg: f64,
    pub ambient: f64,
    pub exposure: f64,
    pub snow: usize,
    pub noise_sigma: f64,
    pub blur_sigma: f64,
    pub overlay: Option<[String; 2]>,
    /// Straight debris on the seabed (pipes, cables): lines that are not the module.
    pub debris: Vec<(f64, f64, f64, f64, f64)>,
    /// A textured seabed (sand grain, ripples, stones; [`super::seabed`])
    /// under the module, or None for the plain mottled one.
    pub ground: Option<Box<super::seabed::Seabed>>,
    pub seed: u64,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct Pose {
    /// Heading minus the heading square to the module's front side, deg.
    pub psi_deg: f64,
    /// The front top edge's midpoint along the starboard axis, m.
    pub lateral_m: f64,
    /// The same midpoint's distance ahead, m.
    pub standoff_m: f64,
    /// Camera height above the top surface, m.
    pub camera_height_m: f64,
}

/// A label plate in the truth: its whole plate's box `[x, y, w, h]`
/// (the projected corners' bounding box, clipped to the frame) and text.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthLabel {
    pub bbox: [i32; 4],
    pub text: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Truth {
    pub psi_deg: f64,
    pub lateral_m: f64,
    pub structure_visible: bool,
    pub labels: Vec<TruthLabel>,
    /// Labels in the frame whose text is too faint to see (below
    /// [`VISIBLE_TEXT_CONTRAST`]) or hidden under the overlay text (see
    /// [`HIDDEN_UNDER_OVERLAY`]): scored by `eval` as neither hits nor
    /// misses, and a detection of one is not a false label.
    pub faint_labels: Vec<TruthLabel>,
    /// Plates in the frame by less than half their box (the part in the
    /// frame): neither to find nor, when found, a false label.
    pub cut_labels: Vec<TruthLabel>,
    /// Which side the truth refers to: of the camera-facing sides whose top
    /// edge shows, the one whose edge is closest to the image horizontal (docs/format.md).
    pub side: &'static str,
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    pub width: u32,
    pub height: u32,
    pub camera_height_m: f64,
    pub standoff_m: f64,
}

impl Truth {
    /// A frame with no side, structure or labels in view (open water, the
    /// seabed, or a module frame before its side is found).
    pub fn without_structure(
        camera: &Camera,
        (hfov_deg, tilt_deg): (f64, f64),
        pose: &Pose,
        standoff_m: f64,
    ) -> Truth {
        Truth {
            psi_deg: 0.0,
            lateral_m: 0.0,
            structure_visible: false,
            labels: Vec::new(),
            faint_labels: Vec::new(),
            cut_labels: Vec::new(),
            side: "none",
            hfov_deg,
            tilt_deg,
            width: camera.width as u32,
            height: camera.height as u32,
            camera_height_m: pose.camera_height_m,
            standoff_m,
        }
    }
}

struct Frame {
    along: [f64; 2],
    into: [f64; 2],
    cam: [f64; 3],
    psi: f64,
}

impl Frame {
    fn new(pose: &Pose) -> Self {
        let psi = pose.psi_deg.to_radians();
        let along = [psi.cos(), psi.sin()];
        let into = [-psi.sin(), psi.cos()];
        let m0 = [pose.lateral_m, pose.standoff_m];
        let cam = [
            -(m0[0] * along[0] + m0[1] * along[1]),
            -(m0[0] * into[0] + m0[1] * into[1]),
            pose.camera_height_m,
        ];
        Frame {
            along,
            into,
            cam,
            psi,
        }
    }

    fn dir_to_module(&self, d: [f64; 3]) -> [f64; 3] {
        [
            d[0] * self.along[0] + d[1] * self.along[1],
            d[0] * self.into[0] + d[1] * self.into[1],
            d[2],
        ]
    }

    /// Module point to the vehicle frame.
    fn to_vehicle(&self, p: [f64; 3]) -> [f64; 3] {
        let rel = [p[0] - self.cam[0], p[1] - self.cam[1]];
        // Inverse of dir_to_module (rotation by -psi).
        [
            rel[0] * self.along[0] + rel[1] * self.into[0],
            rel[0] * self.along[1] + rel[1] * self.into[1],
            p[2] - self.cam[2],
        ]
    }
}

enum Hit {
    Module {
        t: f64,
        normal: [f64; 3],
        p: [f64; 3],
    },
    Seabed {
        t: f64,
        p: [f64; 3],
    },
    Water,
}

fn intersect(origin: [f64; 3], d: [f64; 3], module: Option<&Module>, seabed_c: f64) -> Hit {
    let mut best = Hit::Water;
    let mut best_t = f64::INFINITY;
    if d[2] < -1e-9 {
        let t = (seabed_c - origin[2]) / d[2];
        if t > 0.0 {
            best_t = t;
            best = Hit::Seabed {
                t,
                p: [origin[0] + t * d[0], origin[1] + t * d[1], seabed_c],
            };
        }
    }
    if let Some(m) = module {
        let [w, dd, h] = m.size;
        let lo = [-w / 2.0, 0.0, -h];
        let hi = [w / 2.0, dd, 0.0];
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        let mut axis = usize::MAX;
        let mut sign = 0.0;
        for k in 0..3 {
            if d[k].abs() < 1e-12 {
                if origin[k] < lo[k] || origin[k] > hi[k] {
                    return best;
                }
                continue;
            }
            let (mut a, mut b) = ((lo[k] - origin[k]) / d[k], (hi[k] - origin[k]) / d[k]);
            let mut s = -1.0;
            if a > b {
                std::mem::swap(&mut a, &mut b);
                s = 1.0;
            }
            if a > t0 {
                t0 = a;
                axis = k;
                sign = s;
            }
            t1 = t1.min(b);
            if t0 > t1 {
                return best;
            }
        }
        if axis != usize::MAX && t0 > 0.0 && t0 < best_t {
            let mut normal = [0.0; 3];
            normal[axis] = sign;
            let p = [
                origin[0] + t0 * d[0],
                origin[1] + t0 * d[1],
                origin[2] + t0 * d[2],
            ];
            best = Hit::Module { t: t0, normal, p };
        }
    }
    best
}

fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn scale(a: Rgb, k: f64) -> Rgb {
    [a[0] * k, a[1] * k, a[2] * k]
}

fn module_albedo(m: &Module, p: [f64; 3], normal: [f64; 3]) -> Rgb {
    let [w, d, _h] = m.size;
    let (a, b, c) = (p[0], p[1], p[2]);
    if normal[2] > 0.5 {
        for plate in &m.labels {
            if let Some(col) = plate.sample(a, b) {
                return col;
            }
        }
        if let Some(bar) = m.top_bars.iter().find(|t| t.covers(a, b)) {
            return scale(
                bar.colour,
                0.9 + 0.1 * value_noise(a * 8.0, b * 8.0, m.seed ^ 13),
            );
        }
        let bw = m.beam_width;
        if a < -w / 2.0 + bw || a > w / 2.0 - bw || b < bw || b > d - bw {
            let wear = 0.85 + 0.15 * value_noise(a * 6.0, b * 6.0, m.seed ^ 11);
            return scale(m.beam_colour, wear);
        }
        for &(va, vb, r) in &m.valves {
            let dist = ((a - va).powi(2) + (b - vb).powi(2)).sqrt();
            if dist < r {
                return if dist > 0.75 * r {
                    [0.25, 0.25, 0.25]
                } else {
                    [0.08, 0.08, 0.09]
                };
            }
        }
        let grain = 0.8 + 0.4 * fbm(a * 3.0, b * 3.0, m.seed ^ 5);
        let plate = scale(m.plate_colour, grain);
        let silt = fbm(a * 1.3 + 7.0, b * 1.3, m.seed ^ 7);
        if m.sediment > 0.0 && silt < m.sediment {
            let k = ((m.sediment - silt) * 6.0).min(1.0);
            return mix(plate, [0.42, 0.55, 0.58], 0.8 * k);
        }
        return plate;
    }
    let (face, u) = if normal[1] < -0.5 {
        (Face::Front, a)
    } else if normal[1] > 0.5 {
        (Face::Back, a)
    } else if normal[0] < -0.5 {
        (Face::Left, b)
    } else {
        (Face::Right, b)
    };
    for cl in &m.clutter {
        if cl.face == face && u >= cl.u0 && u <= cl.u1 && c >= cl.v0 && c <= cl.v1 {
            return cl.colour;
        }
    }
    // A top rim just under the top edge, then the weathered face.
    if c > -0.08 {
        return scale(m.beam_colour, 0.9);
    }
    scale(
        m.face_colour,
        0.85 + 0.3 * fbm(u * 2.0, c * 2.0, m.seed ^ 3),
    )
}

/// Whether seabed point `p` lies on one of the environment's debris.
fn on_debris(env: &Environment, p: [f64; 3]) -> bool {
    env.debris.iter().any(|&(a0, b0, a1, b1, width)| {
        let (dx, dy) = (a1 - a0, b1 - b0);
        let len2 = dx * dx + dy * dy;
        let t = (((p[0] - a0) * dx + (p[1] - b0) * dy) / len2).clamp(0.0, 1.0);
        let dist = ((p[0] - a0 - t * dx).powi(2) + (p[1] - b0 - t * dy).powi(2)).sqrt();
        dist < width
    })
}

fn seabed_albedo(env: &Environment, p: [f64; 3]) -> Rgb {
    if on_debris(env, p) {
        return [0.2, 0.22, 0.24];
    }
    let n = fbm(p[0] * 0.8, p[1] * 0.8, env.seed ^ 21);
    let fine = value_noise(p[0] * 9.0, p[1] * 9.0, env.seed ^ 23);
    scale(env.seabed_colour, 0.6 + 0.5 * n + 0.15 * fine)
}

/// The unit ray through an image point, in the vehicle frame.
fn unit_ray(camera: &Camera, p: Point) -> [f64; 3] {
    let r = camera.ray(p);
    let n = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    [r[0] / n, r[1] / n, r[2] / n]
}

/// Where a ray meets a surface: range, the ray in the vehicle frame (for
/// the spotlight cone) and in the module frame, and the surface normal.
struct Lighting {
    t: f64,
    dv: [f64; 3],
    dm: [f64; 3],
    normal: [f64; 3],
}

impl Lighting {
    /// Radiance (before exposure) of a surface of this albedo.
    fn radiance(&self, env: &Environment, axis: [f64; 3], albedo: Rgb) -> Rgb {
        let (t, dv, dm, normal) = (self.t, self.dv, self.dm, self.normal);
        let cone = env.cone_deg.to_radians();
        let cos_axis = dv[0] * axis[0] + dv[1] * axis[1] + dv[2] * axis[2];
        // acos(c)^2 ~ 2 (1 - c) near the axis: a Gaussian cone.
        let spot = (-2.0 * (1.0 - cos_axis) / (cone * cone)).exp();
        let lambert = -(normal[0] * dm[0] + normal[1] * dm[1] + normal[2] * dm[2]);
        let light = env.light_power * spot * lambert.max(0.0) / (t * t).max(0.05) + env.ambient;
        let mut col = [0.0; 3];
        for k in 0..3 {
            // Light travels out and back (e^2); backscatter builds over the range.
            let e = (-env.attenuation[k] * t).exp();
            col[k] = albedo[k] * light * e * e + env.backscatter[k] * (1.0 - e);
        }
        col
    }
}

/// A radiance as the 8-bit BGR pixel the sensor records.
fn to_pixel(env: &Environment, col: Rgb) -> [u8; 3] {
    col.map(|c| (c * env.exposure * 255.0).clamp(0.0, 255.0) as u8)
}

/// Grey level (OpenCV's BGR weights) of an 8-bit BGR pixel.
fn grey_of(px: [u8; 3]) -> f64 {
    0.114 * px[0] as f64 + 0.587 * px[1] as f64 + 0.299 * px[2] as f64
}

/// Renders one frame. `module = None` is open water.
///
/// The steps, in order: ray-cast every pixel ([`ray_cast`]), add marine
/// snow in front of the surfaces hit ([`add_marine_snow`]), blur
/// ([`blur_optics`]), add sensor noise ([`add_sensor_noise`]), burn in the
/// overlay text ([`draw_overlay`]), and work out the ground truth. Each
/// step's random draws come from its own seed, but the order of the steps
/// is part of the output (snow is blurred and noised, the overlay is not):
/// a seed gives the same frame, bit for bit.
pub fn render(
    camera: &Camera,
    hfov_deg: f64,
    tilt_deg: f64,
    pose: &Pose,
    module: Option<&Module>,
    env: &Environment,
) -> Result<(Mat, Truth)> {
    let fr = Frame::new(pose);
    let scene = Scene {
        camera,
        fr: &fr,
        module,
        env,
        seabed_c: -module.map_or(3.0, |m| m.size[2]),
        axis: unit_ray(camera, Point::new(camera.cx, camera.cy)),
    };
    let cast = ray_cast(&scene);
    let mut img = cast.to_mat()?;
    add_marine_snow(&mut img, &cast.depth, camera, env)?;
    blur_optics(&mut img, env)?;
    add_sensor_noise(&mut img, env)?;
    draw_overlay(&mut img, env)?;
    let truth = ground_truth(camera, hfov_deg, tilt_deg, pose, &fr, module, env)?;
    Ok((img, truth))
}

/// What every ray of a frame needs: the camera and its pose, the module
/// (None: open water), the water, the seabed's height `seabed_c` (module
/// frame) and the camera's view axis `axis` (vehicle frame), which the
/// spotlight points along.
struct Scene<'a> {
    camera: &'a Camera,
    fr: &'a Frame,
    module: Option<&'a Module>,
    env: &'a Environment,
    seabed_c: f64,
    axis: [f64; 3],
}

impl Scene<'_> {
    /// The pixel at (x, y), sampled at its centre, and the range to the
    /// surface it sees (infinite for open water).
    fn shade(&self, x: i32, y: i32) -> ([u8; 3], f64) {
        let (env, module) = (self.env, self.module);
        let dv = unit_ray(self.camera, Point::new(x as f64 + 0.5, y as f64 + 0.5));
        let dm = self.fr.dir_to_module(dv);
        let (t, albedo, normal) = match intersect(self.fr.cam, dm, module, self.seabed_c) {
            Hit::Module { t, normal, p } => (t, module_albedo(module.unwrap(), p, normal), normal),
            Hit::Seabed { t, p } => match &env.ground {
                Some(g) if !on_debris(env, p) => {
                    // A pixel's footprint on the ground at range t, m.
                    let fp = t / self.camera.f;
                    let (rel, normal, shade) = g.ground_at([p[0], p[1]], dm, fp, env.seed ^ 61);
                    let albedo = std::array::from_fn(|c| env.seabed_colour[c] * rel[c] * shade);
                    (t, albedo, normal)
                }
                _ => (t, seabed_albedo(env, p), [0.0, 0.0, 1.0]),
            },
            Hit::Water => (f64::INFINITY, [0.0; 3], [0.0; 3]),
        };
        let col = if t.is_finite() {
            let lit = Lighting { t, dv, dm, normal };
            lit.radiance(env, self.axis, albedo)
        } else {
            // Open water fades darker upward from the view axis.
            let up = (dv[2] - self.axis[2]).clamp(-1.0, 1.0);
            scale(env.backscatter, 0.95 - 0.35 * up)
        };
        (to_pixel(env, col), t)
    }

    /// Shades one image row into `row`, and the ranges of the surfaces hit
    /// into `row_depth` (left as they are where a ray meets only water).
    fn shade_row(&self, y: i32, row: &mut [[u8; 3]], row_depth: &mut [f64]) {
        for (x, (px, d)) in row.iter_mut().zip(row_depth.iter_mut()).enumerate() {
            let (pixel, t) = self.shade(x as i32, y);
            *px = pixel;
            if t.is_finite() {
                *d = t;
            }
        }
    }
}

/// The ray-cast frame, row-major: BGR pixels and the range each pixel's
/// ray travelled (infinite for open water), which decides whether a snow
/// particle is in front of the scene.
struct RayCast {
    w: i32,
    h: i32,
    pixels: Vec<[u8; 3]>,
    depth: Vec<f64>,
}

impl RayCast {
    fn to_mat(&self) -> Result<Mat> {
        let (w, h) = (self.w, self.h);
        let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0))?;
        for y in 0..h {
            let row = img.at_row_mut::<Vec3b>(y)?;
            for (dst, src) in row
                .iter_mut()
                .zip(&self.pixels[(y * w) as usize..((y + 1) * w) as usize])
            {
                *dst = Vec3b::from(*src);
            }
        }
        Ok(img)
    }
}

/// Ray-casts every pixel. Rows are independent: they are split in bands
/// over up to 8 threads; each pixel depends on its position alone, so the
/// result does not depend on the number of threads.
fn ray_cast(scene: &Scene) -> RayCast {
    let (w, h) = (scene.camera.width as i32, scene.camera.height as i32);
    let mut pixels = vec![[0u8; 3]; (w * h) as usize];
    let mut depth = vec![f64::INFINITY; (w * h) as usize];
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let rows_per = (h as usize).div_ceil(workers);
    std::thread::scope(|scope| {
        for (k, (pix, dep)) in pixels
            .chunks_mut(rows_per * w as usize)
            .zip(depth.chunks_mut(rows_per * w as usize))
            .enumerate()
        {
            scope.spawn(move || {
                for (j, (row, row_depth)) in pix
                    .chunks_mut(w as usize)
                    .zip(dep.chunks_mut(w as usize))
                    .enumerate()
                {
                    scene.shade_row((k * rows_per + j) as i32, row, row_depth);
                }
            });
        }
    });
    RayCast {
        w,
        h,
        pixels,
        depth,
    }
}

/// Marine snow: `env.snow` lit particles between 0.3 and 3 m from the
/// camera, drawn only where they are nearer than the surface behind them
/// (`depth`), brighter the nearer they are (the lamp is at the camera).
/// Draws from its own RNG, seeded from `env.seed`: x, y and range for
/// every particle, then its size only for a particle not hidden.
pub(super) fn add_marine_snow(
    img: &mut Mat,
    depth: &[f64],
    camera: &Camera,
    env: &Environment,
) -> Result<()> {
    let (w, h) = (img.cols(), img.rows());
    let mut rng = Rng::new(env.seed ^ 0xABCD);
    for _ in 0..env.snow {
        let (x, y) = (rng.range(0.0, w as f64), rng.range(0.0, h as f64));
        let dist = rng.range(0.3, 3.0);
        if dist
            >= depth[(y as i32).clamp(0, h - 1) as usize * w as usize
                + (x as i32).clamp(0, w - 1) as usize]
        {
            continue;
        }
        let radius = (rng.range(0.0006, 0.0025) * camera.f / dist).clamp(1.0, 6.0);
        let b = (env.light_power * 0.02 / (dist * dist)).min(0.9) * env.exposure * 255.0;
        let c = Scalar::new(b * 0.9, b, b * 0.95, 0.0);
        add_particle(img, CvPoint::new(x as i32, y as i32), radius, c)?;
    }
    Ok(())
}

/// Adds one soft disc of light to `img`: particles are faint and lit
/// from the camera, so they add light rather than paint over. The disc is
/// drawn on a black patch the size of its box and added (saturating) to
/// the frame there; a disc wholly outside the frame adds nothing.
fn add_particle(img: &mut Mat, centre: CvPoint, radius: f64, colour: Scalar) -> Result<()> {
    let (w, h) = (img.cols(), img.rows());
    let r = radius.ceil() as i32;
    let roi_rect = core::Rect::new(
        (centre.x - r).max(0),
        (centre.y - r).max(0),
        2 * r + 1,
        2 * r + 1,
    ) & core::Rect::new(0, 0, w, h);
    if roi_rect.width <= 0 || roi_rect.height <= 0 {
        return Ok(());
    }
    let mut dot = Mat::new_rows_cols_with_default(
        roi_rect.height,
        roi_rect.width,
        core::CV_8UC3,
        Scalar::all(0.0),
    )?;
    imgproc::circle(
        &mut dot,
        CvPoint::new(centre.x - roi_rect.x, centre.y - roi_rect.y),
        radius as i32,
        colour,
        -1,
        imgproc::LINE_AA,
        0,
    )?;
    let mut roi = Mat::roi_mut(img, roi_rect)?;
    let mut sum = Mat::default();
    core::add_def(&roi, &dot, &mut sum)?;
    sum.copy_to(&mut roi)?;
    Ok(())
}

/// The lens and the water's forward scatter: a Gaussian blur of
/// `env.blur_sigma` px (none below 0.05 px, where it would round away).
pub(super) fn blur_optics(img: &mut Mat, env: &Environment) -> Result<()> {
    if env.blur_sigma > 0.05 {
        let mut b = Mat::default();
        imgproc::gaussian_blur(
            img,
            &mut b,
            Size::new(0, 0),
            env.blur_sigma,
            0.0,
            core::BORDER_REFLECT,
        )?;
        *img = b;
    }
    Ok(())
}

/// Gaussian sensor noise of `env.noise_sigma` grey levels from OpenCV's
/// RNG, seeded from `env.seed`. It is added in 16-bit signed so that
/// negative noise darkens instead of wrapping; the sum saturates to 8 bits.
pub(super) fn add_sensor_noise(img: &mut Mat, env: &Environment) -> Result<()> {
    if env.noise_sigma > 0.0 {
        let (w, h) = (img.cols(), img.rows());
        let mut noise = Mat::new_rows_cols_with_default(h, w, core::CV_16SC3, Scalar::all(0.0))?;
        core::set_rng_seed((env.seed & 0x7fff_ffff) as i32)?;
        core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(env.noise_sigma))?;
        let mut wide = Mat::default();
        img.convert_to(&mut wide, core::CV_16SC3, 1.0, 0.0)?;
        let mut sum = Mat::default();
        core::add_def(&wide, &noise, &mut sum)?;
        sum.convert_to(img, core::CV_8UC3, 1.0, 0.0)?;
    }
    Ok(())
}

/// The overlay text burned in last, as a ROV's video overlay is: it is
/// not blurred or noised. The same lines ([`overlay_lines`]) give the
/// boxes that hide labels in the truth.
pub(super) fn draw_overlay(img: &mut Mat, env: &Environment) -> Result<()> {
    for line in overlay_lines(env, img.rows())? {
        imgproc::put_text(
            img,
            &line.text,
            line.origin,
            imgproc::FONT_HERSHEY_SIMPLEX,
            line.scale,
            Scalar::all(250.0),
            line.thickness,
            imgproc::LINE_AA,
            false,
        )?;
    }
    Ok(())
}

/// One line of the white overlay text burned into the frame.
struct OverlayLine {
    text: String,
    origin: CvPoint,
    scale: f64,
    thickness: i32,
    /// The text's box, descenders included.
    rect: core::Rect,
}

fn overlay_lines(env: &Environment, h: i32) -> Result<Vec<OverlayLine>> {
    let Some([top, bottom]) = &env.overlay else {
        return Ok(Vec::new());
    };
    let k = h as f64 / 720.0;
    let thickness = ((2.0 * k).round() as i32).max(1);
    let scale = 0.75 * k;
    let mut lines = Vec::new();
    for (text, y) in [(top, 36.0 * k), (bottom, h as f64 - 22.0 * k)] {
        let origin = CvPoint::new((18.0 * k) as i32, y as i32);
        let mut baseline = 0;
        let size = imgproc::get_text_size(
            text,
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            thickness,
            &mut baseline,
        )?;
        let rect = core::Rect::new(
            origin.x,
            origin.y - size.height - thickness,
            size.width,
            size.height + baseline + 2 * thickness,
        );
        lines.push(OverlayLine {
            text: text.clone(),
            origin,
            scale,
            thickness,
            rect,
        });
    }
    Ok(lines)
}

/// A label at least this much of whose box lies under the overlay text's
/// boxes is hidden: its text cannot be read between the overlay's.
pub const HIDDEN_UNDER_OVERLAY: f64 = 0.5;

/// Grey levels between a label's plate and its black text at the plate's
/// centre, as rendered before noise, blur and the codec: light fall-off,
/// attenuation, backscatter and exposure (both ends clip) all shrink it.
fn text_contrast(camera: &Camera, fr: &Frame, env: &Environment, plate: &LabelPlate) -> f64 {
    let centre = [plate.centre[0], plate.centre[1], 0.0];
    let Some(pixel) = project(camera, fr, centre) else {
        return 0.0;
    };
    let rel = [
        centre[0] - fr.cam[0],
        centre[1] - fr.cam[1],
        centre[2] - fr.cam[2],
    ];
    let t = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
    let lit = Lighting {
        t,
        dv: unit_ray(camera, pixel),
        dm: rel.map(|c| c / t),
        normal: [0.0, 0.0, 1.0],
    };
    let axis = unit_ray(camera, Point::new(camera.cx, camera.cy));
    // The plate's colour, and its text's at the centre (faded text is lighter).
    let shade = |albedo: Rgb| grey_of(to_pixel(env, lit.radiance(env, axis, albedo)));
    // A stroke narrower than the optics' blur keeps only part of its
    // contrast.
    let stroke_px = plate.stroke_m * camera.f / t;
    (shade(plate.background) - shade(plate.ink)) * (stroke_px / FULL_STROKE_PX).min(1.0)
}

fn project(camera: &Camera, fr: &Frame, p: [f64; 3]) -> Option<Point> {
    camera.project(fr.to_vehicle(p))
}

/// The frame's truth: the reference side ([`reference_side`]) and the
/// label boxes, split into visible, faint and cut ([`label_truth`]).
fn ground_truth(
    camera: &Camera,
    hfov_deg: f64,
    tilt_deg: f64,
    pose: &Pose,
    fr: &Frame,
    module: Option<&Module>,
    env: &Environment,
) -> Result<Truth> {
    let mut truth = Truth::without_structure(camera, (hfov_deg, tilt_deg), pose, pose.standoff_m);
    let Some(m) = module else { return Ok(truth) };
    let overlay = overlay_lines(env, camera.height as i32)?;
    if let Some(side) = reference_side(camera, fr, m) {
        truth.psi_deg = side.psi.to_degrees();
        truth.lateral_m = side.lateral;
        truth.structure_visible = true;
        truth.side = side.name;
    }
    for plate in &m.labels {
        if let Some((bbox, seen)) = label_truth(camera, fr, env, &overlay, plate) {
            let label = TruthLabel {
                bbox,
                text: plate.text.clone(),
            };
            match seen {
                PlateSeen::Visible => truth.labels.push(label),
                PlateSeen::Faint => truth.faint_labels.push(label),
                PlateSeen::Cut => truth.cut_labels.push(label),
            }
        }
    }
    Ok(truth)
}

/// One side of the module as a candidate reference: its name, the
/// heading relative to square on to it (rad), the lateral offset of its
/// top edge's midpoint (m), and how far its top edge in the image is from
/// the horizontal (rad, 0..pi/2).
#[derive(Clone, Copy, Debug)]
struct SideView {
    name: &'static str,
    psi: f64,
    lateral: f64,
    tilt: f64,
}

/// docs/format.md: the reference is, of the camera-facing sides whose top edge
/// shows (at least a tenth of the frame width of it inside the frame),
/// the one whose edge is closest to the image horizontal, and psi is
/// relative to that side. On a tie the first side in the order front,
/// right, back, left wins.
fn reference_side(camera: &Camera, fr: &Frame, m: &Module) -> Option<SideView> {
    let [w, d, _] = m.size;
    let side = |name, normal, e0, e1| SideEdge {
        name,
        normal,
        e0,
        e1,
    };
    let sides = [
        side("front", [0.0, -1.0], [-w / 2.0, 0.0], [w / 2.0, 0.0]),
        side("right", [1.0, 0.0], [w / 2.0, 0.0], [w / 2.0, d]),
        side("back", [0.0, 1.0], [w / 2.0, d], [-w / 2.0, d]),
        side("left", [-1.0, 0.0], [-w / 2.0, d], [-w / 2.0, 0.0]),
    ];
    let mut best: Option<SideView> = None;
    for edge in &sides {
        let Some(view) = side_view(camera, fr, edge) else {
            continue;
        };
        if best.is_none_or(|bst| view.tilt < bst.tilt) {
            best = Some(view);
        }
    }
    best
}

/// A side of the module: its name, outward normal and top edge's ends,
/// all in the module frame (a, b).
struct SideEdge {
    name: &'static str,
    normal: [f64; 2],
    e0: [f64; 2],
    e1: [f64; 2],
}

/// A side as seen from the camera, or None when it faces away or too
/// little of its top edge is in the frame.
fn side_view(camera: &Camera, fr: &Frame, side: &SideEdge) -> Option<SideView> {
    let SideEdge {
        name,
        normal: n,
        e0,
        e1,
    } = *side;
    let mid = [(e0[0] + e1[0]) / 2.0, (e0[1] + e1[1]) / 2.0];
    let to_cam = [fr.cam[0] - mid[0], fr.cam[1] - mid[1]];
    if n[0] * to_cam[0] + n[1] * to_cam[1] <= 0.0 {
        return None;
    }
    let a = project(camera, fr, [e0[0], e0[1], 0.0]);
    let b = project(camera, fr, [e1[0], e1[1], 0.0]);
    let px_len = match (a, b) {
        (Some(a), Some(b)) => {
            (a.x - b.x).hypot(a.y - b.y) * edge_inside(camera, fr, e0, e1) as f64 / 41.0
        }
        _ => 0.0,
    };
    if px_len < 0.1 * camera.width {
        return None;
    }
    let forward = [fr.psi.sin(), fr.psi.cos()];
    let right = [fr.psi.cos(), -fr.psi.sin()];
    let heading = forward[0].atan2(forward[1]);
    let square = (-n[0]).atan2(-n[1]);
    let psi = wrap_pi(heading - square);
    let lateral = (mid[0] - fr.cam[0]) * right[0] + (mid[1] - fr.cam[1]) * right[1];
    let (a, b) = (a.unwrap(), b.unwrap());
    let tilt = (b.y - a.y).atan2(b.x - a.x).abs();
    let tilt = tilt.min(std::f64::consts::PI - tilt);
    Some(SideView {
        name,
        psi,
        lateral,
        tilt,
    })
}

/// How many of 41 evenly spaced points along the top edge `e0`-`e1`
/// project inside the frame: the fraction of the edge that shows.
fn edge_inside(camera: &Camera, fr: &Frame, e0: [f64; 2], e1: [f64; 2]) -> usize {
    (0..=40)
        .filter(|i| {
            let t = *i as f64 / 40.0;
            let p = [
                e0[0] + t * (e1[0] - e0[0]),
                e0[1] + t * (e1[1] - e0[1]),
                0.0,
            ];
            project(camera, fr, p).is_some_and(|q| {
                q.x >= 0.0 && q.x < camera.width && q.y >= 0.0 && q.y < camera.height
            })
        })
        .count()
}

/// An angle wrapped to (-pi, pi].
fn wrap_pi(x: f64) -> f64 {
    let mut x = x;
    while x > std::f64::consts::PI {
        x -= std::f64::consts::TAU;
    }
    while x <= -std::f64::consts::PI {
        x += std::f64::consts::TAU;
    }
    x
}

/// How a plate in the frame counts in the truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PlateSeen {
    /// To find: its text stands at least [`VISIBLE_TEXT_CONTRAST`] above
    /// the plate and it is not hidden under the overlay.
    Visible,
    /// Its text too dim to see, or under the overlay.
    Faint,
    /// Less than half its box is in the frame: neither to find nor a false
    /// detection.
    Cut,
}

/// A label plate's box `[x, y, w, h]` in the frame (clipped to it), and
/// how it counts. None when a corner does not project or no part of it is
/// in the frame.
fn label_truth(
    camera: &Camera,
    fr: &Frame,
    env: &Environment,
    overlay: &[OverlayLine],
    plate: &LabelPlate,
) -> Option<([i32; 4], PlateSeen)> {
    let corners = plate.corners();
    let pts: Option<Vec<Point>> = corners
        .iter()
        .map(|(a, b)| project(camera, fr, [*a, *b, 0.0]))
        .collect();
    let ((x0, y0, x1, y1), clipped) = bounding_box(&pts?, camera.width, camera.height);
    let full = (x1 - x0) * (y1 - y0);
    let (cx0, cy0, cx1, cy1) = clipped?;
    let mostly_inside = (cx1 - cx0) * (cy1 - cy0) >= 0.5 * full;
    let bbox = [
        cx0.round() as i32,
        cy0.round() as i32,
        (cx1 - cx0).round() as i32,
        (cy1 - cy0).round() as i32,
    ];
    let contrast = text_contrast(camera, fr, env, plate);
    let box_rect = core::Rect::new(bbox[0], bbox[1], bbox[2], bbox[3]);
    let covered: i32 = overlay.iter().map(|l| (l.rect & box_rect).area()).sum();
    let hidden = covered as f64 >= HIDDEN_UNDER_OVERLAY * box_rect.area() as f64;
    let seen = if !mostly_inside {
        PlateSeen::Cut
    } else if contrast >= VISIBLE_TEXT_CONTRAST && !hidden {
        PlateSeen::Visible
    } else {
        PlateSeen::Faint
    };
    (bbox[2] > 0 && bbox[3] > 0).then_some((bbox, seen))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{pose_from, random_environment, random_module, Scenario};

    /// The first label of a random module at the centre of a 45-degree
    /// camera 2 m above the top, lit by `light` and nothing else.
    fn label_truth(light: f64) -> Truth {
        let module = random_module(&mut Rng::new(7)).unwrap();
        let mut env = random_environment(&mut Rng::new(8), Scenario::LabelCloseup);
        let plate = &module.labels[0];
        env.light_power = light;
        env.ambient = 0.0;
        env.attenuation = [0.0; 3];
        env.backscatter = [0.0; 3];
        env.exposure = 1.0;
        env.overlay = None;
        let [ca, cb] = plate.centre;
        let pose = pose_from(ca, cb - 2.0, 0.0, 2.0);
        let camera = Camera::from_hfov(320, 180, 60.0, 45.0);
        render(&camera, 60.0, 45.0, &pose, Some(&module), &env)
            .unwrap()
            .1
    }

    #[test]
    fn overlay_boxes_hold_every_overlay_pixel() {
        let mut env = random_environment(&mut Rng::new(3), Scenario::RandomWalk);
        env.overlay = Some([
            "ROV2 DEPTH 1234.5m HDG 359".into(),
            "2026-12-16 18:59:59".into(),
        ]);
        for h in [360, 720, 1080] {
            let w = h * 16 / 9;
            let mut img =
                Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).unwrap();
            let lines = overlay_lines(&env, h).unwrap();
            assert_eq!(lines.len(), 2);
            for l in &lines {
                imgproc::put_text(
                    &mut img,
                    &l.text,
                    l.origin,
                    imgproc::FONT_HERSHEY_SIMPLEX,
                    l.scale,
                    Scalar::all(250.0),
                    l.thickness,
                    imgproc::LINE_AA,
                    false,
                )
                .unwrap();
            }
            let mut inked = 0;
            for y in 0..h {
                for (x, v) in img.at_row::<u8>(y).unwrap().iter().enumerate() {
                    if *v > 0 {
                        inked += 1;
                        let p = CvPoint::new(x as i32, y);
                        assert!(lines.iter().any(|l| l.rect.contains(p)), "{h}: {p:?}");
                    }
                }
            }
            assert!(inked > 0);
        }
    }

    #[test]
    fn a_lit_label_is_visible_and_an_unlit_one_faint() {
        let lit = label_truth(8.0);
        assert!(!lit.labels.is_empty(), "{lit:?}");
        let dark = label_truth(0.001);
        assert!(dark.labels.is_empty(), "{dark:?}");
        // The same boxes, only moved to the faint list.
        assert_eq!(dark.faint_labels, lit.labels);
    }
}

//! The `seabed` scenario: a camera flying over bare seabed under its own
//! lamp, with no module in view.
//!
//! Every look is drawn per clip from randomised ranges ([`random_seabed`]):
//! sand colour and grain at three scales, one or two sets of ripples,
//! pebbles and stones with soft shadows, optional straight debris (a
//! stick or a pipe fragment: straight edges that are not a top edge), the
//! camera (tilt, field of view, altitude) and its slow drift and yaw, a
//! lamp with a hot-spot, fall-off and vignetting, a gain from dim to
//! near blown out, per-channel water attenuation, backscatter haze,
//! marine snow and sensor noise. The snow, blur, noise and overlay steps
//! are the module scenes' own (`render.rs`).
//!
//! World frame: x east, y north, z up, the seabed at z = 0. A [`Pose`]
//! here means heading `psi_deg` (deg, clockwise from north), position
//! (`lateral_m`, `standoff_m`) = (x, y) and altitude `camera_height_m`.

use super::noise::{fbm, hash2, value_noise, Rng};
use super::render::{self, Environment, Pose, Rgb, Truth};
use crate::geometry::{Camera, Point};
use anyhow::Result;
use opencv::core::{self, Mat, Scalar, Vec3b};
use opencv::prelude::*;
use std::f64::consts::{PI, TAU};

/// One set of sand ripples: crests across `dir` (unit, world), `wavelength`
/// m apart, `slope` the largest surface slope, `asym` the second harmonic
/// (sharper crests), `warp` how far (in wavelengths) the crests wander,
/// `tone` the albedo difference between crest and trough.
#[derive(Clone, Debug)]
pub struct Ripples {
    pub dir: [f64; 2],
    pub wavelength: f64,
    pub slope: f64,
    pub asym: f64,
    pub warp: f64,
    pub tone: f64,
    pub phase: f64,
}

/// A layer of scattered stones: at most one per `cell` m square, present
/// with probability `density`, radius `radius` (m, min..max), light (shell,
/// pale stone) with probability `light_share`.
#[derive(Clone, Debug)]
pub struct Stones {
    pub cell: f64,
    pub density: f64,
    pub radius: [f64; 2],
    pub light_share: f64,
    pub shadow: f64,
    pub seed: u64,
}

/// A straight piece of debris lying on the seabed, `a` to `b` (world m),
/// `half_width` m; a pipe is shaded round, a stick flat.
#[derive(Clone, Debug)]
pub struct Debris {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub half_width: f64,
    pub colour: Rgb,
    pub pipe: bool,
}

/// Everything a seabed clip looks like, drawn once per clip.
#[derive(Clone, Debug)]
pub struct Seabed {
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    /// Mean sand albedo, B, G, R.
    pub sand: Rgb,
    /// Tint of the broad patches (multiplies `sand` where the patch noise is high).
    pub patch_tint: Rgb,
    /// Frequency of the broad patches, 1/m, and their strength.
    pub patch: (f64, f64),
    /// Grain: (frequency 1/m, amplitude) at three scales, coarse to fine.
    pub grain: [(f64, f64); 3],
    pub ripples: Vec<Ripples>,
    pub stones: Vec<Stones>,
    pub debris: Vec<Debris>,
    /// The hot-spot's place in the image, as fractions of (width, height)
    /// from the centre.
    pub hotspot: [f64; 2],
    /// Lamp beam: Gaussian width (deg) and the extra core at a third of it.
    pub beam_deg: f64,
    pub core: f64,
    /// Downwelling ambient light, relative to the lamp at 1 m.
    pub ambient: f64,
    /// Vignetting: brightness lost at the image corners (0..1).
    pub vignette: f64,
    /// The brightest lit sand, in full scale (over 1: blown out).
    pub target: f64,
    /// Attenuation, 1/m (B, G, R).
    pub attenuation: Rgb,
    /// Far water colour (B, G, R, display 0..1).
    pub water: Rgb,
    /// Lamp backscatter colour (B, G, R) and strength, display units.
    pub haze: Rgb,
    pub haze_strength: f64,
    /// Display gain: scene radiance to full scale, set from `target`.
    pub gain: f64,
}

/// A uniform draw in [lo, hi) on a log scale.
fn log_range(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    rng.range(lo.ln(), hi.ln()).exp()
}

/// The seabed, camera and lamp of a clip. The draws go in a fixed order:
/// camera, sand, grain, ripples, stones, lamp, water; debris comes later
/// ([`place_debris`]), once the path is known.
pub fn random_seabed(rng: &mut Rng) -> Seabed {
    let hfov_deg = rng.range(50.0, 90.0);
    let tilt_deg = rng.range(25.0, 60.0);
    let light = rng.range(0.3, 0.75);
    let sand = [
        light * rng.range(0.62, 0.92),
        light * rng.range(0.88, 1.0),
        light * rng.range(0.95, 1.12),
    ];
    let patch_tint = [
        rng.range(0.7, 1.1),
        rng.range(0.75, 1.05),
        rng.range(0.7, 1.05),
    ];
    let patch = (rng.range(0.2, 1.2), rng.range(0.0, 0.35));
    let grain = [
        (rng.range(3.0, 9.0), rng.range(0.04, 0.16)),
        (rng.range(18.0, 40.0), rng.range(0.05, 0.16)),
        (
            rng.range(80.0, 170.0),
            if rng.unit() < 0.7 {
                rng.range(0.06, 0.2)
            } else {
                0.0
            },
        ),
    ];
    let mut ripples = Vec::new();
    let n_ripples = if rng.unit() < 0.15 {
        0
    } else if rng.unit() < 0.6 {
        1
    } else {
        2
    };
    let mut angle = rng.range(0.0, PI);
    for k in 0..n_ripples {
        if k > 0 {
            angle += rng.range(0.5, 1.6);
        }
        let wavelength = if k == 0 {
            log_range(rng, 0.06, 0.7)
        } else {
            log_range(rng, 0.05, 0.3)
        };
        ripples.push(Ripples {
            dir: [angle.cos(), angle.sin()],
            wavelength,
            slope: rng.range(0.05, 0.45) / (k + 1) as f64,
            asym: rng.range(0.0, 0.45),
            warp: rng.range(0.0, 0.6),
            tone: rng.range(0.0, 0.12),
            phase: rng.range(0.0, TAU),
        });
    }
    let stones = vec![
        Stones {
            cell: rng.range(0.08, 0.16),
            density: rng.range(0.0, 0.5),
            radius: [0.1, 0.28],
            light_share: rng.range(0.0, 0.6),
            shadow: rng.range(0.2, 0.55),
            seed: rng.next_u64(),
        },
        Stones {
            cell: rng.range(0.35, 0.8),
            density: if rng.unit() < 0.75 {
                rng.range(0.03, 0.45)
            } else {
                0.0
            },
            radius: [0.08, 0.25],
            light_share: rng.range(0.0, 0.3),
            shadow: rng.range(0.3, 0.7),
            seed: rng.next_u64(),
        },
    ];
    let hotspot = [rng.range(-0.15, 0.15), rng.range(-0.2, 0.25)];
    let beam_deg = rng.range(9.0, 26.0);
    let core = rng.range(0.0, 1.5);
    let ambient = rng.range(0.0, 0.03);
    let vignette = rng.range(0.15, 0.65);
    // From dim (a fifth of full scale) to near blown out.
    let target = log_range(rng, 0.2, 1.25);
    let green = rng.range(0.03, 0.1);
    let attenuation = [
        green + rng.range(-0.01, 0.06),
        green,
        green + rng.range(0.06, 0.35),
    ];
    let w = rng.range(0.02, 0.13);
    let water = [w, w * rng.range(0.8, 1.3), w * rng.range(0.05, 0.3)];
    let haze = [
        rng.range(0.7, 1.0),
        rng.range(0.75, 1.0),
        rng.range(0.15, 0.45),
    ];
    let haze_strength = rng.range(0.02, 0.3);
    Seabed {
        hfov_deg,
        tilt_deg,
        sand,
        patch_tint,
        patch,
        grain,
        ripples,
        stones,
        debris: Vec::new(),
        hotspot,
        beam_deg,
        core,
        ambient,
        vignette,
        target,
        attenuation,
        water,
        haze,
        haze_strength,
        gain: 1.0,
    }
}

/// The camera path: a start heading and altitude (1 to 4 m), then a slow
/// drift (0.1 to 0.5 m/s at 12 fps, its direction within 70 deg of the
/// heading, wandering), a slow yaw (a random walk, at most 2 deg a frame)
/// and the altitude swaying by up to 0.4 m.
pub fn random_path(rng: &mut Rng, n: usize) -> Vec<Pose> {
    let mut psi = rng.range(0.0, 360.0);
    let alt0 = rng.range(1.0, 4.0);
    let sway = rng.range(0.0, 0.4);
    let sway_period = rng.range(40.0, 160.0);
    let sway_phase = rng.range(0.0, TAU);
    let speed = rng.range(0.1, 0.5) / 12.0;
    let mut drift = rng.range(-70.0, 70.0);
    let mut yaw_rate = rng.range(-1.0, 1.0);
    let (mut x, mut y) = (0.0, 0.0);
    let mut poses = Vec::with_capacity(n);
    for i in 0..n {
        let alt = (alt0 + sway * (TAU * i as f64 / sway_period + sway_phase).sin()).clamp(1.0, 4.0);
        poses.push(Pose {
            psi_deg: psi,
            lateral_m: x,
            standoff_m: y,
            camera_height_m: alt,
        });
        let course = (psi + drift).to_radians();
        x += speed * course.sin();
        y += speed * course.cos();
        yaw_rate = (yaw_rate + 0.15 * rng.normal()).clamp(-2.0, 2.0);
        psi = (psi + yaw_rate).rem_euclid(360.0);
        drift = (drift + 2.0 * rng.normal()).clamp(-70.0, 70.0);
    }
    poses
}

/// Where the view axis meets the seabed from `pose`, world (x, y).
fn view_centre(camera: &Camera, pose: &Pose) -> [f64; 2] {
    let (f, r) = heading_axes(pose.psi_deg);
    let (right, fwd) = camera
        .ground_point(Point::new(camera.cx, camera.cy), pose.camera_height_m)
        .unwrap_or((0.0, pose.camera_height_m));
    [
        pose.lateral_m + right * r[0] + fwd * f[0],
        pose.standoff_m + right * r[1] + fwd * f[1],
    ]
}

/// None, one or two pieces of debris, each near where the view axis meets
/// the seabed at a random frame of the path, so that it comes into view: a
/// stick (thin, flat, brown-grey) or a pipe fragment (thicker, round,
/// grey or rust).
pub fn place_debris(rng: &mut Rng, camera: &Camera, poses: &[Pose]) -> Vec<Debris> {
    let u = rng.unit();
    let n = if u < 0.4 {
        0
    } else if u < 0.8 {
        1
    } else {
        2
    };
    let mut debris = Vec::new();
    for _ in 0..n {
        let i = ((rng.unit() * poses.len() as f64) as usize).min(poses.len().saturating_sub(1));
        let c = poses.get(i).map_or([0.0, 0.0], |p| view_centre(camera, p));
        let c = [c[0] + rng.range(-0.6, 0.6), c[1] + rng.range(-0.6, 0.6)];
        let pipe = rng.unit() < 0.5;
        let (len, half_width) = if pipe {
            (rng.range(0.4, 1.5), rng.range(0.02, 0.06))
        } else {
            (rng.range(0.2, 0.8), rng.range(0.006, 0.02))
        };
        let ang = rng.range(0.0, PI);
        let (dx, dy) = (0.5 * len * ang.cos(), 0.5 * len * ang.sin());
        let colour = if pipe {
            if rng.unit() < 0.5 {
                let g = rng.range(0.25, 0.6);
                [g, g, g * rng.range(0.95, 1.05)]
            } else {
                [
                    rng.range(0.05, 0.12),
                    rng.range(0.15, 0.25),
                    rng.range(0.3, 0.45),
                ]
            }
        } else {
            let g = rng.range(0.1, 0.3);
            [g * 0.7, g * 0.85, g]
        };
        debris.push(Debris {
            a: [c[0] - dx, c[1] - dy],
            b: [c[0] + dx, c[1] + dy],
            half_width,
            colour,
            pipe,
        });
    }
    debris
}

/// Forward and right unit vectors (world x, y) of a heading, deg.
fn heading_axes(psi_deg: f64) -> ([f64; 2], [f64; 2]) {
    let psi = psi_deg.to_radians();
    ([psi.sin(), psi.cos()], [psi.cos(), -psi.sin()])
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn normalise(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn unit_ray(camera: &Camera, p: Point) -> [f64; 3] {
    normalise(camera.ray(p))
}

/// What the seabed is at one world point: albedo, surface normal, and the
/// darkening of shadows there (1: none).
struct Surface {
    albedo: Rgb,
    normal: [f64; 3],
    shade: f64,
}

impl Seabed {
    /// The sand, ripples, stones and debris at world point `p`, seen along
    /// the world ray `d` with a pixel footprint of `fp` m (details finer
    /// than a few pixels fade out rather than alias).
    fn surface(&self, p: [f64; 2], d: [f64; 3], fp: f64, seed: u64) -> Surface {
        let mut k = 1.0;
        for (i, &(freq, amp)) in self.grain.iter().enumerate() {
            if amp > 0.0 {
                let fade = smoothstep(0.5, 1.0, 1.0 / (fp * freq * 2.0));
                if fade > 0.0 {
                    let v = value_noise(p[0] * freq, p[1] * freq, seed ^ (31 + i as u64));
                    k += fade * amp * 2.0 * (v - 0.5);
                }
            }
        }
        let pt = fbm(p[0] * self.patch.0, p[1] * self.patch.0, seed ^ 41);
        let pw = self.patch.1 * smoothstep(0.45, 0.75, pt);
        let mut albedo: Rgb =
            std::array::from_fn(|c| self.sand[c] * k * (1.0 + pw * (self.patch_tint[c] - 1.0)));
        let (mut sx, mut sy) = (0.0, 0.0);
        for (i, r) in self.ripples.iter().enumerate() {
            let fade = smoothstep(2.0, 5.0, r.wavelength / fp);
            if fade <= 0.0 {
                continue;
            }
            let warp =
                r.warp * TAU * (value_noise(p[0] * 0.9, p[1] * 0.9, seed ^ (51 + i as u64)) - 0.5);
            let phi = TAU * (p[0] * r.dir[0] + p[1] * r.dir[1]) / r.wavelength + r.phase + warp;
            let s = fade * r.slope * (phi.cos() + 2.0 * r.asym * (2.0 * phi).cos());
            sx += s * r.dir[0];
            sy += s * r.dir[1];
            let t = 1.0 + fade * r.tone * phi.sin();
            albedo = albedo.map(|a| a * t);
        }
        let mut normal = normalise([-sx, -sy, 1.0]);
        let mut shade = 1.0;
        for layer in &self.stones {
            if layer.density <= 0.0 {
                continue;
            }
            if let Some(stone) = self.stone_at(layer, p, d, fp, albedo) {
                match stone {
                    StoneHit::On(a, n) => {
                        albedo = a;
                        normal = n;
                        shade = 1.0;
                    }
                    StoneHit::Shadow(s) => shade *= s,
                }
            }
        }
        for deb in &self.debris {
            if let Some(hit) = debris_at(deb, p, d, fp, albedo) {
                match hit {
                    StoneHit::On(a, n) => {
                        albedo = a;
                        normal = n;
                        shade = 1.0;
                    }
                    StoneHit::Shadow(s) => shade *= s,
                }
            }
        }
        Surface {
            albedo,
            normal,
            shade,
        }
    }

    /// The ground's look at world point `p` for another scene's seabed
    /// (the module scenes): the albedo relative to the mean sand (so the
    /// scene keeps its own seabed colour), the surface normal and the
    /// shade of stones' shadows.
    pub fn ground_at(&self, p: [f64; 2], d: [f64; 3], fp: f64, seed: u64) -> (Rgb, [f64; 3], f64) {
        let s = self.surface(p, d, fp, seed);
        let relative = std::array::from_fn(|c| s.albedo[c] / self.sand[c].max(1e-6));
        (relative, s.normal, s.shade)
    }

    /// The stone of `layer` nearest to `p` among the 3x3 cells around it,
    /// if `p` is on it or in its shadow or contact shade.
    fn stone_at(
        &self,
        layer: &Stones,
        p: [f64; 2],
        d: [f64; 3],
        fp: f64,
        under: Rgb,
    ) -> Option<StoneHit> {
        let cs = layer.cell;
        let (ci, cj) = ((p[0] / cs).floor() as i64, (p[1] / cs).floor() as i64);
        // Shadows fall away from the lamp (at the camera): along the ray's
        // horizontal direction, the longer the lower the ray.
        let dh = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-9);
        let away = [d[0] / dh, d[1] / dh];
        let reach = (dh / -d[2]).min(3.0);
        let mut best: Option<StoneHit> = None;
        let mut shade = 1.0;
        for j in cj - 1..=cj + 1 {
            for i in ci - 1..=ci + 1 {
                if hash2(i, j, layer.seed) >= layer.density {
                    continue;
                }
                let h = |k: u64| hash2(i, j, layer.seed ^ k);
                let r = cs * (layer.radius[0] + (layer.radius[1] - layer.radius[0]) * h(3));
                if r < 0.7 * fp {
                    continue;
                }
                let centre = [
                    (i as f64 + 0.25 + 0.5 * h(1)) * cs,
                    (j as f64 + 0.25 + 0.5 * h(2)) * cs,
                ];
                // Nothing of the stone (at most 1.8 r long, lumpy, its
                // shadow at most 1.2 r off) reaches beyond 4.2 r.
                if (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) > (4.2 * r).powi(2) {
                    continue;
                }
                let elong = 1.0 + 0.8 * h(4);
                let ang = PI * h(5);
                let (ca, sa) = (ang.cos(), ang.sin());
                let local = |q: [f64; 2]| {
                    let (x, y) = (q[0] - centre[0], q[1] - centre[1]);
                    let (u, v) = (x * ca + y * sa, -x * sa + y * ca);
                    ((u / (r * elong)).powi(2) + (v / r).powi(2)).sqrt()
                };
                let lumpy = |q: [f64; 2]| {
                    let (x, y) = ((q[0] - centre[0]) / r, (q[1] - centre[1]) / r);
                    local(q) + 0.35 * (value_noise(2.0 * x, 2.0 * y, layer.seed ^ 99) - 0.5)
                };
                let dist = lumpy(p);
                let edge = (fp / r).max(0.05);
                if dist < 1.0 + edge {
                    let light = h(6) < layer.light_share;
                    let tone = if light {
                        1.15 + 0.5 * h(7)
                    } else {
                        0.45 + 0.55 * h(7)
                    };
                    let tint = [0.9 + 0.2 * h(8), 1.0, 0.9 + 0.25 * h(9)];
                    let mottle =
                        0.85 + 0.3 * value_noise(p[0] / r * 1.5, p[1] / r * 1.5, layer.seed ^ 77);
                    let z = (1.0 - dist.min(1.0).powi(2)).sqrt();
                    // A low, rounded top: lit fairly evenly by the lamp at the
                    // camera, darker towards the rim.
                    let n = normalise([
                        0.7 * (p[0] - centre[0]) / (r * elong),
                        0.7 * (p[1] - centre[1]) / (r * elong),
                        z + 0.4,
                    ]);
                    let cover = 1.0 - smoothstep(1.0 - edge, 1.0 + edge, dist);
                    let mut a = [0.0; 3];
                    for c in 0..3 {
                        let stone = self.sand[c] * tone * tint[c] * mottle;
                        a[c] = under[c] + (stone - under[c]) * cover;
                    }
                    let nn = normalise([n[0] * cover, n[1] * cover, 1.0 - cover + n[2] * cover]);
                    best = Some(StoneHit::On(a, nn));
                } else {
                    // Cast shadow: the stone shifted away from the lamp by
                    // its height times the ray's slope, soft-edged; and a
                    // contact shade just round it.
                    let height = 0.4 * r;
                    let off = height * reach;
                    let sd = lumpy([p[0] - away[0] * off, p[1] - away[1] * off]);
                    let cast = layer.shadow * (1.0 - smoothstep(0.7, 1.25, sd));
                    let contact = 0.2 * (1.0 - smoothstep(1.0, 1.3, dist));
                    shade *= 1.0 - cast.max(contact);
                }
            }
        }
        best.or((shade < 1.0).then_some(StoneHit::Shadow(shade)))
    }
}

enum StoneHit {
    /// On the object: its albedo (blended with the sand at the edge) and normal.
    On(Rgb, [f64; 3]),
    /// On the sand beside it: the darkening.
    Shadow(f64),
}

/// A piece of debris at `p`: on it (straight sides, square ends), in its
/// cast shadow, or neither.
fn debris_at(deb: &Debris, p: [f64; 2], d: [f64; 3], fp: f64, under: Rgb) -> Option<StoneHit> {
    let (dx, dy) = (deb.b[0] - deb.a[0], deb.b[1] - deb.a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let (ux, uy) = (dx / len, dy / len);
    let side = |q: [f64; 2]| {
        let (x, y) = (q[0] - deb.a[0], q[1] - deb.a[1]);
        (x * ux + y * uy, -x * uy + y * ux)
    };
    let (along, across) = side(p);
    let hw = deb.half_width;
    let soft = 0.5 * fp;
    let inside = |along: f64, across: f64| {
        let a = smoothstep(-soft, soft, along) * (1.0 - smoothstep(len - soft, len + soft, along));
        a * (1.0 - smoothstep(hw - soft, hw + soft, across.abs()))
    };
    let cover = inside(along, across);
    if cover > 0.0 {
        let q = (across / hw).clamp(-1.0, 1.0);
        let n = if deb.pipe {
            let z = (1.0 - q * q).sqrt();
            [-uy * q, ux * q, z + 0.1]
        } else {
            [0.0, 0.0, 1.0]
        };
        let n = normalise(n);
        let mut a = [0.0; 3];
        for c in 0..3 {
            a[c] = under[c] + (deb.colour[c] - under[c]) * cover;
        }
        let nn = normalise([n[0] * cover, n[1] * cover, 1.0 - cover + n[2] * cover]);
        return Some(StoneHit::On(a, nn));
    }
    let dh = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-9);
    let off = 2.0 * hw * (dh / -d[2]).min(3.0);
    let (sa, sc) = side([p[0] - d[0] / dh * off, p[1] - d[1] / dh * off]);
    let cast = 0.5 * inside(sa, sc);
    (cast > 0.0).then_some(StoneHit::Shadow(1.0 - cast))
}

/// What one frame needs per pixel.
struct View<'a> {
    sb: &'a Seabed,
    camera: &'a Camera,
    pose: &'a Pose,
    forward: [f64; 2],
    right: [f64; 2],
    lamp: [f64; 3],
    seed: u64,
}

impl<'a> View<'a> {
    fn new(sb: &'a Seabed, camera: &'a Camera, pose: &'a Pose, seed: u64) -> Self {
        let (forward, right) = heading_axes(pose.psi_deg);
        let lamp = unit_ray(
            camera,
            Point::new(
                camera.cx + sb.hotspot[0] * camera.width,
                camera.cy + sb.hotspot[1] * camera.height,
            ),
        );
        View {
            sb,
            camera,
            pose,
            forward,
            right,
            lamp,
            seed,
        }
    }

    /// The lamp's beam along the vehicle-frame ray `dv`: a Gaussian with a
    /// brighter core.
    fn beam(&self, dv: [f64; 3]) -> f64 {
        let cos = (dv[0] * self.lamp[0] + dv[1] * self.lamp[1] + dv[2] * self.lamp[2]).min(1.0);
        let th2 = 2.0 * (1.0 - cos);
        let s2 = self.sb.beam_deg.to_radians().powi(2);
        (-th2 / (2.0 * s2)).exp() + self.sb.core * (-th2 * 9.0 / (2.0 * s2)).exp()
    }

    /// Lamp light on the seabed along `dv` (vehicle frame): returns the
    /// lit radiance (before gain, per channel), the range, and the beam.
    /// `plain` takes flat sand of the mean colour (for setting the gain).
    fn lit(&self, x: f64, y: f64, plain: bool) -> (Rgb, f64, f64) {
        let cam = self.camera;
        let dv = unit_ray(cam, Point::new(x, y));
        let beam = self.beam(dv);
        if dv[2] >= -1e-6 {
            return ([0.0; 3], f64::INFINITY, beam);
        }
        let d = [
            dv[0] * self.right[0] + dv[1] * self.forward[0],
            dv[0] * self.right[1] + dv[1] * self.forward[1],
            dv[2],
        ];
        let alt = self.pose.camera_height_m;
        let t = alt / -d[2];
        let p = [
            self.pose.lateral_m + t * d[0],
            self.pose.standoff_m + t * d[1],
        ];
        let fp = t / (cam.f * (-d[2]).max(0.15));
        let s = if plain {
            Surface {
                albedo: self.sb.sand,
                normal: [0.0, 0.0, 1.0],
                shade: 1.0,
            }
        } else {
            self.sb.surface(p, d, fp, self.seed)
        };
        let n = s.normal;
        let lambert = -(n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
        let light = s.shade * (beam * lambert.max(0.0) / (t * t) + self.sb.ambient * n[2]);
        let col: Rgb = std::array::from_fn(|c| {
            let e = (-self.sb.attenuation[c] * t).exp();
            s.albedo[c] * light * e * e
        });
        (col, t, beam)
    }

    /// The display pixel at (x, y) and the range the ray travelled.
    fn pixel(&self, x: i32, y: i32) -> ([u8; 3], f64) {
        let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
        let (col, t, beam) = self.lit(px, py, false);
        let cam = self.camera;
        let rho2 =
            ((px - cam.cx).powi(2) + (py - cam.cy).powi(2)) / (cam.cx.powi(2) + cam.cy.powi(2));
        let vig = 1.0 - self.sb.vignette * rho2;
        let sb = self.sb;
        let mut out = [0u8; 3];
        for c in 0..3 {
            let fog = if t.is_finite() {
                1.0 - (-sb.attenuation[c] * t).exp()
            } else {
                1.0
            };
            let scatter = sb.target * sb.haze_strength * sb.haze[c] * beam.min(1.5);
            let v = col[c] * sb.gain + (sb.water[c] + scatter) * fog;
            out[c] = (v * vig * 255.0).clamp(0.0, 255.0) as u8;
        }
        (out, t)
    }
}

/// Sets the gain so that the brightest flat sand seen from the first pose
/// (on a 32 x 18 grid) is at `target` of full scale.
pub fn set_gain(sb: &mut Seabed, camera: &Camera, pose: &Pose) {
    let mut peak: f64 = 0.0;
    let view = View::new(sb, camera, pose, 0);
    for j in 0..18 {
        for i in 0..32 {
            let (x, y) = (
                (i as f64 + 0.5) / 32.0 * camera.width,
                (j as f64 + 0.5) / 18.0 * camera.height,
            );
            let (col, _, _) = view.lit(x, y, true);
            peak = peak.max(0.114 * col[0] + 0.587 * col[1] + 0.299 * col[2]);
        }
    }
    let gain = sb.target / peak.max(1e-9);
    sb.gain = gain;
}

/// The truth of a seabed frame, as open water's: no side, no structure,
/// no labels, psi and lateral 0; the camera height is the altitude.
pub fn truth(sb: &Seabed, camera: &Camera, pose: &Pose) -> Truth {
    // The pose's standoff is the drift position here; no side to stand off from.
    Truth::without_structure(camera, (sb.hfov_deg, sb.tilt_deg), pose, 0.0)
}

/// Renders one seabed frame: the lit seabed (rows in bands over up to 8
/// threads; each pixel depends on its position alone), then the module
/// scenes' marine snow, blur, sensor noise and overlay, from `env`.
pub fn render(
    sb: &Seabed,
    camera: &Camera,
    pose: &Pose,
    env: &Environment,
) -> Result<(Mat, Truth)> {
    let view = View::new(sb, camera, pose, env.seed ^ 0x5EAB_ED00);
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut pixels = vec![[0u8; 3]; w * h];
    let mut depth = vec![f64::INFINITY; w * h];
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let rows_per = h.div_ceil(workers);
    std::thread::scope(|scope| {
        for (k, (pix, dep)) in pixels
            .chunks_mut(rows_per * w)
            .zip(depth.chunks_mut(rows_per * w))
            .enumerate()
        {
            let view = &view;
            scope.spawn(move || {
                for (j, (row, row_depth)) in pix.chunks_mut(w).zip(dep.chunks_mut(w)).enumerate() {
                    let y = (k * rows_per + j) as i32;
                    for (x, (px, dd)) in row.iter_mut().zip(row_depth.iter_mut()).enumerate() {
                        let (p, t) = view.pixel(x as i32, y);
                        *px = p;
                        *dd = t;
                    }
                }
            });
        }
    });
    let mut img =
        Mat::new_rows_cols_with_default(h as i32, w as i32, core::CV_8UC3, Scalar::all(0.0))?;
    for y in 0..h {
        let row = img.at_row_mut::<Vec3b>(y as i32)?;
        for (dst, src) in row.iter_mut().zip(&pixels[y * w..(y + 1) * w]) {
            *dst = Vec3b::from(*src);
        }
    }
    render::add_marine_snow(&mut img, &depth, camera, env)?;
    render::blur_optics(&mut img, env)?;
    render::add_sensor_noise(&mut img, env)?;
    render::draw_overlay(&mut img, env)?;
    Ok((img, truth(sb, camera, pose)))
}

#[cfg(test)]
mod tests {
    use crate::synth::{make_clip, ClipSpec, Scenario};
    use opencv::prelude::*;

    fn spec() -> ClipSpec {
        ClipSpec {
            width: 160,
            height: 90,
            hfov_deg: 60.0,
            tilt_deg: 45.0,
            frames: 2,
        }
    }

    fn bytes(m: &opencv::core::Mat) -> Vec<u8> {
        m.data_bytes().unwrap().to_vec()
    }

    #[test]
    fn seabed_truth_claims_no_structure_and_a_seed_repeats() {
        for seed in [1, 5151, 7373] {
            let a = make_clip(Scenario::Seabed, spec(), seed).unwrap();
            let b = make_clip(Scenario::Seabed, spec(), seed).unwrap();
            assert!(a.module.is_none());
            for i in 0..2 {
                let (ia, ta) = a.render_frame(i).unwrap();
                let (ib, tb) = b.render_frame(i).unwrap();
                assert!(!ta.structure_visible, "{ta:?}");
                assert_eq!(ta.side, "none");
                assert_eq!((ta.psi_deg, ta.lateral_m), (0.0, 0.0));
                assert!(
                    ta.labels.is_empty() && ta.faint_labels.is_empty() && ta.cut_labels.is_empty()
                );
                assert_eq!((ia.cols(), ia.rows()), (160, 90));
                assert_eq!(bytes(&ia), bytes(&ib), "seed {seed} frame {i}");
                assert_eq!(
                    serde_json::to_string(&ta).unwrap(),
                    serde_json::to_string(&tb).unwrap()
                );
                // Not a blank frame: the seabed shows.
                let mean = opencv::core::mean_def(&ia).unwrap();
                assert!(mean[1] > 3.0, "seed {seed}: {mean:?}");
            }
        }
        // Another seed, another seabed.
        let c = make_clip(Scenario::Seabed, spec(), 2).unwrap();
        let a = make_clip(Scenario::Seabed, spec(), 1).unwrap();
        assert_ne!(
            bytes(&a.render_frame(0).unwrap().0),
            bytes(&c.render_frame(0).unwrap().0)
        );
    }
}

//! `rovvision synth`: seeded scenes of a subsea module with exact ground
//! truth, as clips along the trajectories that real dives have.

pub mod noise;
pub mod render;
pub mod seabed;

use crate::geometry::Camera;
use anyhow::Result;
use noise::Rng;
use opencv::core::Mat;
use render::{Clutter, Environment, Face, LabelPlate, Module, PlateLook, Pose, Rgb, TopBar, Truth};
use serde::Serialize;
use std::f64::consts::FRAC_PI_2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    RotationSweep,
    LateralSweep,
    CornerOrbit,
    RandomWalk,
    LabelCloseup,
    OpenWater,
    /// Over bare seabed under the lamp, no module in view ([`seabed`]).
    Seabed,
    /// Hovering low over the module's top plate, looking at its plates
    /// and valves with no top edge in view: nothing to square up to.
    TopCloseup,
}

impl Scenario {
    pub const ALL: [Scenario; 8] = [
        Scenario::RotationSweep,
        Scenario::LateralSweep,
        Scenario::CornerOrbit,
        Scenario::RandomWalk,
        Scenario::LabelCloseup,
        Scenario::OpenWater,
        Scenario::Seabed,
        Scenario::TopCloseup,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::RotationSweep => "rotation_sweep",
            Scenario::LateralSweep => "lateral_sweep",
            Scenario::CornerOrbit => "corner_orbit",
            Scenario::RandomWalk => "random_walk",
            Scenario::LabelCloseup => "label_closeup",
            Scenario::OpenWater => "open_water",
            Scenario::Seabed => "seabed",
            Scenario::TopCloseup => "top_closeup",
        }
    }

    pub fn parse(s: &str) -> Option<Scenario> {
        Scenario::ALL.into_iter().find(|x| x.name() == s)
    }
}

/// Camera and clip size, shared by every scenario of a set.
#[derive(Clone, Copy, Debug)]
pub struct ClipSpec {
    pub width: u32,
    pub height: u32,
    pub hfov_deg: f64,
    pub tilt_deg: f64,
    pub frames: usize,
}

/// One clip: a fixed module and water, a camera path.
pub struct Clip {
    pub scenario: Scenario,
    pub spec: ClipSpec,
    pub camera: Camera,
    pub module: Option<Module>,
    pub env: Environment,
    pub poses: Vec<Pose>,
    pub exposures: Vec<f64>,
    /// The seabed scenario's look (its camera is `camera`, drawn with it;
    /// `spec`'s field of view and tilt are not used); None for the others.
    pub seabed: Option<seabed::Seabed>,
}

const WORDS: [&str; 8] = ["V-", "XV ", "HV-", "PV", "CV-", "BV ", "ESD ", "MV-"];

/// The text plates carried before plates had their own stream; still
/// drawn from the module's stream so that its later draws stay as they were.
fn old_label_text(rng: &mut Rng) -> String {
    let n = (rng.unit() * 900.0) as u32 + 10;
    let suffix = if rng.unit() < 0.3 { "A" } else { "" };
    format!("{}{n}{suffix}", rng.pick(&WORDS))
}

/// Tag letters of a plate's text.
const TAGS: [&str; 14] = [
    "V", "XV", "HV", "PV", "CV", "BV", "MV", "FV", "LV", "SV", "ESD", "A", "B", "P",
];

/// A plate's text, 2-6 characters: letters, then `-`, a space or nothing,
/// then one to three digits (`HV-07`, `PV 01`, `XV21`, `A7`).
fn label_text(rng: &mut Rng) -> String {
    let tag = *rng.pick(&TAGS);
    let sep = *rng.pick(&["-", " ", "", "-"]);
    let room = 6 - tag.len() - sep.len();
    let digits = 1 + (rng.unit() * room.min(3) as f64) as usize;
    let number: String = (0..digits)
        .map(|_| char::from(b'0' + (rng.unit() * 10.0) as u8))
        .collect();
    format!("{tag}{sep}{number}")
}

/// A keep-out rectangle on the top plate, (a0, b0, a1, b1): labels and
/// valves are placed so that they do not overlap.
type Taken = (f64, f64, f64, f64);

/// A module with randomised size, colours, valves, labels and clutter.
///
/// The draws from `rng` go in a fixed order (size, beam, plate and face
/// colours, then [`random_labels`], [`random_valves`], [`random_clutter`],
/// sediment, seed): a seed gives the same module, so keep the order.
pub fn random_module(rng: &mut Rng) -> Result<Module> {
    let w = rng.range(3.0, 5.0);
    let d = rng.range(2.5, 4.0);
    let h = rng.range(2.6, 3.4);
    let beam_width = rng.range(0.08, 0.16);
    let beam_colour = [
        rng.range(0.03, 0.2),
        rng.range(0.5, 0.72),
        rng.range(0.7, 0.92),
    ];
    let g = rng.range(0.13, 0.3);
    let plate_colour = [g * rng.range(0.95, 1.1), g, g * rng.range(0.95, 1.1)];
    let f = rng.range(0.32, 0.5);
    let face_colour = [f * rng.range(0.95, 1.15), f, f * rng.range(0.85, 1.0)];
    let mut taken: Vec<Taken> = Vec::new();
    let labels = random_labels(rng, [w, d], beam_width, &mut taken)?;
    let valves = random_valves(rng, [w, d], &mut taken);
    let clutter = random_clutter(rng, [w, d, h]);
    let mut module = Module {
        size: [w, d, h],
        beam_width,
        beam_colour,
        plate_colour,
        face_colour,
        valves,
        labels,
        clutter,
        sediment: if rng.unit() < 0.5 {
            rng.range(0.05, 0.35)
        } else {
            0.0
        },
        seed: rng.next_u64(),
        top_bars: Vec::new(),
    };
    module.top_bars = random_top_bars(&mut Rng::new(module.seed ^ 0x70B0), &module);
    Ok(module)
}

/// None to three bars on the top plate inside the beams, from a stream of
/// their own (the module's seed) so the module's other draws stay as they
/// were: mostly along the module's axes, dark (pipes, seams) or painted
/// like the beams (cable trays).
fn random_top_bars(rng: &mut Rng, m: &Module) -> Vec<TopBar> {
    let [w, d, _] = m.size;
    let inner = m.beam_width + 0.1;
    (0..(rng.unit() * 4.0) as usize)
        .map(|_| {
            let along = rng.unit() < 0.5;
            let len = rng.range(0.8, 2.5);
            let turn = rng.range(-5.0f64, 5.0).to_radians() + if along { 0.0 } else { FRAC_PI_2 };
            let from = [
                rng.range(-w / 2.0 + inner, w / 2.0 - inner),
                rng.range(inner, d - inner),
            ];
            let to = [
                (from[0] + len * turn.cos()).clamp(-w / 2.0 + inner, w / 2.0 - inner),
                (from[1] + len * turn.sin()).clamp(inner, d - inner),
            ];
            let colour = if rng.unit() < 0.6 {
                let v = rng.range(0.05, 0.15);
                [v, v * 1.05, v]
            } else {
                m.beam_colour.map(|c| c * rng.range(0.7, 1.0))
            };
            TopBar {
                from,
                to,
                half_width: rng.range(0.02, 0.06),
                colour,
            }
        })
        .collect()
}

/// One to three label plates on the top plate, inside the beams, at least
/// 0.12 m apart (four tries per label; a label that would overlap one
/// already placed is dropped). Yellow on six in ten, else white, from the
/// module's stream; then each plate's own look ([`plate_look`]).
///
/// The module's stream draws what it always drew (place, size, colour,
/// text), so a seed's module, valves and clutter are what they were; the
/// plate's turn, size within its place, colour variant, text, font,
/// margin and wear come from a stream seeded by its place.
fn random_labels(
    rng: &mut Rng,
    [w, d]: [f64; 2],
    beam_width: f64,
    taken: &mut Vec<Taken>,
) -> Result<Vec<LabelPlate>> {
    let mut labels = Vec::new();
    let n_labels = 1 + (rng.unit() * 3.0) as usize;
    for _ in 0..n_labels * 4 {
        if labels.len() >= n_labels {
            break;
        }
        let lw = rng.range(0.55, 1.0);
        let lh = rng.range(0.2, 0.34);
        let a0 = rng.range(
            -w / 2.0 + beam_width + 0.15,
            w / 2.0 - beam_width - 0.15 - lw,
        );
        let b0 = rng.range(beam_width + 0.25, d - beam_width - 0.25 - lh);
        let r = (a0 - 0.12, b0 - 0.12, a0 + lw + 0.12, b0 + lh + 0.12);
        if taken
            .iter()
            .any(|t| r.0 < t.2 && t.0 < r.2 && r.1 < t.3 && t.1 < r.3)
        {
            continue;
        }
        taken.push(r);
        let bg = if rng.unit() < 0.6 {
            [
                rng.range(0.05, 0.2),
                rng.range(0.7, 0.85),
                rng.range(0.85, 0.97),
            ]
        } else {
            let v = rng.range(0.82, 0.95);
            [v, v, v * 0.98]
        };
        // The module stream's text, drawn as before; the plate's own is
        // [`label_text`]'s from the plate's stream.
        let _ = old_label_text(rng);
        let seed = [lw, lh, a0, b0].iter().fold(0x0091_A7E5_u64, |h, v| {
            (h ^ v.to_bits()).wrapping_mul(0x100_0000_01B3)
        });
        let mut own = Rng::new(seed);
        labels.push(random_plate(&mut own, r, bg)?);
    }
    Ok(labels)
}

/// A plate within the place `(a0, b0, a1, b1)` (its keep-out box, less a
/// little), from its own stream: turn (up to 40 deg either way), length
/// over width (1.8-4), size (60-100% of the largest that fits turned),
/// where in the place, colour, text and look ([`plate_look`]).
fn random_plate(rng: &mut Rng, place: Taken, bg: Rgb) -> Result<LabelPlate> {
    let yaw = rng.range(-40.0f64, 40.0).to_radians();
    let k = rng.range(1.8, 4.0);
    let (pw, ph) = (place.2 - place.0 - 0.04, place.3 - place.1 - 0.04);
    let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
    let largest = (pw / (c + s / k)).min(ph / (s + c / k)).min(1.1);
    let length = largest * rng.range(0.6, 1.0);
    let size = [length, length / k];
    let (ex, ey) = (size[0] * c + size[1] * s, size[0] * s + size[1] * c);
    let centre = [
        rng.range(place.0 + 0.02 + ex / 2.0, place.2 - 0.02 - ex / 2.0),
        rng.range(place.1 + 0.02 + ey / 2.0, place.3 - 0.02 - ey / 2.0),
    ];
    let look = plate_look(rng, bg);
    let text = label_text(rng);
    LabelPlate::turned(centre, size, yaw, &text, &look)
}

/// A plate's look: its colour (the module stream's yellow or white on
/// three in four, else orange or light grey), Hershey face, stroke weight,
/// margin (10-40%), dust (on half the plates), scratches and fade.
fn plate_look(rng: &mut Rng, bg: Rgb) -> PlateLook {
    let background = match (rng.unit() * 8.0) as u32 {
        0 => [
            rng.range(0.05, 0.15),
            rng.range(0.42, 0.58),
            rng.range(0.88, 0.98),
        ],
        1 => {
            let v = rng.range(0.58, 0.75);
            [v * 1.02, v, v * 0.97]
        }
        _ => bg,
    };
    const FONTS: [i32; 5] = [
        opencv::imgproc::FONT_HERSHEY_SIMPLEX,
        opencv::imgproc::FONT_HERSHEY_DUPLEX,
        opencv::imgproc::FONT_HERSHEY_COMPLEX,
        opencv::imgproc::FONT_HERSHEY_TRIPLEX,
        opencv::imgproc::FONT_HERSHEY_PLAIN,
    ];
    let font = *rng.pick(&FONTS);
    let weight = rng.range(1.6, 3.4);
    let margin = rng.range(0.1, 0.4);
    let dust = if rng.unit() < 0.5 {
        rng.range(0.1, 0.45)
    } else {
        0.0
    };
    let scratches = (rng.unit() * 4.0) as usize;
    let fade = if rng.unit() < 0.4 {
        rng.range(0.2, 0.7)
    } else {
        0.0
    };
    PlateLook {
        background,
        font,
        weight,
        margin,
        dust,
        scratches,
        fade,
        seed: rng.next_u64(),
    }
}

/// Up to four valve handles `(a, b, radius)` on the top plate, clear of
/// the labels and of each other (twelve tries).
fn random_valves(rng: &mut Rng, [w, d]: [f64; 2], taken: &mut Vec<Taken>) -> Vec<(f64, f64, f64)> {
    let mut valves = Vec::new();
    for _ in 0..12 {
        if valves.len() >= 4 {
            break;
        }
        let r = rng.range(0.08, 0.16);
        let (a, b) = (
            rng.range(-w / 2.0 + 0.4, w / 2.0 - 0.4),
            rng.range(0.4, d - 0.4),
        );
        if taken
            .iter()
            .any(|t| a + r > t.0 && a - r < t.2 && b + r > t.1 && b - r < t.3)
        {
            continue;
        }
        taken.push((a - r, b - r, a + r, b + r));
        valves.push((a, b, r));
    }
    valves
}

/// Two to six dark shapes on the front and side faces: horizontal pipes
/// (lines parallel to the top edge, lower down, that must not be taken for
/// it) and upright brackets.
fn random_clutter(rng: &mut Rng, [w, d, h]: [f64; 3]) -> Vec<Clutter> {
    let mut clutter = Vec::new();
    for _ in 0..(2 + (rng.unit() * 5.0) as usize) {
        let face = *rng.pick(&[Face::Front, Face::Front, Face::Left, Face::Right]);
        let span = if face == Face::Front { w } else { d };
        // Side faces run u in [0, d]; the front face runs a in [-w/2, w/2].
        let shift = if face == Face::Front { 0.0 } else { span / 2.0 };
        let dark = rng.range(0.06, 0.2);
        let colour = [dark, dark * 1.05, dark];
        if rng.unit() < 0.5 {
            let v = rng.range(-h + 0.3, -0.5);
            let u0 = rng.range(-span / 2.0, 0.0) + shift;
            let len = rng.range(0.3, 0.9) * span;
            clutter.push(Clutter {
                face,
                u0,
                u1: u0 + len,
                v0: v,
                v1: v + rng.range(0.05, 0.12),
                colour,
            });
        } else {
            let u = rng.range(-span / 2.0 + 0.2, span / 2.0 - 0.2) + shift;
            let width = rng.range(0.08, 0.3);
            clutter.push(Clutter {
                face,
                u0: u,
                u1: u + width,
                v0: rng.range(-h, -1.2),
                v1: rng.range(-0.9, -0.3),
                colour,
            });
        }
    }
    clutter
}

pub fn random_environment(rng: &mut Rng, scenario: Scenario) -> Environment {
    let overlay = (rng.unit() < 0.8).then(|| {
        [
            format!(
                "ROV{} DEPTH {:.1}m HDG {:03}",
                1 + (rng.unit() * 3.0) as u32,
                rng.range(80.0, 900.0),
                (rng.unit() * 360.0) as u32
            ),
            format!(
                "2026-{:02}-{:02} {:02}:{:02}:{:02}",
                1 + (rng.unit() * 12.0) as u32,
                1 + (rng.unit() * 28.0) as u32,
                (rng.unit() * 24.0) as u32,
                (rng.unit() * 60.0) as u32,
                (rng.unit() * 60.0) as u32
            ),
        ]
    });
    let mut debris = Vec::new();
    for _ in 0..((rng.unit() * 3.0) as usize) {
        let (a, b) = (rng.range(-8.0, 8.0), rng.range(-6.0, 8.0));
        let ang = rng.range(0.0, std::f64::consts::PI);
        let len = rng.range(0.5, 2.5);
        debris.push((
            a,
            b,
            a + len * ang.cos(),
            b + len * ang.sin(),
            rng.range(0.02, 0.06),
        ));
    }
    Environment {
        seabed_colour: [
            rng.range(0.25, 0.4),
            rng.range(0.35, 0.5),
            rng.range(0.3, 0.45),
        ],
        attenuation: [
            rng.range(0.03, 0.12),
            rng.range(0.04, 0.12),
            rng.range(0.1, 0.3),
        ],
        backscatter: [
            rng.range(0.22, 0.42),
            rng.range(0.22, 0.38),
            rng.range(0.02, 0.1),
        ],
        light_power: rng.range(10.0, 24.0),
        cone_deg: rng.range(28.0, 45.0),
        ambient: rng.range(0.02, 0.08),
        exposure: if scenario == Scenario::LabelCloseup {
            1.0
        } else {
            rng.range(0.8, 1.25)
        },
        snow: (rng.unit() * 400.0) as usize,
        noise_sigma: rng.range(1.0, 5.0),
        blur_sigma: rng.range(0.0, 1.1),
        overlay,
        debris,
        ground: None,
        seed: rng.next_u64(),
    }
    .with_ground(scenario)
}

impl Environment {
    /// Half the module scenes stand on a textured seabed (sand grain,
    /// ripples, stones) drawn from the seabed family, from a stream of its
    /// own (the environment's seed) so the other draws stay as they were.
    fn with_ground(mut self, scenario: Scenario) -> Self {
        if scenario != Scenario::OpenWater && scenario != Scenario::Seabed {
            let mut g = Rng::new(self.seed ^ 0x5EAB_ED00);
            if g.unit() < TEXTURED_GROUND_SHARE {
                self.ground = Some(Box::new(seabed::random_seabed(&mut g)));
            }
        }
        self
    }
}

/// The share of module scenes on a textured seabed.
pub const TEXTURED_GROUND_SHARE: f64 = 0.5;

/// Camera pose from a module-frame position (a, b) and heading, deg.
pub fn pose_from(ca: f64, cb: f64, psi_deg: f64, camera_height_m: f64) -> Pose {
    let psi = psi_deg.to_radians();
    let (f, r) = ([psi.sin(), psi.cos()], [psi.cos(), -psi.sin()]);
    let d = [-ca, -cb];
    Pose {
        psi_deg,
        lateral_m: d[0] * r[0] + d[1] * r[1],
        standoff_m: d[0] * f[0] + d[1] * f[1],
        camera_height_m,
    }
}

/// Where a camera path starts from: its length `n`, stand-off (m) and
/// camera height (m), drawn once per clip before the scenario's own draws.
struct PathStart {
    n: usize,
    standoff: f64,
    height: f64,
}

impl PathStart {
    /// Progress along the path of frame `i`, 0 to 1 (0.5 for a single frame).
    fn t(&self, i: usize) -> f64 {
        if self.n > 1 {
            i as f64 / (self.n - 1) as f64
        } else {
            0.5
        }
    }

    /// `n` poses at this stand-off and height, heading and lateral offset
    /// from `f(t)`.
    fn sweep(&self, f: impl Fn(f64) -> (f64, f64)) -> Vec<Pose> {
        (0..self.n)
            .map(|i| {
                let (psi_deg, lateral_m) = f(self.t(i));
                Pose {
                    psi_deg,
                    lateral_m,
                    standoff_m: self.standoff,
                    camera_height_m: self.height,
                }
            })
            .collect()
    }
}

/// The scenario's camera path and per-frame exposure factors (1 but for
/// `label_closeup`). One function per scenario; each draws from `rng` in a
/// fixed order, which is part of the clip a seed gives.
fn trajectory(
    scenario: Scenario,
    n: usize,
    module: Option<&Module>,
    rng: &mut Rng,
) -> (Vec<Pose>, Vec<f64>) {
    let standoff = rng.range(2.0, 3.5);
    let height = (standoff * rng.range(0.8, 1.2)).clamp(1.6, 3.6);
    let start = PathStart {
        n,
        standoff,
        height,
    };
    let poses = match scenario {
        Scenario::RotationSweep => rotation_sweep(&start, rng),
        Scenario::LateralSweep => lateral_sweep(&start, rng),
        Scenario::CornerOrbit => corner_orbit(&start, module),
        Scenario::RandomWalk => random_walk(&start, rng),
        Scenario::LabelCloseup => return label_closeup(&start, rng),
        Scenario::OpenWater => start.sweep(|t| (40.0 * (t - 0.5), 0.0)),
        Scenario::Seabed => unreachable!("seabed paths are seabed::random_path"),
        Scenario::TopCloseup => top_closeup(&start, rng),
    };
    (poses, vec![1.0; n])
}

/// Heading swept from -35 to 35 degrees (or back), nearly centred.
fn rotation_sweep(start: &PathStart, rng: &mut Rng) -> Vec<Pose> {
    let (from, to) = if rng.unit() < 0.5 {
        (-35.0, 35.0)
    } else {
        (35.0, -35.0)
    };
    let lateral = rng.range(-0.2, 0.2);
    start.sweep(|t| (from + (to - from) * t, lateral))
}

/// Lateral offset swept from -1.5 to 1.5 m (or back), nearly square on.
fn lateral_sweep(start: &PathStart, rng: &mut Rng) -> Vec<Pose> {
    let psi = rng.range(-0.8, 0.8);
    let (from, to) = if rng.unit() < 0.5 {
        (-1.5, 1.5)
    } else {
        (1.5, -1.5)
    };
    start.sweep(|t| (psi, from + (to - from) * t))
}

/// From in front of the front face round the front-right corner, always
/// looking at the corner, so the reference side changes on the way.
fn corner_orbit(start: &PathStart, module: Option<&Module>) -> Vec<Pose> {
    let w = module.map_or(4.0, |m| m.size[0]);
    let radius = start.standoff + 0.5;
    (0..start.n)
        .map(|i| {
            let phi = (-60.0 + 120.0 * start.t(i)).to_radians();
            let (ca, cb) = (w / 2.0 + radius * phi.sin(), -radius * phi.cos());
            // Look at the corner: heading from the camera to (w/2, 0).
            let heading = (w / 2.0 - ca).atan2(-cb).to_degrees();
            pose_from(ca, cb, heading, start.height)
        })
        .collect()
}

/// A random walk in heading, lateral offset and stand-off, clamped to the
/// ranges the tool is specified for; the camera height follows the
/// stand-off.
fn random_walk(start: &PathStart, rng: &mut Rng) -> Vec<Pose> {
    let (mut psi, mut lat, mut sto) =
        (rng.range(-30.0, 30.0), rng.range(-1.2, 1.2), start.standoff);
    let mut poses = Vec::with_capacity(start.n);
    for _ in 0..start.n {
        psi = (psi + 1.6 * rng.normal()).clamp(-35.0, 35.0);
        lat = (lat + 0.06 * rng.normal()).clamp(-1.5, 1.5);
        sto = (sto + 0.04 * rng.normal()).clamp(2.0, 3.5);
        poses.push(Pose {
            psi_deg: psi,
            lateral_m: lat,
            standoff_m: sto,
            camera_height_m: (sto * 1.0).clamp(1.6, 3.6),
        });
    }
    poses
}

/// Close over the labels at a fixed pose, the exposure rising from dark
/// (0.25) to overexposed (2.5): the label stage's light range.
fn label_closeup(start: &PathStart, rng: &mut Rng) -> (Vec<Pose>, Vec<f64>) {
    let sto = rng.range(1.2, 1.8);
    let psi = rng.range(-8.0, 8.0);
    let lateral = rng.range(-0.3, 0.3);
    let pose = Pose {
        psi_deg: psi,
        lateral_m: lateral,
        standoff_m: sto,
        camera_height_m: sto * 1.1,
    };
    let exposures = (0..start.n)
        .map(|i| 0.25 * (10.0f64).powf(start.t(i)))
        .collect();
    (vec![pose; start.n], exposures)
}

/// Hovering over the top plate just behind its front edge, 1.2 to 1.8 m
/// above it, drifting slowly in heading and position.
fn top_closeup(start: &PathStart, rng: &mut Rng) -> Vec<Pose> {
    let height = rng.range(1.2, 1.8);
    let (mut psi, mut ca, mut cb) = (
        rng.range(-30.0, 30.0),
        rng.range(-0.4, 0.4),
        rng.range(0.3, 0.8),
    );
    (0..start.n)
        .map(|_| {
            psi = (psi + 1.0 * rng.normal()).clamp(-35.0, 35.0);
            ca = (ca + 0.02 * rng.normal()).clamp(-0.6, 0.6);
            cb = (cb + 0.02 * rng.normal()).clamp(0.2, 1.0);
            pose_from(ca, cb, psi, height)
        })
        .collect()
}

/// Grows `module`'s top plate so that no edge of it is in view from any
/// of `poses`: the far edge lies beyond the top row's reach and the side
/// edges beyond the frame's half width there (plus a margin, m). The
/// plates and valves stay where they were drawn, near the front.
fn beyond_view(module: &mut Module, camera: &Camera, poses: &[Pose]) {
    const MARGIN_M: f64 = 1.0;
    // The top row's depression below the horizon; a horizon in view is
    // capped at a far reach that haze hides.
    let top_row = camera.tilt_rad - (camera.cy / camera.f).atan();
    for pose in poses {
        let reach = (pose.camera_height_m / top_row.max(0.1).tan()).min(15.0);
        let slant = reach.hypot(pose.camera_height_m);
        let half_width = slant * (camera.cx / camera.f);
        // Camera over (ca, cb) of the module frame, looking along psi:
        // the footprint's far corners bound what the plate must cover.
        let psi = pose.psi_deg.to_radians();
        let cam = [
            -(pose.lateral_m * psi.cos() + pose.standoff_m * -psi.sin()),
            -(pose.lateral_m * psi.sin() + pose.standoff_m * psi.cos()),
        ];
        for side in [-1.0, 1.0] {
            let a = cam[0] + reach * psi.sin() + side * half_width * psi.cos();
            let b = cam[1] + reach * psi.cos() - side * half_width * psi.sin();
            module.size[0] = module.size[0].max(2.0 * (a.abs() + MARGIN_M));
            module.size[1] = module.size[1].max(b + MARGIN_M);
        }
    }
}

pub fn make_clip(scenario: Scenario, spec: ClipSpec, seed: u64) -> Result<Clip> {
    let mut rng = Rng::new(
        seed.wrapping_mul(31)
            .wrapping_add(scenario as u64 * 1_000_003),
    );
    if scenario == Scenario::Seabed {
        return seabed_clip(spec, &mut rng);
    }
    let mut module = if scenario == Scenario::OpenWater {
        None
    } else {
        Some(random_module(&mut rng)?)
    };
    let env = random_environment(&mut rng, scenario);
    let (poses, exposures) = trajectory(scenario, spec.frames, module.as_ref(), &mut rng);
    let camera = Camera::from_hfov(spec.width, spec.height, spec.hfov_deg, spec.tilt_deg);
    if scenario == Scenario::TopCloseup {
        if let Some(m) = module.as_mut() {
            beyond_view(m, &camera, &poses);
        }
    }
    Ok(Clip {
        scenario,
        spec,
        camera,
        module,
        env,
        poses,
        exposures,
        seabed: None,
    })
}

/// A seabed clip. The draws go in a fixed order: the seabed and camera
/// ([`seabed::random_seabed`]), the environment (overlay, blur, noise,
/// seed) with denser, gain-scaled snow, the path, then the debris.
fn seabed_clip(spec: ClipSpec, rng: &mut Rng) -> Result<Clip> {
    let mut sb = seabed::random_seabed(rng);
    let mut env = random_environment(rng, Scenario::Seabed);
    // From sparse to dense snow, lit by the lamp, scaled with the gain.
    env.snow = rng.range(30f64.ln(), 5000f64.ln()).exp() as usize;
    env.light_power = rng.range(6.0, 30.0);
    env.exposure = sb.target;
    env.noise_sigma = rng.range(1.0, 7.0);
    let poses = seabed::random_path(rng, spec.frames);
    let camera = Camera::from_hfov(spec.width, spec.height, sb.hfov_deg, sb.tilt_deg);
    sb.debris = seabed::place_debris(rng, &camera, &poses);
    if let Some(first) = poses.first() {
        seabed::set_gain(&mut sb, &camera, first);
    }
    Ok(Clip {
        scenario: Scenario::Seabed,
        spec,
        camera,
        module: None,
        env,
        exposures: vec![1.0; poses.len()],
        poses,
        seabed: Some(sb),
    })
}

impl Clip {
    /// Renders frame `i` with a pose of the caller's choosing (for `sim`);
    /// for `seabed` a pose is a heading, a position and an altitude
    /// (see [`seabed`]).
    pub fn render_pose(&self, pose: &Pose, exposure: f64, frame_seed: u64) -> Result<(Mat, Truth)> {
        let mut env = self.env.clone();
        env.exposure *= exposure;
        env.seed ^= frame_seed.wrapping_mul(0x9E37_79B9);
        if let Some(sb) = &self.seabed {
            return seabed::render(sb, &self.camera, pose, &env);
        }
        render::render(
            &self.camera,
            self.spec.hfov_deg,
            self.spec.tilt_deg,
            pose,
            self.module.as_ref(),
            &env,
        )
    }

    pub fn render_frame(&self, i: usize) -> Result<(Mat, Truth)> {
        self.render_pose(&self.poses[i], self.exposures[i], i as u64)
    }
}

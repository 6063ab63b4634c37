//! `rovvision synth`: seeded scenes of a subsea module with exact ground
//! truth, as clips along the trajectories that real dives have.

pub mod noise;
pub mod render;

use crate::geometry::Camera;
use anyhow::Result;
use noise::Rng;
use opencv::core::Mat;
use render::{Clutter, Environment, Face, LabelPlate, Module, Pose, Truth};
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    RotationSweep,
    LateralSweep,
    CornerOrbit,
    RandomWalk,
    LabelCloseup,
    OpenWater,
}

impl Scenario {
    pub const ALL: [Scenario; 6] = [
        Scenario::RotationSweep,
        Scenario::LateralSweep,
        Scenario::CornerOrbit,
        Scenario::RandomWalk,
        Scenario::LabelCloseup,
        Scenario::OpenWater,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::RotationSweep => "rotation_sweep",
            Scenario::LateralSweep => "lateral_sweep",
            Scenario::CornerOrbit => "corner_orbit",
            Scenario::RandomWalk => "random_walk",
            Scenario::LabelCloseup => "label_closeup",
            Scenario::OpenWater => "open_water",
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
}

const WORDS: [&str; 8] = ["V-", "XV ", "HV-", "PV", "CV-", "BV ", "ESD ", "MV-"];

fn label_text(rng: &mut Rng) -> String {
    let n = (rng.unit() * 900.0) as u32 + 10;
    let suffix = if rng.unit() < 0.3 { "A" } else { "" };
    format!("{}{n}{suffix}", rng.pick(&WORDS))
}

/// A module with randomised size, colours, valves, labels and clutter.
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
    let mut labels = Vec::new();
    let mut taken: Vec<(f64, f64, f64, f64)> = Vec::new();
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
        labels.push(LabelPlate::new(
            a0,
            a0 + lw,
            b0,
            b0 + lh,
            &label_text(rng),
            bg,
        )?);
    }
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
    let mut clutter = Vec::new();
    for _ in 0..(2 + (rng.unit() * 5.0) as usize) {
        let face = *rng.pick(&[Face::Front, Face::Front, Face::Left, Face::Right]);
        let span = if face == Face::Front { w } else { d };
        let dark = rng.range(0.06, 0.2);
        let colour = [dark, dark * 1.05, dark];
        if rng.unit() < 0.5 {
            // A horizontal pipe: a line parallel to the top edge, lower down.
            let v = rng.range(-h + 0.3, -0.5);
            let u0 =
                rng.range(-span / 2.0, 0.0) + if face == Face::Front { 0.0 } else { span / 2.0 };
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
            let u = rng.range(-span / 2.0 + 0.2, span / 2.0 - 0.2)
                + if face == Face::Front { 0.0 } else { span / 2.0 };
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
    Ok(Module {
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
    })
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
        seed: rng.next_u64(),
    }
}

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

fn trajectory(
    scenario: Scenario,
    n: usize,
    module: Option<&Module>,
    rng: &mut Rng,
) -> (Vec<Pose>, Vec<f64>) {
    let standoff = rng.range(2.0, 3.5);
    let height = (standoff * rng.range(0.8, 1.2)).clamp(1.6, 3.6);
    let t = |i: usize| {
        if n > 1 {
            i as f64 / (n - 1) as f64
        } else {
            0.5
        }
    };
    let mut poses = Vec::with_capacity(n);
    let mut exposures = vec![1.0; n];
    match scenario {
        Scenario::RotationSweep => {
            let (from, to) = if rng.unit() < 0.5 {
                (-35.0, 35.0)
            } else {
                (35.0, -35.0)
            };
            let lateral = rng.range(-0.2, 0.2);
            for i in 0..n {
                poses.push(Pose {
                    psi_deg: from + (to - from) * t(i),
                    lateral_m: lateral,
                    standoff_m: standoff,
                    camera_height_m: height,
                });
            }
        }
        Scenario::LateralSweep => {
            let psi = rng.range(-0.8, 0.8);
            let (from, to) = if rng.unit() < 0.5 {
                (-1.5, 1.5)
            } else {
                (1.5, -1.5)
            };
            for i in 0..n {
                poses.push(Pose {
                    psi_deg: psi,
                    lateral_m: from + (to - from) * t(i),
                    standoff_m: standoff,
                    camera_height_m: height,
                });
            }
        }
        Scenario::CornerOrbit => {
            let w = module.map_or(4.0, |m| m.size[0]);
            let radius = standoff + 0.5;
            for i in 0..n {
                // From in front of the front face round the front-right corner.
                let phi = (-60.0 + 120.0 * t(i)).to_radians();
                let (ca, cb) = (w / 2.0 + radius * phi.sin(), -radius * phi.cos());
                // Look at the corner: heading from the camera to (w/2, 0).
                let heading = (w / 2.0 - ca).atan2(-cb).to_degrees();
                poses.push(pose_from(ca, cb, heading, height));
            }
        }
        Scenario::RandomWalk => {
            let (mut psi, mut lat, mut sto) =
                (rng.range(-30.0, 30.0), rng.range(-1.2, 1.2), standoff);
            for _ in 0..n {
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
        }
        Scenario::LabelCloseup => {
            let sto = rng.range(1.2, 1.8);
            let psi = rng.range(-8.0, 8.0);
            let lateral = rng.range(-0.3, 0.3);
            for i in 0..n {
                poses.push(Pose {
                    psi_deg: psi,
                    lateral_m: lateral,
                    standoff_m: sto,
                    camera_height_m: sto * 1.1,
                });
                // Dark to overexposed.
                exposures[i] = 0.25 * (10.0f64).powf(t(i));
            }
        }
        Scenario::OpenWater => {
            for i in 0..n {
                poses.push(Pose {
                    psi_deg: 40.0 * (t(i) - 0.5),
                    lateral_m: 0.0,
                    standoff_m: standoff,
                    camera_height_m: height,
                });
            }
        }
    }
    (poses, exposures)
}

pub fn make_clip(scenario: Scenario, spec: ClipSpec, seed: u64) -> Result<Clip> {
    let mut rng = Rng::new(
        seed.wrapping_mul(31)
            .wrapping_add(scenario as u64 * 1_000_003),
    );
    let module = if scenario == Scenario::OpenWater {
        None
    } else {
        Some(random_module(&mut rng)?)
    };
    let env = random_environment(&mut rng, scenario);
    let (poses, exposures) = trajectory(scenario, spec.frames, module.as_ref(), &mut rng);
    Ok(Clip {
        scenario,
        spec,
        camera: Camera::from_hfov(spec.width, spec.height, spec.hfov_deg, spec.tilt_deg),
        module,
        env,
        poses,
        exposures,
    })
}

impl Clip {
    /// Renders frame `i` with a pose of the caller's choosing (for `sim`).
    pub fn render_pose(&self, pose: &Pose, exposure: f64, frame_seed: u64) -> Result<(Mat, Truth)> {
        let mut env = self.env.clone();
        env.exposure *= exposure;
        env.seed ^= frame_seed.wrapping_mul(0x9E37_79B9);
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

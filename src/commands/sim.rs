//! `rovvision sim`: the closed-loop field trial the thesis left as future
//! work. A simulated vehicle follows the suggestions on rendered frames.

use crate::cli::SimArgs;
use anyhow::Result;
use opencv::core::Mat;
use opencv::prelude::*;
use rovvision::error::{exit, usage_error};
use rovvision::output::write_atomic;
use rovvision::params::Params;
use rovvision::pipeline::{FrameAnalysis, Pipeline};
use rovvision::stages::suggestion::Suggestion;
use rovvision::synth::noise::Rng;
use rovvision::synth::{make_clip, pose_from, ClipSpec, Scenario};
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
struct Run {
    run: usize,
    start_psi_deg: f64,
    start_lateral_m: f64,
    start_standoff_m: f64,
    steps: usize,
    end_psi_deg: f64,
    end_lateral_m: f64,
    success: bool,
    suggestions: Vec<Suggestion>,
}

#[derive(Serialize)]
struct SimReport {
    runs: usize,
    successes: usize,
    success_rate: f64,
    median_steps_of_successes: Option<f64>,
    max_steps: usize,
    results: Vec<Run>,
}

pub fn sim(args: &SimArgs) -> Result<i32> {
    let params = args.analysis.params();
    params.validate().map_err(usage_error)?;
    if args.runs == 0 || args.steps == 0 {
        return Err(usage_error("--runs and --steps must be at least 1"));
    }
    let spec = ClipSpec {
        width: args.width,
        height: args.height,
        hfov_deg: params.camera.hfov_deg,
        tilt_deg: params.camera.tilt_deg,
        frames: 1,
    };
    let mut results = Vec::new();
    for run in 0..args.runs {
        results.push(run_one(args, &params, spec, run)?);
    }
    let report = summarise(results, args.steps);
    println!(
        "closed loop: {}/{} runs squared up (|psi| < 3 deg) and centred (|lateral| < 0.3 m): {:.1}%; median steps {}",
        report.successes,
        report.runs,
        100.0 * report.success_rate,
        report.median_steps_of_successes.map_or("-".into(), |m| format!("{m}"))
    );
    if let Some(path) = &args.json {
        let mut bytes = serde_json::to_vec_pretty(&report)?;
        bytes.push(b'\n');
        write_atomic(path, &bytes)?;
    }
    Ok(exit::OK)
}

/// The simulated vehicle in the module frame: position (a, b), m, and
/// heading, degrees; the camera height stays fixed over a run.
struct Vehicle {
    pos: [f64; 2],
    heading: f64,
    height: f64,
}

/// A run's random start: the stand-off, height, heading and lateral
/// offset drawn (in that order) from the run's seed.
struct Start {
    standoff: f64,
    psi0: f64,
    lat0: f64,
    vehicle: Vehicle,
}

impl Start {
    fn draw(seed: u64) -> Start {
        let mut rng = Rng::new(seed ^ 0x51);
        let standoff = rng.range(2.0, 3.5);
        let height = (standoff * rng.range(0.8, 1.2)).clamp(1.6, 3.6);
        let (psi0, lat0) = (rng.range(-35.0, 35.0), rng.range(-1.5, 1.5));
        let psi_r = psi0.to_radians();
        let (f, r) = ([psi_r.sin(), psi_r.cos()], [psi_r.cos(), -psi_r.sin()]);
        let pos = [
            -(lat0 * r[0] + standoff * f[0]),
            -(lat0 * r[1] + standoff * f[1]),
        ];
        Start {
            standoff,
            psi0,
            lat0,
            vehicle: Vehicle {
                pos,
                heading: psi0,
                height,
            },
        }
    }
}

impl Vehicle {
    /// Follows one suggestion as a pilot would: turn by the yaw correction
    /// (at most 15 degrees), sway by the lateral offset (at most the
    /// thesis's 0.85 m, and that much when the offset is unknown), or turn
    /// 10 degrees to search. Returns false on "hold": the run is over.
    fn follow(&mut self, a: &FrameAnalysis) -> bool {
        let h = self.heading.to_radians();
        let right = [h.cos(), -h.sin()];
        match a.suggestion {
            Suggestion::Hold => return false,
            Suggestion::RotateLeft | Suggestion::RotateRight => {
                let turn = a
                    .rotation
                    .map_or(0.0, |r| r.yaw_correction_deg)
                    .clamp(-15.0, 15.0);
                self.heading += turn;
            }
            Suggestion::MoveLeft | Suggestion::MoveRight => {
                let sway = a
                    .translation
                    .and_then(|t| t.offset_m)
                    .unwrap_or(if a.suggestion == Suggestion::MoveRight {
                        0.85
                    } else {
                        -0.85
                    })
                    .clamp(-0.85, 0.85);
                self.pos = [self.pos[0] + sway * right[0], self.pos[1] + sway * right[1]];
            }
            Suggestion::Search => self.heading += 10.0,
        }
        true
    }
}

/// One closed-loop run: render the vehicle's view, analyse it, follow the
/// suggestion, until "hold" or `args.steps` steps; the run succeeds when
/// the last frame's truth is square on (|psi| < 3 deg) and centred
/// (|lateral| < 0.3 m).
fn run_one(args: &SimArgs, params: &Params, spec: ClipSpec, run: usize) -> Result<Run> {
    let seed = args.seed.wrapping_mul(1_000_003).wrapping_add(run as u64);
    let clip = make_clip(Scenario::RandomWalk, spec, seed)?;
    let start = Start::draw(seed);
    let mut vehicle = start.vehicle;
    // The pipeline knows the camera's height above the top, as a pilot would.
    let mut params = params.clone();
    params.camera.camera_height_m = Some(vehicle.height);
    let pipeline = Pipeline::new(params);
    let mut suggestions = Vec::new();
    let mut steps = 0;
    let truth = loop {
        let pose = pose_from(
            vehicle.pos[0],
            vehicle.pos[1],
            vehicle.heading,
            vehicle.height,
        );
        let (img, truth) = clip.render_pose(&pose, 1.0, steps as u64)?;
        if steps >= args.steps {
            break truth;
        }
        let a = pipeline.analyze(&img)?;
        suggestions.push(a.suggestion);
        if let Some(dir) = &args.png_dir {
            let caption = format!(
                "run {run} step {steps}: truth psi {:+.1} lateral {:+.2} m",
                truth.psi_deg, truth.lateral_m
            );
            write_step_pngs(dir, run, steps, &img, &a, &caption)?;
        }
        if !vehicle.follow(&a) {
            break truth;
        }
        steps += 1;
    };
    let success =
        truth.structure_visible && truth.psi_deg.abs() < 3.0 && truth.lateral_m.abs() < 0.3;
    let (psi0, lat0) = (start.psi0, start.lat0);
    if !args.quiet {
        eprintln!(
            "run {run:3}: start psi {psi0:+6.1} lateral {lat0:+5.2} m -> {} after {steps:2} steps (psi {:+5.1}, lateral {:+5.2} m)",
            if success { "squared up and centred" } else { "FAILED" },
            truth.psi_deg,
            truth.lateral_m
        );
    }
    Ok(Run {
        run,
        start_psi_deg: psi0,
        start_lateral_m: lat0,
        start_standoff_m: start.standoff,
        steps,
        end_psi_deg: truth.psi_deg,
        end_lateral_m: truth.lateral_m,
        success,
        suggestions,
    })
}

/// `--png-dir`: the step's rendered frame (to rerun `frame` on it) and
/// the same frame annotated with the analysis and `caption`, to see why a
/// run failed.
fn write_step_pngs(
    dir: &Path,
    run: usize,
    steps: usize,
    img: &Mat,
    a: &FrameAnalysis,
    caption: &str,
) -> Result<()> {
    let mut canvas = img.try_clone()?;
    rovvision::annotate::draw(&mut canvas, a, caption)?;
    std::fs::create_dir_all(dir).map_err(|e| {
        rovvision::error::output_error(format!("cannot create {}: {e}", dir.display()))
    })?;
    rovvision::output::write_png(
        &dir.join(format!("run{run:03}_step{steps:02}_frame.png")),
        img,
    )?;
    rovvision::output::write_png(
        &dir.join(format!("run{run:03}_step{steps:02}.png")),
        &canvas,
    )?;
    Ok(())
}

/// The report over all runs: success rate, and the median number of
/// steps of the successful runs (None when no run succeeded).
fn summarise(results: Vec<Run>, max_steps: usize) -> SimReport {
    let successes = results.iter().filter(|r| r.success).count();
    let mut steps: Vec<usize> = results
        .iter()
        .filter(|r| r.success)
        .map(|r| r.steps)
        .collect();
    steps.sort_unstable();
    let median = (!steps.is_empty()).then(|| {
        let n = steps.len();
        if n % 2 == 1 {
            steps[n / 2] as f64
        } else {
            (steps[n / 2 - 1] + steps[n / 2]) as f64 / 2.0
        }
    });
    SimReport {
        runs: results.len(),
        successes,
        success_rate: successes as f64 / results.len() as f64,
        median_steps_of_successes: median,
        max_steps,
        results,
    }
}

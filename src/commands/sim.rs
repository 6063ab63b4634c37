//! `rovvision sim`: the closed-loop field trial the thesis left as future
//! work. A simulated vehicle follows the suggestions on rendered frames.

use crate::cli::SimArgs;
use anyhow::Result;
use opencv::prelude::*;
use rovvision::error::{exit, usage_error};
use rovvision::output::write_atomic;
use rovvision::pipeline::Pipeline;
use rovvision::stages::suggestion::Suggestion;
use rovvision::synth::noise::Rng;
use rovvision::synth::{make_clip, pose_from, ClipSpec, Scenario};
use serde::Serialize;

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
    let mut params = args.analysis.params();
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
        let seed = args.seed.wrapping_mul(1_000_003).wrapping_add(run as u64);
        let clip = make_clip(Scenario::RandomWalk, spec, seed)?;
        let mut rng = Rng::new(seed ^ 0x51);
        let standoff = rng.range(2.0, 3.5);
        let height = (standoff * rng.range(0.8, 1.2)).clamp(1.6, 3.6);
        let (psi0, lat0) = (rng.range(-35.0, 35.0), rng.range(-1.5, 1.5));
        // Vehicle state in the module frame: position (a, b) and heading.
        let (psi_r, mut heading) = (psi0.to_radians(), psi0);
        let (f, r) = ([psi_r.sin(), psi_r.cos()], [psi_r.cos(), -psi_r.sin()]);
        let mut pos = [
            -(lat0 * r[0] + standoff * f[0]),
            -(lat0 * r[1] + standoff * f[1]),
        ];
        // The pipeline knows the camera's height above the top, as a pilot would.
        params.camera.camera_height_m = Some(height);
        let pipeline = Pipeline::new(params.clone());
        let mut suggestions = Vec::new();
        let mut steps = 0;
        let truth = loop {
            let pose = pose_from(pos[0], pos[1], heading, height);
            let (img, truth) = clip.render_pose(&pose, 1.0, steps as u64)?;
            if steps >= args.steps {
                break truth;
            }
            let a = pipeline.analyze(&img)?;
            suggestions.push(a.suggestion);
            if let Some(dir) = &args.png_dir {
                let mut canvas = img.try_clone()?;
                let caption = format!(
                    "run {run} step {steps}: truth psi {:+.1} lateral {:+.2} m",
                    truth.psi_deg, truth.lateral_m
                );
                rovvision::annotate::draw(&mut canvas, &a, &caption)?;
                std::fs::create_dir_all(dir).map_err(|e| {
                    rovvision::error::output_error(format!("cannot create {}: {e}", dir.display()))
                })?;
                // The rendered frame itself, to rerun `frame` on it.
                rovvision::output::write_png(
                    &dir.join(format!("run{run:03}_step{steps:02}_frame.png")),
                    &img,
                )?;
                rovvision::output::write_png(
                    &dir.join(format!("run{run:03}_step{steps:02}.png")),
                    &canvas,
                )?;
            }
            let h = heading.to_radians();
            let right = [h.cos(), -h.sin()];
            match a.suggestion {
                Suggestion::Hold => break truth,
                Suggestion::RotateLeft | Suggestion::RotateRight => {
                    let turn = a
                        .rotation
                        .map_or(0.0, |r| r.yaw_correction_deg)
                        .clamp(-15.0, 15.0);
                    heading += turn;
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
                    pos = [pos[0] + sway * right[0], pos[1] + sway * right[1]];
                }
                Suggestion::Search => heading += 10.0,
            }
            steps += 1;
        };
        let success =
            truth.structure_visible && truth.psi_deg.abs() < 3.0 && truth.lateral_m.abs() < 0.3;
        if !args.quiet {
            eprintln!(
                "run {run:3}: start psi {psi0:+6.1} lateral {lat0:+5.2} m -> {} after {steps:2} steps (psi {:+5.1}, lateral {:+5.2} m)",
                if success { "squared up and centred" } else { "FAILED" },
                truth.psi_deg,
                truth.lateral_m
            );
        }
        results.push(Run {
            run,
            start_psi_deg: psi0,
            start_lateral_m: lat0,
            start_standoff_m: standoff,
            steps,
            end_psi_deg: truth.psi_deg,
            end_lateral_m: truth.lateral_m,
            success,
            suggestions,
        });
    }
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
    let report = SimReport {
        runs: results.len(),
        successes,
        success_rate: successes as f64 / results.len() as f64,
        median_steps_of_successes: median,
        max_steps: args.steps,
        results,
    };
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

//! `rovvision eval`: score guidance against ground truth.

use crate::cli::EvalArgs;
use anyhow::Result;
use rovvision::error::{exit, input_error, usage_error};
use rovvision::eval::{evaluate, read_jsonl};
use rovvision::output::write_atomic;
use rovvision::pipeline::Pipeline;
use rovvision::runner::{analyse_video, default_threads};
use serde_json::Value;
use std::path::PathBuf;

pub fn eval(args: &EvalArgs) -> Result<i32> {
    let (mut truth, mut guidance): (Vec<Value>, Vec<Value>) = (Vec::new(), Vec::new());
    // Frames of several clips are told apart by an offset per clip.
    let mut offset = 0u64;
    let mut add =
        |t: Vec<Value>, g: Vec<Value>, truth: &mut Vec<Value>, guidance: &mut Vec<Value>| {
            let span = t
                .iter()
                .filter_map(|v| v["frame"].as_u64())
                .max()
                .map_or(0, |m| m + 1);
            for mut v in t {
                if let Some(f) = v["frame"].as_u64() {
                    v["frame"] = (f + offset).into();
                }
                truth.push(v);
            }
            for mut v in g {
                if let Some(f) = v["frame"].as_u64() {
                    v["frame"] = (f + offset).into();
                }
                guidance.push(v);
            }
            offset += span;
        };
    if let Some(set) = &args.set {
        let params = args.analysis.params();
        params.validate().map_err(usage_error)?;
        // Video runs: plates are read in frame order while unresolved.
        let pipeline = Pipeline::new(params).deferring_reading();
        let mut gts: Vec<PathBuf> = std::fs::read_dir(set)
            .map_err(|e| input_error(format!("cannot read {}: {e}", set.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().ends_with(".gt.jsonl"))
            .collect();
        gts.sort();
        if gts.is_empty() {
            return Err(input_error(format!(
                "{} holds no *.gt.jsonl files (make a set with `rovvision synth`)",
                set.display()
            )));
        }
        for gt in gts {
            let video = PathBuf::from(gt.to_string_lossy().replace(".gt.jsonl", ".mp4"));
            let t = read_jsonl(&gt)?;
            // The truth records the camera each clip was drawn with; it is
            // the one to analyse with unless the options name another.
            let own;
            let pipeline = match clip_camera(&t).filter(|_| !args.analysis.camera_given()) {
                Some((hfov, tilt)) => {
                    let mut p = pipeline.params().clone();
                    p.camera.hfov_deg = hfov;
                    p.camera.tilt_deg = tilt;
                    p.validate()
                        .map_err(|e| input_error(format!("{}: {e}", gt.display())))?;
                    own = Pipeline::new(p).deferring_reading();
                    &own
                }
                None => &pipeline,
            };
            let lines = analyse_video(&video, pipeline, 1, default_threads())?;
            let g = lines
                .iter()
                .map(serde_json::to_value)
                .collect::<Result<Vec<_>, _>>()?;
            add(t, g, &mut truth, &mut guidance);
        }
    } else {
        if args.truth.is_empty() || args.truth.len() != args.guidance.len() {
            return Err(usage_error(
                "give --set DIR, or as many --truth FILE as --guidance FILE (in pairs)",
            ));
        }
        for (t, g) in args.truth.iter().zip(&args.guidance) {
            let g = if g.is_dir() {
                g.join("guidance.jsonl")
            } else {
                g.clone()
            };
            add(read_jsonl(t)?, read_jsonl(&g)?, &mut truth, &mut guidance);
        }
    }
    let report = evaluate(&guidance, &truth)?;
    if let Some(path) = &args.json {
        let mut bytes = serde_json::to_vec_pretty(&report)?;
        bytes.push(b'\n');
        write_atomic(path, &bytes)?;
    }
    print!("{}", report.table());
    Ok(exit::OK)
}

/// The camera (`hfov_deg`, `tilt_deg`) of a clip's first truth line, if
/// it records one.
fn clip_camera(truth: &[Value]) -> Option<(f64, f64)> {
    let first = truth.first()?;
    Some((first["hfov_deg"].as_f64()?, first["tilt_deg"].as_f64()?))
}

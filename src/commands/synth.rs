//! `rovvision synth`: render seeded clips or stills with ground truth.

use crate::cli::SynthArgs;
use anyhow::Result;
use rovvision::error::{exit, output_error, usage_error};
use rovvision::output::{self, write_atomic};
use rovvision::synth::{make_clip, ClipSpec, Scenario};
use rovvision::video::{Codec, VideoOut};
use std::io::Write;

pub fn synth(args: &SynthArgs) -> Result<i32> {
    let scenarios: Vec<Scenario> =
        if args.scenario.is_empty() || args.scenario.iter().any(|s| s == "all") {
            Scenario::ALL.to_vec()
        } else {
            args.scenario
                .iter()
                .map(|s| {
                    Scenario::parse(s).ok_or_else(|| {
                        let names: Vec<_> = Scenario::ALL.iter().map(|x| x.name()).collect();
                        usage_error(format!(
                            "unknown scenario '{s}' (one of: all, {})",
                            names.join(", ")
                        ))
                    })
                })
                .collect::<Result<_>>()?
        };
    // Written so that NaN fails the check too.
    let angles_ok =
        args.hfov_deg > 0.0 && args.hfov_deg < 180.0 && args.tilt_deg > 0.0 && args.tilt_deg < 90.0;
    if !angles_ok {
        return Err(usage_error(
            "--hfov-deg must be in (0, 180) and --tilt-deg in (0, 90)",
        ));
    }
    if args.width < 32 || args.height < 32 || args.width % 2 == 1 || args.height % 2 == 1 {
        return Err(usage_error(
            "--width and --height must be even and at least 32",
        ));
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| output_error(format!("cannot create {}: {e}", args.out.display())))?;
    let spec = ClipSpec {
        width: args.width,
        height: args.height,
        hfov_deg: args.hfov_deg,
        tilt_deg: args.tilt_deg,
        frames: args.frames,
    };
    for scenario in &scenarios {
        let clip = make_clip(*scenario, spec, args.seed)?;
        let name = scenario.name();
        let mut gt = Vec::new();
        let mut video = if args.stills {
            std::fs::create_dir_all(args.out.join(name)).map_err(|e| {
                output_error(format!(
                    "cannot create {}: {e}",
                    args.out.join(name).display()
                ))
            })?;
            None
        } else {
            Some(VideoOut::create(
                &args.out.join(format!("{name}.mp4")),
                args.fps,
                args.width,
                args.height,
                Codec::H264,
            )?)
        };
        for i in 0..args.frames {
            let (img, truth) = clip.render_frame(i)?;
            match video.as_mut() {
                Some(v) => v.write(&img)?,
                None => {
                    output::write_png(&args.out.join(name).join(format!("frame_{i:06}.png")), &img)?
                }
            }
            let mut line = serde_json::to_value(&truth)?;
            line["frame"] = serde_json::json!(i);
            line["pts_ms"] =
                serde_json::json!((i as f64 * 1000.0 / args.fps * 1000.0).round() / 1000.0);
            line["scenario"] = serde_json::json!(name);
            writeln!(gt, "{}", serde_json::to_string(&line)?)?;
        }
        if let Some(v) = video {
            v.finish()?;
        }
        write_atomic(&args.out.join(format!("{name}.gt.jsonl")), &gt)?;
        if !args.quiet {
            eprintln!(
                "rovvision: {name}: {} frames -> {}",
                args.frames,
                args.out.display()
            );
        }
    }
    Ok(exit::OK)
}

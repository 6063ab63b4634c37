//! `rovvision bench`: decode-only against analysis, side by side in one run.

use crate::cli::BenchArgs;
use anyhow::Result;
use opencv::core::Mat;
use rovvision::error::{exit, usage_error};
use rovvision::output::write_atomic;
use rovvision::params::Params;
use rovvision::pipeline::{Pipeline, StageTimings};
use rovvision::report::GuidanceLine;
use rovvision::resources::{cpu_seconds, peak_rss_bytes, reset_peak_rss};
use rovvision::runner::{configure_opencv_threads, run_frames, RunOptions, StopFlag};
use rovvision::temporal::VideoFilter;
use rovvision::video::VideoSource;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(Serialize, Debug)]
struct Pass {
    name: String,
    threads: usize,
    analysis_height: u32,
    label_height: u32,
    frames: u64,
    wall_s: f64,
    fps: f64,
    /// CPU seconds (all threads) per frame, in milliseconds.
    cpu_ms_per_frame: f64,
    peak_rss_mb: Option<f64>,
    /// Mean wall milliseconds per frame, by stage (analysis passes).
    stage_ms: BTreeMap<&'static str, f64>,
}

struct Meter {
    wall: Instant,
    cpu: f64,
}

impl Meter {
    fn start() -> Self {
        reset_peak_rss();
        Meter {
            wall: Instant::now(),
            cpu: cpu_seconds(),
        }
    }

    fn finish(
        self,
        name: String,
        threads: usize,
        heights: (u32, u32),
        frames: u64,
        stages: [f64; 7],
    ) -> Pass {
        let wall = self.wall.elapsed().as_secs_f64();
        let n = frames.max(1) as f64;
        Pass {
            name,
            threads,
            analysis_height: heights.0,
            label_height: heights.1,
            frames,
            wall_s: wall,
            fps: frames as f64 / wall.max(1e-9),
            cpu_ms_per_frame: (cpu_seconds() - self.cpu) * 1000.0 / n,
            peak_rss_mb: peak_rss_bytes().map(|b| b as f64 / (1024.0 * 1024.0)),
            stage_ms: StageTimings::NAMES
                .iter()
                .zip(stages)
                .map(|(k, v)| (*k, v * 1000.0 / n))
                .collect(),
        }
    }
}

/// Decodes and converts every frame as `guide` does, and nothing else.
fn decode_only(args: &BenchArgs) -> Result<Pass> {
    let mut source = VideoSource::open(&args.video)?;
    let meter = Meter::start();
    let mut frame = Mat::default();
    let mut frames = 0u64;
    while args.frames == 0 || frames < args.frames {
        if source.next_frame().is_none() {
            break;
        }
        if source.retrieve(&mut frame)? {
            frames += 1;
        }
    }
    Ok(meter.finish("decode only".into(), 1, (0, 0), frames, [0.0; 7]))
}

fn analyse(args: &BenchArgs, name: &str, params: Params, threads: usize) -> Result<Pass> {
    let mut source = VideoSource::open(&args.video)?;
    let heights = (params.frame.analysis_height, params.label_height());
    let pipeline = Pipeline::new(params).deferring_reading();
    configure_opencv_threads(threads)?;
    // What guide does to each frame after its analysis, in frame order:
    // the reference track, the confidence gate, the plate texts.
    let mut filter = VideoFilter::new(&pipeline);
    let opts = RunOptions {
        threads,
        max_frames: (args.frames > 0).then_some(args.frames),
        ..RunOptions::default()
    };
    let stop = StopFlag::new(false);
    let meter = Meter::start();
    let (mut frames, mut stages) = (0u64, [0.0f64; 7]);
    let mut sink = std::io::sink();
    run_frames(&mut source, &pipeline, &opts, &stop, |r| {
        if let Ok(a) = &r.analysis {
            let mut a = a.clone();
            filter.apply(&pipeline, r.pos.pts_ms, &mut a, &r.frame);
            let a = &a;
            // The JSON line is made and serialised as `guide` does.
            serde_json::to_writer(&mut sink, &GuidanceLine::new(r.pos.index, r.pos.pts_ms, a))?;
            for (acc, v) in stages.iter_mut().zip(a.timings.values()) {
                *acc += v;
            }
            frames += 1;
        }
        Ok(())
    })?;
    Ok(meter.finish(name.into(), threads, heights, frames, stages))
}

/// Runs the passes and prints their table: decode only, the `guide`
/// analysis, the full-resolution baseline where asked, and decode only
/// again; the JSON report where `--json` names a file.
pub fn bench(args: &BenchArgs) -> Result<i32> {
    let params = args.analysis.params();
    params.validate().map_err(usage_error)?;
    let threads = args.workers.threads();
    let info = VideoSource::open(&args.video)?.info().clone();
    eprintln!(
        "rovvision bench: {} ({}x{}, {}), {} frames per pass",
        info.path,
        info.width,
        info.height,
        info.codec,
        if args.frames == 0 {
            "all".to_string()
        } else {
            args.frames.to_string()
        }
    );
    let (passes, decode_fps) = run_passes(args, &params, threads)?;
    let guide_fps = passes[1].fps;
    let mut table = pass_table(&passes, decode_fps);
    if args.baseline {
        table += &format!(
            "guide / full-resolution pipeline: {:.2}x\n",
            guide_fps / passes[2].fps.max(1e-9)
        );
    }
    table += &stage_table(&passes);
    print!("{table}");
    if let Some(path) = &args.json {
        let doc = serde_json::json!({
            "video": info,
            "decode_fps": decode_fps,
            "guide_over_decode": guide_fps / decode_fps,
            "passes": passes,
        });
        let mut bytes = serde_json::to_vec_pretty(&doc)?;
        bytes.push(b'\n');
        write_atomic(path, &bytes)?;
    }
    Ok(exit::OK)
}

/// The passes in table order, and the decode-only speed the others are
/// measured against: the mean of a decode pass first and one last, as
/// the machine's speed may drift over the run.
fn run_passes(args: &BenchArgs, params: &Params, threads: usize) -> Result<(Vec<Pass>, f64)> {
    let mut passes = vec![decode_only(args)?];
    passes.push(analyse(args, "guide", params.clone(), threads)?);
    if args.baseline {
        let mut full = params.clone();
        full.frame.analysis_height = 0;
        full.frame.label_height = Some(0);
        passes.push(analyse(args, "full-resolution, 1 thread", full, 1)?);
    }
    // Decode once more at the end: the machine's speed may drift.
    let again = decode_only(args)?;
    let decode_fps = 0.5 * (passes[0].fps + again.fps);
    eprintln!(
        "decode-only frames/s: {:.1} (first) and {:.1} (last pass), mean {decode_fps:.1}",
        passes[0].fps, again.fps
    );
    passes.push(Pass {
        name: "decode only (again)".into(),
        ..again
    });
    Ok((passes, decode_fps))
}

/// One row a pass, with its speed over the mean decode-only speed.
fn pass_table(passes: &[Pass], decode_fps: f64) -> String {
    let mut table = format!(
        "{:<28} {:>7} {:>11} {:>8} {:>9} {:>9} {:>12} {:>9}\n",
        "pass",
        "threads",
        "rows l/lab",
        "frames",
        "frames/s",
        "x decode",
        "CPU ms/frame",
        "peak MB"
    );
    for p in passes {
        table += &format!(
            "{:<28} {:>7} {:>11} {:>8} {:>9.1} {:>9.2} {:>12.1} {:>9}\n",
            p.name,
            p.threads,
            rows(p),
            p.frames,
            p.fps,
            p.fps / decode_fps,
            p.cpu_ms_per_frame,
            p.peak_rss_mb.map_or("-".into(), |m| format!("{m:.0}"))
        );
    }
    table
}

/// The rows a pass analysed lines and labels at ("native" for the frame's
/// own), "-" for a decode-only pass, which analyses nothing.
fn rows(p: &Pass) -> String {
    if p.name.starts_with("decode") {
        return "-".to_string();
    }
    let rows = |h: u32| {
        if h == 0 {
            "native".to_string()
        } else {
            h.to_string()
        }
    };
    format!("{}/{}", rows(p.analysis_height), rows(p.label_height))
}

/// The mean wall time of each stage, a column per analysis pass (the
/// decode-only passes have no stages).
fn stage_table(passes: &[Pass]) -> String {
    let mut table = "\nstage wall ms per frame (per worker):\n".to_string();
    let analysed: Vec<&Pass> = passes
        .iter()
        .filter(|p| !p.name.starts_with("decode"))
        .collect();
    table += &format!("{:<24}", "stage");
    for p in &analysed {
        table += &format!(" {:>26}", p.name);
    }
    table += "\n";
    for stage in StageTimings::NAMES {
        table += &format!("{stage:<24}");
        for p in &analysed {
            table += &format!(" {:>26.2}", p.stage_ms[stage]);
        }
        table += "\n";
    }
    table
}

//! The subcommands: options in, files and exit codes out.

pub mod batch;
pub mod bench;
pub mod diff;
pub mod eval;
pub mod sim;
pub mod synth;

use crate::cli::{FrameArgs, GuideArgs, ParamsArgs};
use anyhow::{Context, Result};
use opencv::imgcodecs;
use opencv::prelude::*;
use rovvision::annotate;
use rovvision::capture::{self, capture_stderr};
use rovvision::error::{check_input_file, exit, input_error, usage_error};
use rovvision::interrupt;
use rovvision::output::{self, OutputDir, GUIDANCE_FILE, SUMMARY_FILE};
use rovvision::params::{Departure, Params};
use rovvision::pipeline::{Pipeline, StageTimings};
use rovvision::report::GuidanceLine;
use rovvision::runner::{configure_opencv_threads, run_frames, RunOptions};
use rovvision::stages::preprocess::to_bgr8;
use rovvision::stages::suggestion::Suggestion;
use rovvision::temporal::ReferenceTracker;
use rovvision::timeline::{self, TimelinePoint};
use rovvision::video::{Codec, VideoInfo, VideoOut, VideoSource};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn validated(params: Params) -> Result<Params> {
    params.validate().map_err(usage_error)?;
    Ok(params)
}

/// `rovvision departures`: the switches `--without` takes.
pub fn departures() -> Result<i32> {
    print_stdout(&rovvision::params::departures::markdown_table())?;
    Ok(exit::OK)
}

/// `rovvision params`: every declared analysis parameter.
pub fn params(args: &ParamsArgs) -> Result<i32> {
    let text = if args.markdown {
        rovvision::params::markdown_table()
    } else {
        rovvision::params::plain_table()
    };
    print_stdout(&text)?;
    Ok(exit::OK)
}

/// Writes to stdout; a closed pipe (`| head`) ends quietly, not in a panic.
fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("writing to stdout"),
    }
}

pub fn frame(args: &FrameArgs) -> Result<i32> {
    let params = validated(args.analysis.params())?;
    let path = &args.image;
    let shown = path.display();
    check_input_file(path, "image")?;
    // libpng prints its own "libpng error: ..." line: fold it into ours.
    let (decoded, said) =
        capture_stderr(|| imgcodecs::imread(path.as_os_str(), imgcodecs::IMREAD_UNCHANGED));
    let said = capture::one_line(&said);
    let raw = decoded.map_err(|e| input_error(decode_failure(path, &e.message)))?;
    if raw.empty() {
        let detail = if said.is_empty() {
            String::new()
        } else {
            format!(": {said}")
        };
        return Err(input_error(format!(
            "{shown} is not a readable image (unknown format or damaged{detail})"
        )));
    }
    let bgr = to_bgr8(&raw).map_err(|e| input_error(format!("{shown}: {e}")))?;
    let pipeline = Pipeline::new(params);
    let analysis = pipeline.analyze(&bgr)?;
    let line = GuidanceLine::new(0, 0.0, &analysis);
    if let Some(png) = &args.png {
        let mut canvas = bgr.try_clone()?;
        annotate::draw(
            &mut canvas,
            &analysis,
            &path.file_name().unwrap_or_default().to_string_lossy(),
        )?;
        output::write_png(png, &canvas)?;
    }
    let text = if args.pretty {
        serde_json::to_string_pretty(&line)?
    } else {
        serde_json::to_string(&line)?
    };
    print_stdout(&(text + "\n"))?;
    Ok(exit::OK)
}

/// Why OpenCV's imread threw, in words.
fn decode_failure(path: &Path, opencv_message: &str) -> String {
    let shown = path.display();
    if opencv_message.contains("CV_IO_MAX_IMAGE_PIXELS") {
        let size = image::image_dimensions(path)
            .map(|(w, h)| format!(" ({w}x{h})"))
            .unwrap_or_default();
        return format!(
            "{shown} declares an image too large to decode{size}: over 2^30 pixels, \
OpenCV's limit (environment variable CV_IO_MAX_IMAGE_PIXELS)"
        );
    }
    format!("cannot decode {shown}: {}", opencv_message.trim())
}

#[derive(Serialize)]
struct GuideOptions<'a> {
    stride: u64,
    start_s: Option<f64>,
    end_s: Option<f64>,
    png_every: u64,
    video_out: bool,
    params: &'a Params,
}

#[derive(Serialize)]
struct Summary<'a> {
    tool: ToolInfo,
    input: &'a VideoInfo,
    options: GuideOptions<'a>,
    frames_decoded: u64,
    frames_analysed: u64,
    frames_failed: u64,
    decode_failures: u64,
    suggestions: BTreeMap<&'static str, u64>,
    wall_s: f64,
    fps: f64,
    /// Mean wall milliseconds per analysed frame, by stage.
    stage_ms: BTreeMap<&'static str, f64>,
    complete: bool,
    /// Stopped by SIGINT/SIGTERM: the frames before it are all analysed.
    interrupted: bool,
    incomplete_reason: Option<String>,
    outputs: Outputs,
}

#[derive(Serialize)]
struct ToolInfo {
    name: &'static str,
    version: &'static str,
}

#[derive(Serialize)]
struct Outputs {
    guidance: &'static str,
    frames: Vec<String>,
    video: Option<&'static str>,
    timeline: &'static str,
    report: &'static str,
}

/// `timeline.png` and `report.html`: the plot of the run and a page with
/// the key figures, the plot and up to 12 keyframes, all inline.
fn write_report(
    out: &OutputDir,
    points: &[TimelinePoint],
    frames: &[String],
    offset_unit: &str,
    facts: &[(String, String)],
    title: &str,
) -> Result<()> {
    let plot = timeline::draw(points, offset_unit)?;
    let plot_png = output::encode_png(&plot)?;
    output::write_atomic(&out.path("timeline.png"), &plot_png)?;
    let picks: Vec<&String> = if frames.len() <= 12 {
        frames.iter().collect()
    } else {
        (0..12)
            .map(|i| &frames[i * (frames.len() - 1) / 11])
            .collect()
    };
    let mut keyframes = Vec::new();
    for rel in picks {
        let img = imgcodecs::imread(out.path(rel).as_os_str(), imgcodecs::IMREAD_COLOR)?;
        if img.empty() {
            continue;
        }
        let thumb = timeline::thumbnail(&img, 320)?;
        keyframes.push((rel.clone(), output::encode_png(&thumb)?));
    }
    let page = timeline::html(title, facts, &plot_png, &keyframes);
    output::write_atomic(&out.path("report.html"), page.as_bytes())?;
    Ok(())
}

fn default_out_dir(video: &Path) -> PathBuf {
    let stem = video
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "video".into());
    PathBuf::from(format!("{stem}.rovvision"))
}

pub fn guide(args: &GuideArgs) -> Result<i32> {
    let params = validated(args.analysis.params())?;
    if let (Some(s), Some(e)) = (args.start, args.end) {
        if e < s {
            return Err(usage_error(format!("--end ({e}) is before --start ({s})")));
        }
    }
    let started = Instant::now();
    let mut source = VideoSource::open(&args.video)?;
    let info = source.info().clone();
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.video));
    let out = OutputDir::prepare(&out_dir)?;
    let mut jsonl = out.guidance_writer()?;
    let mut video = if args.video_out {
        let fps = if info.fps > 0.0 {
            info.fps / args.stride as f64
        } else {
            25.0
        };
        Some(VideoOut::create(
            &out.path("annotated.mp4"),
            fps,
            info.width,
            info.height,
            Codec::Mpeg4,
        )?)
    } else {
        None
    };
    let pipeline = Pipeline::new(params.clone());
    let progress = !args.quiet && std::io::stderr().is_terminal();
    let threads = args.workers.threads();
    configure_opencv_threads(threads)?;
    let run_opts = RunOptions {
        threads,
        stride: args.stride,
        start_ms: args.start.map(|s| s * 1000.0),
        end_ms: args.end.map(|s| s * 1000.0),
        max_frames: None,
        debug_stages: args.debug_stages.clone(),
    };

    let mut counts: BTreeMap<&'static str, u64> =
        Suggestion::ALL.iter().map(|s| (s.as_str(), 0)).collect();
    let (mut analysed, mut failed) = (0u64, 0u64);
    let mut frames_written = Vec::new();
    let mut first_error: Option<String> = None;
    let mut last_progress = Instant::now();
    let mut stage_sum = [0.0f64; 7];
    let mut timeline_points = timeline::Timeline::new(2000);
    let mut tracker = ReferenceTracker::new();

    let stats = run_frames(
        &mut source,
        &pipeline,
        &run_opts,
        &interrupt::STOP,
        |result| {
            let pos = result.pos;
            let mut tracked;
            let analysis = match &result.analysis {
                Ok(a) if params.departures.on(Departure::TrackReference) => {
                    tracked = a.clone();
                    tracker.apply(&pipeline, pos.pts_ms, &mut tracked);
                    &tracked
                }
                Ok(a) => a,
                Err(e) => {
                    failed += 1;
                    first_error.get_or_insert_with(|| format!("frame {}: {e}", pos.index));
                    return Ok(());
                }
            };
            for (acc, v) in stage_sum.iter_mut().zip(analysis.timings.values()) {
                *acc += v;
            }
            let line = GuidanceLine::new(pos.index, pos.pts_ms, analysis);
            jsonl.write(&line)?;
            timeline_points.push(TimelinePoint::of(&line));
            *counts.entry(analysis.suggestion.as_str()).or_default() += 1;
            let want_png = args.png_every > 0 && analysed % args.png_every == 0;
            if want_png || video.is_some() {
                let mut canvas = to_bgr8(&result.frame)?;
                let caption = format!("frame {}  {:.2} s", pos.index, pos.pts_ms / 1000.0);
                annotate::draw(&mut canvas, analysis, &caption)?;
                if want_png {
                    let path = out.frame_png(pos.index);
                    output::write_png(&path, &canvas)?;
                    frames_written.push(format!(
                        "{}/{}",
                        output::FRAMES_DIR,
                        path.file_name().unwrap().to_string_lossy()
                    ));
                }
                if let Some(v) = video.as_mut() {
                    v.write(&canvas)?;
                }
            }
            analysed += 1;
            if progress && last_progress.elapsed().as_secs_f64() >= 1.0 {
                last_progress = Instant::now();
                let fps = analysed as f64 / started.elapsed().as_secs_f64();
                eprint!("\rrovvision: {analysed} frames analysed ({fps:.1} frames/s)   ");
            }
            Ok(())
        },
    )?;
    if progress {
        eprintln!();
    }
    jsonl.finish()?;
    if let Some(v) = video {
        v.finish()?;
    }
    let decoded = stats.decoded;
    let reached_end = stats.reached_end;
    let last_index = stats.last_index;

    let mut reasons = Vec::new();
    if failed > 0 {
        reasons.push(format!(
            "{failed} frame(s) failed; first: {}",
            first_error.unwrap_or_default()
        ));
    }
    if source.failed_reads > 0 {
        reasons.push(format!(
            "{} unreadable frame(s) skipped in the stream",
            source.failed_reads
        ));
    }
    let signal = interrupt::received();
    if let Some(sig) = signal {
        reasons.push(format!(
            "interrupted by {} after {decoded} decoded frame(s)",
            interrupt::name(sig)
        ));
    }
    let seen = last_index.map_or(0, |i| i + 1);
    let reported = info.frames_reported;
    // Containers estimate counts from duration for some formats: allow 2%.
    if !reached_end
        && !stats.stopped
        && reported > 0
        && (seen as f64) < reported as f64 * 0.98 - 1.0
    {
        reasons.push(format!(
            "stream ended after {seen} of {reported} frames the container reports"
        ));
    }
    let complete = reasons.is_empty();
    let wall = started.elapsed().as_secs_f64();
    let summary = Summary {
        tool: ToolInfo {
            name: "rovvision",
            version: env!("CARGO_PKG_VERSION"),
        },
        input: &info,
        options: GuideOptions {
            stride: args.stride,
            start_s: args.start,
            end_s: args.end,
            png_every: args.png_every,
            video_out: args.video_out,
            params: &params,
        },
        frames_decoded: decoded,
        frames_analysed: analysed,
        frames_failed: failed,
        decode_failures: source.failed_reads,
        suggestions: counts,
        wall_s: (wall * 1000.0).round() / 1000.0,
        fps: if wall > 0.0 {
            ((analysed as f64 / wall) * 100.0).round() / 100.0
        } else {
            0.0
        },
        stage_ms: StageTimings::NAMES
            .iter()
            .zip(stage_sum)
            .map(|(n, v)| {
                (
                    *n,
                    ((v * 1000.0 / analysed.max(1) as f64) * 100.0).round() / 100.0,
                )
            })
            .collect(),
        complete,
        interrupted: signal.is_some(),
        incomplete_reason: (!complete).then(|| reasons.join("; ")),
        outputs: Outputs {
            guidance: GUIDANCE_FILE,
            frames: frames_written,
            video: args.video_out.then_some("annotated.mp4"),
            timeline: "timeline.png",
            report: "report.html",
        },
    };
    let mut facts = vec![
        ("input".to_string(), info.path.clone()),
        (
            "video".to_string(),
            format!(
                "{}x{}, {:.2} frames/s, {}",
                info.width, info.height, info.fps, info.codec
            ),
        ),
        (
            "frames".to_string(),
            format!(
                "{} decoded, {} analysed, {} failed",
                summary.frames_decoded, summary.frames_analysed, summary.frames_failed
            ),
        ),
        (
            "run".to_string(),
            format!("{:.1} s, {:.1} frames/s", summary.wall_s, summary.fps),
        ),
        (
            "complete".to_string(),
            summary
                .incomplete_reason
                .clone()
                .map_or("yes".into(), |r| format!("no: {r}")),
        ),
    ];
    facts.extend(
        summary
            .suggestions
            .iter()
            .map(|(k, v)| (format!("suggestion {k}"), v.to_string())),
    );
    let offset_unit = if params.camera.camera_height_m.is_some() {
        "m"
    } else {
        "px"
    };
    write_report(
        &out,
        timeline_points.points(),
        &summary.outputs.frames,
        offset_unit,
        &facts,
        &format!("rovvision: {}", info.path),
    )?;
    let mut bytes = serde_json::to_vec_pretty(&summary)?;
    bytes.push(b'\n');
    output::write_atomic(&out.path(SUMMARY_FILE), &bytes)?;
    if !args.quiet {
        eprintln!(
            "rovvision: {analysed} frames analysed in {wall:.1} s ({:.1} frames/s) -> {}",
            summary.fps,
            out_dir.display()
        );
    }
    if let Some(sig) = signal {
        eprintln!(
            "rovvision: interrupted: {analysed} frames analysed and written; summary marked incomplete"
        );
        Ok(interrupt::exit_code(sig))
    } else if complete {
        Ok(exit::OK)
    } else {
        eprintln!(
            "rovvision: warning: incomplete: {}",
            summary.incomplete_reason.as_deref().unwrap_or("")
        );
        Ok(exit::PARTIAL)
    }
}

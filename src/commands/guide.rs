//! `rovvision guide`: a video in; guidance lines, keyframes, the annotated
//! video, the timeline, the report and the summary out.
//!
//! The steps: open the input and the outputs, run the frames (each result
//! goes to [`FrameSink`]), then say whether the run is complete, write the
//! summary and the report, and pick the exit code.

use super::{validated, write_report};
use crate::cli::GuideArgs;
use anyhow::Result;
use rovvision::annotate;
use rovvision::error::{exit, usage_error};
use rovvision::interrupt;
use rovvision::inventory::Inventory;
use rovvision::latency::{LatencyHistogram, LatencySummary};
use rovvision::output::{self, GuidanceOut, OutputDir, StdoutClosed, GUIDANCE_FILE, SUMMARY_FILE};
use rovvision::params::Params;
use rovvision::pipeline::{Pipeline, StageTimings};
use rovvision::progress::{expected_frames, Progress, ProgressMode};
use rovvision::report::GuidanceLine;
use rovvision::runner::{
    configure_opencv_threads, run_frames, DecodeStats, FrameResult, RunOptions,
};
use rovvision::stages::preprocess::to_bgr8;
use rovvision::stages::suggestion::Suggestion;
use rovvision::subtitles::{SubtitleWriter, SRT_FILE, VTT_FILE};
use rovvision::temporal::VideoFilter;
use rovvision::timeline::{self, TimelinePoint};
use rovvision::video::{Codec, InputKind, LiveOptions, VideoInfo, VideoOut, VideoSource};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Points the timeline keeps at most (it thins evenly beyond).
const TIMELINE_POINTS: usize = 2000;
/// Frame rate of the annotated video when the input reports none.
const FALLBACK_FPS: f64 = 25.0;
/// Containers estimate frame counts from the duration for some formats: a
/// stream this much shorter than reported still counts as whole.
const REPORTED_FRAMES_SLACK: f64 = 0.98;

pub fn guide(args: &GuideArgs) -> Result<i32> {
    let params = validated(args.analysis.params())?;
    if let (Some(s), Some(e)) = (args.start, args.end) {
        if e < s {
            return Err(usage_error(format!("--end ({e}) is before --start ({s})")));
        }
    }
    let to_stdout = args.out.as_deref() == Some(Path::new("-"));
    if to_stdout && args.video_out {
        return Err(usage_error(
            "--video-out writes a file, and --out - writes none: give an output folder",
        ));
    }
    let started = Instant::now();
    let live_opts = LiveOptions {
        stall_timeout: Duration::from_secs_f64(args.live.stall_timeout),
        drop_when_behind: !args.live.no_drop,
    };
    let mut source = VideoSource::open_input(&args.video, &live_opts)?;
    let info = source.info().clone();
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.video));
    let out = if to_stdout {
        None
    } else {
        Some(OutputDir::prepare(&out_dir)?)
    };
    let pipeline = Pipeline::new(params.clone()).deferring_reading();
    let threads = args.workers.threads();
    configure_opencv_threads(threads)?;
    let duration_ms = args.live.duration.map(|d| d * 1000.0);
    let start_ms = args.start.map(|s| s * 1000.0);
    let run_opts = RunOptions {
        threads,
        stride: args.stride,
        start_ms,
        // On a file --duration is video time: the end of a window.
        end_ms: match duration_ms {
            Some(d) if !info.live => Some(start_ms.unwrap_or(0.0) + d),
            _ => args.end.map(|s| s * 1000.0),
        },
        max_frames: None,
        debug_stages: args.debug_stages.clone(),
        wall_limit: duration_ms
            .filter(|_| info.live)
            .map(|d| Duration::from_secs_f64(d / 1000.0)),
    };
    let mut sink = FrameSink::open(args, &pipeline, out.as_ref(), &info)?;
    let stats = match run_frames(
        &mut source,
        &pipeline,
        &run_opts,
        &interrupt::STOP,
        |result| sink.consume(result),
    ) {
        // The reader of --out - has gone: nobody is left to tell.
        Err(e) if e.is::<StdoutClosed>() => return Ok(exit::OK),
        other => other?,
    };
    let latency = sink.latency.summary();
    let tally = sink.finish()?;
    let signal = interrupt::received();
    let reasons = incomplete_reasons(&tally, &stats, source.failed_reads, &info, signal);
    let wall = started.elapsed().as_secs_f64();
    let facts = RunFacts {
        stats: &stats,
        failed_reads: source.failed_reads,
        wall,
        reasons: &reasons,
        signal,
        ended_by: ended_by(args, &info, &stats, signal),
        latency,
        to_stdout,
    };
    let summary = summary_of(args, &params, &info, &tally, &facts);
    let Some(out) = out else {
        // --out -: the summary is one line on stderr, beside the lines.
        eprintln!("{}", serde_json::to_string(&summary)?);
        return Ok(exit_code_of_run(&summary, signal, &info));
    };
    let offset_unit = if params.camera.camera_height_m.is_some() {
        "m"
    } else {
        "px"
    };
    let video = rovvision::subtitles::relative_video_src(&out_dir, &args.video)
        .map(rovvision::timeline::ReportVideo::new);
    write_report(
        &out,
        tally.timeline.points(),
        &summary.outputs.frames,
        offset_unit,
        &report_facts(&summary, &info),
        &format!("rovvision: {}", info.path),
        &tally.plates,
        video.as_ref(),
    )?;
    let mut bytes = serde_json::to_vec_pretty(&summary)?;
    bytes.push(b'\n');
    output::write_atomic(&out.path(SUMMARY_FILE), &bytes)?;
    Ok(exit_code(args, &summary, &out_dir, wall, signal, &info))
}

/// Why decoding stopped, in the summary's words (docs/format.md).
fn ended_by(
    args: &GuideArgs,
    info: &VideoInfo,
    stats: &DecodeStats,
    signal: Option<i32>,
) -> &'static str {
    if signal.is_some() {
        "interrupt"
    } else if stats.stalled {
        "stall"
    } else if stats.wall_limit_reached || (stats.reached_end && args.live.duration.is_some()) {
        "duration"
    } else if stats.reached_end {
        "end_time"
    } else if stats.stopped && !info.live {
        "error"
    } else {
        "end_of_stream"
    }
}

/// What the run came to, beside the frames' tally.
struct RunFacts<'a> {
    stats: &'a DecodeStats,
    failed_reads: u64,
    wall: f64,
    reasons: &'a [String],
    signal: Option<i32>,
    ended_by: &'static str,
    latency: Option<LatencySummary>,
    to_stdout: bool,
}

/// What the frames of a run added up to.
struct Tally {
    suggestions: BTreeMap<&'static str, u64>,
    analysed: u64,
    failed: u64,
    first_error: Option<String>,
    /// The keyframe PNGs written, relative to the output folder.
    frames_written: Vec<String>,
    /// Seconds per stage group, summed over the analysed frames.
    stage_sum: [f64; 7],
    timeline: timeline::Timeline,
    /// The plates read (`--read-text`), captioned crops for the report.
    plates: Vec<(String, Vec<u8>, f64, f64)>,
}

/// Takes each analysed frame in order: tracks the reference edge, writes
/// its guidance line, keyframe and video frame, counts it, shows progress.
struct FrameSink<'a> {
    args: &'a GuideArgs,
    pipeline: &'a Pipeline,
    /// The output folder; `None` with `--out -` (no files).
    out: Option<&'a OutputDir>,
    guidance: GuidanceOut,
    /// guidance.vtt and guidance.srt (not with `--out -`).
    subtitles: Option<SubtitleWriter>,
    /// The last analysed frame's time and the time between analysed
    /// frames: where the last cue ends.
    last_pts_ms: Option<f64>,
    frame_interval_ms: f64,
    /// From each frame's arrival to its line written.
    latency: LatencyHistogram,
    video: Option<VideoOut>,
    filter: VideoFilter,
    tally: Tally,
    /// A bar on a terminal, plain lines elsewhere, nothing with `-q`.
    progress: Progress,
    /// The plates read, by text (`--read-text`): `labels.json`.
    inventory: Option<Inventory>,
}

impl<'a> FrameSink<'a> {
    fn open(
        args: &'a GuideArgs,
        pipeline: &'a Pipeline,
        out: Option<&'a OutputDir>,
        info: &VideoInfo,
    ) -> Result<Self> {
        let guidance = match out {
            Some(out) => GuidanceOut::File(out.guidance_writer()?),
            None => GuidanceOut::stdout(),
        };
        let subtitles = match out {
            Some(out) => Some(SubtitleWriter::create(out.root())?),
            None => None,
        };
        let fps = if info.fps > 0.0 {
            info.fps
        } else {
            FALLBACK_FPS
        };
        let video = match out.filter(|_| args.video_out) {
            Some(out) => {
                let fps = if info.fps > 0.0 {
                    info.fps / args.stride as f64
                } else {
                    FALLBACK_FPS
                };
                Some(VideoOut::create(
                    &out.path("annotated.mp4"),
                    fps,
                    info.width,
                    info.height,
                    Codec::Mpeg4,
                )?)
            }
            None => None,
        };
        let progress = Progress::for_video(
            expected_frames(
                info.frames_reported,
                info.fps,
                args.stride,
                args.start,
                args.end,
            ),
            &args.video.file_name().unwrap_or_default().to_string_lossy(),
            match ProgressMode::for_stderr(args.quiet) {
                // With --out - stderr carries the summary line: no plain
                // progress lines in a log beside it, and no bar drawn
                // between the guidance lines on the same terminal.
                ProgressMode::Lines if out.is_none() => ProgressMode::Off,
                ProgressMode::Bar if out.is_none() && std::io::stdout().is_terminal() => {
                    ProgressMode::Off
                }
                mode => mode,
            },
        );
        Ok(FrameSink {
            args,
            pipeline,
            out,
            guidance,
            subtitles,
            last_pts_ms: None,
            frame_interval_ms: 1000.0 * args.stride as f64 / fps,
            latency: LatencyHistogram::default(),
            video,
            filter: VideoFilter::new(pipeline),
            tally: Tally {
                suggestions: Suggestion::ALL.iter().map(|s| (s.as_str(), 0)).collect(),
                analysed: 0,
                failed: 0,
                first_error: None,
                frames_written: Vec::new(),
                stage_sum: [0.0; 7],
                timeline: timeline::Timeline::new(TIMELINE_POINTS),
                plates: Vec::new(),
            },
            progress,
            inventory: out.and(pipeline.params().labels.read_text.then(Inventory::default)),
        })
    }

    fn consume(&mut self, result: &FrameResult) -> Result<()> {
        let pos = result.pos;
        let mut tracked;
        let analysis = match &result.analysis {
            Ok(a) => {
                tracked = a.clone();
                self.filter
                    .apply(self.pipeline, pos.pts_ms, &mut tracked, &result.frame);
                &tracked
            }
            Err(e) => {
                self.tally.failed += 1;
                self.tally
                    .first_error
                    .get_or_insert_with(|| format!("frame {}: {e}", pos.index));
                return Ok(());
            }
        };
        if let Some(inventory) = self.inventory.as_mut() {
            inventory.add(&result.frame, pos.index, pos.pts_ms, &analysis.labels)?;
        }
        let t = &mut self.tally;
        for (acc, v) in t.stage_sum.iter_mut().zip(analysis.timings.values()) {
            *acc += v;
        }
        let line = GuidanceLine::new(pos.index, pos.pts_ms, analysis);
        self.guidance.write(&line)?;
        self.latency.push(pos.arrived.elapsed());
        if let Some(subs) = self.subtitles.as_mut() {
            subs.push(&line)?;
        }
        self.last_pts_ms = Some(pos.pts_ms);
        t.timeline.push(TimelinePoint::of(&line));
        *t.suggestions
            .entry(analysis.suggestion.as_str())
            .or_default() += 1;
        let want_png = self.out.is_some()
            && self.args.png_every > 0
            && t.analysed.is_multiple_of(self.args.png_every);
        if want_png || self.video.is_some() {
            let mut canvas = to_bgr8(&result.frame)?;
            let caption = format!("frame {}  {:.2} s", pos.index, pos.pts_ms / 1000.0);
            annotate::draw(&mut canvas, analysis, &caption)?;
            if let Some(out) = self.out.filter(|_| want_png) {
                let path = out.frame_png(pos.index);
                output::write_png(&path, &canvas)?;
                t.frames_written.push(format!(
                    "{}/{}",
                    output::FRAMES_DIR,
                    path.file_name().unwrap().to_string_lossy()
                ));
            }
            if let Some(v) = self.video.as_mut() {
                v.write(&canvas)?;
            }
        }
        t.analysed += 1;
        self.show_progress();
        Ok(())
    }

    fn show_progress(&mut self) {
        self.progress.advance(self.tally.analysed);
    }

    /// Closes the guidance file and the video; what the frames added up to.
    fn finish(self) -> Result<Tally> {
        self.progress.finish(None);
        self.guidance.finish()?;
        if let Some(subs) = self.subtitles {
            let end = self.last_pts_ms.map_or(0.0, |t| t + self.frame_interval_ms);
            subs.finish(end)?;
        }
        if let Some(v) = self.video {
            v.finish()?;
        }
        let mut tally = self.tally;
        if let (Some(inventory), Some(out)) = (&self.inventory, self.out) {
            inventory.write(out)?;
            tally.plates = inventory.captioned_crops();
        }
        Ok(tally)
    }
}

/// Why the run is not complete; empty when it is.
fn incomplete_reasons(
    tally: &Tally,
    stats: &DecodeStats,
    failed_reads: u64,
    info: &VideoInfo,
    signal: Option<i32>,
) -> Vec<String> {
    let mut reasons = Vec::new();
    if tally.failed > 0 {
        reasons.push(format!(
            "{} frame(s) failed; first: {}",
            tally.failed,
            tally.first_error.clone().unwrap_or_default()
        ));
    }
    if failed_reads > 0 {
        reasons.push(format!(
            "{failed_reads} unreadable frame(s) skipped in the stream"
        ));
    }
    // Ctrl-C is how a live run is meant to end; a file's is cut short.
    if let Some(sig) = signal.filter(|_| !info.live) {
        reasons.push(format!(
            "interrupted by {} after {} decoded frame(s)",
            interrupt::name(sig),
            stats.decoded
        ));
    }
    let seen = stats.last_index.map_or(0, |i| i + 1);
    let reported = info.frames_reported;
    if !stats.reached_end
        && !stats.stopped
        && reported > 0
        && (seen as f64) < reported as f64 * REPORTED_FRAMES_SLACK - 1.0
    {
        reasons.push(format!(
            "stream ended after {seen} of {reported} frames the container reports"
        ));
    }
    reasons
}

fn summary_of<'a>(
    args: &GuideArgs,
    params: &'a Params,
    info: &'a VideoInfo,
    tally: &Tally,
    run: &RunFacts,
) -> Summary<'a> {
    let complete = run.reasons.is_empty();
    let analysed = tally.analysed;
    let wall = run.wall;
    let files = !run.to_stdout;
    Summary {
        tool: ToolInfo {
            name: "rovvision",
            version: env!("CARGO_PKG_VERSION"),
        },
        input: info,
        options: GuideOptions {
            stride: args.stride,
            start_s: args.start,
            end_s: args.end,
            duration_s: args.live.duration,
            stall_timeout_s: args.live.stall_timeout,
            png_every: args.png_every,
            video_out: args.video_out,
            params,
        },
        frames_decoded: run.stats.decoded,
        frames_analysed: analysed,
        frames_failed: tally.failed,
        decode_failures: run.failed_reads,
        frames_dropped: run.stats.dropped,
        suggestions: tally.suggestions.clone(),
        wall_s: (wall * 1000.0).round() / 1000.0,
        fps: if wall > 0.0 {
            ((analysed as f64 / wall) * 100.0).round() / 100.0
        } else {
            0.0
        },
        stage_ms: StageTimings::NAMES
            .iter()
            .zip(tally.stage_sum)
            .map(|(n, v)| {
                (
                    *n,
                    ((v * 1000.0 / analysed.max(1) as f64) * 100.0).round() / 100.0,
                )
            })
            .collect(),
        latency: run.latency,
        ended_by: run.ended_by,
        complete,
        interrupted: run.signal.is_some(),
        incomplete_reason: (!complete).then(|| run.reasons.join("; ")),
        outputs: Outputs {
            guidance: if files { GUIDANCE_FILE } else { "-" },
            frames: tally.frames_written.clone(),
            video: args.video_out.then_some("annotated.mp4"),
            subtitles: files.then_some([VTT_FILE, SRT_FILE]),
            timeline: files.then_some("timeline.png"),
            report: files.then_some("report.html"),
        },
    }
}

/// The key figures of the report page, in the order shown.
fn report_facts(summary: &Summary, info: &VideoInfo) -> Vec<(String, String)> {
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
    facts
}

/// The closing lines on stderr and the exit code (README "Exit codes").
fn exit_code(
    args: &GuideArgs,
    summary: &Summary,
    out_dir: &Path,
    wall: f64,
    signal: Option<i32>,
    info: &VideoInfo,
) -> i32 {
    let analysed = summary.frames_analysed;
    if !args.quiet {
        eprintln!(
            "rovvision: {analysed} frames analysed in {wall:.1} s ({:.1} frames/s) -> {}",
            summary.fps,
            out_dir.display()
        );
    }
    if !args.quiet && info.live && summary.ended_by != "end_of_stream" {
        eprintln!("rovvision: live source ended by {}", summary.ended_by);
    }
    if signal.is_some() && !info.live {
        eprintln!(
            "rovvision: interrupted: {analysed} frames analysed and written; summary marked incomplete"
        );
    } else if !summary.complete {
        eprintln!(
            "rovvision: warning: incomplete: {}",
            summary.incomplete_reason.as_deref().unwrap_or("")
        );
    }
    exit_code_of_run(summary, signal, info)
}

/// README "Exit codes": a signal ends a file's run with 128 + its number,
/// a live one cleanly (it is how a live run is meant to end).
fn exit_code_of_run(summary: &Summary, signal: Option<i32>, info: &VideoInfo) -> i32 {
    match signal {
        Some(sig) if !info.live => interrupt::exit_code(sig),
        _ if summary.complete => exit::OK,
        _ => exit::PARTIAL,
    }
}

#[derive(Serialize)]
struct GuideOptions<'a> {
    stride: u64,
    start_s: Option<f64>,
    end_s: Option<f64>,
    duration_s: Option<f64>,
    stall_timeout_s: f64,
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
    /// Frames a live source dropped while the analysis was behind.
    frames_dropped: u64,
    suggestions: BTreeMap<&'static str, u64>,
    wall_s: f64,
    fps: f64,
    /// Mean wall milliseconds per analysed frame, by stage.
    stage_ms: BTreeMap<&'static str, f64>,
    /// From a frame's arrival at the decoder to its guidance line written.
    latency: Option<LatencySummary>,
    /// Why decoding stopped: end_of_stream, end_time, duration, stall,
    /// interrupt or error.
    ended_by: &'static str,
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
    /// guidance.vtt and guidance.srt.
    subtitles: Option<[&'static str; 2]>,
    timeline: Option<&'static str>,
    report: Option<&'static str>,
}

fn default_out_dir(video: &Path) -> PathBuf {
    let kind = InputKind::of(video);
    // An .sdp file has a name of its own, as a video file does.
    if kind.is_live() && kind != InputKind::Sdp {
        let name = video.to_string_lossy();
        let safe: String = match name.as_ref() {
            "-" => "stdin".into(),
            n => n
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect(),
        };
        return PathBuf::from(format!("{safe}.rovvision"));
    }
    let stem = video
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "video".into());
    PathBuf::from(format!("{stem}.rovvision"))
}

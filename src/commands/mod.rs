//! The subcommands: options in, files and exit codes out.

pub mod batch;
pub mod bench;
pub mod diff;
pub mod eval;
mod guide;
pub mod shell;
pub mod sim;
pub mod synth;

use crate::cli::{FrameArgs, ListArgs};
use anyhow::{Context, Result};
use opencv::imgcodecs;
use opencv::prelude::*;
use rovvision::annotate;
use rovvision::capture::{self, capture_stderr};
use rovvision::error::{check_input_file, exit, input_error, usage_error};
use rovvision::output::{self, OutputDir};
use rovvision::params::Params;
use rovvision::pipeline::Pipeline;
use rovvision::report::GuidanceLine;
use rovvision::stages::preprocess::to_bgr8;
use rovvision::timeline::{self, ReportVideo, TimelinePoint};
use std::io::Write;
use std::path::Path;

pub use guide::guide;

pub(crate) fn validated(params: Params) -> Result<Params> {
    params.validate().map_err(usage_error)?;
    Ok(params)
}

/// `rovvision departures`: the switches `--without` takes.
pub fn departures(args: &ListArgs) -> Result<i32> {
    let text = if args.markdown {
        rovvision::params::departures::markdown_table()
    } else {
        rovvision::params::departures::plain_list()
    };
    print_stdout(&text)?;
    Ok(exit::OK)
}

/// `rovvision params`: every declared analysis parameter.
pub fn params(args: &ListArgs) -> Result<i32> {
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

/// `timeline.png` and `report.html`: the plot of the run and a page with
/// the key figures, the plot and up to 12 keyframes, all inline. With
/// `video` the page also plays the footage with the guidance subtitles
/// (`guidance.vtt`) as its track: give
/// `subtitles::relative_video_src(out_dir, input).map(ReportVideo::new)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_report(
    out: &OutputDir,
    points: &[TimelinePoint],
    frames: &[String],
    offset_unit: &str,
    facts: &[(String, String)],
    title: &str,
    plates: &[(String, Vec<u8>, f64, f64)],
    video: Option<&ReportVideo>,
) -> Result<()> {
    let spans: Vec<timeline::PlateSpan> = plates
        .iter()
        .map(|(caption, _, t0, t1)| {
            // The caption starts with the plate's text (a tag: no colon).
            let text = caption.split(':').next().unwrap_or(caption);
            (text.to_string(), *t0, *t1)
        })
        .collect();
    let plot = timeline::draw(points, offset_unit, &spans)?;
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
    let crops: Vec<(String, Vec<u8>)> = plates
        .iter()
        .map(|(caption, png, _, _)| (caption.clone(), png.clone()))
        .collect();
    let page = timeline::html_with_video(title, facts, &plot_png, &keyframes, &crops, video);
    output::write_atomic(&out.path("report.html"), page.as_bytes())?;
    Ok(())
}

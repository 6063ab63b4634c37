//! Video input (OpenCV's FFmpeg backend) and the annotated-video writer.

use crate::error::{check_input_file, input_error, output_error};
use anyhow::{Context, Result};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture, VideoWriter};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// After this many consecutive failed reads the stream is taken as ended.
pub const MAX_CONSECUTIVE_FAILURES: u32 = 8;

#[derive(Clone, Debug, Serialize)]
pub struct VideoInfo {
    pub path: String,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// Frame count the container reports (0 when unknown; may be an estimate).
    pub frames_reported: u64,
    pub codec: String,
}

/// One decoded frame's position in the stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePos {
    /// Position in the stream, from 0; unreadable frames skipped before it
    /// count, so a frame keeps its number whatever was lost before it.
    pub index: u64,
    pub pts_ms: f64,
}

pub struct VideoSource {
    cap: VideoCapture,
    info: VideoInfo,
    /// The first frame, decoded at open to prove the file is a video.
    pending: Option<(Mat, f64)>,
    /// Time of the last frame handed out, to keep times increasing.
    last_pts: Option<f64>,
    next_index: u64,
    /// Reads that failed before a later one succeeded.
    pub failed_reads: u64,
}

fn fourcc_to_string(v: f64) -> String {
    let code = v as u32;
    let s: String = (0..4)
        .map(|i| ((code >> (8 * i)) & 0xff) as u8)
        .filter(|b| b.is_ascii_graphic())
        .map(|b| b as char)
        .collect();
    if s.is_empty() {
        "unknown".into()
    } else {
        s
    }
}

impl VideoSource {
    pub fn open(path: &Path) -> Result<Self> {
        let shown = path.display();
        check_input_file(path, "video file")?;
        let mut cap = VideoCapture::from_file(path.as_os_str(), videoio::CAP_FFMPEG)
            .map_err(|e| input_error(format!("cannot open {shown} as video: {}", e.message)))?;
        if !cap.is_opened().unwrap_or(false) {
            return Err(input_error(format!(
                "{shown} is not a readable video (no video stream, unknown format, damaged or truncated)"
            )));
        }
        let mut first = Mat::default();
        let ok = cap.read(&mut first).unwrap_or(false);
        if !ok || first.empty() {
            return Err(input_error(format!(
                "{shown} holds no decodable video frames"
            )));
        }
        let pts = cap.get(videoio::CAP_PROP_POS_MSEC).unwrap_or(0.0);
        let fps = cap.get(videoio::CAP_PROP_FPS).unwrap_or(0.0);
        let count = cap.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(0.0);
        let info = VideoInfo {
            path: path.display().to_string(),
            width: first.cols() as u32,
            height: first.rows() as u32,
            fps: if fps.is_finite() && fps > 0.0 {
                fps
            } else {
                0.0
            },
            frames_reported: if count.is_finite() && count > 0.0 {
                count as u64
            } else {
                0
            },
            codec: fourcc_to_string(cap.get(videoio::CAP_PROP_FOURCC).unwrap_or(0.0)),
        };
        Ok(VideoSource {
            cap,
            info,
            pending: Some((first, pts)),
            last_pts: Some(pts),
            next_index: 0,
            failed_reads: 0,
        })
    }

    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    fn pts(&mut self, index: u64) -> f64 {
        let interval = if self.info.fps > 0.0 {
            1000.0 / self.info.fps
        } else {
            40.0
        };
        let raw = match self.cap.get(videoio::CAP_PROP_POS_MSEC) {
            Ok(v) if v.is_finite() && v >= 0.0 => Some(v),
            _ => None,
        };
        // Frames the decoder flushes at the end of a stream with B-frames
        // report 0: a time that does not advance is taken as one frame
        // interval after the last.
        let pts = match (raw, self.last_pts) {
            (Some(v), Some(last)) if v <= last => last + interval,
            (Some(v), _) => v,
            (None, Some(last)) => last + interval,
            (None, None) => index as f64 * interval,
        };
        self.last_pts = Some(pts);
        pts
    }

    /// Moves to the next frame (decoding it); `None` at the end of the
    /// stream. Call [`VideoSource::retrieve`] to get its pixels.
    pub fn next_frame(&mut self) -> Option<FramePos> {
        if self.next_index == 0 {
            if let Some((_, pts)) = &self.pending {
                self.next_index = 1;
                return Some(FramePos {
                    index: 0,
                    pts_ms: *pts,
                });
            }
        }
        self.pending = None;
        let mut failures = 0;
        loop {
            if self.cap.grab().unwrap_or(false) {
                // Each failed grab consumed one packet: one lost frame.
                let index = self.next_index + failures as u64;
                self.next_index = index + 1;
                self.failed_reads += failures as u64;
                return Some(FramePos {
                    index,
                    pts_ms: self.pts(index),
                });
            }
            failures += 1;
            if failures >= MAX_CONSECUTIVE_FAILURES {
                return None;
            }
        }
    }

    /// The pixels of the frame [`VideoSource::next_frame`] moved to.
    pub fn retrieve(&mut self, frame: &mut Mat) -> Result<bool> {
        if let Some((first, _)) = self.pending.take() {
            *frame = first;
            return Ok(true);
        }
        Ok(self.cap.retrieve_def(frame).unwrap_or(false) && !frame.empty())
    }
}

/// Video codecs the writer offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codec {
    /// MPEG-4 part 2: fast to encode (about 10 ms a 720p frame).
    Mpeg4,
    /// H.264 (libx264 through FFmpeg): what real dive recorders write.
    H264,
}

/// Writes frames to `<final>.partial.mp4`, renamed on `finish`, so an
/// interrupted run never leaves a video that looks complete.
pub struct VideoOut {
    writer: VideoWriter,
    /// The encoded frame size: the requested one, at least 2 x 2.
    size: Size,
    partial: PathBuf,
    target: PathBuf,
}

impl VideoOut {
    pub fn create(target: &Path, fps: f64, width: u32, height: u32, codec: Codec) -> Result<Self> {
        let partial = target.with_extension("partial.mp4");
        let fourcc = match codec {
            Codec::Mpeg4 => VideoWriter::fourcc('m', 'p', '4', 'v')?,
            Codec::H264 => VideoWriter::fourcc('a', 'v', 'c', '1')?,
        };
        let fps = if fps > 0.0 { fps } else { 25.0 };
        // The encoders refuse a frame 1 pixel wide or high: such frames
        // are scaled up to 2 pixels.
        let size = Size::new(width.max(2) as i32, height.max(2) as i32);
        // FFmpeg only: when it refuses, the GStreamer fallback would print
        // several lines of its own warnings on stderr.
        let writer = VideoWriter::new_with_backend(
            partial.as_os_str(),
            videoio::CAP_FFMPEG,
            fourcc,
            fps,
            size,
            true,
        )
        .map_err(|e| {
            output_error(format!(
                "cannot create {}: {}",
                partial.display(),
                e.message
            ))
        })?;
        if !writer.is_opened()? {
            return Err(output_error(format!(
                "cannot create video {}",
                partial.display()
            )));
        }
        Ok(VideoOut {
            writer,
            size,
            partial,
            target: target.to_path_buf(),
        })
    }

    /// Writes an 8-bit BGR frame, resized to the video's size if it
    /// differs (a stream whose resolution changes, a 1-pixel frame).
    pub fn write(&mut self, frame: &Mat) -> Result<()> {
        let resized;
        let frame = if frame.size()? == self.size {
            frame
        } else {
            let mut out = Mat::default();
            opencv::imgproc::resize(
                frame,
                &mut out,
                self.size,
                0.0,
                0.0,
                opencv::imgproc::INTER_LINEAR,
            )?;
            resized = out;
            &resized
        };
        self.writer
            .write(frame)
            .context("writing annotated video frame")?;
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.writer.release()?;
        std::fs::rename(&self.partial, &self.target)
            .map_err(|e| output_error(format!("cannot write {}: {e}", self.target.display())))?;
        Ok(())
    }
}

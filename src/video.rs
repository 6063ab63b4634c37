//! Video input (OpenCV's FFmpeg backend) and the annotated-video writer.

use crate::error::{check_input_file, input_error, output_error};
use anyhow::{Context, Result};
use crossbeam_channel::{bounded, Receiver, RecvTimeoutError, Sender, TrySendError};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture, VideoWriter};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// After this many consecutive failed reads the stream is taken as ended.
pub const MAX_CONSECUTIVE_FAILURES: u32 = 8;

/// Decoded frames a live source holds for the analysis; when the analysis
/// falls behind, the oldest of them is dropped for the newest.
pub const LIVE_QUEUE_FRAMES: usize = 2;

/// Time FFmpeg may take to probe a live stream at open (it reads a few
/// seconds of it to find the codec), beyond the stall timeout.
const FFMPEG_PROBE_ALLOWANCE: Duration = Duration::from_secs(5);

#[derive(Clone, Debug, Serialize)]
pub struct VideoInfo {
    pub path: String,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// Frame count the container reports (0 when unknown; may be an estimate).
    pub frames_reported: u64,
    pub codec: String,
    /// A stream without a length (a URL, stdin, a camera device): it is
    /// read as it comes, frames are dropped when the analysis falls behind.
    pub live: bool,
}

/// One decoded frame's position in the stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePos {
    /// Position in the stream, from 0; unreadable frames skipped before it
    /// count, so a frame keeps its number whatever was lost before it.
    pub index: u64,
    pub pts_ms: f64,
    /// When the decoder had the frame: the start of its latency.
    pub arrived: Instant,
}

/// What a `guide` input names, by its spelling: a file, the standard
/// input (`-`), a URL the FFmpeg backend opens, an SDP file describing an
/// RTP stream, or a camera device.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputKind {
    File,
    Stdin,
    Url,
    Sdp,
    Device,
}

impl InputKind {
    pub fn of(path: &Path) -> InputKind {
        let text = path.to_string_lossy();
        if text == "-" {
            return InputKind::Stdin;
        }
        if let Some((scheme, _)) = text.split_once("://") {
            if !scheme.is_empty()
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
            {
                return InputKind::Url;
            }
        }
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("sdp"))
        {
            return InputKind::Sdp;
        }
        if text.starts_with("/dev/") && is_char_device(path) {
            return InputKind::Device;
        }
        InputKind::File
    }

    /// Whether the input has no length and is read as it comes.
    pub fn is_live(&self) -> bool {
        *self != InputKind::File
    }
}

fn is_char_device(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::metadata(path).is_ok_and(|m| m.file_type().is_char_device())
}

/// How long a live source may be silent: at open (waiting for the stream
/// to start) and between frames. Then the run ends as stalled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveOptions {
    pub stall_timeout: Duration,
    /// Drop the oldest waiting frame when the analysis is behind; off,
    /// the reader waits instead (a pipe of a recorded file: every frame).
    pub drop_when_behind: bool,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            stall_timeout: Duration::from_secs(10),
            drop_when_behind: true,
        }
    }
}

/// Why a source gave no more frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamEnd {
    /// The stream ended (end of file, the sender closed it).
    Ended,
    /// A live source sent nothing for the stall timeout.
    Stalled,
    /// The caller's stop flag was set while waiting for a live frame.
    Stopped,
}

/// The decoder proper: an OpenCV capture and the frame numbering.
struct Decoder {
    cap: VideoCapture,
    /// The first frame, decoded at open to prove the input is a video.
    pending: Option<(Mat, f64)>,
    /// Time of the last frame handed out, to keep times increasing.
    last_pts: Option<f64>,
    next_index: u64,
    fps: f64,
    /// Reads that failed before a later one succeeded.
    failed_reads: u64,
}

pub struct VideoSource {
    info: VideoInfo,
    feed: Feed,
    /// Reads that failed before a later one succeeded.
    pub failed_reads: u64,
    /// Set once the source has given its last frame.
    pub end: Option<StreamEnd>,
}

/// Where frames come from: the decoder on the caller's thread (a file:
/// every frame, at the pace the caller takes them) or a reader thread
/// that keeps up with a live stream ([`LiveFeed`]).
enum Feed {
    Direct(Box<Decoder>),
    Live(LiveFeed),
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
    /// Opens a video file.
    pub fn open(path: &Path) -> Result<Self> {
        check_input_file(path, "video file")?;
        let cap = VideoCapture::from_file(path.as_os_str(), videoio::CAP_FFMPEG).map_err(|e| {
            input_error(format!(
                "cannot open {} as video: {}",
                path.display(),
                e.message
            ))
        })?;
        let (decoder, info) = Decoder::start(cap, &path.display().to_string(), false)?;
        Ok(VideoSource {
            info,
            feed: Feed::Direct(Box::new(decoder)),
            failed_reads: 0,
            end: None,
        })
    }

    /// Opens what a `guide` input names ([`InputKind`]): a file as
    /// [`VideoSource::open`] does, anything else as a live source, opened
    /// and read on a thread of its own ([`LiveFeed`]). A live source that
    /// gives no first frame within the stall timeout (and FFmpeg's
    /// probing allowance) is an input error.
    pub fn open_input(path: &Path, live: &LiveOptions) -> Result<Self> {
        let kind = InputKind::of(path);
        if !kind.is_live() {
            return Self::open(path);
        }
        match kind {
            // Nothing would ever come: FFmpeg would wait for a video typed in.
            InputKind::Stdin if std::io::IsTerminal::is_terminal(&std::io::stdin()) => {
                return Err(input_error(
                    "'-' reads a video stream from stdin, but stdin is a terminal: pipe one in (ffmpeg ... -f mpegts - | rovvision guide -)",
                ))
            }
            InputKind::Device => check_input_file_or_device(path)?,
            InputKind::Sdp => check_input_file(path, "SDP file")?,
            _ => {}
        }
        let (feed, info) = LiveFeed::open(kind, path.to_path_buf(), *live)?;
        Ok(VideoSource {
            info,
            feed: Feed::Live(feed),
            failed_reads: 0,
            end: None,
        })
    }

    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    /// Frames a live source dropped because the analysis was behind.
    pub fn dropped(&self) -> u64 {
        match &self.feed {
            Feed::Direct(_) => 0,
            Feed::Live(live) => live.dropped.load(Ordering::Relaxed),
        }
    }

    /// Moves to the next frame (decoding it); `None` at the end of the
    /// stream ([`VideoSource::end`] says why). Call
    /// [`VideoSource::retrieve`] to get its pixels.
    pub fn next_frame(&mut self) -> Option<FramePos> {
        self.next_frame_or_stop(&AtomicBool::new(false))
    }

    /// As [`VideoSource::next_frame`], but a live source waiting for its
    /// next frame gives up when `stop` is set.
    pub fn next_frame_or_stop(&mut self, stop: &AtomicBool) -> Option<FramePos> {
        let next = match &mut self.feed {
            Feed::Direct(d) => {
                let next = d.next_frame();
                self.failed_reads = d.failed_reads;
                next.ok_or(StreamEnd::Ended)
            }
            Feed::Live(live) => {
                let next = live.next_frame(stop);
                self.failed_reads = live.failed.load(Ordering::Relaxed);
                next
            }
        };
        match next {
            Ok(pos) => Some(pos),
            Err(end) => {
                self.end = Some(end);
                None
            }
        }
    }

    /// The pixels of the frame [`VideoSource::next_frame`] moved to.
    pub fn retrieve(&mut self, frame: &mut Mat) -> Result<bool> {
        match &mut self.feed {
            Feed::Direct(d) => d.retrieve(frame),
            Feed::Live(live) => Ok(live.retrieve(frame)),
        }
    }
}

/// Opens a live source's capture (on the reader thread: a pipe that
/// never sends would hold the open for ever).
fn open_live_capture(kind: &InputKind, path: &Path, live: &LiveOptions) -> Result<VideoCapture> {
    let shown = path.display().to_string();
    // FFmpeg probes a stream before the first frame (by default up to 5 s
    // or 5 MB of it, which on a pipe is 5 MB however long that takes):
    // a live stream is probed for 1 s. The decoder's own timeouts leave
    // room for that; the stall timeout proper is kept by the feed.
    let mut options = vec!["analyzeduration;1000000", "probesize;1000000"];
    if *kind == InputKind::Sdp {
        // An SDP file names RTP over UDP: FFmpeg refuses those protocols
        // from a file unless they are allowed.
        options.push("protocol_whitelist;file,udp,rtp");
    }
    if std::env::var_os(FFMPEG_CAPTURE_OPTIONS).is_none() {
        std::env::set_var(FFMPEG_CAPTURE_OPTIONS, options.join("|"));
    }
    let wait_ms = (live.stall_timeout + FFMPEG_PROBE_ALLOWANCE)
        .as_millis()
        .min(i32::MAX as u128) as i32;
    let timeouts = opencv::core::Vector::<i32>::from_slice(&[
        videoio::CAP_PROP_OPEN_TIMEOUT_MSEC,
        wait_ms,
        videoio::CAP_PROP_READ_TIMEOUT_MSEC,
        wait_ms,
    ]);
    match kind {
        // FFmpeg's own name for file descriptor 0: it reads a pipe as a
        // stream, without seeking.
        InputKind::Stdin => {
            VideoCapture::from_file_with_params("pipe:0", videoio::CAP_FFMPEG, &timeouts)
        }
        InputKind::Device => VideoCapture::from_file(path.as_os_str(), videoio::CAP_V4L2),
        _ => VideoCapture::from_file_with_params(&shown, videoio::CAP_FFMPEG, &timeouts),
    }
    .map_err(|e| input_error(format!("cannot open {shown}: {}", e.message)))
}

/// The FFmpeg backend's options for opening an input (OpenCV reads them
/// from the environment).
const FFMPEG_CAPTURE_OPTIONS: &str = "OPENCV_FFMPEG_CAPTURE_OPTIONS";

/// A device must exist and be readable; it is not a regular file.
fn check_input_file_or_device(path: &Path) -> Result<()> {
    std::fs::OpenOptions::new()
        .read(true)
        .open(path)
        .map(|_| ())
        .map_err(|e| input_error(format!("cannot open {}: {e}", path.display())))
}

impl Decoder {
    /// Checks the capture opened and decodes its first frame.
    fn start(mut cap: VideoCapture, shown: &str, live: bool) -> Result<(Decoder, VideoInfo)> {
        if !cap.is_opened().unwrap_or(false) {
            return Err(input_error(if live {
                format!("cannot open {shown}: no stream came, or not one FFmpeg can read (unknown format or protocol, refused connection)")
            } else {
                format!(
                    "{shown} is not a readable video (no video stream, unknown format, damaged or truncated)"
                )
            }));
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
        let fps = if fps.is_finite() && fps > 0.0 && fps < 1000.0 {
            fps
        } else {
            0.0
        };
        let info = VideoInfo {
            path: shown.to_string(),
            width: first.cols() as u32,
            height: first.rows() as u32,
            fps,
            frames_reported: if !live && count.is_finite() && count > 0.0 {
                count as u64
            } else {
                0
            },
            codec: fourcc_to_string(cap.get(videoio::CAP_PROP_FOURCC).unwrap_or(0.0)),
            live,
        };
        let decoder = Decoder {
            cap,
            pending: Some((first, pts)),
            last_pts: Some(pts),
            next_index: 0,
            fps,
            failed_reads: 0,
        };
        Ok((decoder, info))
    }

    fn pts(&mut self, index: u64) -> f64 {
        let interval = if self.fps > 0.0 {
            1000.0 / self.fps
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

    fn next_frame(&mut self) -> Option<FramePos> {
        if self.next_index == 0 {
            if let Some((_, pts)) = &self.pending {
                self.next_index = 1;
                return Some(FramePos {
                    index: 0,
                    pts_ms: *pts,
                    arrived: Instant::now(),
                });
            }
        }
        self.pending = None;
        let mut failures = 0;
        loop {
            if self.cap.grab().unwrap_or(false) {
                let arrived = Instant::now();
                // Each failed grab consumed one packet: one lost frame.
                let index = self.next_index + failures as u64;
                self.next_index = index + 1;
                self.failed_reads += failures as u64;
                return Some(FramePos {
                    index,
                    pts_ms: self.pts(index),
                    arrived,
                });
            }
            failures += 1;
            if failures >= MAX_CONSECUTIVE_FAILURES {
                return None;
            }
        }
    }

    fn retrieve(&mut self, frame: &mut Mat) -> Result<bool> {
        if let Some((first, _)) = self.pending.take() {
            *frame = first;
            return Ok(true);
        }
        Ok(self.cap.retrieve_def(frame).unwrap_or(false) && !frame.empty())
    }
}

/// A decoded frame on its way from the reader thread.
struct LiveFrame {
    pos: FramePos,
    frame: Mat,
}

/// Reads a live stream on a thread of its own, as fast as it comes, into
/// a queue of [`LIVE_QUEUE_FRAMES`]: when the queue is full the oldest
/// frame is dropped (counted), so the analysis always gets the newest and
/// memory stays bounded. The thread owns the decoder, so a reader stuck in
/// a read that no timeout ends (a pipe that stopped sending) is left
/// behind rather than holding up the end of the run.
struct LiveFeed {
    frames: Receiver<LiveFrame>,
    /// Buffers the caller is done with, for the reader to decode into.
    recycle: Sender<Mat>,
    /// The frame [`LiveFeed::next_frame`] took, until retrieved.
    current: Option<Mat>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicU64>,
    options: LiveOptions,
}

impl LiveFeed {
    /// Starts the reader thread, which opens the source, and waits for
    /// its first frame.
    fn open(kind: InputKind, path: PathBuf, options: LiveOptions) -> Result<(LiveFeed, VideoInfo)> {
        let (tx, rx) = bounded::<LiveFrame>(LIVE_QUEUE_FRAMES);
        let (recycle_tx, recycle_rx) = bounded::<Mat>(LIVE_QUEUE_FRAMES + 2);
        let (info_tx, info_rx) = bounded::<Result<VideoInfo>>(1);
        let dropped = Arc::new(AtomicU64::new(0));
        let failed = Arc::new(AtomicU64::new(0));
        let oldest = options.drop_when_behind.then(|| rx.clone());
        let (d, f) = (dropped.clone(), failed.clone());
        let shown = path.display().to_string();
        let named = shown.clone();
        std::thread::spawn(move || {
            let started = open_live_capture(&kind, &path, &options)
                .and_then(|cap| Decoder::start(cap, &shown, true))
                .map_err(|e| match kind {
                    InputKind::Stdin => input_error(format!(
                        "{}; through a pipe FFmpeg cannot seek: send MPEG-TS or Matroska, or an MP4 with its index at the front (ffmpeg -movflags +faststart)",
                        crate::error::one_line(&e)
                    )),
                    _ => e,
                });
            match started {
                Ok((decoder, info)) => {
                    if info_tx.send(Ok(info)).is_ok() {
                        live_reader(decoder, tx, oldest, recycle_rx, d, f);
                    }
                }
                Err(e) => {
                    let _ = info_tx.send(Err(e));
                }
            }
        });
        let wait = options.stall_timeout + FFMPEG_PROBE_ALLOWANCE;
        let info = match info_rx.recv_timeout(wait) {
            Ok(started) => started?,
            Err(_) => {
                return Err(input_error(format!(
                    "no video frame came from {} within {:.0} s (--stall-timeout plus {} s to probe the stream)",
                    named,
                    wait.as_secs_f64(),
                    FFMPEG_PROBE_ALLOWANCE.as_secs()
                )))
            }
        };
        let feed = LiveFeed {
            frames: rx,
            recycle: recycle_tx,
            current: None,
            dropped,
            failed,
            options,
        };
        Ok((feed, info))
    }

    fn next_frame(&mut self, stop: &AtomicBool) -> std::result::Result<FramePos, StreamEnd> {
        // Waits in short slices so a stop is seen at once.
        const SLICE: Duration = Duration::from_millis(100);
        let since = Instant::now();
        loop {
            if stop.load(Ordering::SeqCst) {
                return Err(StreamEnd::Stopped);
            }
            match self.frames.recv_timeout(SLICE) {
                Ok(f) => {
                    if let Some(old) = self.current.replace(f.frame) {
                        let _ = self.recycle.try_send(old);
                    }
                    return Ok(f.pos);
                }
                Err(RecvTimeoutError::Disconnected) => return Err(StreamEnd::Ended),
                Err(RecvTimeoutError::Timeout) => {
                    if since.elapsed() >= self.options.stall_timeout {
                        return Err(StreamEnd::Stalled);
                    }
                }
            }
        }
    }

    fn retrieve(&mut self, frame: &mut Mat) -> bool {
        match self.current.take() {
            Some(m) => {
                let old = std::mem::replace(frame, m);
                if !old.empty() {
                    let _ = self.recycle.try_send(old);
                }
                true
            }
            None => false,
        }
    }
}

fn live_reader(
    mut decoder: Decoder,
    frames: Sender<LiveFrame>,
    oldest: Option<Receiver<LiveFrame>>,
    recycle: Receiver<Mat>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicU64>,
) {
    while let Some(pos) = decoder.next_frame() {
        failed.store(decoder.failed_reads, Ordering::Relaxed);
        let mut frame = recycle.try_recv().unwrap_or_default();
        if !decoder.retrieve(&mut frame).unwrap_or(false) {
            failed.fetch_add(1, Ordering::Relaxed);
            decoder.failed_reads += 1;
            continue;
        }
        let mut item = LiveFrame { pos, frame };
        let Some(oldest) = &oldest else {
            // Every frame: wait for the analysis (the source is held back).
            if frames.send(item).is_err() {
                return;
            }
            continue;
        };
        loop {
            match frames.try_send(item) {
                Ok(()) => break,
                Err(TrySendError::Full(back)) => {
                    // Behind: the oldest queued frame makes room.
                    if oldest.try_recv().is_ok() {
                        dropped.fetch_add(1, Ordering::Relaxed);
                    }
                    item = back;
                }
                // The run is over: nobody takes frames any more.
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_is_live_by_its_spelling_and_a_file_is_not() {
        let kind = |s: &str| InputKind::of(Path::new(s));
        assert_eq!(kind("-"), InputKind::Stdin);
        assert_eq!(kind("udp://127.0.0.1:5600"), InputKind::Url);
        assert_eq!(kind("rtsp://rov.local/cam?x=1"), InputKind::Url);
        assert_eq!(kind("srt+tls://h:1"), InputKind::Url);
        assert_eq!(kind("dive.SDP"), InputKind::Sdp);
        assert_eq!(kind("dive.mp4"), InputKind::File);
        assert_eq!(kind("./-"), InputKind::File);
        // Not a scheme: a path with "://" further on stays a file.
        assert_eq!(kind("a b://c"), InputKind::File);
        assert_eq!(kind("://x"), InputKind::File);
        // /dev/ names a device only when it is one.
        assert_eq!(kind("/dev/null"), InputKind::Device);
        assert_eq!(kind("/dev/no-such-camera"), InputKind::File);
        assert!(!InputKind::File.is_live());
        assert!(InputKind::Stdin.is_live() && InputKind::Device.is_live());
    }
}

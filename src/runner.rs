//! Frame-parallel video analysis: one thread decodes, `threads` workers
//! analyse, and the caller receives the results in frame order.
//!
//! Decoded frames live in a fixed pool of buffers that travel decoder ->
//! worker -> caller -> decoder, so memory is bounded by the pool, not by
//! the video's length, and no full-frame buffer is allocated per frame
//! once the pool has warmed up.

use crate::pipeline::{FrameAnalysis, NoTrace, Pipeline, StageImageDir};
use crate::plate_track::PlatePatch;
use crate::stages::labels::LabelBox;
use crate::video::{FramePos, StreamEnd, VideoSource};
use anyhow::Result;
use crossbeam_channel::{bounded, unbounded, Receiver, Sender};
use opencv::core::Mat;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which frames to analyse and how many workers to use.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Analysis workers (at least 1).
    pub threads: usize,
    /// Analyse every `stride`-th frame of those in the time window.
    pub stride: u64,
    pub start_ms: Option<f64>,
    pub end_ms: Option<f64>,
    /// Analyse at most this many frames.
    pub max_frames: Option<u64>,
    /// Write each analysed frame's intermediate images here (see
    /// [`crate::pipeline::StageImageDir`]).
    pub debug_stages: Option<std::path::PathBuf>,
    /// Stop decoding this long after the run started (wall clock; for
    /// live sources, whose length is not known).
    pub wall_limit: Option<std::time::Duration>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            threads: 1,
            stride: 1,
            start_ms: None,
            end_ms: None,
            max_frames: None,
            debug_stages: None,
            wall_limit: None,
        }
    }
}

/// One analysed (or failed) frame, handed to the caller in frame order.
pub struct FrameResult {
    pub pos: FramePos,
    /// The decoded frame, for annotation; returned to the pool afterwards.
    pub frame: Mat,
    pub analysis: std::result::Result<FrameAnalysis, String>,
}

/// What the decoder saw.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DecodeStats {
    pub decoded: u64,
    pub last_index: Option<u64>,
    /// The run stopped at `end_ms`, not at the end of the stream.
    pub reached_end: bool,
    /// Stopped early by [`StopFlag`] or a failing consumer.
    pub stopped: bool,
    /// Stopped at [`RunOptions::wall_limit`].
    pub wall_limit_reached: bool,
    /// A live source sent nothing for its stall timeout.
    pub stalled: bool,
    /// Frames a live source dropped because the analysis was behind.
    pub dropped: u64,
}

/// Frames handed to consumers by every run in this process, for progress
/// displays that span several runs (`batch`).
pub static FRAMES_DELIVERED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Set from anywhere (a signal handler, the consumer) to stop decoding;
/// frames already decoded are still analysed and delivered.
pub type StopFlag = AtomicBool;

/// Consecutive frames analysed by one worker in order: the first finds
/// label plates, the others carry them (see [`LabelCarry`]). Which frames
/// go together depends on the frame sequence alone, so results are the
/// same for any number of workers.
struct Job {
    frames: Vec<JobFrame>,
}

struct JobFrame {
    seq: u64,
    pos: FramePos,
    frame: Mat,
    /// Set when the frame could not be decoded: nothing to analyse.
    error: Option<String>,
}

/// Number of analysis workers that fits this machine's cores.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs going on at once in this process (`batch --jobs`).
static CONCURRENT_RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(1);

/// Tells [`configure_opencv_threads`] how many runs share the process.
pub fn set_concurrent_runs(n: usize) {
    CONCURRENT_RUNS.store(n.max(1), Ordering::SeqCst);
}

/// OpenCV's own thread pool, sized so workers and OpenCV do not
/// oversubscribe the cores: a single worker of a single run may use them
/// all; with several workers, here or in runs beside this one, each runs
/// OpenCV single-threaded.
pub fn configure_opencv_threads(workers: usize) -> Result<()> {
    let all = workers * CONCURRENT_RUNS.load(Ordering::SeqCst);
    let n = if all <= 1 { -1 } else { 1 };
    opencv::core::set_num_threads(n)?;
    Ok(())
}

/// Decodes `source`, analyses the selected frames on `opts.threads`
/// workers and calls `consume` for each, in frame order. An error from
/// `consume` stops the run (frames in flight are dropped) and is returned.
pub fn run_frames(
    source: &mut VideoSource,
    pipeline: &Pipeline,
    opts: &RunOptions,
    stop: &StopFlag,
    mut consume: impl FnMut(&FrameResult) -> Result<()>,
) -> Result<DecodeStats> {
    let threads = opts.threads.max(1);
    let label_every = pipeline.params().frame.label_every.max(1) as usize;
    // A live frame goes to a worker at once rather than wait for the
    // chunk to fill (2 frame intervals of latency at --label-every 3):
    // each worker carries its plates across its own frames instead. The
    // output of a live run depends on timing anyway (frames are dropped).
    let live = source.info().live;
    let chunk = if live { 1 } else { label_every };
    // Enough buffers for every worker to hold a chunk, the decoder to
    // fill one and the queue to hold one, and the consumer to be a frame
    // or two behind.
    let pool_size = chunk * (threads + 2) + 2;
    let (pool_tx, pool_rx): (Sender<Mat>, Receiver<Mat>) = bounded(pool_size);
    for _ in 0..pool_size {
        pool_tx.send(Mat::default()).expect("pool has room");
    }
    let (job_tx, job_rx) = bounded::<Job>(1);
    let (done_tx, done_rx) = unbounded::<(u64, FrameResult)>();
    let consumer_failed = AtomicBool::new(false);

    std::thread::scope(|scope| -> Result<DecodeStats> {
        let consumer_failed = &consumer_failed;
        let decoder = scope.spawn(move || {
            decode_loop(source, opts, chunk, stop, consumer_failed, pool_rx, job_tx)
        });
        for _ in 0..threads {
            let job_rx = job_rx.clone();
            let done_tx = done_tx.clone();
            scope.spawn(move || {
                let mut carry = LabelCarry::default();
                'jobs: for job in job_rx.iter() {
                    if !live || carry.carried >= label_every - 1 {
                        carry = LabelCarry::default();
                    }
                    for f in job.frames {
                        let analysis = match f.error {
                            Some(e) => Err(e),
                            None => carry.analyze(pipeline, &f.frame, f.pos.index, opts),
                        };
                        let result = FrameResult {
                            pos: f.pos,
                            frame: f.frame,
                            analysis,
                        };
                        if done_tx.send((f.seq, result)).is_err() {
                            break 'jobs;
                        }
                    }
                }
            });
        }
        drop(job_rx);
        drop(done_tx);

        let mut pool_tx = Some(pool_tx);
        let mut waiting: BTreeMap<u64, FrameResult> = BTreeMap::new();
        let mut next = 0u64;
        let mut failure = None;
        for (seq, result) in done_rx.iter() {
            if failure.is_some() {
                continue;
            }
            waiting.insert(seq, result);
            while let Some(result) = waiting.remove(&next) {
                next += 1;
                FRAMES_DELIVERED.fetch_add(1, Ordering::Relaxed);
                if let Err(e) = consume(&result) {
                    consumer_failed.store(true, Ordering::SeqCst);
                    failure = Some(e);
                    waiting.clear();
                    // A decoder waiting for a buffer must not wait forever.
                    pool_tx = None;
                    break;
                }
                // The decoder may have stopped already: a closed pool is fine.
                if let Some(pool) = &pool_tx {
                    let _ = pool.try_send(result.frame);
                }
            }
        }
        drop(pool_tx);
        let stats = decoder
            .join()
            .map_err(|_| anyhow::anyhow!("the decoder thread panicked"))?;
        match failure {
            Some(e) => Err(e),
            None => Ok(stats),
        }
    })
}

/// Analyses every `stride`-th frame of a video into guidance lines, on
/// `threads` workers: the core of `guide` without its files, for `eval
/// --set`. A frame that fails to decode or analyse fails the call.
pub fn analyse_video(
    path: &std::path::Path,
    pipeline: &Pipeline,
    stride: u64,
    threads: usize,
) -> Result<Vec<crate::report::GuidanceLine>> {
    let mut source = VideoSource::open(path)?;
    configure_opencv_threads(threads)?;
    let opts = RunOptions {
        threads,
        stride,
        ..RunOptions::default()
    };
    let mut out = Vec::new();
    let mut filter = crate::temporal::VideoFilter::new(pipeline);
    run_frames(&mut source, pipeline, &opts, &StopFlag::new(false), |r| {
        let mut a = r
            .analysis
            .as_ref()
            .map_err(|e| anyhow::anyhow!("{}: frame {}: {e}", path.display(), r.pos.index))?
            .clone();
        filter.apply(pipeline, r.pos.pts_ms, &mut a, &r.frame);
        out.push(crate::report::GuidanceLine::new(
            r.pos.index,
            r.pos.pts_ms,
            &a,
        ));
        Ok(())
    })?;
    Ok(out)
}

/// Least normalised cross-correlation of a carried plate's patch with
/// the frame; below it (the plate turned, left the view, or the view
/// changed) the frame finds its plates afresh. Carried plates of the
/// tuning sets' slides match at 0.9 and above (docs/method.md, departure
/// 55).
pub const MIN_CARRY_SCORE: f64 = 0.6;

/// Label plates found on a chunk's key frame, carried to its other frames
/// (departure 55 `label-carry`): the label stage is the costliest, and a
/// plate slides with the view between frames 1/30 s apart. Each plate is
/// found again by its patch ([`PlatePatch`]); when one is not, or on the
/// chunk's first frame, the frame finds its plates and becomes the key.
/// A key without plates carries none: a plate coming into view is found
/// up to `--label-every` - 1 frames late.
#[derive(Default)]
struct LabelCarry {
    key: Option<Vec<(LabelBox, PlatePatch)>>,
    /// Frames that carried the key's plates since it was found.
    carried: usize,
}

impl LabelCarry {
    fn analyze(
        &mut self,
        pipeline: &Pipeline,
        frame: &Mat,
        index: u64,
        opts: &RunOptions,
    ) -> std::result::Result<FrameAnalysis, String> {
        if pipeline.params().frame.label_every <= 1 {
            return analyze_guarded(pipeline, frame, index, opts, None);
        }
        let clock = std::time::Instant::now();
        let carried = self.key.as_ref().and_then(|key| carry(key, frame));
        let carrying = carried.is_some();
        let mut carry_seconds = clock.elapsed().as_secs_f64();
        let mut analysis = analyze_guarded(pipeline, frame, index, opts, carried);
        match &mut analysis {
            Ok(a) if !carrying => {
                let clock = std::time::Instant::now();
                self.key = key_of(frame, &a.labels);
                self.carried = 0;
                carry_seconds += clock.elapsed().as_secs_f64();
                a.timings.labels += carry_seconds;
            }
            Ok(a) => {
                self.carried += 1;
                a.timings.labels += carry_seconds;
            }
            Err(_) => self.key = None,
        }
        analysis
    }
}

/// The patches of a key frame's plates; `None` where one cannot be cut
/// (the frame then carries nothing on).
fn key_of(frame: &Mat, labels: &[LabelBox]) -> Option<Vec<(LabelBox, PlatePatch)>> {
    labels
        .iter()
        .map(|b| {
            let r = opencv::core::Rect::new(b.x, b.y, b.w, b.h);
            PlatePatch::of(frame, r).ok().flatten().map(|p| (*b, p))
        })
        .collect()
}

/// The key's plates where they are in `frame`; `None` unless every one
/// is found surely.
fn carry(key: &[(LabelBox, PlatePatch)], frame: &Mat) -> Option<Vec<LabelBox>> {
    key.iter()
        .map(|(b, patch)| {
            let (r, score) = patch.find_in(frame).ok().flatten()?;
            (score >= MIN_CARRY_SCORE).then_some(LabelBox {
                x: r.x,
                y: r.y,
                w: r.width,
                h: r.height,
                ink: b.ink,
                text: b.text,
                // Carried boxes are not read (only key frames are).
                quad: None,
            })
        })
        .collect()
}

/// A panic in a stage is a bug, but it must cost one frame, not the run.
fn analyze_guarded(
    pipeline: &Pipeline,
    frame: &Mat,
    index: u64,
    opts: &RunOptions,
    labels: Option<Vec<LabelBox>>,
) -> std::result::Result<FrameAnalysis, String> {
    let analyse = || match &opts.debug_stages {
        Some(dir) => {
            pipeline.analyze_traced(frame, labels.clone(), &mut StageImageDir::new(dir, index))
        }
        None => pipeline.analyze_traced(frame, labels.clone(), &mut NoTrace),
    };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(analyse)) {
        Ok(Ok(a)) => Ok(a),
        Ok(Err(e)) => Err(format!("{e:#}")),
        Err(_) => Err("internal error: the analysis panicked".into()),
    }
}

fn decode_loop(
    source: &mut VideoSource,
    opts: &RunOptions,
    chunk: usize,
    stop: &StopFlag,
    consumer_failed: &AtomicBool,
    pool: Receiver<Mat>,
    jobs: Sender<Job>,
) -> DecodeStats {
    let mut stats = DecodeStats::default();
    let mut considered = 0u64;
    let mut seq = 0u64;
    let mut frames = Vec::with_capacity(chunk);
    let stride = opts.stride.max(1);
    let started = std::time::Instant::now();
    // A buffer is taken before the frame is read: a live source that had
    // to wait for one hands over the newest frame, not one held meanwhile.
    let mut buffer: Option<Mat> = None;
    loop {
        if stop.load(Ordering::SeqCst) || consumer_failed.load(Ordering::SeqCst) {
            stats.stopped = true;
            break;
        }
        if opts.max_frames.is_some_and(|m| seq >= m) {
            stats.reached_end = true;
            break;
        }
        if opts.wall_limit.is_some_and(|l| started.elapsed() >= l) {
            stats.wall_limit_reached = true;
            break;
        }
        if buffer.is_none() {
            match pool.recv() {
                Ok(b) => buffer = Some(b),
                Err(_) => {
                    stats.stopped = true;
                    break;
                }
            }
        }
        let next = source.next_frame_or_stop(stop);
        stats.dropped = source.dropped();
        let Some(pos) = next else {
            match source.end {
                Some(StreamEnd::Stalled) => stats.stalled = true,
                Some(StreamEnd::Stopped) => stats.stopped = true,
                _ => {}
            }
            break;
        };
        stats.decoded += 1;
        stats.last_index = Some(pos.index);
        if opts.end_ms.is_some_and(|end| pos.pts_ms > end) {
            stats.reached_end = true;
            break;
        }
        if opts.start_ms.is_some_and(|s| pos.pts_ms < s) {
            continue;
        }
        let take = considered.is_multiple_of(stride);
        considered += 1;
        if !take {
            continue;
        }
        let mut frame = buffer.take().expect("a buffer was taken above");
        let error = match source.retrieve(&mut frame) {
            Ok(true) => None,
            Ok(false) => Some(format!("frame {} could not be decoded", pos.index)),
            Err(e) => Some(format!("frame {} could not be decoded: {e:#}", pos.index)),
        };
        frames.push(JobFrame {
            seq,
            pos,
            frame,
            error,
        });
        seq += 1;
        if frames.len() >= chunk
            && jobs
                .send(Job {
                    frames: std::mem::take(&mut frames),
                })
                .is_err()
        {
            stats.stopped = true;
            return stats;
        }
    }
    // Frames already decoded are analysed, however the run ended.
    if !frames.is_empty() && jobs.send(Job { frames }).is_err() {
        stats.stopped = true;
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Rect, Scalar, CV_8UC3};
    use opencv::imgproc;

    /// A dark frame with a light plate carrying dark strokes at `(x, y)`.
    fn frame_with_plate(x: i32, y: i32) -> Mat {
        let mut m = Mat::new_rows_cols_with_default(360, 640, CV_8UC3, Scalar::all(50.0)).unwrap();
        let plate = Rect::new(x, y, 110, 36);
        imgproc::rectangle(&mut m, plate, Scalar::all(190.0), -1, imgproc::LINE_8, 0).unwrap();
        for (i, h) in [26, 16, 26, 20].iter().enumerate() {
            let r = Rect::new(x + 10 + 24 * i as i32, y + 5, 8, *h);
            imgproc::rectangle(&mut m, r, Scalar::all(30.0), -1, imgproc::LINE_8, 0).unwrap();
        }
        m
    }

    fn plate_box(x: i32, y: i32) -> LabelBox {
        LabelBox {
            x,
            y,
            w: 110,
            h: 36,
            ink: 0.2,
            text: None,
            quad: None,
        }
    }

    #[test]
    fn a_carried_plate_moves_with_the_view_and_keeps_its_ink() {
        let key = key_of(&frame_with_plate(200, 120), &[plate_box(200, 120)]).unwrap();
        let moved = carry(&key, &frame_with_plate(226, 104)).unwrap();
        assert_eq!(moved.len(), 1);
        let b = moved[0];
        assert!((b.x - 226).abs() <= 2 && (b.y - 104).abs() <= 2, "{b:?}");
        assert_eq!((b.w, b.h, b.ink), (110, 36, 0.2));
    }

    #[test]
    fn a_plate_not_found_again_carries_nothing_and_a_key_without_plates_carries_none() {
        let key = key_of(&frame_with_plate(200, 120), &[plate_box(200, 120)]).unwrap();
        let gone = Mat::new_rows_cols_with_default(360, 640, CV_8UC3, Scalar::all(50.0)).unwrap();
        assert!(
            carry(&key, &gone).is_none(),
            "the frame must find its plates afresh"
        );
        let empty_key = key_of(&gone, &[]).unwrap();
        assert_eq!(
            carry(&empty_key, &frame_with_plate(200, 120)),
            Some(Vec::new())
        );
    }
}

//! Frame-parallel video analysis: one thread decodes, `threads` workers
//! analyse, and the caller receives the results in frame order.
//!
//! Decoded frames live in a fixed pool of buffers that travel decoder ->
//! worker -> caller -> decoder, so memory is bounded by the pool, not by
//! the video's length, and no full-frame buffer is allocated per frame
//! once the pool has warmed up.

use crate::pipeline::{FrameAnalysis, Pipeline, StageImageDir};
use crate::video::{FramePos, VideoSource};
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
}

/// Frames handed to consumers by every run in this process, for progress
/// displays that span several runs (`batch`).
pub static FRAMES_DELIVERED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Set from anywhere (a signal handler, the consumer) to stop decoding;
/// frames already decoded are still analysed and delivered.
pub type StopFlag = AtomicBool;

struct Job {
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
    // Enough buffers for every worker to hold one, the queue to hold one
    // per worker, and the consumer to be a frame or two behind.
    let pool_size = 2 * threads + 2;
    let (pool_tx, pool_rx): (Sender<Mat>, Receiver<Mat>) = bounded(pool_size);
    for _ in 0..pool_size {
        pool_tx.send(Mat::default()).expect("pool has room");
    }
    let (job_tx, job_rx) = bounded::<Job>(threads);
    let (done_tx, done_rx) = unbounded::<(u64, FrameResult)>();
    let consumer_failed = AtomicBool::new(false);

    std::thread::scope(|scope| -> Result<DecodeStats> {
        let consumer_failed = &consumer_failed;
        let decoder =
            scope.spawn(move || decode_loop(source, opts, stop, consumer_failed, pool_rx, job_tx));
        for _ in 0..threads {
            let job_rx = job_rx.clone();
            let done_tx = done_tx.clone();
            scope.spawn(move || {
                for job in job_rx.iter() {
                    let analysis = match job.error {
                        Some(e) => Err(e),
                        None => analyze_guarded(pipeline, &job.frame, job.pos.index, opts),
                    };
                    let result = FrameResult {
                        pos: job.pos,
                        frame: job.frame,
                        analysis,
                    };
                    if done_tx.send((job.seq, result)).is_err() {
                        break;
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
        filter.apply(pipeline, r.pos.pts_ms, &mut a);
        out.push(crate::report::GuidanceLine::new(
            r.pos.index,
            r.pos.pts_ms,
            &a,
        ));
        Ok(())
    })?;
    Ok(out)
}

/// A panic in a stage is a bug, but it must cost one frame, not the run.
fn analyze_guarded(
    pipeline: &Pipeline,
    frame: &Mat,
    index: u64,
    opts: &RunOptions,
) -> std::result::Result<FrameAnalysis, String> {
    let analyse = || match &opts.debug_stages {
        Some(dir) => pipeline.analyze_traced(frame, &mut StageImageDir::new(dir, index)),
        None => pipeline.analyze(frame),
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
    stop: &StopFlag,
    consumer_failed: &AtomicBool,
    pool: Receiver<Mat>,
    jobs: Sender<Job>,
) -> DecodeStats {
    let mut stats = DecodeStats::default();
    let mut considered = 0u64;
    let mut seq = 0u64;
    let stride = opts.stride.max(1);
    loop {
        if stop.load(Ordering::SeqCst) || consumer_failed.load(Ordering::SeqCst) {
            stats.stopped = true;
            break;
        }
        if opts.max_frames.is_some_and(|m| seq >= m) {
            stats.reached_end = true;
            break;
        }
        let Some(pos) = source.next_frame() else {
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
        let Ok(mut frame) = pool.recv() else {
            stats.stopped = true;
            break;
        };
        let error = match source.retrieve(&mut frame) {
            Ok(true) => None,
            Ok(false) => Some(format!("frame {} could not be decoded", pos.index)),
            Err(e) => Some(format!("frame {} could not be decoded: {e:#}", pos.index)),
        };
        if jobs
            .send(Job {
                seq,
                pos,
                frame,
                error,
            })
            .is_err()
        {
            stats.stopped = true;
            break;
        }
        seq += 1;
    }
    stats
}

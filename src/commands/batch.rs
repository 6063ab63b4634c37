//! `rovvision batch`: many videos, one output folder each, resumable,
//! shardable across a cluster, one bad file never stopping the others.

use crate::cli::{BatchArgs, GuideArgs};
use anyhow::{Context, Result};
use rovvision::error::{exit, exit_code_of, one_line, usage_error};
use rovvision::interrupt;
use rovvision::output::write_atomic;
use rovvision::progress::{BatchProgress, ProgressMode};
use rovvision::runner::FRAMES_DELIVERED;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// File extensions taken as video when a directory is searched.
pub const VIDEO_EXTENSIONS: [&str; 14] = [
    "mp4", "m4v", "mov", "mkv", "avi", "mpg", "mpeg", "ts", "mts", "m2ts", "webm", "wmv", "flv",
    "3gp",
];

/// Written last, atomically, into a video's folder when its run finished:
/// complete, partial or failed (see [`DoneMarker`]).
pub const DONE_MARKER: &str = "done.json";
pub const BATCH_SUMMARY: &str = "batch.json";
/// The plates of all videos, by text (see [`gather_plates`]).
pub const BATCH_LABELS: &str = "batch-labels.json";

fn is_video(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

fn walk(dir: &Path, skip: Option<&Path>, out: &mut Vec<PathBuf>) -> Result<()> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read directory {}", dir.display()))?;
    for entry in entries {
        let path = entry?.path();
        if path.is_dir() {
            // The batch's own output (annotated videos) is never input.
            if skip.is_some_and(|s| path.canonicalize().is_ok_and(|p| p == s)) {
                continue;
            }
            walk(&path, skip, out)?;
        } else if is_video(&path) {
            out.push(path);
        }
    }
    Ok(())
}

/// The work list: files as given, directories searched recursively by
/// extension, `--files-from` lines; sorted by path text and deduplicated,
/// so every machine given the same inputs sees the same list.
pub fn work_list(
    inputs: &[PathBuf],
    files_from: Option<&Path>,
    output: &Path,
) -> Result<Vec<PathBuf>> {
    let skip = output.canonicalize().ok();
    let mut given: Vec<PathBuf> = inputs.to_vec();
    if let Some(list) = files_from {
        let text = std::fs::read_to_string(list).map_err(|e| {
            usage_error(format!("cannot read --files-from {}: {e}", list.display()))
        })?;
        given.extend(
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
                .map(PathBuf::from),
        );
    }
    let mut out = Vec::new();
    for path in given {
        if path.is_dir() {
            walk(&path, skip.as_deref(), &mut out).map_err(|e| usage_error(format!("{e:#}")))?;
        } else {
            // Missing or unreadable files stay in the list and fail there,
            // reported with the others.
            out.push(path);
        }
    }
    out.sort_by(|a, b| a.as_os_str().cmp(b.as_os_str()));
    out.dedup();
    Ok(out)
}

/// This task's share of the list: every `count`-th item from `index`.
pub fn shard<T: Clone>(items: &[T], index: u64, count: u64) -> Vec<T> {
    items
        .iter()
        .enumerate()
        .filter(|(i, _)| *i as u64 % count == index)
        .map(|(_, v)| v.clone())
        .collect()
}

fn env_u64(name: &str) -> Result<Option<u64>> {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .parse()
            .map(Some)
            .map_err(|_| usage_error(format!("{name}={v} is not a whole number"))),
        Err(_) => Ok(None),
    }
}

/// `(index, count)` from the options, or from the array-job variables of
/// Slurm, Kubernetes Indexed Jobs or AWS Batch; `(0, 1)` when none is set.
pub fn shard_spec(index: Option<u64>, count: Option<u64>) -> Result<(u64, u64)> {
    let (index, count) = match index {
        Some(i) => (i, count),
        None => {
            if let Some(task) = env_u64("SLURM_ARRAY_TASK_ID")? {
                // Arrays may start at 1 (--array=1-10): index from the minimum.
                let min = env_u64("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
                let n = match count {
                    Some(n) => Some(n),
                    None => env_u64("SLURM_ARRAY_TASK_COUNT")?,
                };
                (task.saturating_sub(min), n)
            } else if let Some(i) = env_u64("JOB_COMPLETION_INDEX")? {
                (i, count)
            } else if let Some(i) = env_u64("AWS_BATCH_JOB_ARRAY_INDEX")? {
                (i, count)
            } else {
                (0, Some(count.unwrap_or(1)))
            }
        }
    };
    let count = count.ok_or_else(|| {
        usage_error(format!(
            "shard index {index} given (option or array-job variable) but no shard count: add --shard-count N"
        ))
    })?;
    if count == 0 || index >= count {
        return Err(usage_error(format!(
            "shard index {index} is not below the shard count {count}"
        )));
    }
    Ok((index, count))
}

/// FNV-1a, 64 bit: stable across machines and Rust versions, unlike std's
/// hasher.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// `<file stem>-<8 hex digits>`: the digits hash the path as listed, the
/// file's size and the options, so equal names in different folders and
/// runs with other options never share a folder.
pub fn folder_name(video: &Path, size: u64, options: &str) -> String {
    let stem = video
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "video".into());
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let mut key = video.as_os_str().as_encoded_bytes().to_vec();
    key.push(0);
    key.extend(size.to_string().bytes());
    key.push(0);
    key.extend(options.bytes());
    format!("{safe}-{:08x}", fnv1a(&key) as u32)
}

#[derive(Serialize, Clone, Debug)]
struct Outcome {
    video: String,
    folder: Option<String>,
    /// done, partial, failed, interrupted, not_run (interrupted before
    /// it), or, finished by an earlier run with the same options and size,
    /// skipped (done), skipped_partial or skipped_failed.
    status: &'static str,
    exit_code: Option<i32>,
    frames_analysed: u64,
    frames_failed: u64,
    suggestions: BTreeMap<String, u64>,
    seconds: f64,
    error: Option<String>,
}

/// What `batch` takes from a video's `summary.json` (written by `guide`,
/// where the whole summary is): the counts for its table. Lenient like the
/// untyped reading it replaced: other fields are ignored, a missing one
/// reads as zero or none.
#[derive(Deserialize, Default, Debug, PartialEq)]
#[serde(default)]
struct SummaryCounts {
    frames_analysed: u64,
    frames_failed: u64,
    decode_failures: u64,
    suggestions: BTreeMap<String, u64>,
    incomplete_reason: Option<String>,
}

/// `done.json`, written last when a video's run finished: `status` "done"
/// (complete), "partial" (exit 5: damaged, as finished as it will get) or
/// "failed" (any other error but a signal), with the exit code and the
/// error. A later run with the same options and file size skips the video
/// unless `--retry-partial`, `--retry-failed` or `--force` asks for it.
/// The fields are in name order. Read leniently: a marker written before
/// `status` existed (only `options`, `size`, `tool_version`, `video`)
/// reads as done, and other fields are ignored.
#[derive(Serialize, Deserialize, Debug, PartialEq)]
#[serde(default)]
struct DoneMarker {
    error: Option<String>,
    exit_code: i32,
    options: String,
    size: u64,
    status: String,
    tool_version: String,
    video: String,
}

impl Default for DoneMarker {
    fn default() -> Self {
        DoneMarker {
            error: None,
            exit_code: exit::OK,
            options: String::new(),
            size: 0,
            status: "done".into(),
            tool_version: String::new(),
            video: String::new(),
        }
    }
}

/// Writes `done.json` for a finished run (creating the folder, which a
/// video that failed before its output was opened lacks).
fn mark_finished(
    dir: &Path,
    video: &Path,
    size: u64,
    options: &str,
    status: &str,
    outcome: &Outcome,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let doc = DoneMarker {
        error: outcome.error.clone(),
        exit_code: outcome.exit_code.unwrap_or(exit::INTERNAL),
        options: options.to_string(),
        size,
        status: status.to_string(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        video: video.display().to_string(),
    };
    write_atomic(&dir.join(DONE_MARKER), &serde_json::to_vec(&doc)?)
}

/// The marker of an earlier run of this video with these options and this
/// file size, if one finished.
fn earlier_run(marker: &Path, options: &str, size: u64) -> Option<DoneMarker> {
    let text = std::fs::read_to_string(marker).ok()?;
    let m: DoneMarker = serde_json::from_str(&text).ok()?;
    (m.options == options && m.size == size).then_some(m)
}

/// The status of a video skipped for its earlier run's `status`, or `None`
/// when it is to be redone: done is always kept (short of `--force`),
/// partial and failed unless retried, anything else redone.
fn skipped_as(earlier: &str, retry_partial: bool, retry_failed: bool) -> Option<&'static str> {
    match earlier {
        "done" => Some("skipped"),
        "partial" if !retry_partial => Some("skipped_partial"),
        "failed" if !retry_failed => Some("skipped_failed"),
        _ => None,
    }
}

fn read_summary(dir: &Path) -> Option<SummaryCounts> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()
}

fn fill_from_summary(o: &mut Outcome, dir: &Path) {
    if let Some(s) = read_summary(dir) {
        o.frames_analysed = s.frames_analysed;
        o.frames_failed = s.frames_failed + s.decode_failures;
        o.suggestions = s.suggestions.into_iter().filter(|(_, v)| *v > 0).collect();
        if o.error.is_none() {
            o.error = s.incomplete_reason;
        }
    }
}

fn process(args: &BatchArgs, video: &Path, options: &str, threads: u64) -> Outcome {
    let started = Instant::now();
    let mut outcome = Outcome {
        video: video.display().to_string(),
        folder: None,
        status: "failed",
        exit_code: None,
        frames_analysed: 0,
        frames_failed: 0,
        suggestions: BTreeMap::new(),
        seconds: 0.0,
        error: None,
    };
    let size = match std::fs::metadata(video) {
        Ok(m) => m.len(),
        Err(e) => {
            outcome.error = Some(format!("cannot read {}: {e}", video.display()));
            outcome.exit_code = Some(exit::INPUT);
            return outcome;
        }
    };
    let name = folder_name(video, size, options);
    let dir = args.out.join(&name);
    outcome.folder = Some(name);
    let marker = dir.join(DONE_MARKER);
    if let Some(earlier) = earlier_run(&marker, options, size).filter(|_| !args.force) {
        if let Some(status) = skipped_as(&earlier.status, args.retry_partial, args.retry_failed) {
            outcome.status = status;
            outcome.exit_code = Some(earlier.exit_code);
            outcome.error = earlier.error;
            fill_from_summary(&mut outcome, &dir);
            return outcome;
        }
    }
    // A marker from an earlier run must not outlive a redo that fails.
    let _ = std::fs::remove_file(&marker);
    let mut run = args.run.clone();
    run.quiet = true;
    if run.workers.threads.is_none() {
        run.workers.threads = Some(threads);
    }
    // One folder of stage images per video, named as its output folder.
    if let (Some(debug), Some(name)) = (&run.debug_stages, dir.file_name()) {
        run.debug_stages = Some(debug.join(name));
    }
    let guide_args = GuideArgs {
        video: video.to_path_buf(),
        out: Some(dir.clone()),
        live: crate::cli::LiveArgs::default(),
        run,
    };
    let code = match super::guide(&guide_args) {
        Ok(code) => code,
        Err(err) => {
            outcome.error = Some(one_line(&err));
            exit_code_of(&err)
        }
    };
    outcome.exit_code = Some(code);
    outcome.seconds = started.elapsed().as_secs_f64();
    fill_from_summary(&mut outcome, &dir);
    outcome.status = match code {
        exit::OK => "done",
        exit::PARTIAL => "partial",
        c if c > 128 => "interrupted",
        _ => "failed",
    };
    // An interrupted run is never marked: the next run redoes it.
    if outcome.status != "interrupted" {
        if let Err(e) = mark_finished(&dir, video, size, options, outcome.status, &outcome) {
            let note = format!("{DONE_MARKER} not written, redone next time: {e:#}");
            outcome.error = Some(match outcome.error.take() {
                Some(err) => format!("{err}; {note}"),
                None => note,
            });
            if outcome.status == "done" {
                outcome.status = "failed";
            }
        }
    }
    outcome
}

fn print_table(outcomes: &[Outcome]) -> String {
    let mut t = format!(
        "{:<40} {:>15} {:>8} {:>8} {:>8}  {}\n",
        "video", "status", "frames", "failures", "seconds", "suggestions"
    );
    for o in outcomes {
        let mut name = o.video.clone();
        if name.chars().count() > 40 {
            name = format!(
                "...{}",
                name.chars()
                    .rev()
                    .take(37)
                    .collect::<Vec<_>>()
                    .into_iter()
                    .rev()
                    .collect::<String>()
            );
        }
        let sugg: Vec<String> = o
            .suggestions
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        t += &format!(
            "{:<40} {:>15} {:>8} {:>8} {:>8.1}  {}\n",
            name,
            o.status,
            o.frames_analysed,
            o.frames_failed,
            o.seconds,
            if let Some(e) = &o.error {
                format!("{} [{}]", sugg.join(", "), e)
            } else {
                sugg.join(", ")
            }
        );
    }
    t
}

/// What a batch run works through, decided before the first video.
struct Plan {
    index: u64,
    count: u64,
    /// Every video listed, and this shard's share of them.
    all: Vec<PathBuf>,
    mine: Vec<PathBuf>,
    /// The options as JSON text: part of the folder names and markers.
    options: String,
    jobs: usize,
    /// Worker threads for each video's run.
    threads: u64,
    /// Progress on stderr: bars on a terminal, a line per video
    /// elsewhere, nothing with `--quiet`.
    mode: ProgressMode,
}

/// Checks the options, lists and shards the videos and shares the cores.
fn plan(args: &BatchArgs) -> Result<Plan> {
    args.run.analysis.params().validate().map_err(usage_error)?;
    if args.inputs.is_empty() && args.files_from.is_none() {
        return Err(usage_error(
            "no inputs: give videos, directories or --files-from LIST",
        ));
    }
    let (index, count) = shard_spec(args.shard_index, args.shard_count)?;
    std::fs::create_dir_all(&args.out).map_err(|e| {
        rovvision::error::output_error(format!("cannot create {}: {e}", args.out.display()))
    })?;
    let all = work_list(&args.inputs, args.files_from.as_deref(), &args.out)?;
    let mine = shard(&all, index, count);
    let options = serde_json::to_string(&serde_json::json!({
        "stride": args.run.stride,
        "start_s": args.run.start,
        "end_s": args.run.end,
        "png_every": args.run.png_every,
        "video_out": args.run.video_out,
        "params": args.run.analysis.params(),
        "tool_version": env!("CARGO_PKG_VERSION"),
    }))?;
    let jobs = args.jobs.clamp(1, mine.len().max(1) as u64) as usize;
    // Share the cores: each of the jobs gets its part for its workers.
    let threads = (rovvision::runner::default_threads() / jobs).max(1) as u64;
    rovvision::runner::set_concurrent_runs(jobs);
    let mode = ProgressMode::for_stderr(args.run.quiet);
    Ok(Plan {
        index,
        count,
        all,
        mine,
        options,
        jobs,
        threads,
        mode,
    })
}

/// What the job threads share while the videos run.
struct Progress {
    started: Instant,
    next: AtomicUsize,
    finished: AtomicUsize,
    outcomes: Mutex<Vec<Option<Outcome>>>,
    frames_at_start: u64,
    shown: BatchProgress,
}

/// One job: takes the next video not yet taken until none is left or a
/// signal came, and reports each as it finishes.
fn run_jobs(args: &BatchArgs, plan: &Plan, progress: &Progress) {
    loop {
        if interrupt::STOP.load(Ordering::SeqCst) {
            break;
        }
        let i = progress.next.fetch_add(1, Ordering::SeqCst);
        let Some(video) = plan.mine.get(i) else { break };
        let o = progress
            .shown
            .run_video(|| process(args, video, &plan.options, plan.threads));
        let n = progress.finished.fetch_add(1, Ordering::SeqCst) + 1;
        progress.shown.video_finished(&format!(
            "rovvision batch: [{n}/{}] {} {}: {} frames in {:.1} s{}",
            plan.mine.len(),
            o.status,
            o.video,
            o.frames_analysed,
            o.seconds,
            o.error
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})"))
        ));
        progress.outcomes.lock().unwrap()[i] = Some(o);
    }
}

/// The frames and frames/s of all the videos on the batch's bar, twice a
/// second, until all are done or a signal.
fn show_progress(plan: &Plan, progress: &Progress) {
    let total = plan.mine.len();
    while progress.finished.load(Ordering::SeqCst) < total
        && !interrupt::STOP.load(Ordering::SeqCst)
    {
        std::thread::sleep(std::time::Duration::from_millis(500));
        let frames = FRAMES_DELIVERED.load(Ordering::Relaxed) - progress.frames_at_start;
        progress
            .shown
            .frames(frames, progress.started.elapsed().as_secs_f64());
    }
}

/// Runs the shard's videos, `plan.jobs` at a time, in list order of the
/// outcomes; a video a signal kept from starting is `not_run`.
fn run_all(args: &BatchArgs, plan: &Plan, started: Instant) -> Vec<Outcome> {
    let progress = Progress {
        started,
        next: AtomicUsize::new(0),
        finished: AtomicUsize::new(0),
        outcomes: Mutex::new(vec![None; plan.mine.len()]),
        frames_at_start: FRAMES_DELIVERED.load(Ordering::Relaxed),
        shown: BatchProgress::new(plan.mine.len() as u64, plan.mode),
    };
    std::thread::scope(|scope| {
        for _ in 0..plan.jobs {
            scope.spawn(|| run_jobs(args, plan, &progress));
        }
        if plan.mode == ProgressMode::Bar {
            scope.spawn(|| show_progress(plan, &progress));
        }
    });
    progress.shown.finish();
    progress
        .outcomes
        .into_inner()
        .unwrap()
        .into_iter()
        .zip(&plan.mine)
        .map(|(o, v)| {
            o.unwrap_or_else(|| Outcome {
                video: v.display().to_string(),
                folder: None,
                status: "not_run",
                exit_code: None,
                frames_analysed: 0,
                frames_failed: 0,
                suggestions: BTreeMap::new(),
                seconds: 0.0,
                error: Some("interrupted before it started".into()),
            })
        })
        .collect()
}

/// One sighting of a plate text in one video, from its `labels.json`
/// (written by `guide --read-text`); read leniently.
#[derive(Deserialize, Serialize, Default, Debug, Clone, PartialEq)]
#[serde(default)]
struct Sighting {
    #[serde(skip_deserializing)]
    video: String,
    #[serde(skip_deserializing)]
    folder: String,
    #[serde(skip_serializing)]
    text: String,
    confidence: f64,
    first_ms: f64,
    last_ms: f64,
    frames: u64,
}

/// The plate texts of all the batch's videos: which dives saw `HV-07`,
/// when, on how many frames (videos run without `--read-text` add none).
fn gather_plates(out: &Path, outcomes: &[Outcome]) -> BTreeMap<String, Vec<Sighting>> {
    let mut by_text: BTreeMap<String, Vec<Sighting>> = BTreeMap::new();
    for o in outcomes {
        let Some(folder) = &o.folder else { continue };
        let Ok(text) = std::fs::read_to_string(out.join(folder).join("labels.json")) else {
            continue;
        };
        let Ok(listed) = serde_json::from_str::<Vec<Sighting>>(&text) else {
            continue;
        };
        for mut s in listed.into_iter().filter(|s| !s.text.is_empty()) {
            s.video = o.video.clone();
            s.folder = folder.clone();
            by_text.entry(s.text.clone()).or_default().push(s);
        }
    }
    by_text
}

/// `batch-labels.json` (`batch-labels.shard-I-of-N.json` for a shard):
/// [`gather_plates`].
fn write_plates(args: &BatchArgs, plan: &Plan, outcomes: &[Outcome]) -> Result<()> {
    let plates = gather_plates(&args.out, outcomes);
    let name = if plan.count > 1 {
        format!("batch-labels.shard-{}-of-{}.json", plan.index, plan.count)
    } else {
        BATCH_LABELS.to_string()
    };
    let mut bytes = serde_json::to_vec_pretty(&plates)?;
    bytes.push(b'\n');
    write_atomic(&args.out.join(name), &bytes)
}

/// `batch.json` (`batch.shard-I-of-N.json` for a shard of several).
fn write_summary(
    args: &BatchArgs,
    plan: &Plan,
    outcomes: &[Outcome],
    all_done: bool,
    started: Instant,
) -> Result<()> {
    let (index, count) = (plan.index, plan.count);
    let summary = serde_json::json!({
        "tool": {"name": "rovvision", "version": env!("CARGO_PKG_VERSION")},
        "shard_index": index,
        "shard_count": count,
        "videos_listed": plan.all.len(),
        "videos_in_shard": plan.mine.len(),
        "all_done": all_done,
        "interrupted": interrupt::received().is_some(),
        "wall_s": started.elapsed().as_secs_f64(),
        "videos": outcomes,
    });
    let name = if count > 1 {
        format!("batch.shard-{index}-of-{count}.json")
    } else {
        BATCH_SUMMARY.to_string()
    };
    let mut bytes = serde_json::to_vec_pretty(&summary)?;
    bytes.push(b'\n');
    write_atomic(&args.out.join(name), &bytes)
}

pub fn batch(args: &BatchArgs) -> Result<i32> {
    let plan = plan(args)?;
    if plan.mode != ProgressMode::Off {
        eprintln!(
            "rovvision batch: {} of {} videos (shard {}/{}), {} at a time -> {}",
            plan.mine.len(),
            plan.all.len(),
            plan.index,
            plan.count,
            plan.jobs,
            args.out.display()
        );
    }
    let started = Instant::now();
    let outcomes = run_all(args, &plan, started);
    let ok = outcomes
        .iter()
        .all(|o| o.status == "done" || o.status == "skipped");
    write_summary(args, &plan, &outcomes, ok, started)?;
    write_plates(args, &plan, &outcomes)?;
    if plan.mode != ProgressMode::Off {
        eprint!("{}", print_table(&outcomes));
    }
    Ok(match interrupt::received() {
        Some(sig) => interrupt::exit_code(sig),
        None if ok => exit::OK,
        None => exit::INTERNAL,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plates_are_gathered_by_text_across_videos() {
        let out = tempfile::tempdir().unwrap();
        let write = |folder: &str, body: &str| {
            std::fs::create_dir_all(out.path().join(folder)).unwrap();
            std::fs::write(out.path().join(folder).join("labels.json"), body).unwrap();
        };
        write(
            "dive1-0001",
            r#"[{"text": "HV-07", "confidence": 0.9, "first_ms": 1000.0, "last_ms": 5000.0, "frames": 90, "crop": "labels/HV-07.png"}]"#,
        );
        write(
            "dive2-0002",
            r#"[{"text": "HV-07", "confidence": 0.85, "first_ms": 200.0, "last_ms": 900.0, "frames": 12},
                {"text": "PV 01", "confidence": 0.95, "first_ms": 0.0, "last_ms": 100.0, "frames": 3}]"#,
        );
        write("dive3-0003", "not json");
        let outcome = |video: &str, folder: Option<&str>| Outcome {
            video: video.into(),
            folder: folder.map(str::to_string),
            status: "done",
            exit_code: Some(0),
            frames_analysed: 0,
            frames_failed: 0,
            suggestions: BTreeMap::new(),
            seconds: 0.0,
            error: None,
        };
        let outcomes = [
            outcome("dive1.mp4", Some("dive1-0001")),
            outcome("dive2.mp4", Some("dive2-0002")),
            outcome("dive3.mp4", Some("dive3-0003")),
            outcome("dive4.mp4", None),
        ];
        let plates = gather_plates(out.path(), &outcomes);
        assert_eq!(plates.keys().collect::<Vec<_>>(), ["HV-07", "PV 01"]);
        let hv = &plates["HV-07"];
        assert_eq!(hv.len(), 2);
        assert_eq!((hv[0].video.as_str(), hv[0].frames), ("dive1.mp4", 90));
        assert_eq!((hv[1].video.as_str(), hv[1].first_ms), ("dive2.mp4", 200.0));
        let json = serde_json::to_value(&plates).unwrap();
        assert!(
            json["HV-07"][0].get("text").is_none(),
            "the text is the key"
        );
    }

    #[test]
    fn shards_partition_the_list() {
        let items: Vec<u32> = (0..23).collect();
        let mut seen: Vec<u32> = (0..4).flat_map(|i| shard(&items, i, 4)).collect();
        seen.sort();
        assert_eq!(seen, items);
        assert_eq!(shard(&items, 1, 4), vec![1, 5, 9, 13, 17, 21]);
    }

    #[test]
    fn folder_names_differ_for_equal_names_and_other_options() {
        let a = folder_name(Path::new("day1/dive.mp4"), 100, "{}");
        let b = folder_name(Path::new("day2/dive.mp4"), 100, "{}");
        let c = folder_name(Path::new("day1/dive.mp4"), 100, "{\"stride\":2}");
        assert!(a.starts_with("dive-") && a.len() == "dive-".len() + 8);
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a, folder_name(Path::new("day1/dive.mp4"), 100, "{}"));
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
    }

    #[test]
    fn done_markers_from_before_the_status_read_as_done() {
        // The bytes a marker had before `status`, `exit_code` and `error`.
        let old = r#"{"options":"{\"stride\":2}","size":123,"tool_version":"0.1.0","video":"day 1/dive \u00e9.mp4"}"#;
        let m: DoneMarker = serde_json::from_str(old).unwrap();
        assert_eq!((m.status.as_str(), m.exit_code, m.error), ("done", 0, None));
        assert_eq!((m.options.as_str(), m.size), ("{\"stride\":2}", 123));
        assert_eq!(m.video, "day 1/dive \u{e9}.mp4");
        let bare: DoneMarker = serde_json::from_str("{\"options\":\"x\",\"more\":1}").unwrap();
        assert_eq!(bare.options, "x");
    }

    #[test]
    fn finished_runs_are_marked_and_found_again_only_with_the_same_options_and_size() {
        let dir = tempfile::tempdir().unwrap();
        let folder = dir.path().join("cut-0001");
        let outcome = Outcome {
            video: "cut.mp4".into(),
            folder: Some("cut-0001".into()),
            status: "partial",
            exit_code: Some(exit::PARTIAL),
            frames_analysed: 21,
            frames_failed: 0,
            suggestions: BTreeMap::new(),
            seconds: 1.0,
            error: Some("stream ended after 21 of 48 frames".into()),
        };
        // The folder need not exist yet (a video that failed on opening).
        mark_finished(&folder, Path::new("cut.mp4"), 99, "{}", "partial", &outcome).unwrap();
        let marker = folder.join(DONE_MARKER);
        let m = earlier_run(&marker, "{}", 99).unwrap();
        assert_eq!((m.status.as_str(), m.exit_code), ("partial", 5));
        assert_eq!(
            m.error.as_deref(),
            Some("stream ended after 21 of 48 frames")
        );
        assert!(earlier_run(&marker, "{\"stride\":2}", 99).is_none());
        assert!(
            earlier_run(&marker, "{}", 100).is_none(),
            "the file changed"
        );
        let text = std::fs::read_to_string(&marker).unwrap();
        assert!(
            text.starts_with("{\"error\":"),
            "fields in name order: {text}"
        );
    }

    #[test]
    fn resume_skips_finished_runs_unless_their_class_is_retried() {
        assert_eq!(skipped_as("done", true, true), Some("skipped"));
        assert_eq!(skipped_as("partial", false, false), Some("skipped_partial"));
        assert_eq!(skipped_as("partial", false, true), Some("skipped_partial"));
        assert_eq!(skipped_as("partial", true, false), None);
        assert_eq!(skipped_as("failed", false, false), Some("skipped_failed"));
        assert_eq!(skipped_as("failed", true, false), Some("skipped_failed"));
        assert_eq!(skipped_as("failed", false, true), None);
        assert_eq!(skipped_as("interrupted", false, false), None);
        assert_eq!(skipped_as("", false, false), None);
    }

    #[test]
    fn summary_counts_ignore_other_fields_and_default_missing_ones() {
        let s: SummaryCounts = serde_json::from_str(
            r#"{"tool":{"name":"rovvision"},"frames_analysed":7,"decode_failures":2,
                "suggestions":{"hold":3,"search":0},"incomplete_reason":null,"complete":true}"#,
        )
        .unwrap();
        assert_eq!(s.frames_analysed, 7);
        assert_eq!(s.frames_failed, 0);
        assert_eq!(s.decode_failures, 2);
        assert_eq!(s.suggestions.get("hold"), Some(&3));
        assert_eq!(s.incomplete_reason, None);
        let empty: SummaryCounts = serde_json::from_str("{}").unwrap();
        assert_eq!(empty, SummaryCounts::default());
    }

    #[test]
    fn explicit_shard_needs_a_count_below_it() {
        assert_eq!(shard_spec(Some(2), Some(3)).unwrap(), (2, 3));
        assert!(shard_spec(Some(3), Some(3)).is_err());
        assert!(shard_spec(Some(0), Some(0)).is_err());
    }
}

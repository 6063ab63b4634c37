//! Progress on stderr: a drawn bar on a terminal, plain lines when stderr
//! is not one (a log file, CI), nothing with `--quiet`.
//!
//! A video's progress ([`Progress`]) counts analysed frames against the
//! number expected from the container's frame count ([`expected_frames`];
//! a spinner when that is unknown), with frames/s and the time left. A
//! batch ([`BatchProgress`]) draws one bar for its videos and, through
//! [`BatchProgress::run_video`], one bar per running video below it.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::cell::RefCell;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar redrawn in place (stderr is a terminal).
    Bar,
    /// A plain line every [`LINE_INTERVAL`] (stderr is a file or a pipe).
    Lines,
    /// Nothing (`--quiet`).
    Off,
}

impl ProgressMode {
    /// `Off` when quiet, else `Bar` on a terminal and `Lines` elsewhere.
    pub fn choose(quiet: bool, terminal: bool) -> Self {
        match (quiet, terminal) {
            (true, _) => ProgressMode::Off,
            (false, true) => ProgressMode::Bar,
            (false, false) => ProgressMode::Lines,
        }
    }

    /// [`ProgressMode::choose`] for this process's stderr.
    pub fn for_stderr(quiet: bool) -> Self {
        Self::choose(quiet, std::io::stderr().is_terminal())
    }
}

/// Time between two plain progress lines of a video; a run shorter than
/// this prints none.
pub const LINE_INTERVAL: Duration = Duration::from_secs(10);

/// The frames a run will analyse: those of the container's reported count
/// (`reported`, 0 when unknown) between `start_s` and `end_s`, every
/// `stride`-th. `None` when the count is unknown, or when a start or end
/// is given and the frame rate is not.
pub fn expected_frames(
    reported: u64,
    fps: f64,
    stride: u64,
    start_s: Option<f64>,
    end_s: Option<f64>,
) -> Option<u64> {
    if reported == 0 {
        return None;
    }
    let rate_known = fps.is_finite() && fps > 0.0;
    if (start_s.is_some() || end_s.is_some()) && !rate_known {
        return None;
    }
    let first = start_s.map_or(0, |s| (s * fps).ceil() as u64);
    let end = end_s.map_or(reported, |e| ((e * fps).floor() as u64 + 1).min(reported));
    let in_range = end.saturating_sub(first);
    Some(in_range.div_ceil(stride.max(1)))
}

/// A plain progress line: `rovvision: LABEL: 120/480 frames (25%), 30.0
/// frames/s, about 12 s left`; without a total, frames and frames/s only.
pub fn progress_line(label: &str, done: u64, total: Option<u64>, elapsed_s: f64) -> String {
    let fps = if elapsed_s > 0.0 {
        done as f64 / elapsed_s
    } else {
        0.0
    };
    match total {
        Some(total) if total > 0 => {
            let pct = (done as f64 / total as f64 * 100.0).min(100.0);
            let left = if fps > 0.0 {
                format!(
                    ", about {:.0} s left",
                    total.saturating_sub(done) as f64 / fps
                )
            } else {
                String::new()
            };
            format!(
                "rovvision: {label}: {done}/{total} frames ({pct:.0}%), {fps:.1} frames/s{left}"
            )
        }
        _ => format!("rovvision: {label}: {done} frames, {fps:.1} frames/s"),
    }
}

thread_local! {
    /// The batch's bars, while this thread runs one of its videos.
    static GROUP: RefCell<Option<MultiProgress>> = const { RefCell::new(None) };
}

enum Shown {
    Bar(ProgressBar),
    Lines { last: Instant },
    Off,
}

/// One video's progress.
pub struct Progress {
    shown: Shown,
    label: String,
    total: Option<u64>,
    started: Instant,
}

fn frames_style(total_known: bool) -> ProgressStyle {
    let template = if total_known {
        "{prefix} [{bar:30}] {pos}/{len} frames, {msg}, {eta} left"
    } else {
        "{prefix} {spinner} {pos} frames, {msg}"
    };
    ProgressStyle::with_template(template)
        .expect("a valid template")
        .progress_chars("=> ")
}

impl Progress {
    /// The progress of a run expected to analyse `total` frames (`None`:
    /// not known, a spinner), named `label`. Inside
    /// [`BatchProgress::run_video`] the bar is drawn among the batch's,
    /// whatever `mode`: the batch chose for its videos.
    pub fn for_video(total: Option<u64>, label: &str, mode: ProgressMode) -> Progress {
        let group = GROUP.with(|g| g.borrow().clone());
        let shown = match (group, mode) {
            (Some(group), _) => Shown::Bar(Self::bar(total, label, Some(&group))),
            (None, ProgressMode::Bar) => Shown::Bar(Self::bar(total, label, None)),
            (None, ProgressMode::Lines) => Shown::Lines {
                last: Instant::now(),
            },
            (None, ProgressMode::Off) => Shown::Off,
        };
        Progress {
            shown,
            label: label.to_string(),
            total,
            started: Instant::now(),
        }
    }

    /// Added to the group before anything is set on it: a bar drawn on
    /// its own first would leave a stray line among the group's.
    fn bar(total: Option<u64>, label: &str, group: Option<&MultiProgress>) -> ProgressBar {
        let mut bar = match total {
            Some(n) => ProgressBar::new(n),
            None => ProgressBar::new_spinner(),
        };
        if let Some(group) = group {
            bar = group.add(bar);
        }
        bar.set_style(frames_style(total.is_some()));
        bar.set_prefix(format!("rovvision: {label}"));
        bar.set_message("0.0 frames/s");
        bar
    }

    /// `frames_done` frames analysed so far.
    pub fn advance(&mut self, frames_done: u64) {
        let elapsed = self.started.elapsed().as_secs_f64();
        match &mut self.shown {
            Shown::Bar(bar) => {
                // A stream longer than its container says.
                if bar.length().is_some_and(|len| frames_done > len) {
                    bar.set_length(frames_done);
                }
                bar.set_position(frames_done);
                if elapsed > 0.0 {
                    bar.set_message(format!("{:.1} frames/s", frames_done as f64 / elapsed));
                }
            }
            Shown::Lines { last } => {
                if last.elapsed() >= LINE_INTERVAL {
                    *last = Instant::now();
                    eprintln!(
                        "{}",
                        progress_line(&self.label, frames_done, self.total, elapsed)
                    );
                }
            }
            Shown::Off => {}
        }
    }

    /// Takes the bar away (a closing line is the caller's) and prints
    /// `message`, if any, unless quiet. Dropped unfinished (a run that
    /// failed), the bar is taken away too, before the error line.
    pub fn finish(self, message: Option<&str>) {
        if let Shown::Bar(bar) = &self.shown {
            bar.finish_and_clear();
        }
        if let (Some(m), false) = (message, matches!(self.shown, Shown::Off)) {
            eprintln!("{m}");
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Shown::Bar(bar) = &self.shown {
            if !bar.is_finished() {
                bar.finish_and_clear();
            }
        }
    }
}

/// A batch's progress: videos finished of the total, frames and frames/s
/// of them all; on a terminal a bar, and one bar per running video below.
pub struct BatchProgress {
    mode: ProgressMode,
    group: Option<MultiProgress>,
    bar: Option<ProgressBar>,
}

impl BatchProgress {
    pub fn new(videos: u64, mode: ProgressMode) -> BatchProgress {
        if mode != ProgressMode::Bar {
            return BatchProgress {
                mode,
                group: None,
                bar: None,
            };
        }
        let group = MultiProgress::new();
        let bar = group.add(ProgressBar::new(videos));
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} videos, {msg}, {eta} left",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix("rovvision batch:");
        bar.set_message("0 frames");
        // Drawn at once and kept fresh while a long video runs.
        bar.enable_steady_tick(Duration::from_millis(500));
        BatchProgress {
            mode,
            group: Some(group),
            bar: Some(bar),
        }
    }

    /// Runs one video's analysis on this thread with its [`Progress`]
    /// drawn among the batch's bars (on a terminal; otherwise just runs).
    pub fn run_video<R>(&self, f: impl FnOnce() -> R) -> R {
        let Some(group) = &self.group else {
            return f();
        };
        GROUP.with(|g| *g.borrow_mut() = Some(group.clone()));
        struct Reset;
        impl Drop for Reset {
            fn drop(&mut self) {
                GROUP.with(|g| *g.borrow_mut() = None);
            }
        }
        let _reset = Reset;
        f()
    }

    /// A video finished: counted, and `line` printed (above the bars on a
    /// terminal, as a plain line otherwise, not at all when quiet).
    pub fn video_finished(&self, line: &str) {
        match (&self.bar, self.mode) {
            (Some(bar), _) => {
                bar.inc(1);
                bar.println(line);
            }
            (None, ProgressMode::Lines) => eprintln!("{line}"),
            _ => {}
        }
    }

    /// The frames analysed so far by all the batch's videos.
    pub fn frames(&self, frames: u64, elapsed_s: f64) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!(
                "{frames} frames, {:.1} frames/s",
                frames as f64 / elapsed_s.max(1e-9)
            ));
        }
    }

    /// Takes the bars away.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        if let Some(group) = &self.group {
            let _ = group.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_is_off_and_a_terminal_gets_the_bar() {
        assert_eq!(ProgressMode::choose(true, true), ProgressMode::Off);
        assert_eq!(ProgressMode::choose(true, false), ProgressMode::Off);
        assert_eq!(ProgressMode::choose(false, true), ProgressMode::Bar);
        assert_eq!(ProgressMode::choose(false, false), ProgressMode::Lines);
    }

    #[test]
    fn plain_lines_say_frames_rate_and_time_left() {
        assert_eq!(
            progress_line("dive.mp4", 120, Some(480), 4.0),
            "rovvision: dive.mp4: 120/480 frames (25%), 30.0 frames/s, about 12 s left"
        );
        assert_eq!(
            progress_line("dive.mp4", 120, None, 4.0),
            "rovvision: dive.mp4: 120 frames, 30.0 frames/s"
        );
        // More than reported: no negative time, no more than 100%.
        assert_eq!(
            progress_line("x", 500, Some(480), 10.0),
            "rovvision: x: 500/480 frames (100%), 50.0 frames/s, about 0 s left"
        );
        assert_eq!(
            progress_line("x", 0, Some(480), 0.0),
            "rovvision: x: 0/480 frames (0%), 0.0 frames/s"
        );
    }

    #[test]
    fn expected_frames_follow_stride_start_and_end() {
        assert_eq!(expected_frames(48, 12.0, 1, None, None), Some(48));
        assert_eq!(expected_frames(48, 12.0, 5, None, None), Some(10));
        assert_eq!(expected_frames(0, 12.0, 1, None, None), None);
        // Frames 12..=24 (1 s to 2 s at 12 frames/s).
        assert_eq!(expected_frames(48, 12.0, 1, Some(1.0), Some(2.0)), Some(13));
        assert_eq!(expected_frames(48, 12.0, 1, None, Some(100.0)), Some(48));
        assert_eq!(expected_frames(48, 12.0, 1, Some(100.0), None), Some(0));
        assert_eq!(expected_frames(48, 0.0, 1, Some(1.0), None), None);
        assert_eq!(expected_frames(48, 0.0, 2, None, None), Some(24));
    }

    #[test]
    fn off_and_lines_draw_no_bar_and_a_batch_off_its_terminal_adds_none() {
        let mut p = Progress::for_video(Some(10), "x", ProgressMode::Off);
        p.advance(5);
        assert!(matches!(p.shown, Shown::Off));
        p.finish(None);
        let batch = BatchProgress::new(3, ProgressMode::Lines);
        assert!(batch.group.is_none());
        let inner = batch.run_video(|| Progress::for_video(None, "y", ProgressMode::Off));
        assert!(matches!(inner.shown, Shown::Off));
    }

    #[test]
    fn a_batch_on_a_terminal_draws_its_videos_among_its_bars_on_that_thread_only() {
        let batch = BatchProgress::new(2, ProgressMode::Bar);
        let inner = batch.run_video(|| Progress::for_video(Some(48), "a", ProgressMode::Off));
        assert!(matches!(inner.shown, Shown::Bar(_)));
        inner.finish(None);
        let after = Progress::for_video(Some(48), "b", ProgressMode::Off);
        assert!(
            matches!(after.shown, Shown::Off),
            "the group is left behind"
        );
        batch.finish();
    }
}

//! `guidance.vtt` and `guidance.srt`: the guidance as subtitles over the
//! original footage (docs/format.md section 4b), and the path from the
//! output folder to the video for the report page's `<video>`.
//!
//! A cue is a run of consecutive guidance lines with the same suggestion
//! and the same plate texts in view. [`SubtitleWriter`] streams: it keeps
//! only the current run's first and last line, and writes a cue to both
//! files as soon as the run ends, so memory stays flat in the video's
//! length. Both files are written under temporary names and renamed by
//! [`SubtitleWriter::finish`]; a run that stops before it leaves no file
//! under a final name.

use crate::error::output_error;
use crate::report::GuidanceLine;
use crate::stages::rotation::Direction;
use crate::stages::suggestion::Suggestion;
use anyhow::Result;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Component, Path, PathBuf};

pub const VTT_FILE: &str = "guidance.vtt";
pub const SRT_FILE: &str = "guidance.srt";

/// The temporary name a subtitle file has until [`SubtitleWriter::finish`].
pub fn partial_name(final_name: &str) -> String {
    format!(".{final_name}.partial")
}

/// The plate texts a line shows: `labels[].text` that were read, sorted,
/// without repeats.
pub fn plate_texts(line: &GuidanceLine) -> Vec<String> {
    let mut texts: Vec<String> = line
        .labels
        .iter()
        .filter_map(|l| l.text.as_deref())
        .map(clean)
        .filter(|t| !t.is_empty())
        .collect();
    texts.sort();
    texts.dedup();
    texts
}

/// One line of cue text: no line breaks, no `-->` (which would end a
/// WebVTT cue's text), trimmed.
fn clean(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    while s.contains("-->") {
        s = s.replace("-->", "->");
    }
    s.trim().to_string()
}

fn side(d: Direction) -> &'static str {
    match d {
        Direction::Left => "left",
        Direction::Right => "right",
        Direction::Hold => "hold",
    }
}

/// `a` or `a → b` (each through `show`) when the two differ by at least
/// `step`, the precision shown.
fn span(first: f64, last: f64, step: f64, show: impl Fn(f64) -> String) -> String {
    // (The tolerance keeps 0.42 against 0.41 a step apart.)
    if (first - last).abs() >= step * (1.0 - 1e-9) {
        format!("{} → {}", show(first), show(last))
    } else {
        show(first)
    }
}

// Rounded half away from zero (not `{:.0}`'s half to even), so values a
// step apart never show the same.
fn degrees(v: f64) -> String {
    format!("{}°", v.abs().round())
}

fn metres(v: f64) -> String {
    format!("{:.2} m", (v.abs() * 100.0).round() / 100.0)
}

fn pixels(v: f64) -> String {
    format!("{} px", v.abs().round())
}

/// The sideways offset of a line: metres when `translation.offset_m` is
/// given, else pixels; `None` without a translation.
fn offset(line: &GuidanceLine) -> Option<(f64, bool)> {
    let t = line.translation.as_ref()?;
    Some(match t.offset_m {
        Some(m) => (m, true),
        None => (t.offset_px, false),
    })
}

/// The text of the cue for a run of lines from `first` to `last` (the same
/// line for a run of one): 1 to 3 lines.
///
/// 1. The suggestion in words. A turn gives `rotation.yaw_correction_deg`,
///    the in-place turn that squares the vehicle up, which is what
///    `rotation.direction` and so the suggestion come from (not
///    `maneuver.turn_deg`, half of it, the orbit manoeuvre's turn); a move
///    gives the sideways offset (`translation.offset_m` in metres when both
///    lines have it, else `offset_px`). Magnitudes only, the word gives the
///    side: `rotate left 12°`, `move right 0.42 m`, `move left 35 px`;
///    `first → last` when the run's first and last values differ by at
///    least the precision shown (1°, 0.01 m, 1 px). `hold`; `search`.
/// 2. With a turn, the sideways move that follows it, from the run's
///    start: `then move right 0.42 m` (`translation.direction`), or
///    `centred (3 px)` within the offset tolerance.
/// 3. `plates: HV-07, PV 01` when plate texts are in view.
pub fn cue_text(first: &GuidanceLine, last: &GuidanceLine) -> String {
    let mut lines = Vec::with_capacity(3);
    let yaw = |l: &GuidanceLine| l.rotation.as_ref().map(|r| r.yaw_correction_deg);
    let turn = |word: &str| match (yaw(first), yaw(last)) {
        (Some(a), Some(b)) => format!("{word} {}", span(a, b, 1.0, degrees)),
        (Some(a), None) | (None, Some(a)) => format!("{word} {}", degrees(a)),
        (None, None) => word.to_string(),
    };
    let shift = |word: &str| match (offset(first), offset(last)) {
        (Some((a, true)), Some((b, true))) => format!("{word} {}", span(a, b, 0.01, metres)),
        (Some(_), Some(_)) => {
            let px = |l: &GuidanceLine| l.translation.as_ref().map_or(0.0, |t| t.offset_px);
            format!("{word} {}", span(px(first), px(last), 1.0, pixels))
        }
        (Some((a, m)), None) | (None, Some((a, m))) => {
            format!("{word} {}", if m { metres(a) } else { pixels(a) })
        }
        (None, None) => word.to_string(),
    };
    match first.suggestion {
        Suggestion::RotateLeft => lines.push(turn("rotate left")),
        Suggestion::RotateRight => lines.push(turn("rotate right")),
        Suggestion::MoveLeft => lines.push(shift("move left")),
        Suggestion::MoveRight => lines.push(shift("move right")),
        Suggestion::Hold => lines.push("hold".to_string()),
        Suggestion::Search => lines.push("search".to_string()),
    }
    if matches!(
        first.suggestion,
        Suggestion::RotateLeft | Suggestion::RotateRight
    ) {
        if let (Some((v, m)), Some(t)) = (offset(first), first.translation.as_ref()) {
            let size = if m { metres(v) } else { pixels(v) };
            // The suggestion rotates first, then sways (SPEC): the
            // second line says what comes after the turn.
            lines.push(match t.direction {
                Direction::Hold => format!("centred ({size})"),
                d => format!("then move {} {size}", side(d)),
            });
        }
    }
    let plates = plate_texts(first);
    if !plates.is_empty() {
        lines.push(format!("plates: {}", plates.join(", ")));
    }
    lines.join("\n")
}

/// Milliseconds as whole milliseconds, never negative.
fn whole_ms(ms: f64) -> u64 {
    if ms.is_finite() && ms > 0.0 {
        ms.round() as u64
    } else {
        0
    }
}

fn clock(ms: u64, sep: char) -> String {
    let (h, rest) = (ms / 3_600_000, ms % 3_600_000);
    let (m, rest) = (rest / 60_000, rest % 60_000);
    let (s, milli) = (rest / 1000, rest % 1000);
    format!("{h:02}:{m:02}:{s:02}{sep}{milli:03}")
}

/// WebVTT's `HH:MM:SS.mmm` (hours at least two digits), rounded to ms.
pub fn vtt_time(ms: f64) -> String {
    clock(whole_ms(ms), '.')
}

/// SRT's `HH:MM:SS,mmm`, rounded to ms.
pub fn srt_time(ms: f64) -> String {
    clock(whole_ms(ms), ',')
}

/// Cue text as its lines, each non-empty and without `-->`.
fn text_lines(text: &str) -> impl Iterator<Item = String> + '_ {
    text.lines().map(clean).filter(|l| !l.is_empty())
}

/// One WebVTT cue, `&`, `<`, `>` escaped, ending in a blank line.
pub fn vtt_cue(start_ms: f64, end_ms: f64, text: &str) -> String {
    let mut cue = format!("{} --> {}\n", vtt_time(start_ms), vtt_time(end_ms));
    for line in text_lines(text) {
        cue += &line
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;");
        cue.push('\n');
    }
    cue.push('\n');
    cue
}

/// One SRT cue numbered `index` (from 1), ending in a blank line.
pub fn srt_cue(index: u64, start_ms: f64, end_ms: f64, text: &str) -> String {
    let mut cue = format!("{index}\n{} --> {}\n", srt_time(start_ms), srt_time(end_ms));
    for line in text_lines(text) {
        cue += &line;
        cue.push('\n');
    }
    cue.push('\n');
    cue
}

struct Target {
    tmp: PathBuf,
    path: PathBuf,
    out: BufWriter<File>,
}

impl Target {
    fn create(dir: &Path, name: &str) -> Result<Target> {
        let path = dir.join(name);
        let tmp = dir.join(partial_name(name));
        // A file left by an earlier run would look like this run's.
        if path.exists() {
            std::fs::remove_file(&path)
                .map_err(|e| output_error(format!("cannot replace {}: {e}", path.display())))?;
        }
        let f = File::create(&tmp)
            .map_err(|e| output_error(format!("cannot create {}: {e}", tmp.display())))?;
        Ok(Target {
            tmp,
            path,
            out: BufWriter::new(f),
        })
    }

    fn write(&mut self, text: &str) -> Result<()> {
        self.out
            .write_all(text.as_bytes())
            .map_err(|e| output_error(format!("cannot write {}: {e}", self.tmp.display())))
    }

    fn sync(&mut self) -> Result<()> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_all())
            .map_err(|e| output_error(format!("cannot write {}: {e}", self.tmp.display())))
    }

    fn rename(&self) -> Result<()> {
        std::fs::rename(&self.tmp, &self.path).map_err(|e| {
            output_error(format!(
                "cannot rename {} to {}: {e}",
                self.tmp.display(),
                self.path.display()
            ))
        })
    }
}

/// The run of lines the next cue is made of.
struct Run {
    first: GuidanceLine,
    last: GuidanceLine,
    plates: Vec<String>,
}

/// Streams `guidance.vtt` and `guidance.srt` into an output folder.
///
/// Cue times come from the lines' `pts_ms` (the decoder's timestamps): a
/// cue starts at its run's first line and ends where the next run starts,
/// so the cues tile the timeline; the last ends at the time given to
/// [`finish`](Self::finish). Times are whole milliseconds. Should the
/// timestamps not increase, a cue starts no earlier than the previous one
/// ended and lasts at least 1 ms.
pub struct SubtitleWriter {
    /// `None` once finished (or failed while finishing).
    files: Option<[Target; 2]>,
    run: Option<Run>,
    /// Cues written so far (SRT numbers them from 1).
    cues: u64,
    /// Where the previous cue ended, ms.
    ended_ms: u64,
}

impl SubtitleWriter {
    /// Opens `dir/.guidance.vtt.partial` and `dir/.guidance.srt.partial`
    /// (removing a `guidance.vtt` or `guidance.srt` left by an earlier run)
    /// and writes the WebVTT header.
    pub fn create(dir: &Path) -> Result<SubtitleWriter> {
        let vtt = Target::create(dir, VTT_FILE)?;
        let srt = match Target::create(dir, SRT_FILE) {
            Ok(srt) => srt,
            Err(e) => {
                let _ = std::fs::remove_file(&vtt.tmp);
                return Err(e);
            }
        };
        let mut w = SubtitleWriter {
            files: Some([vtt, srt]),
            run: None,
            cues: 0,
            ended_ms: 0,
        };
        w.files.as_mut().unwrap()[0].write("WEBVTT\n\n")?;
        Ok(w)
    }

    /// Takes the next analysed frame's line (in frame order). Writes the
    /// previous run's cue when this line starts a new run.
    pub fn push(&mut self, line: &GuidanceLine) -> Result<()> {
        let plates = plate_texts(line);
        if let Some(run) = &mut self.run {
            if run.first.suggestion == line.suggestion && run.plates == plates {
                run.last.clone_from(line);
                return Ok(());
            }
        }
        let next = Run {
            first: line.clone(),
            last: line.clone(),
            plates,
        };
        if let Some(done) = self.run.replace(next) {
            self.write_cue(&done, line.pts_ms)?;
        }
        Ok(())
    }

    fn write_cue(&mut self, run: &Run, end_ms: f64) -> Result<()> {
        let start = whole_ms(run.first.pts_ms).max(self.ended_ms);
        let end = whole_ms(end_ms).max(start + 1);
        let text = cue_text(&run.first, &run.last);
        self.cues += 1;
        let (s, e) = (start as f64, end as f64);
        let vtt = vtt_cue(s, e, &text);
        let srt = srt_cue(self.cues, s, e, &text);
        let files = self
            .files
            .as_mut()
            .expect("a finished SubtitleWriter takes no more cues");
        files[0].write(&vtt)?;
        files[1].write(&srt)?;
        self.ended_ms = end;
        Ok(())
    }

    /// Writes the last cue, ending at `end_ms` (the last frame's time plus
    /// one frame interval), syncs both files and gives them their final
    /// names. Returns the number of cues written.
    pub fn finish(mut self, end_ms: f64) -> Result<u64> {
        if let Some(run) = self.run.take() {
            self.write_cue(&run, end_ms)?;
        }
        let mut files = self.files.take().expect("finish runs once");
        let result = (|| {
            for f in files.iter_mut() {
                f.sync()?;
            }
            for f in files.iter() {
                f.rename()?;
            }
            Ok(self.cues)
        })();
        if result.is_err() {
            for f in files.iter() {
                let _ = std::fs::remove_file(&f.tmp);
            }
        }
        result
    }
}

impl Drop for SubtitleWriter {
    /// Not finished: the partial files are removed; nothing takes a final
    /// name.
    fn drop(&mut self) {
        if let Some(files) = self.files.take() {
            for f in files {
                let tmp = f.tmp.clone();
                drop(f);
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

/// Percent-encodes one path component for a URL: everything but
/// `A-Z a-z 0-9 - . _ ~` (so a space, `#`, `?`, `%`, `:` cannot change
/// what the URL means).
fn encode_component(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    for &b in bytes {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~') {
            s.push(b as char);
        } else {
            s += &format!("%{b:02X}");
        }
    }
    s
}

fn component_bytes(c: &std::ffi::OsStr) -> Vec<u8> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        c.as_bytes().to_vec()
    }
    #[cfg(not(unix))]
    {
        c.to_string_lossy().into_owned().into_bytes()
    }
}

/// The URL of `video` relative to the folder `out_dir` (where
/// `report.html` is), for the report's `<video src>`: `../dive.mp4` for a
/// video beside the output folder. Both paths are made absolute and
/// canonical first (so links resolve); each component is percent-encoded.
/// A `file://` URL when no relative path joins them (another drive).
/// `None` when `video` is not an existing regular file: stdin (`-`), a URL
/// (`udp://...`), a device, a folder, or a path that does not exist.
pub fn relative_video_src(out_dir: &Path, video: &Path) -> Option<String> {
    let shown = video.to_string_lossy();
    if shown == "-" || shown.contains("://") {
        return None;
    }
    if !std::fs::metadata(video).ok()?.is_file() {
        return None;
    }
    let video = video.canonicalize().ok()?;
    let normal = |p: &Path| -> Vec<Vec<u8>> {
        p.components()
            .filter_map(|c| match c {
                Component::Normal(n) => Some(component_bytes(n)),
                _ => None,
            })
            .collect()
    };
    let encode = |parts: &[Vec<u8>]| {
        parts
            .iter()
            .map(|p| encode_component(p))
            .collect::<Vec<_>>()
            .join("/")
    };
    let file_url = || format!("file:///{}", encode(&normal(&video)));
    let Ok(dir) = out_dir.canonicalize() else {
        return Some(file_url());
    };
    let root = |p: &Path| {
        p.components()
            .take_while(|c| matches!(c, Component::Prefix(_) | Component::RootDir))
            .map(|c| c.as_os_str().to_os_string())
            .collect::<Vec<_>>()
    };
    if root(&dir) != root(&video) {
        return Some(file_url());
    }
    let (d, v) = (normal(&dir), normal(&video));
    let common = d.iter().zip(&v).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".to_string(); d.len() - common];
    parts.extend(v[common..].iter().map(|p| encode_component(p)));
    Some(parts.join("/"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{LabelJson, PointJson, ReferenceLineJson, RotationJson, TranslationJson};

    fn line(frame: u64, pts_ms: f64, suggestion: Suggestion) -> GuidanceLine {
        let mut l: GuidanceLine = serde_json::from_str(r#"{"frame": 0}"#).unwrap();
        l.frame = frame;
        l.pts_ms = pts_ms;
        l.suggestion = suggestion;
        l
    }

    fn guided(
        frame: u64,
        pts_ms: f64,
        yaw: f64,
        offset_px: f64,
        offset_m: Option<f64>,
        suggestion: Suggestion,
    ) -> GuidanceLine {
        let mut l = line(frame, pts_ms, suggestion);
        l.rotation = Some(RotationJson {
            image_angle_deg: 0.0,
            psi_deg: -yaw,
            yaw_correction_deg: yaw,
            direction: Direction::of(yaw, 1.0),
            reference_line: ReferenceLineJson {
                rho: 1.0,
                theta: 1.5,
                class: 1,
                segment: [[0.0, 0.0], [1.0, 1.0]],
            },
            confidence: 1.0,
        });
        l.translation = Some(TranslationJson {
            offset_px,
            direction: Direction::of(offset_px, 10.0),
            target: PointJson { x: 0.0, y: 0.0 },
            offset_m,
        });
        l
    }

    fn with_plates(mut l: GuidanceLine, texts: &[Option<&str>]) -> GuidanceLine {
        l.labels = texts
            .iter()
            .map(|t| LabelJson {
                bbox: [0, 0, 10, 10],
                text: t.map(str::to_string),
                text_confidence: t.map(|_| 0.9),
            })
            .collect();
        l
    }

    fn read(dir: &Path, name: &str) -> String {
        std::fs::read_to_string(dir.join(name)).unwrap()
    }

    #[test]
    fn cue_text_says_the_turn_the_offset_and_the_plates() {
        let a = guided(0, 0.0, -12.3, 40.0, Some(0.42), Suggestion::RotateLeft);
        let a = with_plates(a, &[Some("PV 01"), None, Some("HV-07"), Some("PV 01")]);
        assert_eq!(
            cue_text(&a, &a),
            "rotate left 12°\nthen move right 0.42 m\nplates: HV-07, PV 01"
        );
        let b = guided(1, 40.0, -3.4, -40.0, None, Suggestion::RotateLeft);
        assert_eq!(cue_text(&b, &b), "rotate left 3°\nthen move left 40 px");
        // First and last differ by a degree or more: both.
        let a = guided(0, 0.0, -12.3, 40.0, Some(0.42), Suggestion::RotateLeft);
        assert_eq!(
            cue_text(&a, &b),
            "rotate left 12° → 3°\nthen move right 0.42 m"
        );
        let c = guided(1, 40.0, -11.9, 40.0, Some(0.42), Suggestion::RotateLeft);
        assert_eq!(cue_text(&a, &c), "rotate left 12°\nthen move right 0.42 m");
        // Halves round away from zero; a step apart is never shown as equal.
        let h1 = guided(0, 0.0, -12.5, 40.0, None, Suggestion::RotateLeft);
        let h2 = guided(1, 0.0, -11.5, 40.0, None, Suggestion::RotateLeft);
        assert_eq!(
            cue_text(&h1, &h2),
            "rotate left 13° → 12°\nthen move right 40 px"
        );
        let r = guided(0, 0.0, 7.6, 3.0, None, Suggestion::RotateRight);
        assert_eq!(cue_text(&r, &r), "rotate right 8°\ncentred (3 px)");

        let m = guided(0, 0.0, 0.2, 35.2, None, Suggestion::MoveRight);
        assert_eq!(cue_text(&m, &m), "move right 35 px");
        let m2 = guided(1, 0.0, 0.2, 20.0, None, Suggestion::MoveRight);
        assert_eq!(cue_text(&m, &m2), "move right 35 px → 20 px");
        let mm = guided(0, 0.0, 0.2, -50.0, Some(-0.42), Suggestion::MoveLeft);
        let mm2 = guided(0, 0.0, 0.2, -30.0, Some(-0.3), Suggestion::MoveLeft);
        assert_eq!(cue_text(&mm, &mm), "move left 0.42 m");
        assert_eq!(cue_text(&mm, &mm2), "move left 0.42 m → 0.30 m");
        let mm3 = guided(0, 0.0, 0.2, -50.0, Some(-0.41), Suggestion::MoveLeft);
        assert_eq!(cue_text(&mm, &mm3), "move left 0.42 m → 0.41 m");
        // Metres only when both ends have them.
        assert_eq!(cue_text(&mm, &m2), "move left 50 px → 20 px");

        let h = guided(0, 0.0, 0.2, 1.0, None, Suggestion::Hold);
        assert_eq!(cue_text(&h, &h), "hold");
        let s = with_plates(line(0, 0.0, Suggestion::Search), &[Some("HV-07")]);
        assert_eq!(cue_text(&s, &s), "search\nplates: HV-07");
    }

    #[test]
    fn plate_texts_cannot_break_a_cue() {
        let s = with_plates(
            line(0, 0.0, Suggestion::Search),
            &[Some("A-->B\n\nC"), Some("  "), Some("x<y&z")],
        );
        let text = cue_text(&s, &s);
        assert_eq!(text, "search\nplates: A->B  C, x<y&z");
        let vtt = vtt_cue(0.0, 1.0, &text);
        assert_eq!(
            vtt,
            "00:00:00.000 --> 00:00:00.001\nsearch\nplates: A-&gt;B  C, x&lt;y&amp;z\n\n"
        );
        assert_eq!(vtt.matches("-->").count(), 1);
        // A text that itself has blank lines or arrows is cleaned too.
        assert_eq!(
            vtt_cue(0.0, 1.0, "a\n\n--> b\n"),
            "00:00:00.000 --> 00:00:00.001\na\n-&gt; b\n\n"
        );
        assert_eq!(
            srt_cue(3, 0.0, 1.0, "a\n\nx<y"),
            "3\n00:00:00,000 --> 00:00:00,001\na\nx<y\n\n"
        );
    }

    #[test]
    fn times_round_to_milliseconds_with_two_digit_hours_or_more() {
        assert_eq!(vtt_time(1250.4), "00:00:01.250");
        assert_eq!(vtt_time(1250.5), "00:00:01.251");
        assert_eq!(srt_time(3_723_004.0), "01:02:03,004");
        assert_eq!(srt_time(59_999.6), "00:01:00,000");
        assert_eq!(vtt_time(-5.0), "00:00:00.000");
        assert_eq!(vtt_time(f64::NAN), "00:00:00.000");
        assert_eq!(vtt_time(123.0 * 3_600_000.0), "123:00:00.000");
    }

    #[test]
    fn runs_merge_into_cues_that_tile_the_timeline() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SubtitleWriter::create(dir.path()).unwrap();
        let plate = |l| with_plates(l, &[Some("HV-07")]);
        let lines = [
            guided(0, 0.0, -12.0, 40.0, Some(0.42), Suggestion::RotateLeft),
            guided(1, 83.333, -9.0, 40.0, Some(0.40), Suggestion::RotateLeft),
            guided(2, 166.667, -3.0, 40.0, Some(0.38), Suggestion::RotateLeft),
            // Same suggestion, a plate comes into view: a new cue.
            plate(guided(
                3,
                250.0,
                -2.0,
                40.0,
                Some(0.38),
                Suggestion::RotateLeft,
            )),
            plate(guided(
                4,
                333.333,
                0.3,
                40.0,
                Some(0.38),
                Suggestion::MoveRight,
            )),
            line(5, 416.667, Suggestion::Search),
            line(6, 500.0, Suggestion::Search),
        ];
        for l in &lines {
            w.push(l).unwrap();
        }
        assert!(!dir.path().join(VTT_FILE).exists() && !dir.path().join(SRT_FILE).exists());
        assert_eq!(w.finish(583.333).unwrap(), 4);
        assert_eq!(
            read(dir.path(), VTT_FILE),
            "WEBVTT\n\n\
00:00:00.000 --> 00:00:00.250\nrotate left 12° → 3°\nthen move right 0.42 m\n\n\
00:00:00.250 --> 00:00:00.333\nrotate left 2°\nthen move right 0.38 m\nplates: HV-07\n\n\
00:00:00.333 --> 00:00:00.417\nmove right 0.38 m\nplates: HV-07\n\n\
00:00:00.417 --> 00:00:00.583\nsearch\n\n"
        );
        assert_eq!(
            read(dir.path(), SRT_FILE),
            "1\n00:00:00,000 --> 00:00:00,250\nrotate left 12° → 3°\nthen move right 0.42 m\n\n\
2\n00:00:00,250 --> 00:00:00,333\nrotate left 2°\nthen move right 0.38 m\nplates: HV-07\n\n\
3\n00:00:00,333 --> 00:00:00,417\nmove right 0.38 m\nplates: HV-07\n\n\
4\n00:00:00,417 --> 00:00:00,583\nsearch\n\n"
        );
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".partial"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }

    /// The `start --> end` times of each cue of an SRT or WebVTT text, ms.
    fn cue_times(text: &str) -> Vec<(u64, u64)> {
        let ms = |t: &str| {
            let t = t.trim().replace(',', ".");
            let (hms, milli) = t.split_once('.').unwrap();
            let p: Vec<u64> = hms.split(':').map(|x| x.parse().unwrap()).collect();
            let (h, m, s) = match p[..] {
                [h, m, s] => (h, m, s),
                [m, s] => (0, m, s),
                _ => panic!("time {t}"),
            };
            ((h * 60 + m) * 60 + s) * 1000 + milli.parse::<u64>().unwrap()
        };
        text.lines()
            .filter_map(|l| l.split_once(" --> "))
            .map(|(a, b)| (ms(a), ms(b.split(' ').next().unwrap())))
            .collect()
    }

    #[test]
    fn timestamps_that_do_not_increase_still_give_ordered_cues() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SubtitleWriter::create(dir.path()).unwrap();
        w.push(&line(0, 1000.0, Suggestion::Search)).unwrap();
        w.push(&line(1, 1000.2, Suggestion::Hold)).unwrap();
        w.push(&line(2, 0.0, Suggestion::Search)).unwrap();
        w.push(&line(3, 1000.0, Suggestion::Hold)).unwrap();
        w.finish(900.0).unwrap();
        let times = cue_times(&read(dir.path(), SRT_FILE));
        assert_eq!(
            times,
            vec![(1000, 1001), (1001, 1002), (1002, 1003), (1003, 1004)]
        );
        assert_eq!(cue_times(&read(dir.path(), VTT_FILE)), times);
    }

    #[test]
    fn nothing_takes_a_final_name_before_finish() {
        let dir = tempfile::tempdir().unwrap();
        // Files of an earlier run are removed, not left beside this one's.
        std::fs::write(dir.path().join(VTT_FILE), "WEBVTT\n\nold").unwrap();
        std::fs::write(dir.path().join(SRT_FILE), "old").unwrap();
        let mut w = SubtitleWriter::create(dir.path()).unwrap();
        w.push(&line(0, 0.0, Suggestion::Search)).unwrap();
        w.push(&line(1, 40.0, Suggestion::Hold)).unwrap();
        w.push(&line(2, 80.0, Suggestion::Search)).unwrap();
        for name in [VTT_FILE, SRT_FILE] {
            assert!(!dir.path().join(name).exists(), "{name} before finish");
            assert!(dir.path().join(partial_name(name)).exists());
        }
        drop(w);
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert!(names.is_empty(), "an unfinished writer leaves {names:?}");

        // A run with no frames: a valid, empty pair.
        let w = SubtitleWriter::create(dir.path()).unwrap();
        assert_eq!(w.finish(0.0).unwrap(), 0);
        assert_eq!(read(dir.path(), VTT_FILE), "WEBVTT\n\n");
        assert_eq!(read(dir.path(), SRT_FILE), "");
    }

    #[test]
    fn an_unwritable_folder_is_an_output_error() {
        let dir = tempfile::tempdir().unwrap();
        let err = SubtitleWriter::create(&dir.path().join("missing"))
            .err()
            .unwrap();
        assert_eq!(crate::error::exit_code_of(&err), crate::error::exit::OUTPUT);
    }

    /// Runs ffmpeg on `file`, converting to `format`; its stdout.
    fn ffmpeg_reads(file: &Path, format: &str) -> String {
        let out = std::process::Command::new("ffmpeg")
            .args(["-nostdin", "-v", "error", "-i"])
            .arg(file)
            .args(["-f", format, "-"])
            .output()
            .unwrap_or_else(|e| {
                panic!("ffmpeg is needed to check the subtitle files ({e}): scripts/setup.sh installs it")
            });
        assert!(
            out.status.success() && out.stderr.is_empty(),
            "ffmpeg could not read {}: {}",
            file.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    }

    #[test]
    fn ffmpeg_reads_both_files_back_with_their_cues_and_times() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SubtitleWriter::create(dir.path()).unwrap();
        let frame_ms = 1000.0 / 12.0;
        let mut k = 0;
        for (n, s) in [
            (13, Suggestion::RotateRight),
            (7, Suggestion::MoveLeft),
            (5, Suggestion::Hold),
            (20, Suggestion::Search),
        ] {
            for _ in 0..n {
                let l = guided(k, k as f64 * frame_ms, 5.0, -30.0, Some(-0.3), s);
                let l = with_plates(l, &[(k > 20).then_some("HV-07 <&>")]);
                w.push(&l).unwrap();
                k += 1;
            }
        }
        let cues = w.finish(k as f64 * frame_ms).unwrap();
        let srt = read(dir.path(), SRT_FILE);
        let vtt = read(dir.path(), VTT_FILE);
        let ours = cue_times(&srt);
        assert_eq!(ours.len() as u64, cues);
        assert_eq!(cues, 5);
        assert_eq!(cue_times(&vtt), ours);
        assert_eq!(*ours.last().unwrap(), (2083, 3750));

        let from_srt = ffmpeg_reads(&dir.path().join(SRT_FILE), "srt");
        assert_eq!(cue_times(&from_srt), ours, "{from_srt}");
        assert!(from_srt.contains("rotate right 5°"), "{from_srt}");
        let from_vtt = ffmpeg_reads(&dir.path().join(VTT_FILE), "webvtt");
        assert_eq!(cue_times(&from_vtt), ours, "{from_vtt}");
        assert!(from_vtt.contains("plates: HV-07"), "{from_vtt}");
        // And each file as the other format: the same cues.
        let vtt_as_srt = ffmpeg_reads(&dir.path().join(VTT_FILE), "srt");
        assert_eq!(cue_times(&vtt_as_srt), ours, "{vtt_as_srt}");
    }

    #[test]
    fn video_src_is_relative_to_the_output_folder_and_url_safe() {
        let root = tempfile::tempdir().unwrap();
        let base = root.path().join("dives");
        let out = base.join("dive 1.rovvision");
        std::fs::create_dir_all(&out).unwrap();
        let video = base.join("dive #1 100%?.mp4");
        std::fs::write(&video, b"x").unwrap();
        assert_eq!(
            relative_video_src(&out, &video).as_deref(),
            Some("../dive%20%231%20100%25%3F.mp4")
        );
        // Inside the output folder, and a few folders away.
        let inner = out.join("clip.mp4");
        std::fs::write(&inner, b"x").unwrap();
        assert_eq!(
            relative_video_src(&out, &inner).as_deref(),
            Some("clip.mp4")
        );
        let far = root.path().join("raw").join("a").join("v.mp4");
        std::fs::create_dir_all(far.parent().unwrap()).unwrap();
        std::fs::write(&far, b"x").unwrap();
        assert_eq!(
            relative_video_src(&out, &far).as_deref(),
            Some("../../raw/a/v.mp4")
        );
        // A path through `..` and a symbolic link resolve first.
        let dotted = out
            .join("..")
            .join("..")
            .join("raw")
            .join("a")
            .join("v.mp4");
        assert_eq!(
            relative_video_src(&out, &dotted).as_deref(),
            Some("../../raw/a/v.mp4")
        );
        #[cfg(unix)]
        {
            let link = base.join("link.mp4");
            std::os::unix::fs::symlink(&far, &link).unwrap();
            assert_eq!(
                relative_video_src(&out, &link).as_deref(),
                Some("../../raw/a/v.mp4")
            );
        }
        // An output folder that cannot be resolved: an absolute URL.
        let canonical = far.canonicalize().unwrap();
        assert_eq!(
            relative_video_src(&root.path().join("gone"), &far),
            Some(format!("file://{}", canonical.display()))
        );
        // Not a file: no src.
        for v in ["-", "udp://239.0.0.1:1234", "rtsp://cam/stream"] {
            assert_eq!(relative_video_src(&out, Path::new(v)), None, "{v}");
        }
        assert_eq!(relative_video_src(&out, &base), None);
        assert_eq!(relative_video_src(&out, &base.join("missing.mp4")), None);
    }
}

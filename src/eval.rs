//! Scores guidance lines (docs/format.md section 4) against ground-truth lines.
//!
//! Both inputs are JSONL, joined on the integer field `"frame"`. Guidance is
//! read leniently: it is the output under test, so a malformed or missing
//! field there counts against the tool (as a wrong or absent answer) rather
//! than aborting the evaluation. Ground truth is read strictly for the fields
//! every metric depends on, because a silently skipped truth frame would
//! make the scores look better than they are.
//!
//! Sign conventions of the truth: `psi_deg > 0` means the vehicle is turned
//! clockwise of square-on, so the correct yaw correction is `-psi_deg` and
//! the correct turn is `"left"`; `lateral_m > 0` means the target lies to
//! starboard, so the correct sideways move is `"right"`.

use anyhow::{anyhow, Context, Result};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Turn frames: below 3 degrees the tool may legitimately hold, above 35 the
/// reference line is out of the geometry's validity range.
const TURN_MIN_DEG: f64 = 3.0;
const TURN_MAX_DEG: f64 = 35.0;
/// Frames this close to square-on should produce a "hold".
const HOLD_MAX_DEG: f64 = 1.0;
/// Sway is only meaningful once the heading is roughly square-on, and only
/// for offsets large enough that a move is clearly called for.
const SWAY_MAX_PSI_DEG: f64 = 5.0;
const SWAY_MIN_LATERAL_M: f64 = 0.25;
/// Label boxes are small and the detector's boxes are loose, so a lenient
/// overlap threshold is used.
const LABEL_IOU_MIN: f64 = 0.3;

/// Scores over one set of frames. Rates are `None` where no frame qualified,
/// so "no evidence" is never confused with "0 %" or "100 %".
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Truth lines in the set.
    pub frames_truth: usize,
    /// Truth lines that have a guidance line with the same frame.
    pub frames_guided: usize,

    pub turn_frames: usize,
    pub turn_accuracy: Option<f64>,
    pub turn_coverage: Option<f64>,

    pub yaw_frames: usize,
    pub yaw_mae_deg: Option<f64>,

    pub hold_frames: usize,
    pub hold_accuracy: Option<f64>,

    pub sway_frames: usize,
    pub sway_accuracy: Option<f64>,

    pub label_tp: usize,
    pub label_fp: usize,
    pub label_fn: usize,
    pub label_precision: Option<f64>,
    pub label_recall: Option<f64>,
    /// `2 TP / (2 TP + FP + FN)`: equals the harmonic mean of precision and
    /// recall where both exist, and is still defined (as 0) when the tool
    /// found nothing but there was something to find.
    pub label_f1: Option<f64>,
    /// Faint truth labels (text too dim to see or under the overlay; not
    /// in the figures above) and how many of them were found.
    pub label_faint: usize,
    pub label_faint_hits: usize,
    /// F1 with the faint labels counted as labels to find.
    pub label_f1_with_faint: Option<f64>,
    /// Visible truth plates with a text, found, and at least
    /// [`LEGIBLE_MIN_PX`] on their short side: those a reading should get.
    pub text_legible: usize,
    /// Of those, read exactly.
    pub text_exact: usize,
    /// Exact-text recall on the legible plates.
    pub text_recall: Option<f64>,
    /// Detections that gave a text, and how many of those texts differ
    /// from the plate's (or sit on no visible plate).
    pub text_reads: usize,
    pub text_wrong: usize,
    pub wrong_read_rate: Option<f64>,

    pub open_water_frames: usize,
    pub false_structure_rate: Option<f64>,
    /// Of the guided frames with no top edge in view: the fraction that
    /// say `search`, and the fraction that claim a reference edge (a
    /// `rotation`). A wrong answer is worse than none.
    pub blind_frames: usize,
    pub search_when_blind: Option<f64>,
    pub reference_when_blind: Option<f64>,
}

#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct EvalReport {
    pub overall: Metrics,
    /// Only truth lines with a string `"scenario"` appear here; all lines
    /// appear in `overall`.
    pub scenarios: BTreeMap<String, Metrics>,
}

/// Intersection over union of two `[x, y, w, h]` boxes. Degenerate or
/// non-finite boxes give 0 so that they can never produce a match.
pub fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let valid = |r: &[f64; 4]| r.iter().all(|v| v.is_finite()) && r[2] > 0.0 && r[3] > 0.0;
    if !valid(&a) || !valid(&b) {
        return 0.0;
    }
    let iw = ((a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0])).max(0.0);
    let ih = ((a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 && inter.is_finite() {
        inter / union
    } else {
        0.0
    }
}

/// Reads one JSON value per non-blank line. Errors carry `path:line` so a
/// bad line in a long log can be found directly.
pub fn read_jsonl(path: &Path) -> Result<Vec<Value>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut values = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let value: Value = serde_json::from_str(line)
            .map_err(|e| anyhow!("{}:{}: invalid JSON: {e}", path.display(), i + 1))?;
        values.push(value);
    }
    Ok(values)
}

/// Scores `guidance` against `truth`. Each truth line is one evaluated
/// frame; if the guidance repeats a frame number, its first line is used.
pub fn evaluate(guidance: &[Value], truth: &[Value]) -> Result<EvalReport> {
    let mut by_frame: HashMap<i64, &Value> = HashMap::new();
    for g in guidance {
        if let Some(frame) = g.get("frame").and_then(as_frame) {
            by_frame.entry(frame).or_insert(g);
        }
    }

    let mut overall = Tally::default();
    let mut scenarios: BTreeMap<String, Tally> = BTreeMap::new();
    for (i, line) in truth.iter().enumerate() {
        let t = TruthFrame::parse(line, i + 1)?;
        let score = FrameScore::new(&t, by_frame.get(&t.frame).copied());
        overall.add(&score);
        if let Some(name) = t.scenario {
            scenarios.entry(name).or_default().add(&score);
        }
    }

    Ok(EvalReport {
        overall: overall.metrics(),
        scenarios: scenarios
            .into_iter()
            .map(|(name, tally)| (name, tally.metrics()))
            .collect(),
    })
}

impl EvalReport {
    /// A fixed-width text table: one row per scenario, then "all".
    /// `frames` is guided/truth; turn accuracy is followed by its coverage;
    /// yaw MAE is in degrees; "-" marks a metric with no qualifying frames.
    pub fn table(&self) -> String {
        let header = [
            "scenario",
            "frames",
            "turn acc (cov)",
            "yaw MAE",
            "hold acc",
            "sway acc",
            "label P/R/F1",
            "faint found",
            "false structure",
            "search when blind",
            "text exact (wrong)",
        ];
        let mut rows: Vec<Vec<String>> = vec![header.iter().map(|s| s.to_string()).collect()];
        let named = self.scenarios.iter().map(|(n, m)| (n.as_str(), m));
        for (name, m) in named.chain(std::iter::once(("all", &self.overall))) {
            rows.push(table_row(name, m));
        }

        let mut widths = vec![0; header.len()];
        for row in &rows {
            for (w, cell) in widths.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }

        let mut out = String::new();
        for (r, row) in rows.iter().enumerate() {
            let cells: Vec<String> = row
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(c, (cell, &w))| {
                    // Names read best left-aligned, numbers right-aligned.
                    if c == 0 {
                        format!("{cell:<w$}")
                    } else {
                        format!("{cell:>w$}")
                    }
                })
                .collect();
            out.push_str(cells.join("  ").trim_end());
            out.push('\n');
            if r == 0 {
                let total = widths.iter().sum::<usize>() + 2 * (widths.len() - 1);
                out.push_str(&"-".repeat(total));
                out.push('\n');
            }
        }
        out
    }
}

fn table_row(name: &str, m: &Metrics) -> Vec<String> {
    let turn = match m.turn_accuracy {
        None => "-".to_string(),
        Some(_) => format!("{} ({})", pct(m.turn_accuracy), pct(m.turn_coverage)),
    };
    let yaw = m
        .yaw_mae_deg
        .map_or_else(|| "-".to_string(), |v| format!("{v:.2}"));
    let labels = if m.label_f1.is_none() {
        "-".to_string()
    } else {
        format!(
            "{}/{}/{}",
            pct(m.label_precision),
            pct(m.label_recall),
            pct(m.label_f1)
        )
    };
    vec![
        name.to_string(),
        format!("{}/{}", m.frames_guided, m.frames_truth),
        turn,
        yaw,
        pct(m.hold_accuracy),
        pct(m.sway_accuracy),
        labels,
        if m.label_faint == 0 {
            "-".to_string()
        } else {
            format!("{}/{}", m.label_faint_hits, m.label_faint)
        },
        pct(m.false_structure_rate),
        pct(m.search_when_blind),
        if m.text_legible + m.text_reads == 0 {
            "-".to_string()
        } else {
            format!("{}/{} ({})", m.text_exact, m.text_legible, m.text_wrong)
        },
    ]
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1}%", 100.0 * v))
}

fn ratio(num: usize, den: usize) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

/// Accepts `7` and also `7.0`, since some JSON writers emit integral floats.
fn as_frame(v: &Value) -> Option<i64> {
    v.as_i64().or_else(|| {
        v.as_f64()
            .filter(|f| f.fract() == 0.0 && f.abs() < 9.0e15)
            .map(|f| f as i64)
    })
}

/// A label as the format writes it, `{"bbox": [x, y, w, h], ...}` (other
/// fields such as `text` ignored), or a bare `[x, y, w, h]` array.
fn as_label_box(v: &Value) -> Option<[f64; 4]> {
    as_box(v.get("bbox").unwrap_or(v))
}

/// A label's `text`, where it is a string.
fn label_text(v: &Value) -> Option<String> {
    v.get("text").and_then(Value::as_str).map(str::to_string)
}

/// A plate this short on its short side, px, is not expected to be read
/// (issue 21: about 36 px for a legible tag).
pub const LEGIBLE_MIN_PX: f64 = 36.0;

/// A plate a reading should get (issue 21: "whole, clean and large"): at
/// least [`LEGIBLE_MIN_PX`] on its short side and, where the frame size is
/// known, not cut by the frame's edge (a truth box is clipped to the
/// frame, so a cut plate touches it).
fn is_legible(b: [f64; 4], frame: Option<(f64, f64)>) -> bool {
    let whole = frame.is_none_or(|(w, h)| {
        b[0] >= 0.5 && b[1] >= 0.5 && b[0] + b[2] <= w - 0.5 && b[1] + b[3] <= h - 0.5
    });
    whole && b[2].min(b[3]) >= LEGIBLE_MIN_PX
}

/// Reads a `[x, y, w, h]` array; anything else is not a box.
fn as_box(v: &Value) -> Option<[f64; 4]> {
    let a = v.as_array()?;
    if a.len() != 4 {
        return None;
    }
    let mut b = [0.0; 4];
    for (dst, src) in b.iter_mut().zip(a) {
        *dst = src.as_f64()?;
    }
    Some(b)
}

struct TruthFrame {
    frame: i64,
    psi_deg: f64,
    /// Optional: without it the frame simply takes no part in sway scoring.
    lateral_m: Option<f64>,
    structure_visible: bool,
    labels: Vec<[f64; 4]>,
    /// Each visible label's text, where the truth gives one.
    label_texts: Vec<Option<String>>,
    /// Optional: labels in view whose text cannot be seen (too dim, or
    /// under the overlay).
    faint_labels: Vec<[f64; 4]>,
    /// Each faint label's text, where the truth gives one.
    faint_texts: Vec<Option<String>>,
    /// Optional: plates less than half in the frame (the part in it):
    /// neither to find nor a false label.
    cut_labels: Vec<[f64; 4]>,
    cut_texts: Vec<Option<String>>,
    /// The frame's width and height, where the truth gives them: a plate
    /// touching the frame's edge is cut, not whole.
    frame_size: Option<(f64, f64)>,
    scenario: Option<String>,
}

impl TruthFrame {
    /// `line` (1-based) goes into the error so that the message alone, even
    /// printed without its cause chain, locates the problem.
    fn parse(v: &Value, line: usize) -> Result<Self> {
        let frame = v
            .get("frame")
            .and_then(as_frame)
            .ok_or_else(|| anyhow!("truth line {line}: missing or non-integer field \"frame\""))?;
        let bad = |what: &str| anyhow!("truth line {line} (frame {frame}): missing or {what}");
        let psi_deg = v
            .get("psi_deg")
            .and_then(Value::as_f64)
            .ok_or_else(|| bad("non-numeric field \"psi_deg\""))?;
        let structure_visible = v
            .get("structure_visible")
            .and_then(Value::as_bool)
            .ok_or_else(|| bad("non-boolean field \"structure_visible\""))?;
        let boxes = |name: &str| -> Vec<[f64; 4]> {
            v.get(name)
                .and_then(Value::as_array)
                .map(|a| a.iter().filter_map(as_label_box).collect())
                .unwrap_or_default()
        };
        let labels = label_boxes(v);
        let label_texts = label_texts(v);
        let faint_labels = boxes("faint_labels");
        let faint_texts = texts_at(v, "faint_labels");
        let cut_labels = boxes("cut_labels");
        let cut_texts = texts_at(v, "cut_labels");
        let size = |k: &str| v.get(k).and_then(Value::as_f64);
        Ok(TruthFrame {
            frame,
            psi_deg,
            lateral_m: v.get("lateral_m").and_then(Value::as_f64),
            structure_visible,
            labels,
            label_texts,
            faint_labels,
            faint_texts,
            cut_labels,
            cut_texts,
            frame_size: size("width").zip(size("height")),
            scenario: v
                .get("scenario")
                .and_then(Value::as_str)
                .map(str::to_string),
        })
    }
}

/// The boxes of a line's `labels` (a guidance or a truth line):
/// `{"bbox": [x, y, w, h]}` objects; a bare box array is accepted too,
/// malformed entries are dropped.
fn label_boxes(g: &Value) -> Vec<[f64; 4]> {
    g.get("labels")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(as_label_box).collect())
        .unwrap_or_default()
}

/// The texts of [`label_boxes`], in the same order.
fn label_texts(g: &Value) -> Vec<Option<String>> {
    texts_at(g, "labels")
}

/// The texts of the well-formed label objects in the array at `key`.
fn texts_at(g: &Value, key: &str) -> Vec<Option<String>> {
    g.get(key)
        .and_then(Value::as_array)
        .map(|a| {
            a.iter()
                .filter(|l| as_label_box(l).is_some())
                .map(label_text)
                .collect()
        })
        .unwrap_or_default()
}

/// Greedy one-to-one matching, best overlap first, of the detections not
/// yet `used` to `truths`; marks the matched detections used and returns
/// how many truths were matched.
fn match_boxes(detections: &[[f64; 4]], used: &mut [bool], truths: &[[f64; 4]]) -> usize {
    matched_pairs(detections, used, truths).len()
}

/// [`match_boxes`]'s pairs, (detection, truth).
fn matched_pairs(
    detections: &[[f64; 4]],
    used: &mut [bool],
    truths: &[[f64; 4]],
) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (d, &db) in detections.iter().enumerate() {
        if used[d] {
            continue;
        }
        for (t, &tb) in truths.iter().enumerate() {
            let o = iou(db, tb);
            if o >= LABEL_IOU_MIN {
                pairs.push((o, d, t));
            }
        }
    }
    // Ties broken by index so the result does not depend on sort stability.
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut truth_used = vec![false; truths.len()];
    let mut matched = Vec::new();
    for (_, d, t) in pairs {
        if !used[d] && !truth_used[t] {
            used[d] = true;
            truth_used[t] = true;
            matched.push((d, t));
        }
    }
    matched
}

/// Text outcome of one frame (see [`Metrics::text_recall`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct TextScore {
    legible: usize,
    exact: usize,
    reads: usize,
    wrong: usize,
}

/// Each detection matched to a visible plate with a text: a legible one
/// (whole, large: [`is_legible`]) read exactly counts for recall. Every
/// text given that is not its plate's is a wrong read; the plate may be
/// a faint one (matched after the visible, as for label scoring), whose
/// text read right is no error, and a text on no plate is wrong.
fn score_texts(detections: &[[f64; 4]], read: &[Option<String>], t: &TruthFrame) -> TextScore {
    let mut used = vec![false; detections.len()];
    let pairs = matched_pairs(detections, &mut used, &t.labels);
    let faint_pairs = matched_pairs(detections, &mut used, &t.faint_labels);
    let cut_pairs = matched_pairs(detections, &mut used, &t.cut_labels);
    let mut s = TextScore::default();
    let text_of = |d: usize| read.get(d).cloned().flatten();
    for d in 0..detections.len() {
        let Some(got) = text_of(d) else { continue };
        s.reads += 1;
        let of = |pairs: &[(usize, usize)], texts: &[Option<String>]| {
            pairs
                .iter()
                .find(|(pd, _)| *pd == d)
                .and_then(|(_, t)| texts.get(*t).cloned().flatten())
        };
        let want = of(&pairs, &t.label_texts)
            .or_else(|| of(&faint_pairs, &t.faint_texts))
            .or_else(|| of(&cut_pairs, &t.cut_texts));
        if want.as_deref() != Some(got.as_str()) {
            s.wrong += 1;
        }
    }
    for (d, i) in pairs {
        let Some(want) = t.label_texts.get(i).cloned().flatten() else {
            continue;
        };
        if is_legible(t.labels[i], t.frame_size) {
            s.legible += 1;
            s.exact += usize::from(text_of(d).as_deref() == Some(want.as_str()));
        }
    }
    s
}

/// Label outcome of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct LabelScore {
    tp: usize,
    fp: usize,
    fn_: usize,
    /// Faint truth labels in the frame, and how many a detection matched.
    faint: usize,
    faint_hits: usize,
}

/// Detections matched to the visible labels first; a detection left over
/// that matches a faint label (text too dim to see or under the overlay,
/// synth's `faint_labels`) is neither a hit nor a false label, and a faint label
/// missed is not a miss: scoring them either way would score noise. The
/// same holds for a plate mostly out of the frame (`cut_labels`), matched
/// last.
fn score_labels(detections: &[[f64; 4]], t: &TruthFrame) -> LabelScore {
    let (visible, faint) = (&t.labels, &t.faint_labels);
    let mut used = vec![false; detections.len()];
    let tp = match_boxes(detections, &mut used, visible);
    let faint_hits = match_boxes(detections, &mut used, faint);
    let cut_hits = match_boxes(detections, &mut used, &t.cut_labels);
    LabelScore {
        tp,
        fp: detections.len() - tp - faint_hits - cut_hits,
        fn_: visible.len() - tp,
        faint: faint.len(),
        faint_hits,
    }
}

fn direction(section: Option<&Value>) -> Option<&str> {
    section?.get("direction")?.as_str()
}

/// What one truth frame contributes to each metric; `None` where the frame
/// does not qualify for that metric.
struct FrameScore {
    guided: bool,
    /// (direction correct, rotation present)
    turn: Option<(bool, bool)>,
    yaw_abs_err: Option<f64>,
    hold_correct: Option<bool>,
    sway_correct: Option<bool>,
    labels: LabelScore,
    texts: TextScore,
    false_structure: Option<bool>,
    /// A guided frame with no top edge in view: (said `search`, claimed
    /// a reference edge).
    blind: Option<(bool, bool)>,
}

impl FrameScore {
    fn new(t: &TruthFrame, g: Option<&Value>) -> Self {
        // A rotation or translation that is not an object is as good as null.
        let section = |name: &str| g.and_then(|g| g.get(name)).filter(|s| s.is_object());
        let rotation = section("rotation");
        let translation = section("translation");
        let rot_dir = direction(rotation);

        let psi = t.psi_deg;
        let vis = t.structure_visible;

        let turn = (vis && (TURN_MIN_DEG..=TURN_MAX_DEG).contains(&psi.abs())).then(|| {
            let want = if psi > 0.0 { "left" } else { "right" };
            (rot_dir == Some(want), rotation.is_some())
        });

        let yaw_abs_err = if vis && psi.abs() <= TURN_MAX_DEG {
            rotation
                .and_then(|r| r.get("yaw_correction_deg")?.as_f64())
                .map(|yaw| (yaw + psi).abs())
        } else {
            None
        };

        let hold_correct = (vis && psi.abs() < HOLD_MAX_DEG).then(|| rot_dir == Some("hold"));

        let sway_correct = match t.lateral_m {
            Some(lat) if vis && psi.abs() < SWAY_MAX_PSI_DEG && lat.abs() >= SWAY_MIN_LATERAL_M => {
                let want = if lat > 0.0 { "right" } else { "left" };
                Some(direction(translation) == Some(want))
            }
            _ => None,
        };

        let detections = g.map(label_boxes).unwrap_or_default();
        let labels = score_labels(&detections, t);
        let read = g.map(label_texts).unwrap_or_default();
        let texts = score_texts(&detections, &read, t);

        // An unguided frame claims nothing, so it is not a false structure.
        let false_structure = (!vis).then(|| {
            g.is_some_and(|g| g.get("suggestion").and_then(Value::as_str) != Some("search"))
        });

        let blind = match g {
            Some(g) if !vis => Some((
                g.get("suggestion").and_then(Value::as_str) == Some("search"),
                rotation.is_some(),
            )),
            _ => None,
        };

        FrameScore {
            blind,
            guided: g.is_some(),
            turn,
            yaw_abs_err,
            hold_correct,
            sway_correct,
            labels,
            texts,
            false_structure,
        }
    }
}

#[derive(Default)]
struct Tally {
    frames_truth: usize,
    frames_guided: usize,
    turn_frames: usize,
    turn_correct: usize,
    turn_covered: usize,
    yaw_frames: usize,
    yaw_err_sum: f64,
    hold_frames: usize,
    hold_correct: usize,
    sway_frames: usize,
    sway_correct: usize,
    label_tp: usize,
    label_fp: usize,
    label_fn: usize,
    label_faint: usize,
    label_faint_hits: usize,
    text: TextScore,
    open_water_frames: usize,
    false_structure: usize,
    blind_frames: usize,
    blind_search: usize,
    blind_reference: usize,
}

impl Tally {
    fn add(&mut self, s: &FrameScore) {
        self.frames_truth += 1;
        self.frames_guided += usize::from(s.guided);
        if let Some((correct, covered)) = s.turn {
            self.turn_frames += 1;
            self.turn_correct += usize::from(correct);
            self.turn_covered += usize::from(covered);
        }
        if let Some(err) = s.yaw_abs_err {
            self.yaw_frames += 1;
            self.yaw_err_sum += err;
        }
        if let Some(correct) = s.hold_correct {
            self.hold_frames += 1;
            self.hold_correct += usize::from(correct);
        }
        if let Some(correct) = s.sway_correct {
            self.sway_frames += 1;
            self.sway_correct += usize::from(correct);
        }
        self.label_tp += s.labels.tp;
        self.label_fp += s.labels.fp;
        self.label_fn += s.labels.fn_;
        self.label_faint += s.labels.faint;
        self.label_faint_hits += s.labels.faint_hits;
        self.text.legible += s.texts.legible;
        self.text.exact += s.texts.exact;
        self.text.reads += s.texts.reads;
        self.text.wrong += s.texts.wrong;
        if let Some((search, reference)) = s.blind {
            self.blind_frames += 1;
            self.blind_search += usize::from(search);
            self.blind_reference += usize::from(reference);
        }
        if let Some(false_structure) = s.false_structure {
            self.open_water_frames += 1;
            self.false_structure += usize::from(false_structure);
        }
    }

    fn metrics(&self) -> Metrics {
        let (tp, fp, fn_) = (self.label_tp, self.label_fp, self.label_fn);
        Metrics {
            frames_truth: self.frames_truth,
            frames_guided: self.frames_guided,
            turn_frames: self.turn_frames,
            turn_accuracy: ratio(self.turn_correct, self.turn_frames),
            turn_coverage: ratio(self.turn_covered, self.turn_frames),
            yaw_frames: self.yaw_frames,
            yaw_mae_deg: (self.yaw_frames > 0).then(|| self.yaw_err_sum / self.yaw_frames as f64),
            hold_frames: self.hold_frames,
            hold_accuracy: ratio(self.hold_correct, self.hold_frames),
            sway_frames: self.sway_frames,
            sway_accuracy: ratio(self.sway_correct, self.sway_frames),
            label_tp: tp,
            label_fp: fp,
            label_fn: fn_,
            label_precision: ratio(tp, tp + fp),
            label_recall: ratio(tp, tp + fn_),
            label_f1: ratio(2 * tp, 2 * tp + fp + fn_),
            label_faint: self.label_faint,
            label_faint_hits: self.label_faint_hits,
            label_f1_with_faint: {
                let (tp, fn_) = (
                    tp + self.label_faint_hits,
                    fn_ + self.label_faint - self.label_faint_hits,
                );
                ratio(2 * tp, 2 * tp + fp + fn_)
            },
            text_legible: self.text.legible,
            text_exact: self.text.exact,
            text_recall: ratio(self.text.exact, self.text.legible),
            text_reads: self.text.reads,
            text_wrong: self.text.wrong,
            wrong_read_rate: ratio(self.text.wrong, self.text.reads),
            open_water_frames: self.open_water_frames,
            false_structure_rate: ratio(self.false_structure, self.open_water_frames),
            blind_frames: self.blind_frames,
            search_when_blind: ratio(self.blind_search, self.blind_frames),
            reference_when_blind: ratio(self.blind_reference, self.blind_frames),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    const EPS: f64 = 1e-9;

    fn close(actual: Option<f64>, expected: f64) -> bool {
        actual.is_some_and(|a| (a - expected).abs() < EPS)
    }

    /// A visible-structure truth line with no labels and no scenario.
    fn truth(frame: i64, psi: f64, lateral: f64) -> Value {
        json!({"frame": frame, "psi_deg": psi, "lateral_m": lateral,
               "structure_visible": true, "labels": []})
    }

    fn rot(frame: i64, direction: &str, yaw: f64) -> Value {
        json!({"frame": frame,
               "rotation": {"psi_deg": -yaw, "yaw_correction_deg": yaw, "direction": direction},
               "translation": null, "labels": [], "suggestion": "hold"})
    }

    fn sway(frame: i64, direction: &str) -> Value {
        json!({"frame": frame, "rotation": null,
               "translation": {"offset_px": 10.0, "direction": direction},
               "labels": [], "suggestion": "hold"})
    }

    fn no_rot(frame: i64) -> Value {
        json!({"frame": frame, "rotation": null, "translation": null,
               "labels": [], "suggestion": "search"})
    }

    fn overall(guidance: &[Value], truth: &[Value]) -> Metrics {
        evaluate(guidance, truth).unwrap().overall
    }

    #[test]
    fn iou_identical_boxes_is_one() {
        assert!((iou([3.0, 4.0, 10.0, 20.0], [3.0, 4.0, 10.0, 20.0]) - 1.0).abs() < EPS);
    }

    #[test]
    fn iou_half_shifted_is_one_third() {
        // Intersection 50, union 150.
        let v = iou([0.0, 0.0, 10.0, 10.0], [5.0, 0.0, 10.0, 10.0]);
        assert!((v - 1.0 / 3.0).abs() < EPS, "{v}");
    }

    #[test]
    fn iou_contained_box_is_area_ratio() {
        let v = iou([0.0, 0.0, 10.0, 10.0], [2.0, 2.0, 5.0, 5.0]);
        assert!((v - 0.25).abs() < EPS, "{v}");
    }

    #[test]
    fn iou_disjoint_and_touching_are_zero() {
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [20.0, 20.0, 5.0, 5.0]), 0.0);
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [10.0, 0.0, 10.0, 10.0]), 0.0);
    }

    #[test]
    fn iou_degenerate_boxes_are_zero() {
        let good = [0.0, 0.0, 10.0, 10.0];
        assert_eq!(iou(good, [0.0, 0.0, 0.0, 10.0]), 0.0);
        assert_eq!(iou(good, [5.0, 5.0, -3.0, 4.0]), 0.0);
        assert_eq!(iou(good, [f64::NAN, 0.0, 10.0, 10.0]), 0.0);
        assert_eq!(iou([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn turn_accuracy_three_of_four() {
        let truth = [
            truth(0, 10.0, 0.0),  // want left
            truth(1, -10.0, 0.0), // want right
            truth(2, 3.0, 0.0),   // boundary, included
            truth(3, -35.0, 0.0), // boundary, included; guidance wrong
            truth(4, 2.9, 0.0),   // too small, excluded
            truth(5, 35.1, 0.0),  // too large, excluded
        ];
        let guidance = [
            rot(0, "left", -10.0),
            rot(1, "right", 10.0),
            rot(2, "left", -3.0),
            rot(3, "left", 35.0),
            rot(4, "right", 0.0),
            rot(5, "right", 0.0),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.turn_frames, 4);
        assert!(close(m.turn_accuracy, 0.75), "{:?}", m.turn_accuracy);
        assert!(close(m.turn_coverage, 1.0), "{:?}", m.turn_coverage);
    }

    #[test]
    fn turn_missing_or_null_rotation_counts_wrong() {
        let truth = [
            truth(0, 10.0, 0.0),
            truth(1, 10.0, 0.0), // rotation null
            truth(2, 10.0, 0.0), // no guidance line at all
            truth(3, -20.0, 0.0),
        ];
        let guidance = [rot(0, "left", -10.0), no_rot(1), rot(3, "right", 20.0)];
        let m = overall(&guidance, &truth);
        assert_eq!(m.turn_frames, 4);
        assert!(close(m.turn_accuracy, 0.5), "{:?}", m.turn_accuracy);
        assert!(close(m.turn_coverage, 0.5), "{:?}", m.turn_coverage);
        assert_eq!(m.frames_truth, 4);
        assert_eq!(m.frames_guided, 3);
    }

    #[test]
    fn turn_ignores_frames_without_structure() {
        let mut t = truth(0, 10.0, 0.0);
        t["structure_visible"] = json!(false);
        let m = overall(&[rot(0, "right", 0.0)], &[t]);
        assert_eq!(m.turn_frames, 0);
        assert_eq!(m.turn_accuracy, None);
        assert_eq!(m.turn_coverage, None);
    }

    #[test]
    fn yaw_mae_over_frames_with_rotation() {
        let mut hidden = truth(5, 10.0, 0.0);
        hidden["structure_visible"] = json!(false);
        let truth = [
            truth(0, 10.0, 0.0), // yaw -8: error 2
            truth(1, -4.0, 0.0), // yaw 5: error 1
            truth(2, 0.5, 0.0),  // yaw 0: error 0.5
            truth(3, 40.0, 0.0), // |psi| > 35, excluded
            truth(4, 10.0, 0.0), // rotation null, excluded
            hidden,              // no structure, excluded
        ];
        let guidance = [
            rot(0, "left", -8.0),
            rot(1, "right", 5.0),
            rot(2, "hold", 0.0),
            rot(3, "left", 0.0),
            no_rot(4),
            rot(5, "left", 100.0),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.yaw_frames, 3);
        assert!(close(m.yaw_mae_deg, 3.5 / 3.0), "{:?}", m.yaw_mae_deg);
    }

    #[test]
    fn yaw_mae_is_null_without_rotations() {
        let m = overall(&[no_rot(0)], &[truth(0, 10.0, 0.0)]);
        assert_eq!(m.yaw_frames, 0);
        assert_eq!(m.yaw_mae_deg, None);
    }

    #[test]
    fn hold_accuracy_three_of_four() {
        let truth = [
            truth(0, 0.5, 0.0),
            truth(1, -0.9, 0.0),
            truth(2, 0.0, 0.0),
            truth(3, 0.2, 0.0), // missing from guidance: wrong
            truth(4, 1.0, 0.0), // not < 1, excluded
        ];
        let guidance = [
            rot(0, "hold", 0.0),
            rot(1, "hold", 0.0),
            rot(2, "hold", 0.0),
            rot(4, "left", -1.0),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.hold_frames, 4);
        assert!(close(m.hold_accuracy, 0.75), "{:?}", m.hold_accuracy);
    }

    #[test]
    fn hold_turning_instead_counts_wrong() {
        let m = overall(&[rot(0, "left", -0.5)], &[truth(0, 0.5, 0.0)]);
        assert_eq!(m.hold_frames, 1);
        assert!(close(m.hold_accuracy, 0.0), "{:?}", m.hold_accuracy);
    }

    #[test]
    fn sway_accuracy_three_of_four() {
        let truth = [
            truth(0, 0.0, 0.5),   // want right
            truth(1, 2.0, -0.3),  // want left
            truth(2, -4.9, 1.0),  // want right
            truth(3, 0.0, 0.25),  // boundary, included; translation null
            truth(4, 0.0, 0.24),  // too small, excluded
            truth(5, 5.0, 1.0),   // heading off, excluded
            truth(6, -5.0, -1.0), // heading off, excluded
        ];
        let guidance = [
            sway(0, "right"),
            sway(1, "left"),
            sway(2, "right"),
            no_rot(3),
            sway(4, "left"),
            sway(5, "left"),
            sway(6, "right"),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.sway_frames, 4);
        assert!(close(m.sway_accuracy, 0.75), "{:?}", m.sway_accuracy);
    }

    #[test]
    fn sway_wrong_direction_and_missing_count_wrong() {
        let truth = [truth(0, 0.0, 0.5), truth(1, 0.0, -0.5)];
        let m = overall(&[sway(0, "left")], &truth);
        assert_eq!(m.sway_frames, 2);
        assert!(close(m.sway_accuracy, 0.0), "{:?}", m.sway_accuracy);
    }

    #[test]
    fn sway_skips_truth_without_lateral() {
        let t = json!({"frame": 0, "psi_deg": 0.0, "structure_visible": true});
        let m = overall(&[sway(0, "right")], &[t]);
        assert_eq!(m.sway_frames, 0);
        assert_eq!(m.sway_accuracy, None);
    }

    fn labelled_truth(frame: i64, boxes: &[[f64; 4]]) -> Value {
        json!({"frame": frame, "psi_deg": 0.0, "lateral_m": 0.0,
               "structure_visible": true, "labels": boxes})
    }

    fn labelled_guidance(frame: i64, boxes: &[[f64; 4]]) -> Value {
        let labels: Vec<Value> = boxes.iter().map(|b| json!({"bbox": b})).collect();
        json!({"frame": frame, "rotation": null, "translation": null,
               "labels": labels, "suggestion": "hold"})
    }

    #[test]
    fn labels_precision_recall_f1() {
        let truth = [
            labelled_truth(0, &[[0.0, 0.0, 10.0, 10.0], [100.0, 100.0, 20.0, 20.0]]),
            // Missing from guidance: its box is a false negative.
            labelled_truth(1, &[[50.0, 50.0, 10.0, 10.0]]),
        ];
        let guidance = [labelled_guidance(
            0,
            &[
                [1.0, 1.0, 10.0, 10.0],     // matches the first truth
                [102.0, 100.0, 20.0, 20.0], // matches the second
                [300.0, 300.0, 10.0, 10.0], // nothing there
            ],
        )];
        let m = overall(&guidance, &truth);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (2, 1, 1));
        assert!(close(m.label_precision, 2.0 / 3.0));
        assert!(close(m.label_recall, 2.0 / 3.0));
        assert!(close(m.label_f1, 2.0 / 3.0));
    }

    #[test]
    fn truth_labels_as_objects_with_bbox_and_extra_fields_are_read() {
        let mut t = labelled_truth(0, &[]);
        t["labels"] = json!([
            {"bbox": [10.0, 10.0, 100.0, 40.0], "text": "HV-07", "wear": 0.3},
            [300.0, 10.0, 80.0, 30.0]
        ]);
        t["faint_labels"] = json!([{"bbox": [500.0, 10.0, 80.0, 30.0]}]);
        t["plate_colour"] = json!("white");
        let g = labelled_guidance(0, &[[12.0, 11.0, 98.0, 38.0], [500.0, 10.0, 80.0, 30.0]]);
        let m = overall(&[g], &[t]);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (1, 0, 1));
        assert_eq!((m.label_faint, m.label_faint_hits), (1, 1));
    }

    #[test]
    fn texts_count_whole_large_plates_for_recall_and_a_faint_plate_read_right_is_no_error() {
        let mut t = labelled_truth(0, &[]);
        t["width"] = json!(640.0);
        t["height"] = json!(360.0);
        t["labels"] = json!([
            {"bbox": [10.0, 10.0, 100.0, 40.0], "text": "HV-07"},
            // Cut by the frame's right edge: not legible, whoever reads it.
            {"bbox": [560.0, 10.0, 80.0, 40.0], "text": "PV-01"},
        ]);
        t["faint_labels"] = json!([{"bbox": [300.0, 200.0, 90.0, 40.0], "text": "XV-21"}]);
        let read = |texts: [Option<&str>; 3]| {
            let boxes = [
                [10.0, 10.0, 100.0, 40.0],
                [560.0, 10.0, 80.0, 40.0],
                [300.0, 200.0, 90.0, 40.0],
            ];
            let labels: Vec<Value> = boxes
                .iter()
                .zip(texts)
                .map(|(b, t)| json!({"bbox": b, "text": t}))
                .collect();
            json!({"frame": 0, "rotation": null, "translation": null,
                   "labels": labels, "suggestion": "search"})
        };
        let m = overall(&[read([Some("HV-07"), None, Some("XV-21")])], &[t.clone()]);
        assert_eq!((m.text_legible, m.text_exact), (1, 1));
        assert_eq!((m.text_reads, m.text_wrong), (2, 0));
        let m = overall(&[read([Some("HV-01"), Some("PV-01"), Some("XV-27")])], &[t]);
        assert_eq!((m.text_legible, m.text_exact), (1, 0));
        assert_eq!((m.text_reads, m.text_wrong), (3, 2));
    }

    #[test]
    fn search_and_reference_when_blind_count_guided_blind_frames() {
        let blind = |frame: i64| json!({"frame": frame, "psi_deg": 0.0, "structure_visible": false, "labels": []});
        let truth = [blind(0), blind(1), blind(2), blind(3), truth(4, 10.0, 0.0)];
        let guidance = [
            no_rot(0),
            no_rot(1),
            rot(2, "left", 5.0),
            rot(4, "left", -10.0),
        ];
        let m = overall(&guidance, &truth);
        // Frame 3 has no guidance line: it answers nothing either way.
        assert_eq!(m.blind_frames, 3);
        assert!(close(m.search_when_blind, 2.0 / 3.0));
        assert!(close(m.reference_when_blind, 1.0 / 3.0));
        assert!(close(m.false_structure_rate, 1.0 / 4.0));
        let report = evaluate(&guidance, &truth).unwrap();
        assert!(report.table().contains("search when blind"));
    }

    #[test]
    fn labels_below_iou_threshold_do_not_match() {
        // IoU 0.25 < 0.3.
        let truth = [labelled_truth(0, &[[0.0, 0.0, 10.0, 10.0]])];
        let guidance = [labelled_guidance(0, &[[2.0, 2.0, 5.0, 5.0]])];
        let m = overall(&guidance, &truth);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (0, 1, 1));
        assert!(close(m.label_f1, 0.0));
    }

    #[test]
    fn labels_one_detection_overlapping_two_truths_matches_once() {
        let a = [0.0, 0.0, 10.0, 8.0]; // IoU with detection 0.8
        let b = [0.0, 2.0, 10.0, 10.0]; // IoU with detection 80/120
        let truth = [labelled_truth(0, &[b, a])];
        let guidance = [labelled_guidance(0, &[[0.0, 0.0, 10.0, 10.0]])];
        let m = overall(&guidance, &truth);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (1, 0, 1));
        assert!(close(m.label_precision, 1.0));
        assert!(close(m.label_recall, 0.5));
    }

    #[test]
    fn faint_labels_are_neither_hits_misses_nor_false_labels() {
        let visible = [0.0, 0.0, 10.0, 10.0];
        let (faint_found, faint_missed) = ([100.0, 0.0, 10.0, 10.0], [200.0, 0.0, 10.0, 10.0]);
        let mut t = labelled_truth(0, &[visible]);
        t["faint_labels"] = json!([faint_found, faint_missed]);
        let guidance = [labelled_guidance(
            0,
            &[
                [1.0, 0.0, 10.0, 10.0],   // the visible label
                [101.0, 0.0, 10.0, 10.0], // the faint one: not a false label
                [300.0, 0.0, 10.0, 10.0], // nothing: a false label
            ],
        )];
        let m = overall(&guidance, &[t]);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (1, 1, 0));
        assert_eq!((m.label_faint, m.label_faint_hits), (2, 1));
        assert!(close(m.label_f1, 2.0 / 3.0));
        // Counted as labels: TP 2, FP 1, FN 1.
        assert!(close(m.label_f1_with_faint, 4.0 / 6.0));
    }

    #[test]
    fn a_plate_mostly_out_of_the_frame_is_neither_a_miss_nor_a_false_label() {
        let mut t = labelled_truth(0, &[[0.0, 100.0, 10.0, 10.0]]);
        t["cut_labels"] =
            json!([{"bbox": [500.0, 0.0, 80.0, 12.0], "text": "CV-837"}, [700.0, 0.0, 50.0, 10.0]]);
        let guidance = [labelled_guidance(
            0,
            &[
                [0.0, 100.0, 10.0, 10.0], // the visible label
                [502.0, 0.0, 78.0, 12.0], // the cut one: not a false label
                [300.0, 0.0, 10.0, 10.0], // nothing: a false label
            ],
        )];
        let m = overall(&guidance, &[t]);
        // The cut plate missed is no miss either.
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (1, 1, 0));
        assert_eq!((m.label_faint, m.label_faint_hits), (0, 0));
    }

    #[test]
    fn a_detection_takes_a_visible_label_before_a_faint_one() {
        // One detection overlapping both: it is the visible label's hit.
        let mut t = labelled_truth(0, &[[0.0, 0.0, 10.0, 10.0]]);
        t["faint_labels"] = json!([[0.0, 0.0, 10.0, 9.0]]);
        let m = overall(&[labelled_guidance(0, &[[0.0, 0.0, 10.0, 9.0]])], &[t]);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (1, 0, 0));
        assert_eq!((m.label_faint, m.label_faint_hits), (1, 0));
    }

    #[test]
    fn labels_greedy_takes_best_pair_first() {
        // d0 overlaps a (0.8) and b (0.667); d1 overlaps only b (1/3).
        // Best-first gives d0-a then d1-b; matching d0-b first would leave
        // a unmatched.
        let a = [0.0, 0.0, 10.0, 8.0];
        let b = [0.0, 2.0, 10.0, 10.0];
        let d0 = [0.0, 0.0, 10.0, 10.0];
        let d1 = [0.0, 7.0, 10.0, 10.0]; // with b: 50 / 150
        assert!(iou(d1, a) < LABEL_IOU_MIN);
        assert!(iou(d1, b) >= LABEL_IOU_MIN);
        let m = overall(
            &[labelled_guidance(0, &[d0, d1])],
            &[labelled_truth(0, &[b, a])],
        );
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (2, 0, 0));
        assert!(close(m.label_f1, 1.0));
    }

    #[test]
    fn labels_rates_null_when_denominators_zero() {
        let m = overall(&[labelled_guidance(0, &[])], &[labelled_truth(0, &[])]);
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (0, 0, 0));
        assert_eq!(m.label_precision, None);
        assert_eq!(m.label_recall, None);
        assert_eq!(m.label_f1, None);

        // Nothing detected, something to find: precision undefined, recall 0.
        let m = overall(
            &[labelled_guidance(0, &[])],
            &[labelled_truth(0, &[[0.0, 0.0, 5.0, 5.0]])],
        );
        assert_eq!(m.label_precision, None);
        assert!(close(m.label_recall, 0.0));
        assert!(close(m.label_f1, 0.0));
    }

    fn open_water(frame: i64) -> Value {
        json!({"frame": frame, "psi_deg": 0.0, "lateral_m": 0.0,
               "structure_visible": false, "labels": []})
    }

    fn suggest(frame: i64, suggestion: &str) -> Value {
        json!({"frame": frame, "rotation": null, "translation": null,
               "labels": [], "suggestion": suggestion})
    }

    #[test]
    fn false_structure_rate_counts_non_search() {
        let truth = [
            open_water(0),
            open_water(1),
            open_water(2), // missing from guidance: treated as search
            open_water(3),
            truth(4, 0.0, 0.0), // structure visible, excluded
        ];
        let guidance = [
            suggest(0, "search"),
            suggest(1, "hold"),
            suggest(3, "rotate_left"),
            suggest(4, "hold"),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.open_water_frames, 4);
        assert!(
            close(m.false_structure_rate, 0.5),
            "{:?}",
            m.false_structure_rate
        );
    }

    #[test]
    fn per_scenario_split() {
        let mut lines = Vec::new();
        let mut guidance = Vec::new();
        // "calm": 2 turn frames, one right; "surge": 1 turn frame, right,
        // plus an open-water frame; one unlabelled frame counts only overall.
        for (frame, scenario, psi, dir) in [
            (0, Some("calm"), 10.0, "left"),
            (1, Some("calm"), 10.0, "right"),
            (2, Some("surge"), -10.0, "right"),
            (3, None, 10.0, "left"),
        ] {
            let mut t = truth(frame, psi, 0.0);
            if let Some(s) = scenario {
                t["scenario"] = json!(s);
            }
            lines.push(t);
            guidance.push(rot(frame, dir, -psi));
        }
        let mut ow = open_water(4);
        ow["scenario"] = json!("surge");
        lines.push(ow);
        guidance.push(suggest(4, "search"));

        let r = evaluate(&guidance, &lines).unwrap();
        assert_eq!(r.scenarios.len(), 2);
        let calm = &r.scenarios["calm"];
        let surge = &r.scenarios["surge"];
        assert_eq!((calm.frames_truth, calm.turn_frames), (2, 2));
        assert!(close(calm.turn_accuracy, 0.5));
        assert_eq!(calm.open_water_frames, 0);
        assert_eq!(calm.false_structure_rate, None);
        assert_eq!((surge.frames_truth, surge.turn_frames), (2, 1));
        assert!(close(surge.turn_accuracy, 1.0));
        assert!(close(surge.false_structure_rate, 0.0));
        assert_eq!((r.overall.frames_truth, r.overall.turn_frames), (5, 4));
        assert!(close(r.overall.turn_accuracy, 0.75));
    }

    #[test]
    fn no_scenarios_without_scenario_field() {
        let r = evaluate(&[rot(0, "left", -10.0)], &[truth(0, 10.0, 0.0)]).unwrap();
        assert!(r.scenarios.is_empty());
    }

    #[test]
    fn table_has_scenario_rows_and_all() {
        let mut a = truth(0, 10.0, 0.0);
        a["scenario"] = json!("pipe_approach");
        let mut b = open_water(1);
        b["scenario"] = json!("blue_water");
        let r = evaluate(&[rot(0, "left", -10.0)], &[a, b]).unwrap();
        let table = r.table();
        let lines: Vec<&str> = table.lines().collect();
        // Header, rule, two scenarios, "all".
        assert_eq!(lines.len(), 5, "{table}");
        assert!(lines[0].starts_with("scenario"), "{table}");
        assert!(lines[2].starts_with("blue_water"), "{table}");
        assert!(lines[3].starts_with("pipe_approach"), "{table}");
        assert!(lines[4].starts_with("all"), "{table}");
        assert!(lines[3].contains("100.0% (100.0%)"), "{table}");
        assert!(lines[3].contains("1/1"), "{table}");
        assert!(lines[4].contains("1/2"), "{table}");
        // blue_water has no turn frames and no labels: dashes, not numbers.
        assert!(lines[2].contains(" - "), "{table}");
        assert!(!lines[2].contains("(100.0%)"), "{table}");
    }

    #[test]
    fn table_formats_percentages_with_one_decimal() {
        let truth = [
            truth(0, 10.0, 0.0),
            truth(1, 10.0, 0.0),
            truth(2, 10.0, 0.0),
        ];
        let guidance = [rot(0, "left", -10.0), rot(1, "left", -9.0), no_rot(2)];
        let table = evaluate(&guidance, &truth).unwrap().table();
        assert!(table.contains("66.7% (66.7%)"), "{table}");
        assert!(table.contains("0.50"), "{table}"); // yaw MAE (0 + 1) / 2
    }

    #[test]
    fn error_when_truth_lacks_frame() {
        let t = json!({"psi_deg": 0.0, "structure_visible": true});
        let err = evaluate(&[], &[t]).unwrap_err();
        assert!(err.to_string().contains("\"frame\""), "{err}");
    }

    #[test]
    fn error_when_truth_lacks_psi_or_visibility() {
        let no_psi = json!({"frame": 3, "structure_visible": true});
        let err = evaluate(&[], &[no_psi]).unwrap_err();
        assert!(err.to_string().contains("\"psi_deg\""), "{err}");

        let no_vis = json!({"frame": 3, "psi_deg": 1.0});
        let err = evaluate(&[], &[truth(0, 0.0, 0.0), no_vis]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("\"structure_visible\""), "{msg}");
        assert!(msg.contains("truth line 2"), "{msg}");
    }

    #[test]
    fn odd_guidance_does_not_panic() {
        // An odd truth "labels" value is treated as empty too.
        let mut odd_truth_labels = truth(9, 0.0, 0.0);
        odd_truth_labels["labels"] = json!("none");
        let guidance = [
            json!({"frame": 0}),                                   // no fields at all
            json!({"frame": 1, "rotation": "left", "labels": {}}), // wrong types
            json!({"frame": 2, "rotation": {"direction": 7},
                   "labels": [{"bbox": [1, 2]}, {"bbox": "x"}, 5]}),
            json!({"rotation": {"direction": "left"}}), // no frame: ignored
            json!(42),
            json!({"frame": "3", "rotation": {"direction": "left"}}),
        ];
        let truth = [
            labelled_truth(0, &[[0.0, 0.0, 4.0, 4.0]]),
            truth(1, 10.0, 0.0),
            truth(2, 10.0, 0.0),
            truth(3, 10.0, 0.0),
        ];
        let m = overall(&guidance, &truth);
        assert_eq!(m.frames_guided, 3);
        assert_eq!(m.turn_frames, 3);
        assert!(close(m.turn_accuracy, 0.0));
        // Only frame 2's rotation is an object.
        assert!(close(m.turn_coverage, 1.0 / 3.0));
        assert_eq!((m.label_tp, m.label_fp, m.label_fn), (0, 0, 1));
        assert_eq!(overall(&[], &[odd_truth_labels]).label_fn, 0);
    }

    #[test]
    fn guidance_frame_as_integral_float_joins() {
        let mut g = rot(0, "left", -10.0);
        g["frame"] = json!(0.0);
        let m = overall(&[g], &[truth(0, 10.0, 0.0)]);
        assert_eq!(m.frames_guided, 1);
        assert!(close(m.turn_accuracy, 1.0));
    }

    #[test]
    fn report_serializes_nulls() {
        let r = evaluate(&[], &[truth(0, 10.0, 0.0)]).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["overall"]["frames_truth"], json!(1));
        assert_eq!(v["overall"]["turn_accuracy"], json!(0.0));
        assert_eq!(v["overall"]["yaw_mae_deg"], Value::Null);
        assert!(v["scenarios"].as_object().unwrap().is_empty());
    }

    #[test]
    fn read_jsonl_skips_blank_lines() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ok.jsonl");
        std::fs::write(&path, "{\"frame\": 0}\n\n  \r\n{\"frame\": 1}\r\n").unwrap();
        let values = read_jsonl(&path).unwrap();
        assert_eq!(values.len(), 2);
        assert_eq!(values[1]["frame"], json!(1));
    }

    #[test]
    fn read_jsonl_error_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad_truth.jsonl");
        std::fs::write(&path, "{\"frame\": 0}\n\n{\"frame\": \n").unwrap();
        let msg = read_jsonl(&path).unwrap_err().to_string();
        assert!(msg.contains("bad_truth.jsonl:3"), "{msg}");
    }

    #[test]
    fn read_jsonl_missing_file_names_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("absent.jsonl");
        let msg = read_jsonl(&path).unwrap_err().to_string();
        assert!(msg.contains("absent.jsonl"), "{msg}");
    }
}

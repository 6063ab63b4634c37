//! Reference-edge tracking and the confidence gate across video frames
//! (departures from the thesis, which judges every frame alone); the gate
//! is described at [`ConfidenceGate`].
//!
//! The single-frame rule picks the reference among a frame's candidate
//! edges; in one frame out of many, clutter, a label edge or a half-lit
//! beam wins, and the suggestion flips for that frame. Along a video the
//! vehicle's heading changes smoothly, so a frame whose reference jumps
//! away from a steady track, while one of its own candidates continues the
//! track, takes that candidate. Nothing is invented: a frame without such a
//! candidate keeps its own estimate (and a lasting change, such as the
//! vehicle rounding a corner to another side, becomes the new track after
//! two frames); a frame without structure stays "search".

use crate::params::Departure;
use crate::pipeline::{FrameAnalysis, Pipeline};
use crate::stages::confidence::Candidate;
use crate::stages::labels::{LabelBox, PlateText};
use opencv::core::Mat;
use std::collections::VecDeque;

/// What a video's frames go through, in order, after the per-frame
/// analysis: the reference track (departure `track-reference`), then the
/// confidence gate (departure `reference-confidence`).
#[derive(Debug)]
pub struct VideoFilter {
    tracker: Option<ReferenceTracker>,
    gate: Option<ConfidenceGate>,
    votes: Option<TextVote>,
}

impl VideoFilter {
    pub fn new(pipeline: &Pipeline) -> Self {
        let on = |d| pipeline.params().departures.on(d);
        VideoFilter {
            tracker: on(Departure::TrackReference).then(ReferenceTracker::new),
            gate: on(Departure::ReferenceConfidence).then(ConfidenceGate::new),
            votes: pipeline.params().labels.read_text.then(TextVote::default),
        }
    }

    /// Applies the filters to one frame's analysis (frames in order).
    /// `frame` is the decoded frame: a pipeline that defers reading
    /// ([`Pipeline::deferring_reading`]) has its plates read here.
    pub fn apply(&mut self, pipeline: &Pipeline, pts_ms: f64, a: &mut FrameAnalysis, frame: &Mat) {
        if let Some(t) = self.tracker.as_mut() {
            t.apply(pipeline, pts_ms, a);
        }
        if let Some(g) = self.gate.as_mut() {
            g.apply(pipeline, pts_ms, a);
        }
        if let Some(v) = self.votes.as_mut() {
            if pipeline.defers_reading() {
                let mut seconds = 0.0;
                {
                    let mut reader = plate_reader(frame, &mut seconds);
                    v.apply(a, Some(&mut reader));
                }
                a.timings.labels += seconds;
            } else {
                v.apply(a, None);
            }
        }
    }
}

/// Readings that must agree before a plate's text is given on video
/// (issue 21: vote over frames). One reading is a frame that read its
/// plates (carried frames repeat it); a single confident misreading
/// (`HV-997` for `HV-991`) is not enough.
pub const MIN_TEXT_VOTES: u32 = 2;

/// Least share of a plate's readings (with a text) that the given text
/// must have.
pub const TEXT_VOTE_SHARE: f64 = 2.0 / 3.0;

/// Frames a plate's track survives unseen.
pub const TEXT_TRACK_FRAMES: u64 = 15;

/// Least overlap (IoU) of a plate's box with its track's last box.
pub const TEXT_TRACK_IOU: f64 = 0.3;

/// Plate texts voted over frames: each plate is followed by the overlap
/// of its box from frame to frame; every frame that read its plates adds
/// each one's text as a vote; a plate shows the text most of its votes
/// agree on once it has [`MIN_TEXT_VOTES`], else none.
#[derive(Debug, Default)]
pub struct TextVote {
    tracks: Vec<PlateTrack>,
    frame: u64,
}

#[derive(Debug)]
struct PlateTrack {
    bbox: [i32; 4],
    last_frame: u64,
    /// text -> (votes, sum of confidences)
    votes: std::collections::BTreeMap<String, (u32, f64)>,
}

fn iou(a: [i32; 4], b: [i32; 4]) -> f64 {
    let ix = ((a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0])).max(0) as f64;
    let iy = ((a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1])).max(0) as f64;
    let inter = ix * iy;
    let union = (a[2] * a[3] + b[2] * b[3]) as f64 - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

impl PlateTrack {
    /// The text its votes agree on, with the mean confidence of its votes.
    fn decision(&self) -> Option<crate::stages::labels::PlateText> {
        let total: u32 = self.votes.values().map(|v| v.0).sum();
        let (text, (n, sum)) = self.votes.iter().max_by_key(|(_, v)| v.0)?;
        (*n >= MIN_TEXT_VOTES && *n as f64 >= TEXT_VOTE_SHARE * total as f64)
            .then(|| crate::stages::labels::PlateText::new(text, sum / *n as f64))
            .flatten()
    }
}

impl TextVote {
    /// Follows the frame's plates and gives each the text its track's
    /// votes agree on. With `read`, a plate on a frame that found its
    /// plates (not a carried one) is read by it, and voted, only while
    /// its track has no text yet: a plate resolved once is not read
    /// again. Without, the texts the frame's own reading gave are voted.
    pub fn apply(&mut self, a: &mut FrameAnalysis, mut read: Option<&mut PlateReader>) {
        self.frame += 1;
        let frame = self.frame;
        self.tracks
            .retain(|t| frame - t.last_frame <= TEXT_TRACK_FRAMES);
        let mut taken = vec![false; self.tracks.len()];
        for label in &mut a.labels {
            let b = label.bbox();
            let best = (0..self.tracks.len())
                .filter(|&i| !taken[i])
                .map(|i| (i, iou(self.tracks[i].bbox, b)))
                .filter(|(_, o)| *o >= TEXT_TRACK_IOU)
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .map(|(i, _)| i);
            let i = match best {
                Some(i) => i,
                None => {
                    self.tracks.push(PlateTrack {
                        bbox: b,
                        last_frame: frame,
                        votes: Default::default(),
                    });
                    taken.push(false);
                    self.tracks.len() - 1
                }
            };
            taken[i] = true;
            let track = &mut self.tracks[i];
            track.bbox = b;
            track.last_frame = frame;
            if let Some(read) = read.as_mut() {
                if !a.labels_carried && track.decision().is_none() {
                    label.text = read(label);
                }
            }
            if let (false, Some(t)) = (a.labels_carried, label.text) {
                let v = track
                    .votes
                    .entry(t.as_str().to_string())
                    .or_insert((0, 0.0));
                v.0 += 1;
                v.1 += t.confidence;
            }
            label.text = track.decision();
        }
    }
}

/// What reads a plate for [`TextVote::apply`]: its text, where sure.
pub type PlateReader<'a> = dyn FnMut(&LabelBox) -> Option<PlateText> + 'a;

/// Reads a plate on `frame` for [`TextVote::apply`]; a reading that fails
/// (an OpenCV error) gives no text, and the time goes to `seconds`.
pub fn plate_reader<'a>(
    frame: &'a Mat,
    seconds: &'a mut f64,
) -> impl FnMut(&LabelBox) -> Option<PlateText> + 'a {
    move |label| {
        let clock = std::time::Instant::now();
        let text = crate::stages::plate_text::read_plate(frame, label)
            .ok()
            .flatten();
        *seconds += clock.elapsed().as_secs_f64();
        text
    }
}

/// On video, a reference must earn trust: a new one (no edge followed
/// just before) guides at once only when it is sure (confidence at least
/// [`SURE`]); otherwise it must persist, at about the same heading, for
/// [`PERSIST_FRAMES`] frames, and the frames before say search. An edge
/// being followed goes on while its confidence stays above half of
/// --min-confidence (a weaker frame of the same edge: glare, a passing
/// fish) and is dropped when its support fades below that or another
/// edge takes its place; frames with no candidate at all say search but
/// do not end it before [`MEMORY_MS`].
#[derive(Debug, Default)]
pub struct ConfidenceGate {
    /// (pts_ms, psi_deg) of the last frame guided along the followed edge.
    followed: Option<(f64, f64)>,
    /// (pts_ms, psi_deg, frames) of a new reference not yet trusted.
    pending: Option<(f64, f64, usize)>,
    /// Frames whose guidance was held back.
    pub withheld: u64,
    /// Frames below --min-confidence that went on along the followed edge.
    pub held_on: u64,
}

/// A new reference at least this sure guides at once.
pub const SURE: f64 = 0.8;
/// A new reference less sure must be seen in this many frames in a row.
pub const PERSIST_FRAMES: usize = 3;
/// The fastest turn an ROV makes, deg/s: how far a followed edge's
/// heading may have moved since it was last seen.
pub const TURN_RATE_DEG_S: f64 = 30.0;
/// A followed edge goes on down to this share of --min-confidence.
pub const FOLLOW_SHARE: f64 = 0.5;

impl ConfidenceGate {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn apply(&mut self, pipeline: &Pipeline, pts_ms: f64, a: &mut FrameAnalysis) {
        let recent = |t: f64| pts_ms - t <= MEMORY_MS;
        let camera = a.camera;
        let psi_of = |c: &Candidate| camera.psi_deg(c.line.line());
        if let Some((t, psi)) = self.followed.filter(|(t, _)| recent(*t)) {
            // The heading may have moved on over frames without guidance.
            let reach = JUMP_DEG + TURN_RATE_DEG_S * (pts_ms - t).max(0.0) / 1000.0;
            let continues = |p: f64| {
                let apart = (p - psi).abs();
                apart <= reach || (apart - 90.0).abs() <= SIDE_SWITCH_DEG
            };
            if let Some(r) = a.rotation.as_ref().filter(|r| continues(r.psi_deg)) {
                self.followed = Some((pts_ms, r.psi_deg));
                return;
            }
            // Not guided by itself: the followed edge, weaker this frame. A
            // frame sure of another edge is left to the rules for a new one.
            let weaker = if a.rotation.is_some() {
                None
            } else {
                a.reference
                    .iter()
                    .chain(a.candidates.iter())
                    .filter(|c| continues(psi_of(c)))
                    .filter(|c| pipeline.sure_enough(c, FOLLOW_SHARE))
                    .max_by(|x, y| x.confidence.total_cmp(&y.confidence))
                    .copied()
            };
            if let Some(c) = weaker {
                self.held_on += 1;
                pipeline.guide_with_reference(a, c);
                self.followed = Some((pts_ms, psi_of(&c)));
                return;
            }
            // A frame with no candidate at all (a wave of snow, a blur)
            // says nothing against the edge: it stays followed until its
            // memory runs out.
            if a.reference.is_none() && a.candidates.is_empty() {
                return;
            }
        }
        self.followed = None;
        let (Some(r), Some(c)) = (a.rotation.as_ref(), a.reference) else {
            self.pending = None;
            return;
        };
        let psi = r.psi_deg;
        let frames = match self.pending {
            Some((t, p, n)) if recent(t) && (psi - p).abs() <= MATCH_DEG => n + 1,
            _ => 1,
        };
        if c.confidence >= SURE || frames >= PERSIST_FRAMES {
            self.pending = None;
            self.followed = Some((pts_ms, psi));
        } else {
            self.pending = Some((pts_ms, psi, frames));
            pipeline.withhold(a);
            self.withheld += 1;
        }
    }
}

/// A reference this far (degrees of psi) from the track's prediction is
/// a jump, not motion.
pub const JUMP_DEG: f64 = 8.0;
/// A candidate this close to the prediction continues the track.
pub const MATCH_DEG: f64 = 4.0;
/// A jump within this of 90 deg is a change of side, not an outlier.
pub const SIDE_SWITCH_DEG: f64 = 20.0;
/// Estimates older than this (ms) no longer predict.
pub const MEMORY_MS: f64 = 1000.0;

#[derive(Debug, Default)]
pub struct ReferenceTracker {
    /// (pts_ms, psi_deg) of the latest frames with a reference, oldest first.
    track: VecDeque<(f64, f64)>,
    /// Frames whose reference was taken from the track.
    pub switched: u64,
}

impl ReferenceTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// The psi expected at `pts_ms`: the last two estimates extrapolated,
    /// when they agree with each other and are recent.
    pub fn predict(&self, pts_ms: f64) -> Option<f64> {
        let n = self.track.len();
        if n < 2 {
            return None;
        }
        let (t1, a) = self.track[n - 2];
        let (t2, b) = self.track[n - 1];
        if pts_ms - t1 > MEMORY_MS || (b - a).abs() > JUMP_DEG {
            return None;
        }
        let slope = if t2 > t1 { (b - a) / (t2 - t1) } else { 0.0 };
        let step = (slope * (pts_ms - t2)).clamp(-JUMP_DEG, JUMP_DEG);
        Some(b + step)
    }

    /// Applies the track to one frame's analysis (frames in order) and
    /// records its reference. Returns whether the reference was changed.
    pub fn apply(&mut self, pipeline: &Pipeline, pts_ms: f64, a: &mut FrameAnalysis) -> bool {
        let mut switched = false;
        if let (Some(predicted), Some(r)) = (self.predict(pts_ms), a.rotation.as_ref()) {
            let jump = (r.psi_deg - predicted).abs();
            // About a right angle is the other side of the module coming
            // round a corner into view: the single-frame rule's choice of
            // the more frontal side stands.
            let other_side = (jump - 90.0).abs() <= SIDE_SWITCH_DEG;
            if jump > JUMP_DEG && !other_side {
                let camera = a.camera;
                let best = a
                    .candidates
                    .iter()
                    .filter(|c| (camera.psi_deg(c.line.line()) - predicted).abs() <= MATCH_DEG)
                    .max_by(|x, y| x.line.segment.length().total_cmp(&y.line.segment.length()))
                    .copied();
                if let Some(c) = best {
                    pipeline.guide_with_reference(a, c);
                    switched = true;
                    self.switched += 1;
                }
            }
        }
        if let Some(r) = &a.rotation {
            self.track.push_back((pts_ms, r.psi_deg));
            while self.track.len() > 2 {
                self.track.pop_front();
            }
        }
        switched
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::suggestion::Suggestion;

    fn tracker(points: &[(f64, f64)]) -> ReferenceTracker {
        ReferenceTracker {
            track: points.iter().copied().collect(),
            switched: 0,
        }
    }

    /// One plate at `x` read as `text` (or unread), carried or not.
    fn plate_frame(
        base: &FrameAnalysis,
        x: i32,
        text: Option<&str>,
        carried: bool,
    ) -> FrameAnalysis {
        let mut a = base.clone();
        a.labels = vec![crate::stages::labels::LabelBox {
            x,
            y: 50,
            w: 100,
            h: 30,
            ink: 0.1,
            text: text.and_then(|t| crate::stages::labels::PlateText::new(t, 0.9)),
            quad: None,
        }];
        a.labels_carried = carried;
        a
    }

    #[test]
    fn a_plate_text_is_given_once_two_readings_agree_and_a_misreading_is_outvoted() {
        let (_, base) = analysed(6.0);
        let mut vote = TextVote::default();
        let shown = |vote: &mut TextVote, x, text, carried| {
            let mut a = plate_frame(&base, x, text, carried);
            vote.apply(&mut a, None);
            a.labels[0].text.map(|t| t.as_str().to_string())
        };
        // One reading, then its carried frames: not yet.
        assert_eq!(shown(&mut vote, 100, Some("HV-997"), false), None);
        assert_eq!(shown(&mut vote, 102, Some("HV-997"), true), None);
        assert_eq!(shown(&mut vote, 104, Some("HV-997"), true), None);
        // Two readings of the true text outvote it (2 of 3 is not 2/3 of
        // the votes for the misreading).
        assert_eq!(shown(&mut vote, 106, Some("HV-991"), false), None);
        assert_eq!(
            shown(&mut vote, 108, Some("HV-991"), false).as_deref(),
            Some("HV-991")
        );
        // An unsure frame (no text) keeps what the votes say.
        assert_eq!(
            shown(&mut vote, 110, None, false).as_deref(),
            Some("HV-991")
        );
        // Another plate far away is another track.
        assert_eq!(shown(&mut vote, 500, Some("PV 01"), false), None);
    }

    #[test]
    fn a_plate_is_read_only_until_its_text_is_agreed_and_never_on_carried_frames() {
        let (_, base) = analysed(6.0);
        let mut vote = TextVote::default();
        let mut reads = 0;
        let mut step = |vote: &mut TextVote, x, carried| {
            let mut a = plate_frame(&base, x, None, carried);
            let mut reader = |_: &LabelBox| {
                reads += 1;
                PlateText::new("HV-07", 0.9)
            };
            vote.apply(&mut a, Some(&mut reader));
            a.labels[0].text.map(|t| t.as_str().to_string())
        };
        assert_eq!(step(&mut vote, 100, false), None);
        assert_eq!(step(&mut vote, 102, true).as_deref(), None);
        assert_eq!(step(&mut vote, 104, false).as_deref(), Some("HV-07"));
        // Agreed: the frames after show it without reading it again.
        for x in [106, 108, 110] {
            assert_eq!(step(&mut vote, x, false).as_deref(), Some("HV-07"));
        }
        assert_eq!(reads, 2);
    }

    #[test]
    fn predicts_by_extrapolating_a_steady_track() {
        let t = tracker(&[(0.0, 10.0), (100.0, 12.0)]);
        assert!((t.predict(200.0).unwrap() - 14.0).abs() < 1e-9);
        // The step is capped: a long gap does not run away.
        assert!((t.predict(900.0).unwrap() - 20.0).abs() < 1e-9);
    }

    /// A rendered frame at `psi` through the pipeline.
    fn analysed(psi: f64) -> (Pipeline, FrameAnalysis) {
        let spec = crate::scene::SceneSpec {
            width: 640,
            height: 360,
            psi_deg: psi,
            seed: 3,
            ..crate::scene::SceneSpec::default()
        };
        let (img, _) = crate::scene::render(&spec).unwrap();
        let pipeline = Pipeline::new(crate::params::Params::default());
        let a = pipeline.analyze(&img).unwrap();
        (pipeline, a)
    }

    #[test]
    fn a_jump_away_from_the_track_takes_the_candidate_that_continues_it() {
        let (pipeline, a) = analysed(6.0);
        let true_psi = a.rotation.unwrap().psi_deg;
        assert!((true_psi - 6.0).abs() < 1.0, "{true_psi}");
        // A frame whose single-frame rule picked a wrong line: the same
        // analysis with its reference rotated by 20 deg.
        let mut wrong = a.clone();
        let mut r = wrong.rotation.unwrap();
        r.psi_deg += 20.0;
        wrong.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(t.apply(&pipeline, 200.0, &mut wrong));
        assert!(wrong.reference_from_track);
        let fixed = wrong.rotation.unwrap().psi_deg;
        assert!((fixed - true_psi).abs() < 1e-9, "{fixed} vs {true_psi}");
        assert_eq!(wrong.suggestion, a.suggestion);
        assert_eq!(t.switched, 1);

        // About a right angle away is another side: left as it is.
        let mut other = a.clone();
        let mut r = other.rotation.unwrap();
        r.psi_deg -= 88.0;
        other.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(!t.apply(&pipeline, 200.0, &mut other));
        assert!(!other.reference_from_track);
        assert!((other.rotation.unwrap().psi_deg - (true_psi - 88.0)).abs() < 1e-9);

        // No candidate near the track: the frame keeps its own estimate,
        // and two such frames make the new track.
        let mut lone = a.clone();
        lone.candidates.clear();
        let mut r = lone.rotation.unwrap();
        r.psi_deg += 20.0;
        lone.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(!t.apply(&pipeline, 200.0, &mut lone.clone()));
        assert!(!t.apply(&pipeline, 300.0, &mut lone.clone()));
        assert!((t.predict(400.0).unwrap() - (true_psi + 20.0)).abs() < 1e-9);
    }

    #[test]
    fn no_prediction_from_a_jump_a_stale_track_or_one_point() {
        assert!(tracker(&[(0.0, 10.0), (100.0, 30.0)])
            .predict(200.0)
            .is_none());
        assert!(tracker(&[(0.0, 10.0), (100.0, 11.0)])
            .predict(1500.0)
            .is_none());
        assert!(tracker(&[(0.0, 10.0)]).predict(100.0).is_none());
        assert!(tracker(&[]).predict(100.0).is_none());
    }

    /// A frame of `a` whose reference has confidence `c`, guided or held
    /// back by the single-frame rule as the pipeline would.
    fn with_confidence(pipeline: &Pipeline, a: &FrameAnalysis, c: f64) -> FrameAnalysis {
        let mut f = a.clone();
        let mut r = f.reference.unwrap();
        r.confidence = c;
        for other in &mut f.candidates {
            other.confidence = c;
        }
        if pipeline.sure_enough(&r, 1.0) {
            pipeline.guide_with_reference(&mut f, r);
            f.reference_from_track = false;
        } else {
            f.reference = Some(r);
            pipeline.withhold(&mut f);
        }
        f
    }

    #[test]
    fn a_new_unsure_reference_must_persist_a_sure_one_guides_at_once() {
        let (pipeline, a) = analysed(6.0);
        let mut gate = ConfidenceGate::new();
        let mut frames: Vec<FrameAnalysis> = (0..4)
            .map(|_| with_confidence(&pipeline, &a, 0.6))
            .collect();
        for (i, f) in frames.iter_mut().enumerate() {
            gate.apply(&pipeline, 100.0 * i as f64, f);
        }
        let guided: Vec<bool> = frames.iter().map(|f| f.rotation.is_some()).collect();
        assert_eq!(guided, [false, false, true, true]);
        assert_eq!(frames[0].suggestion, Suggestion::Search);
        assert_eq!(gate.withheld, 2);

        let mut gate = ConfidenceGate::new();
        let mut sure = with_confidence(&pipeline, &a, 0.95);
        gate.apply(&pipeline, 0.0, &mut sure);
        assert!(sure.rotation.is_some());
        assert_eq!(gate.withheld, 0);
    }

    #[test]
    fn a_followed_edge_goes_on_while_weaker_and_is_dropped_when_support_fades() {
        let (pipeline, a) = analysed(6.0);
        let mut gate = ConfidenceGate::new();
        let mut first = with_confidence(&pipeline, &a, 0.95);
        gate.apply(&pipeline, 0.0, &mut first);
        // Below --min-confidence (0.5) but above half of it: goes on.
        let mut weaker = with_confidence(&pipeline, &a, 0.3);
        assert!(weaker.rotation.is_none());
        gate.apply(&pipeline, 100.0, &mut weaker);
        assert!(weaker.rotation.is_some());
        assert_eq!(weaker.suggestion, first.suggestion);
        assert_eq!(gate.held_on, 1);
        // Support faded: search, and the edge is no longer followed.
        let mut faded = with_confidence(&pipeline, &a, 0.1);
        gate.apply(&pipeline, 200.0, &mut faded);
        assert!(faded.rotation.is_none());
        let mut again = with_confidence(&pipeline, &a, 0.3);
        gate.apply(&pipeline, 300.0, &mut again);
        assert!(
            again.rotation.is_none(),
            "a weak edge does not start a track"
        );
    }

    #[test]
    fn a_frame_sure_of_its_own_reference_keeps_it_over_the_other_side() {
        let (pipeline, a) = analysed(6.0);
        let mut gate = ConfidenceGate::new();
        let mut first = with_confidence(&pipeline, &a, 0.95);
        gate.apply(&pipeline, 0.0, &mut first);
        let own = first.rotation.unwrap().psi_deg;
        // The next frame is sure of an edge 20 deg away (a fast turn) and
        // also holds a candidate about a right angle from the followed one.
        let mut next = with_confidence(&pipeline, &a, 0.95);
        let mut jumped = next.rotation.unwrap();
        jumped.psi_deg = own + 20.0;
        next.rotation = Some(jumped);
        let mut side = next.reference.unwrap();
        let mid = side.line.segment.midpoint();
        let theta = (0..1800)
            .map(|i| i as f64 * 0.1f64.to_radians())
            .min_by(|x, y| {
                let psi = |t: f64| {
                    let l = crate::geometry::Line::new(mid.x * t.cos() + mid.y * t.sin(), t);
                    (a.camera.psi_deg(&l) - (own - 90.0)).abs()
                };
                psi(*x).total_cmp(&psi(*y))
            })
            .unwrap();
        side.line.segment.line =
            crate::geometry::Line::new(mid.x * theta.cos() + mid.y * theta.sin(), theta);
        assert!((a.camera.psi_deg(side.line.line()) - (own - 90.0)).abs() < 1.0);
        next.candidates = vec![side];
        gate.apply(&pipeline, 100.0, &mut next);
        let kept = next.rotation.unwrap().psi_deg;
        assert!((kept - (own + 20.0)).abs() < 1e-9, "{kept} vs {own}");
    }
}

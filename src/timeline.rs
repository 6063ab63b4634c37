//! The run at a glance: `timeline.png` (yaw correction, lateral offset,
//! suggestion and label count against time, with gaps where the structure
//! was lost) and a self-contained `report.html`.

use crate::report::GuidanceLine;
use crate::stages::suggestion::Suggestion;
use anyhow::Result;
use base64::Engine;
use opencv::core::{Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// What the plot needs of one guidance line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimelinePoint {
    pub t_s: f64,
    pub yaw_correction_deg: Option<f64>,
    /// Metres when the camera height is known, else pixels.
    pub offset: Option<f64>,
    pub suggestion: Suggestion,
    pub labels: usize,
}

impl TimelinePoint {
    pub fn of(line: &GuidanceLine) -> Self {
        TimelinePoint {
            t_s: line.pts_ms / 1000.0,
            yaw_correction_deg: line.rotation.as_ref().map(|r| r.yaw_correction_deg),
            offset: line
                .translation
                .as_ref()
                .map(|t| t.offset_m.unwrap_or(t.offset_px)),
            suggestion: line.suggestion,
            labels: line.labels.len(),
        }
    }
}

/// The points of a run, at most `2 * limit` of them whatever its length:
/// when full, neighbours are merged pairwise (a pair with a lost frame
/// counts as lost, so gaps never vanish from the plot). Keeps `guide`'s
/// memory independent of the video's length.
pub struct Timeline {
    points: Vec<TimelinePoint>,
    limit: usize,
}

impl Timeline {
    pub fn new(limit: usize) -> Self {
        Timeline {
            points: Vec::new(),
            limit: limit.max(2),
        }
    }

    pub fn push(&mut self, p: TimelinePoint) {
        self.points.push(p);
        if self.points.len() >= 2 * self.limit {
            let merged = self
                .points
                .chunks(2)
                .map(|c| match c {
                    [a, b] => {
                        let both = |x: Option<f64>, y: Option<f64>| Some(0.5 * (x? + y?));
                        TimelinePoint {
                            t_s: a.t_s,
                            yaw_correction_deg: both(a.yaw_correction_deg, b.yaw_correction_deg),
                            offset: both(a.offset, b.offset),
                            suggestion: if b.suggestion == Suggestion::Search {
                                b.suggestion
                            } else {
                                a.suggestion
                            },
                            labels: a.labels.max(b.labels),
                        }
                    }
                    [a] => *a,
                    _ => unreachable!(),
                })
                .collect();
            self.points = merged;
        }
    }

    pub fn points(&self) -> &[TimelinePoint] {
        &self.points
    }
}

pub fn suggestion_colour(s: Suggestion) -> Scalar {
    // BGR
    match s {
        Suggestion::Search => Scalar::new(190.0, 190.0, 190.0, 0.0),
        Suggestion::Hold => Scalar::new(60.0, 170.0, 60.0, 0.0),
        Suggestion::RotateLeft => Scalar::new(200.0, 120.0, 30.0, 0.0),
        Suggestion::RotateRight => Scalar::new(30.0, 120.0, 220.0, 0.0),
        Suggestion::MoveLeft => Scalar::new(160.0, 60.0, 160.0, 0.0),
        Suggestion::MoveRight => Scalar::new(40.0, 190.0, 220.0, 0.0),
    }
}

const W: i32 = 1600;
const PANEL_H: i32 = 190;
const LEFT: i32 = 110;
const RIGHT: i32 = 30;
const TOP: i32 = 40;

fn text(img: &mut Mat, s: &str, at: Point, scale: f64, colour: Scalar) -> Result<()> {
    imgproc::put_text(
        img,
        s,
        at,
        imgproc::FONT_HERSHEY_SIMPLEX,
        scale,
        colour,
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(())
}

fn nice_step(range: f64, ticks: f64) -> f64 {
    let raw = (range / ticks).max(1e-9);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// The time axis: seconds to image columns over the plot width.
#[derive(Clone, Copy)]
struct TimeAxis {
    t0: f64,
    t1: f64,
}

impl TimeAxis {
    /// From the first to the last point; 0 to 1 s when that is no span.
    fn of(points: &[TimelinePoint]) -> Self {
        let (t0, t1) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.t_s), b.max(p.t_s))
            });
        let (t0, t1) = if t0.is_finite() && t1 > t0 {
            (t0, t1)
        } else {
            (0.0, 1.0)
        };
        TimeAxis { t0, t1 }
    }

    fn x_of(&self, t: f64) -> i32 {
        let plot_w = (W - LEFT - RIGHT) as f64;
        LEFT + ((t - self.t0) / (self.t1 - self.t0) * plot_w).round() as i32
    }
}

/// A value panel's vertical axis: `lo..hi` over the panel area `r`.
struct ValueAxis {
    r: Rect,
    lo: f64,
    hi: f64,
}

impl ValueAxis {
    /// Symmetric about zero (at least +-0.001) for the signed panels, from
    /// zero (to at least 1) for the label count; -1..1 without values.
    fn of(r: Rect, values: &[f64], signed: bool) -> Self {
        let (mut lo, mut hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        if !lo.is_finite() {
            (lo, hi) = (-1.0, 1.0);
        }
        if signed {
            let m = lo.abs().max(hi.abs()).max(1e-3);
            (lo, hi) = (-m, m);
        } else {
            lo = 0.0;
            hi = hi.max(1.0);
        }
        ValueAxis { r, lo, hi }
    }

    fn y_of(&self, v: f64) -> i32 {
        let r = self.r;
        r.y + r.height
            - 4
            - ((v - self.lo) / (self.hi - self.lo) * (r.height - 8) as f64).round() as i32
    }
}

fn panel_top(i: i32) -> i32 {
    TOP + i * PANEL_H
}

/// The area of panel `i` where its values are drawn.
fn panel_area(i: i32) -> Rect {
    Rect::new(LEFT, panel_top(i) + 10, W - LEFT - RIGHT, PANEL_H - 30)
}

/// Each frame's span of columns reaches halfway to its neighbours (half a
/// frame interval at the ends), so strips and gaps tile the axis.
fn frame_spans(points: &[TimelinePoint], axis: TimeAxis) -> Vec<(i32, i32)> {
    // Half the spacing of frames either side: gaps show as shaded spans.
    let half = if points.len() > 1 {
        0.5 * (axis.t1 - axis.t0) / (points.len() - 1) as f64
    } else {
        0.5
    };
    (0..points.len())
        .map(|i| {
            let t = points[i].t_s;
            let lo = if i > 0 {
                0.5 * (points[i - 1].t_s + t)
            } else {
                t - half
            };
            let hi = if i + 1 < points.len() {
                0.5 * (t + points[i + 1].t_s)
            } else {
                t + half
            };
            let (a, b) = (axis.x_of(lo), axis.x_of(hi));
            (a, b.max(a + 1))
        })
        .collect()
}

/// The four panels' frames and names, shaded grey where the structure was
/// lost.
fn draw_panels(
    img: &mut Mat,
    points: &[TimelinePoint],
    spans: &[(i32, i32)],
    offset_unit: &str,
) -> Result<()> {
    let (black, grey) = (Scalar::all(0.0), Scalar::all(225.0));
    let names = [
        "yaw correction (deg)".to_string(),
        format!("lateral offset ({offset_unit})"),
        "suggestion".to_string(),
        "labels".to_string(),
    ];
    for (i, name) in names.iter().enumerate() {
        let r = panel_area(i as i32);
        for (p, &(a, b)) in points.iter().zip(spans) {
            if p.yaw_correction_deg.is_some() {
                continue;
            }
            fill_span(img, r, (a, b), grey)?;
        }
        imgproc::rectangle(img, r, black, 1, imgproc::LINE_8, 0)?;
        text(img, name, Point::new(r.x + 6, r.y + 18), 0.5, black)?;
    }
    Ok(())
}

/// Ticks and their numbers left of a value panel, and the zero line when
/// zero is inside.
fn draw_value_ticks(img: &mut Mat, axis: &ValueAxis) -> Result<()> {
    let (black, r) = (Scalar::all(0.0), axis.r);
    let step = nice_step(axis.hi - axis.lo, 6.0);
    let mut tick = (axis.lo / step).ceil() * step;
    while tick <= axis.hi + 1e-9 {
        let y = axis.y_of(tick);
        let (a, b) = (Point::new(r.x - 5, y), Point::new(r.x, y));
        imgproc::line(img, a, b, black, 1, imgproc::LINE_8, 0)?;
        let label = format!("{:.3}", tick + 0.0);
        let label = label.trim_end_matches('0').trim_end_matches('.');
        text(img, label, Point::new(10, y + 5), 0.45, black)?;
        tick += step;
    }
    if axis.lo < 0.0 && axis.hi > 0.0 {
        let y = axis.y_of(0.0);
        let (a, b) = (Point::new(r.x, y), Point::new(r.x + r.width, y));
        imgproc::line(img, a, b, Scalar::all(160.0), 1, imgproc::LINE_8, 0)?;
    }
    Ok(())
}

/// What a value panel plots of a point (`None`: a break in the line).
type Series = fn(&TimelinePoint) -> Option<f64>;

/// A value panel: its axis, and a polyline broken wherever the value is
/// missing (a dot where a stretch starts).
fn draw_value_panel(
    img: &mut Mat,
    points: &[TimelinePoint],
    time: TimeAxis,
    panel: i32,
    value: Series,
) -> Result<()> {
    let values: Vec<f64> = points.iter().filter_map(value).collect();
    let axis = ValueAxis::of(panel_area(panel), &values, panel != 3);
    draw_value_ticks(img, &axis)?;
    let mut prev: Option<Point> = None;
    let colour = Scalar::new(160.0, 60.0, 20.0, 0.0);
    for p in points {
        match value(p) {
            Some(v) => {
                let q = Point::new(time.x_of(p.t_s), axis.y_of(v));
                match prev {
                    Some(a) => imgproc::line(img, a, q, colour, 2, imgproc::LINE_AA, 0)?,
                    None => {
                        imgproc::circle(img, q, 2, colour, imgproc::FILLED, imgproc::LINE_8, 0)?
                    }
                }
                prev = Some(q);
            }
            None => prev = None,
        }
    }
    Ok(())
}

/// The suggestion panel: one coloured strip per frame, and a legend.
fn draw_suggestions(img: &mut Mat, points: &[TimelinePoint], spans: &[(i32, i32)]) -> Result<()> {
    let r = Rect::new(LEFT, panel_top(2) + 30, W - LEFT - RIGHT, PANEL_H - 70);
    for (p, &(a, b)) in points.iter().zip(spans) {
        fill_span(img, r, (a, b), suggestion_colour(p.suggestion))?;
    }
    let mut lx = LEFT + 120;
    for s in Suggestion::ALL {
        imgproc::rectangle(
            img,
            Rect::new(lx, panel_top(2) + 14, 14, 12),
            suggestion_colour(s),
            imgproc::FILLED,
            imgproc::LINE_8,
            0,
        )?;
        let at = Point::new(lx + 18, panel_top(2) + 25);
        text(img, s.as_str(), at, 0.45, Scalar::all(0.0))?;
        lx += 30 + 9 * s.as_str().len() as i32;
    }
    Ok(())
}

/// The time axis under the panels: ticks, seconds and its name.
fn draw_time_axis(img: &mut Mat, time: TimeAxis, panels: i32) -> Result<()> {
    let black = Scalar::all(0.0);
    let y = TOP + panels * PANEL_H;
    let step = nice_step(time.t1 - time.t0, 10.0);
    let mut t = (time.t0 / step).ceil() * step;
    while t <= time.t1 + 1e-9 {
        let x = time.x_of(t);
        let (a, b) = (Point::new(x, y - 20), Point::new(x, y - 14));
        imgproc::line(img, a, b, black, 1, imgproc::LINE_8, 0)?;
        text(img, &format!("{t:.1}"), Point::new(x - 14, y), 0.45, black)?;
        t += step;
    }
    let at = Point::new(W / 2 - 30, y + 28);
    text(img, "time (s)", at, 0.5, black)
}

/// A plate read on the video: its text and the first and last time it
/// was shown, seconds (from the inventory).
pub type PlateSpan = (String, f64, f64);

/// At most this many plates get a bar in the labels panel (the rest are
/// in labels.json).
const MAX_PLATE_BARS: usize = 8;

/// The plates read, as bars over the time they were in view, each with
/// its text, in the labels panel's upper part.
fn draw_plate_spans(img: &mut Mat, time: TimeAxis, plates: &[PlateSpan]) -> Result<()> {
    let r = panel_area(3);
    let colour = Scalar::new(30.0, 120.0, 200.0, 0.0);
    let row_h = ((r.height - 30) / MAX_PLATE_BARS as i32).max(6);
    for (i, (name, t0, t1)) in plates.iter().take(MAX_PLATE_BARS).enumerate() {
        let y = r.y + 28 + i as i32 * row_h;
        let (a, b) = (time.x_of(*t0), time.x_of(*t1).max(time.x_of(*t0) + 2));
        imgproc::rectangle(
            img,
            Rect::new(a, y, b - a, (row_h / 2).max(3)),
            colour,
            imgproc::FILLED,
            imgproc::LINE_8,
            0,
        )?;
        // Beside the bar's end, or before its start where the end is at
        // the right edge, or over the bar.
        let mut base = 0;
        let w =
            imgproc::get_text_size(name, imgproc::FONT_HERSHEY_SIMPLEX, 0.4, 1, &mut base)?.width;
        let x = if b + 4 + w <= W {
            b + 4
        } else if a - 4 - w >= LEFT {
            a - 4 - w
        } else {
            a + 4
        };
        text(img, name, Point::new(x, y + row_h / 2), 0.4, colour)?;
    }
    Ok(())
}

/// Draws the timeline; `offset_unit` labels the offset panel ("m" or
/// "px"); `plates` are drawn as bars in the labels panel.
pub fn draw(points: &[TimelinePoint], offset_unit: &str, plates: &[PlateSpan]) -> Result<Mat> {
    let panels = 4;
    let h = TOP + panels * PANEL_H + 50;
    let mut img = Mat::new_rows_cols_with_default(h, W, opencv::core::CV_8UC3, Scalar::all(255.0))?;
    let time = TimeAxis::of(points);
    let title = "rovvision timeline (grey: structure lost)";
    text(&mut img, title, Point::new(LEFT, 26), 0.7, Scalar::all(0.0))?;
    let spans = frame_spans(points, time);
    draw_panels(&mut img, points, &spans, offset_unit)?;
    let series: [(i32, Series); 3] = [
        (0, |p| p.yaw_correction_deg),
        (1, |p| p.offset),
        (3, |p| Some(p.labels as f64)),
    ];
    for (panel, value) in series {
        draw_value_panel(&mut img, points, time, panel, value)?;
    }
    draw_suggestions(&mut img, points, &spans)?;
    draw_plate_spans(&mut img, time, plates)?;
    draw_time_axis(&mut img, time, panels)?;
    Ok(img)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A PNG as an inline `data:` URI, so the page needs nothing beside it.
pub fn data_uri(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

/// Shrinks a BGR image to `width` px wide for the keyframe strip.
pub fn thumbnail(bgr: &Mat, width: i32) -> Result<Mat> {
    let h = ((bgr.rows() as f64) * width as f64 / bgr.cols().max(1) as f64).round() as i32;
    let mut out = Mat::default();
    imgproc::resize(
        bgr,
        &mut out,
        Size::new(width, h.max(1)),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    Ok(out)
}

/// The video the report page plays, with the guidance as its subtitle
/// track.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReportVideo {
    /// The video's URL from the page's folder: a relative path
    /// ([`crate::subtitles::relative_video_src`]) or a `file://` URL.
    pub src: String,
    /// The WebVTT track's URL from the page's folder (`guidance.vtt`).
    pub track: String,
}

impl ReportVideo {
    /// `src` with the track `guidance.vtt` beside the page.
    pub fn new(src: impl Into<String>) -> Self {
        ReportVideo {
            src: src.into(),
            track: crate::subtitles::VTT_FILE.to_string(),
        }
    }
}

/// The report page: the summary's key figures, the timeline, a strip of
/// keyframes and one of the plates read (`(caption, png bytes)` each; no
/// plates section without plates), all inline.
pub fn html(
    title: &str,
    facts: &[(String, String)],
    timeline_png: &[u8],
    keyframes: &[(String, Vec<u8>)],
    plates: &[(String, Vec<u8>)],
) -> String {
    html_with_video(title, facts, timeline_png, keyframes, plates, None)
}

/// [`html`], and with `video` the footage under the title, played with the
/// guidance subtitles shown (the only things the page does not hold
/// inline: the video and its track are linked).
pub fn html_with_video(
    title: &str,
    facts: &[(String, String)],
    timeline_png: &[u8],
    keyframes: &[(String, Vec<u8>)],
    plates: &[(String, Vec<u8>)],
    video: Option<&ReportVideo>,
) -> String {
    let mut page = format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>\
body{{font-family:sans-serif;margin:24px;color:#222}} table{{border-collapse:collapse}}\
td,th{{border:1px solid #ccc;padding:3px 8px;text-align:left}} .strip{{display:flex;flex-wrap:wrap;gap:8px}}\
.strip figure{{margin:0}} .strip figcaption{{font-size:12px}} img{{max-width:100%}}</style></head><body>\n\
<h1>{t}</h1>\n",
        t = escape(title)
    );
    if let Some(v) = video {
        page += &format!(
            "<video controls preload=\"metadata\" style=\"max-width:100%\" src=\"{}\">\
<track kind=\"subtitles\" src=\"{}\" srclang=\"en\" label=\"guidance\" default>\
</video>\n",
            escape(&v.src),
            escape(&v.track)
        );
    }
    page += "<table>\n";
    for (k, v) in facts {
        page += &format!("<tr><th>{}</th><td>{}</td></tr>\n", escape(k), escape(v));
    }
    page += "</table>\n<h2>Timeline</h2>\n";
    page += &format!(
        "<img alt=\"timeline\" src=\"{}\">\n",
        data_uri(timeline_png)
    );
    page += "<h2>Keyframes</h2>\n<div class=\"strip\">\n";
    for (caption, png) in keyframes {
        page += &format!(
            "<figure><img alt=\"{c}\" src=\"{}\"><figcaption>{c}</figcaption></figure>\n",
            data_uri(png),
            c = escape(caption)
        );
    }
    page += "</div>\n";
    if !plates.is_empty() {
        page += "<h2>Plates read</h2>\n<div class=\"strip\">\n";
        for (caption, png) in plates {
            page += &format!(
                "<figure><img alt=\"{c}\" src=\"{}\"><figcaption>{c}</figcaption></figure>\n",
                data_uri(png),
                c = escape(caption)
            );
        }
        page += "</div>\n";
    }
    page += "</body></html>\n";
    page
}

/// Fills the columns `a..b` of the panel area `r` (at least one pixel).
fn fill_span(img: &mut Mat, r: Rect, (a, b): (i32, i32), colour: Scalar) -> Result<()> {
    let x = a.max(r.x);
    let width = (b - a).min(r.x + r.width - x).max(1);
    imgproc::rectangle(
        img,
        Rect::new(x, r.y, width, r.height),
        colour,
        imgproc::FILLED,
        imgproc::LINE_8,
        0,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(t: f64, yaw: Option<f64>, s: Suggestion) -> TimelinePoint {
        TimelinePoint {
            t_s: t,
            yaw_correction_deg: yaw,
            offset: yaw.map(|y| y / 10.0),
            suggestion: s,
            labels: 1,
        }
    }

    #[test]
    fn lost_structure_is_shaded_and_values_are_drawn() {
        let mut pts: Vec<TimelinePoint> = (0..50)
            .map(|i| {
                point(
                    i as f64 * 0.1,
                    Some(10.0 - i as f64 * 0.4),
                    Suggestion::RotateLeft,
                )
            })
            .collect();
        for p in &mut pts[20..30] {
            p.yaw_correction_deg = None;
            p.offset = None;
            p.suggestion = Suggestion::Search;
        }
        let img = draw(&pts, "m", &[]).unwrap();
        assert_eq!(img.cols(), W);
        // Inside the yaw panel, over the gap (t = 2.5 s): shaded grey.
        let x = LEFT + ((2.5 / 4.9) * (W - LEFT - RIGHT) as f64) as i32;
        let y = TOP + 10 + (PANEL_H - 30) / 2 + 30;
        let px = img.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
        assert_eq!((px[0], px[1], px[2]), (225, 225, 225));
        // Over a guided stretch the suggestion strip has its colour.
        let x = LEFT + 20;
        let y = TOP + 2 * PANEL_H + 60;
        let px = img.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
        assert_eq!((px[0], px[1], px[2]), (200, 120, 30));
    }

    #[test]
    fn a_plate_read_is_a_bar_over_the_time_it_was_in_view() {
        let pts: Vec<TimelinePoint> = (0..50)
            .map(|i| point(i as f64 * 0.1, Some(1.0), Suggestion::Hold))
            .collect();
        let bar_colour = |img: &Mat, t: f64| {
            let x = LEFT + ((t / 4.9) * (W - LEFT - RIGHT) as f64) as i32;
            let y = panel_area(3).y + 28 + 1;
            let px = img.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
            (px[0], px[1], px[2])
        };
        let with = draw(&pts, "px", &[("HV-07".into(), 1.0, 3.0)]).unwrap();
        assert_eq!(bar_colour(&with, 2.0), (30, 120, 200));
        assert_ne!(bar_colour(&with, 4.0), (30, 120, 200));
        let without = draw(&pts, "px", &[]).unwrap();
        assert_ne!(bar_colour(&without, 2.0), (30, 120, 200));
    }

    #[test]
    fn long_runs_are_merged_but_keep_their_gaps() {
        let mut t = Timeline::new(100);
        for i in 0..10_000 {
            let lost = (5000..5003).contains(&i);
            t.push(point(
                i as f64,
                (!lost).then_some(1.0),
                if lost {
                    Suggestion::Search
                } else {
                    Suggestion::Hold
                },
            ));
        }
        assert!(t.points().len() < 200);
        assert!(t.points().iter().any(|p| p.yaw_correction_deg.is_none()));
        assert!(t.points().windows(2).all(|w| w[0].t_s < w[1].t_s));
        assert_eq!(t.points()[0].t_s, 0.0);
    }

    #[test]
    fn report_is_self_contained_and_escaped() {
        let page = html(
            "dive <1>",
            &[("frames".into(), "12 & more".into())],
            b"\x89PNG",
            &[("frame 0".into(), b"\x89PNG".to_vec())],
            &[],
        );
        assert!(page.contains("dive &lt;1&gt;") && page.contains("12 &amp; more"));
        assert_eq!(page.matches("data:image/png;base64,").count(), 2);
        assert!(!page.contains("http://") && !page.contains("https://"));
        assert!(
            !page.contains("Plates read"),
            "a plates section without plates"
        );
    }

    #[test]
    fn the_video_is_embedded_with_the_guidance_track_only_when_given() {
        let page = html("dive", &[], b"\x89PNG", &[], &[]);
        assert!(!page.contains("<video") && !page.contains("<track"));
        let video = ReportVideo::new("../dive%201.mp4");
        let with = html_with_video("dive", &[], b"\x89PNG", &[], &[], Some(&video));
        assert!(with.contains(
            "<video controls preload=\"metadata\" style=\"max-width:100%\" src=\"../dive%201.mp4\">\
<track kind=\"subtitles\" src=\"guidance.vtt\" srclang=\"en\" label=\"guidance\" default></video>"
        ));
        // Near the top: after the title, before the figures.
        let at = |s: &str| with.find(s).unwrap();
        assert!(at("<h1>") < at("<video") && at("<video") < at("<table>"));
        assert_eq!(with.matches("<table>").count(), 1);
        // A src is an attribute value: quotes and ampersands escaped.
        let odd = ReportVideo::new("a\"b&c.mp4");
        let page = html_with_video("dive", &[], b"\x89PNG", &[], &[], Some(&odd));
        assert!(page.contains("src=\"a&quot;b&amp;c.mp4\""));
    }

    #[test]
    fn plates_read_are_shown_with_their_caption() {
        let page = html(
            "dive",
            &[],
            b"\x89PNG",
            &[],
            &[("HV 07: 1.0-2.0 s, 30 frames".into(), b"\x89PNG".to_vec())],
        );
        assert!(page.contains("<h2>Plates read</h2>"));
        assert!(page.contains("HV 07: 1.0-2.0 s, 30 frames"));
        assert_eq!(page.matches("data:image/png;base64,").count(), 2);
    }
}

//! The plates a video showed, by their text (issue 21): for each distinct
//! text read (`--read-text`), when it was first and last in view, on how
//! many frames, and its best sighting (the surest reading) with a crop.
//! `guide` writes it as `labels.json` and `labels/<text>.png`, so that a
//! log or a search over an archive can say "HV-07 seen from 00:03:12 to
//! 00:03:40".

use crate::output::{encode_png, write_atomic, OutputDir};
use crate::stages::labels::LabelBox;
use anyhow::Result;
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// The folder of the crops, inside the output folder.
pub const CROPS_DIR: &str = "labels";
/// The inventory's file name, inside the output folder.
pub const INVENTORY_FILE: &str = "labels.json";

/// One distinct plate text of a video.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlateEntry {
    pub text: String,
    /// The best reading's confidence.
    pub confidence: f64,
    pub first_frame: u64,
    pub first_ms: f64,
    pub last_frame: u64,
    pub last_ms: f64,
    /// Analysed frames on which the text was read (or carried).
    pub frames: u64,
    pub best_frame: u64,
    /// The plate's box on the best frame, `[x, y, w, h]`.
    pub best_bbox: [i32; 4],
    /// The crop of the best frame, relative to the output folder.
    pub crop: String,
}

/// The inventory being gathered, frame by frame in order.
#[derive(Default)]
pub struct Inventory {
    entries: BTreeMap<String, PlateEntry>,
    /// The best sighting's crop, PNG-encoded, by text.
    crops: BTreeMap<String, Vec<u8>>,
}

/// `v` to 3 decimals (docs/format.md's rounding of seconds and ratios).
fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The crop's file name for `text`: its characters, a space as `_`.
fn crop_name(text: &str) -> String {
    let safe: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{CROPS_DIR}/{safe}.png")
}

impl Inventory {
    /// Adds the plates of one analysed frame (`frame`: the decoded frame,
    /// in the pixels of `labels`).
    pub fn add(&mut self, frame: &Mat, index: u64, pts_ms: f64, labels: &[LabelBox]) -> Result<()> {
        for b in labels {
            let Some(t) = b.text else { continue };
            let text = t.as_str().to_string();
            let bbox = b.bbox();
            let entry = self
                .entries
                .entry(text.clone())
                .or_insert_with(|| PlateEntry {
                    text: text.clone(),
                    confidence: f64::NEG_INFINITY,
                    first_frame: index,
                    first_ms: round3(pts_ms),
                    last_frame: index,
                    last_ms: round3(pts_ms),
                    frames: 0,
                    best_frame: index,
                    best_bbox: bbox,
                    crop: crop_name(&text),
                });
            if entry.last_frame != index || entry.frames == 0 {
                entry.frames += 1;
            }
            entry.last_frame = index;
            entry.last_ms = round3(pts_ms);
            if t.confidence > entry.confidence {
                entry.confidence = round3(t.confidence);
                entry.best_frame = index;
                entry.best_bbox = bbox;
                let r = Rect::new(b.x, b.y, b.w, b.h) & Rect::new(0, 0, frame.cols(), frame.rows());
                if r.width > 0 && r.height > 0 {
                    let crop = Mat::roi(frame, r)?.try_clone()?;
                    self.crops.insert(text, encode_png(&crop)?);
                }
            }
        }
        Ok(())
    }

    /// The distinct plates, by text.
    pub fn entries(&self) -> Vec<&PlateEntry> {
        self.entries.values().collect()
    }

    /// Each plate's crop with a caption (text, span in seconds, frames)
    /// and its first and last time (s), for the report page and the
    /// timeline; the caption starts with the text.
    pub fn captioned_crops(&self) -> Vec<(String, Vec<u8>, f64, f64)> {
        self.entries
            .values()
            .filter_map(|e| {
                let png = self.crops.get(&e.text)?;
                let caption = format!(
                    "{}: {:.1}-{:.1} s, {} frames",
                    e.text,
                    e.first_ms / 1000.0,
                    e.last_ms / 1000.0,
                    e.frames
                );
                Some((
                    caption,
                    png.clone(),
                    e.first_ms / 1000.0,
                    e.last_ms / 1000.0,
                ))
            })
            .collect()
    }

    /// Writes `labels.json` (always, `[]` when nothing was read) and the
    /// crops, each file atomically.
    pub fn write(&self, out: &OutputDir) -> Result<()> {
        if !self.crops.is_empty() {
            std::fs::create_dir_all(out.path(CROPS_DIR))?;
        }
        for (text, png) in &self.crops {
            write_atomic(&out.path(&crop_name(text)), png)?;
        }
        let mut bytes = serde_json::to_vec_pretty(&self.entries())?;
        bytes.push(b'\n');
        write_atomic(&out.path(INVENTORY_FILE), &bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::labels::PlateText;
    use opencv::core::{Scalar, CV_8UC3};

    fn plate(x: i32, text: &str, confidence: f64) -> LabelBox {
        LabelBox {
            x,
            y: 40,
            w: 60,
            h: 20,
            ink: 0.1,
            text: PlateText::new(text, confidence),
            quad: None,
        }
    }

    #[test]
    fn each_text_is_listed_once_with_its_span_count_and_surest_sighting() {
        let frame = Mat::new_rows_cols_with_default(120, 200, CV_8UC3, Scalar::all(90.0)).unwrap();
        let mut inv = Inventory::default();
        let unread = LabelBox {
            text: None,
            ..plate(100, "X1", 0.9)
        };
        inv.add(&frame, 10, 400.0, &[plate(10, "HV-07", 0.85), unread])
            .unwrap();
        inv.add(
            &frame,
            11,
            440.0,
            &[plate(12, "HV-07", 0.95), plate(100, "PV 01", 0.9)],
        )
        .unwrap();
        inv.add(&frame, 14, 560.0, &[plate(15, "HV-07", 0.9)])
            .unwrap();
        let e = inv.entries();
        assert_eq!(e.len(), 2);
        let hv = e.iter().find(|e| e.text == "HV-07").unwrap();
        assert_eq!(
            (hv.first_frame, hv.last_frame, hv.frames, hv.best_frame),
            (10, 14, 3, 11)
        );
        assert_eq!(
            (hv.first_ms, hv.last_ms, hv.best_bbox),
            (400.0, 560.0, [12, 40, 60, 20])
        );
        assert_eq!(hv.crop, "labels/HV-07.png");
        let pv = e.iter().find(|e| e.text == "PV 01").unwrap();
        assert_eq!((pv.frames, pv.crop.as_str()), (1, "labels/PV_01.png"));
    }

    #[test]
    fn the_inventory_and_its_crops_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let out = OutputDir::prepare(dir.path()).unwrap();
        let frame = Mat::new_rows_cols_with_default(120, 200, CV_8UC3, Scalar::all(90.0)).unwrap();
        let mut inv = Inventory::default();
        inv.add(&frame, 3, 100.0, &[plate(10, "CV88", 0.9)])
            .unwrap();
        inv.write(&out).unwrap();
        let listed: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(INVENTORY_FILE)).unwrap())
                .unwrap();
        assert_eq!(listed[0]["text"], "CV88");
        assert!(dir.path().join("labels/CV88.png").is_file());
        let empty = tempfile::tempdir().unwrap();
        Inventory::default()
            .write(&OutputDir::prepare(empty.path()).unwrap())
            .unwrap();
        assert_eq!(
            std::fs::read_to_string(empty.path().join(INVENTORY_FILE)).unwrap(),
            "[]\n"
        );
    }
}

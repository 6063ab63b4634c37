//! The output directory of `guide`: streamed JSONL, atomic files.

use crate::error::output_error;
use crate::report::GuidanceLine;
use anyhow::{Context, Result};
use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub const GUIDANCE_FILE: &str = "guidance.jsonl";
pub const SUMMARY_FILE: &str = "summary.json";
pub const FRAMES_DIR: &str = "frames";

/// Writes `bytes` to a temporary name beside `path`, syncs, then renames:
/// readers see the old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(output_error(format!(
            "cannot write {}: {e}",
            path.display()
        )));
    }
    Ok(())
}

/// Encodes an 8-bit BGR image as PNG (fast compression).
pub fn encode_png(bgr: &Mat) -> Result<Vec<u8>> {
    let mut rgb = Mat::default();
    imgproc::cvt_color_def(bgr, &mut rgb, imgproc::COLOR_BGR2RGB)?;
    let rgb = if rgb.is_continuous() {
        rgb
    } else {
        rgb.try_clone()?
    };
    let bytes = rgb.data_bytes()?;
    let mut out = Vec::with_capacity(bytes.len() / 4);
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    image::ImageEncoder::write_image(
        encoder,
        bytes,
        rgb.cols() as u32,
        rgb.rows() as u32,
        image::ExtendedColorType::Rgb8,
    )
    .context("encoding PNG")?;
    Ok(out)
}

pub fn write_png(path: &Path, bgr: &Mat) -> Result<()> {
    write_atomic(path, &encode_png(bgr)?)
}

pub struct OutputDir {
    root: PathBuf,
}

impl OutputDir {
    /// Creates the directory, proves it writable and removes a summary left
    /// by an earlier run, so a crash now cannot leave an old "complete"
    /// summary beside new, partial results.
    pub fn prepare(root: &Path) -> Result<Self> {
        let shown = root.display();
        if root.exists() && !root.is_dir() {
            return Err(output_error(format!(
                "output path {shown} exists and is not a directory"
            )));
        }
        std::fs::create_dir_all(root.join(FRAMES_DIR))
            .map_err(|e| output_error(format!("cannot create output directory {shown}: {e}")))?;
        let probe = root.join(format!(".rovvision-probe-{}", std::process::id()));
        File::create(&probe)
            .map_err(|e| output_error(format!("output directory {shown} is not writable: {e}")))?;
        let _ = std::fs::remove_file(&probe);
        let summary = root.join(SUMMARY_FILE);
        if summary.exists() {
            std::fs::remove_file(&summary)
                .map_err(|e| output_error(format!("cannot replace {}: {e}", summary.display())))?;
        }
        Ok(OutputDir {
            root: root.to_path_buf(),
        })
    }

    /// The folder itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    pub fn frame_png(&self, frame: u64) -> PathBuf {
        self.root
            .join(FRAMES_DIR)
            .join(format!("frame_{frame:06}.png"))
    }

    pub fn guidance_writer(&self) -> Result<JsonlWriter> {
        JsonlWriter::create(&self.path(GUIDANCE_FILE))
    }
}

/// `guidance.jsonl`, one complete line per analysed frame, flushed as it goes.
pub struct JsonlWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl JsonlWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let f = File::create(path)
            .map_err(|e| output_error(format!("cannot create {}: {e}", path.display())))?;
        Ok(JsonlWriter {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    pub fn write(&mut self, line: &GuidanceLine) -> Result<()> {
        let mut buf = serde_json::to_vec(line)?;
        buf.push(b'\n');
        self.out
            .write_all(&buf)
            .and_then(|_| self.out.flush())
            .map_err(|e| output_error(format!("cannot write {}: {e}", self.path.display())))
    }

    pub fn finish(mut self) -> Result<()> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_all())
            .map_err(|e| output_error(format!("cannot write {}: {e}", self.path.display())))
    }
}

/// The reader of `guide --out -` closed its end of stdout: the run ends
/// quietly, as `frame | head` does.
#[derive(Debug)]
pub struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stdout was closed")
    }
}

impl std::error::Error for StdoutClosed {}

/// Where guidance lines go: `guidance.jsonl`, or stdout (`--out -`), a
/// line at a time, flushed as each frame is done.
pub enum GuidanceOut {
    File(JsonlWriter),
    Stdout(std::io::Stdout),
}

impl GuidanceOut {
    pub fn stdout() -> Self {
        GuidanceOut::Stdout(std::io::stdout())
    }

    /// Writes one line; on stdout a closed reader is [`StdoutClosed`].
    pub fn write(&mut self, line: &GuidanceLine) -> Result<()> {
        match self {
            GuidanceOut::File(w) => w.write(line),
            GuidanceOut::Stdout(out) => {
                let mut buf = serde_json::to_vec(line)?;
                buf.push(b'\n');
                let mut lock = out.lock();
                match lock.write_all(&buf).and_then(|_| lock.flush()) {
                    Ok(()) => Ok(()),
                    Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                        Err(anyhow::Error::new(StdoutClosed))
                    }
                    Err(e) => Err(output_error(format!("cannot write to stdout: {e}"))),
                }
            }
        }
    }

    pub fn finish(self) -> Result<()> {
        match self {
            GuidanceOut::File(w) => w.finish(),
            GuidanceOut::Stdout(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_file_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("rovvision-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("summary.json");
        write_atomic(&p, b"{\"a\":1}").unwrap();
        write_atomic(&p, b"{\"a\":2}").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{\"a\":2}");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains(".tmp-")
            })
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn prepare_rejects_a_file_and_removes_stale_summary() {
        let dir = std::env::temp_dir().join(format!("rovvision-prep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("plain");
        std::fs::write(&file, b"x").unwrap();
        let err = OutputDir::prepare(&file).err().unwrap();
        assert_eq!(crate::error::exit_code_of(&err), crate::error::exit::OUTPUT);
        let out = dir.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join(SUMMARY_FILE), b"{}").unwrap();
        OutputDir::prepare(&out).unwrap();
        assert!(!out.join(SUMMARY_FILE).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! Command-line definitions: every flag is defined once here and turned
//! into the library's `Params`.

use clap::{Args, Parser, Subcommand};
use rovvision::params::{CameraParams, Params};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "rovvision",
    version,
    about = "Visual guidance for ROV dive video: how to turn and sway to square up to a subsea module, and where its valve labels are.",
    long_about = "rovvision reads ROV dive video (or single images) and, for every frame, finds the \
subsea module's structure lines, estimates the vehicle's yaw error against the nearest \
top-surface edge, the sideways offset to that edge's midpoint, the vertical vanishing point and \
the valve label boxes, and suggests the next move (rotate first, then sway). \
Geometry and output follow SPEC.md; the method is Chen (NTNU 2018).\n\n\
Exit codes: 0 success, 1 internal error, 2 invalid usage or option value, 3 input missing, \
empty, unreadable or not a video/image, 4 output cannot be written, 5 output written but some \
frames could not be decoded or analysed (summary says \"complete\": false), 130/143 guide \
stopped by SIGINT/SIGTERM (frames before it written, summary says \"interrupted\": true)."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Analyse a video: writes guidance.jsonl, summary.json and annotated PNG keyframes.
    Guide(GuideArgs),
    /// Analyse one image: prints one guidance JSON object to stdout.
    Frame(FrameArgs),
    /// Render seeded clips (H.264) or stills of a subsea module with exact ground truth.
    Synth(SynthArgs),
    /// Score guidance against ground truth: turn, yaw, hold, sway, labels, false structure.
    Eval(EvalArgs),
    /// Closed-loop trial: a simulated vehicle follows the suggestions on rendered frames.
    Sim(SimArgs),
    /// Benchmark: decode-only frames/s against guide's, per-stage times, CPU per frame, peak memory.
    Bench(BenchArgs),
    /// Analyse many videos: one output folder each, resumable, shardable across array jobs.
    Batch(BatchArgs),
    /// Compare two guide output folders frame by frame (guidance and annotated images); exit 1 on a difference.
    Diff(DiffArgs),
}

#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 no difference beyond the tolerances, 1 a regression \
(listed; difference images written), 2 invalid usage, 3 a folder or file cannot be read."
)]
pub struct DiffArgs {
    /// The expected (golden) guide output folder, or its guidance.jsonl.
    pub expected: PathBuf,
    /// The folder of the run under test, or its guidance.jsonl.
    pub actual: PathBuf,
    /// Largest difference of psi and yaw correction, degrees.
    #[arg(long, default_value_t = 0.5)]
    pub angle_tol_deg: f64,
    /// Largest difference of the lateral offset, pixels.
    #[arg(long, default_value_t = 5.0)]
    pub px_tol: f64,
    /// Largest difference of the vanishing point, pixels.
    #[arg(long, default_value_t = 25.0)]
    pub vp_tol_px: f64,
    /// Label boxes match at this intersection over union or more.
    #[arg(long, default_value_t = 0.5)]
    pub label_iou: f64,
    /// Largest RMS difference of annotated PNGs (0-255 scale, all channels).
    #[arg(long, default_value_t = 3.0)]
    pub image_rms: f64,
    /// Where difference images go (default: ACTUAL/diff).
    #[arg(long, value_name = "DIR")]
    pub diff_dir: Option<PathBuf>,
    /// Differences listed at most.
    #[arg(long, default_value_t = 40)]
    pub max_lines: usize,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 every video done (or done before with the same options), \
1 some video failed or is partial (see batch.json), 2 invalid usage, 130/143 interrupted.\n\n\
Shards default from SLURM_ARRAY_TASK_ID (minus SLURM_ARRAY_TASK_MIN) and SLURM_ARRAY_TASK_COUNT, \
JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs) or AWS_BATCH_JOB_ARRAY_INDEX; with the last two \
give --shard-count."
)]
pub struct BatchArgs {
    /// Videos and directories (searched recursively for video file extensions).
    pub inputs: Vec<PathBuf>,
    /// Also read input paths from this file, one a line (# comments and blank lines skipped).
    #[arg(long, value_name = "LIST")]
    pub files_from: Option<PathBuf>,
    /// Output directory: one folder per video (<name>-<hash of path, size and options>) and batch.json.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Skip videos done before with the same options and redo partial ones (the default).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Redo every video, done or not.
    #[arg(long)]
    pub force: bool,
    /// Videos analysed at the same time (each gets cores / jobs workers unless --threads is given).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Take every N-th video of the sorted list from this index (0-based).
    #[arg(long, value_name = "I")]
    pub shard_index: Option<u64>,
    /// Number of shards the list is split into.
    #[arg(long, value_name = "N")]
    pub shard_count: Option<u64>,
    #[command(flatten)]
    pub run: GuideRunArgs,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Video to measure (H.264 as dive recorders write it).
    pub video: PathBuf,
    /// Frames per pass (0 = the whole video).
    #[arg(long, default_value_t = 0)]
    pub frames: u64,
    /// Also run the full-resolution pipeline on one thread (`--analysis-height 0 --threads 1`), for the speed-up.
    #[arg(long)]
    pub baseline: bool,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub workers: WorkerArgs,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

#[derive(Args, Debug)]
pub struct SimArgs {
    /// Number of seeded random starts (|psi| up to 35 deg, lateral up to 1.5 m, stand-off 2-3.5 m).
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Most steps per run; a run also ends when the suggestion is "hold".
    #[arg(long, default_value_t = 30)]
    pub steps: usize,
    /// Seed of the starts and scenes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rendered frame width, px.
    #[arg(long, default_value_t = 960)]
    pub width: u32,
    /// Rendered frame height, px.
    #[arg(long, default_value_t = 540)]
    pub height: u32,
    /// Also write every run as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also write every step's annotated frame here (run<R>_step<S>.png), to see why a run failed, and the rendered frame (run<R>_step<S>_frame.png), to rerun `frame` on it.
    #[arg(long, value_name = "DIR")]
    pub png_dir: Option<PathBuf>,
    /// No line per run on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A directory made by `synth`: analyse each <scenario>.mp4 there and score it against <scenario>.gt.jsonl.
    #[arg(long, conflicts_with_all = ["truth", "guidance"])]
    pub set: Option<PathBuf>,
    /// Ground-truth JSONL (SPEC section 6); pairs with the --guidance of the same position.
    #[arg(long)]
    pub truth: Vec<PathBuf>,
    /// guidance.jsonl of a `guide` run (or its output directory).
    #[arg(long)]
    pub guidance: Vec<PathBuf>,
    /// Also write the metrics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Analysis options for --set.
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Output directory: <scenario>.mp4 (or <scenario>/frame_NNNNNN.png) and <scenario>.gt.jsonl.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Scenarios to render (repeatable): rotation_sweep, lateral_sweep, corner_orbit, random_walk, label_closeup, open_water, or all.
    #[arg(long)]
    pub scenario: Vec<String>,
    /// Frames per scenario.
    #[arg(long, default_value_t = 60)]
    pub frames: usize,
    /// Seed: the same seed gives the same scenes, bit for bit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 1280)]
    /// Frame width, px (even).
    pub width: u32,
    /// Frame height, px (even).
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Camera horizontal field of view, degrees.
    #[arg(long, default_value_t = 60.0)]
    pub hfov_deg: f64,
    /// Camera tilt below the horizontal, degrees.
    #[arg(long, default_value_t = 45.0)]
    pub tilt_deg: f64,
    /// Frame rate of the clips.
    #[arg(long, default_value_t = 12.0)]
    pub fps: f64,
    /// Write PNG stills instead of H.264 clips.
    #[arg(long)]
    pub stills: bool,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct GuideArgs {
    /// Input video file (anything FFmpeg decodes: mp4, mkv, avi, mov, ...).
    pub video: PathBuf,
    /// Output directory (created if missing). Default: <video name>.rovvision in the current directory.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub run: GuideRunArgs,
}

/// Everything about a guide run but its input and output: shared by
/// `guide` and `batch`.
#[derive(Args, Debug, Clone)]
pub struct GuideRunArgs {
    /// Analyse every N-th frame (1 = every frame).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = at_least_one)]
    pub stride: u64,
    /// Skip frames before this time (seconds, decoder timestamps).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = non_negative)]
    pub start: Option<f64>,
    /// Stop after this time (seconds, decoder timestamps).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = non_negative)]
    pub end: Option<f64>,
    /// Write an annotated PNG of every N-th analysed frame, starting with the first (0 = none).
    #[arg(long, default_value_t = 25, value_name = "N")]
    pub png_every: u64,
    /// Also write the annotated video (annotated.mp4, MPEG-4 part 2).
    #[arg(long)]
    pub video_out: bool,
    /// No progress line on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub workers: WorkerArgs,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

impl std::ops::Deref for GuideArgs {
    type Target = GuideRunArgs;
    fn deref(&self) -> &GuideRunArgs {
        &self.run
    }
}

/// How many frames are analysed at once.
#[derive(Args, Debug, Clone)]
pub struct WorkerArgs {
    /// Analysis worker threads; frames are decoded on one more thread and results written in frame order, identical for any count. Default: the number of CPU cores.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=256), help_heading = "Performance")]
    pub threads: Option<u64>,
}

impl WorkerArgs {
    pub fn threads(&self) -> usize {
        self.threads
            .map_or_else(rovvision::runner::default_threads, |n| n as usize)
    }
}

#[derive(Args, Debug)]
pub struct FrameArgs {
    /// Input image (PNG, JPEG, TIFF, ...; 8 or 16 bit, grey, colour or with alpha).
    pub image: PathBuf,
    /// Also write the annotated image to this PNG file.
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// Indent the JSON output.
    #[arg(long)]
    pub pretty: bool,
    #[command(flatten)]
    pub analysis: AnalysisArgs,
}

fn at_least_one(s: &str) -> Result<u64, String> {
    match s.trim().parse::<i128>() {
        Ok(v) if (1..=u64::MAX as i128).contains(&v) => Ok(v as u64),
        Ok(_) => Err(format!("must be 1 or more, got {s}")),
        Err(_) => Err(format!("must be a whole number, 1 or more, got '{s}'")),
    }
}

fn non_negative(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be zero or more, got {s}"))
    }
}

/// Camera model and every thesis parameter, with the thesis defaults.
/// Pixel sizes are stated for a 720-pixel-high frame and scaled with the
/// frame height unless --no-scale is given.
#[derive(Args, Debug, Clone)]
pub struct AnalysisArgs {
    /// Camera horizontal field of view, degrees (0 < hfov < 180). Sets f = (w/2)/tan(hfov/2).
    #[arg(
        long,
        default_value_t = 60.0,
        allow_negative_numbers = true,
        help_heading = "Camera"
    )]
    pub hfov_deg: f64,
    /// Camera tilt below the horizontal, degrees (0 < tilt < 90).
    #[arg(
        long,
        default_value_t = 45.0,
        allow_negative_numbers = true,
        help_heading = "Camera"
    )]
    pub tilt_deg: f64,
    /// Camera height above the module's top surface, metres; adds translation.offset_m.
    #[arg(long, allow_negative_numbers = true, help_heading = "Camera")]
    pub camera_height_m: Option<f64>,

    /// A top-edge segment shorter than this fraction of the frame width cannot be the reference line.
    #[arg(long, default_value_t = 0.15, help_heading = "Guidance")]
    pub reference_min_length: f64,
    /// |yaw correction| below this many degrees is "hold".
    #[arg(long, default_value_t = 1.0, help_heading = "Guidance")]
    pub yaw_tolerance_deg: f64,
    /// |lateral target offset| below this fraction of the frame width is "hold".
    #[arg(long, default_value_t = 0.03, help_heading = "Guidance")]
    pub offset_tolerance: f64,
    /// Thesis step-1 sway before each turn, metres (half the vehicle width).
    #[arg(long, default_value_t = 0.85, help_heading = "Guidance")]
    pub maneuver_sway_m: f64,

    /// Run the thesis method alone, with SPEC's fixes but none of this tool's departures (README): for comparison.
    #[arg(long, help_heading = "Lines")]
    pub thesis_method: bool,
    /// Use pixel sizes as given instead of scaling them with the frame height.
    #[arg(long, help_heading = "Lines")]
    pub no_scale: bool,
    /// Analyse frames more than a quarter taller than this many rows downscaled to it (results are given in full-resolution pixels); 0 = native resolution, the full-resolution pipeline.
    #[arg(long, value_name = "ROWS", default_value_t = rovvision::params::DEFAULT_ANALYSIS_HEIGHT, help_heading = "Performance")]
    pub analysis_height: u32,
    /// Rows for the label stage alone (small text reads better with more; 0 = native). Default: as --analysis-height.
    #[arg(long, value_name = "ROWS", help_heading = "Performance")]
    pub label_height: Option<u32>,
    /// Interference mask threshold on (S-H)+(V-S).
    #[arg(long, default_value_t = 200.0, help_heading = "Lines")]
    pub mask_threshold: f64,
    /// Interference mask dilation (square), px at 720 px frame height (scaled with the frame).
    #[arg(long, default_value_t = 80.0, help_heading = "Lines")]
    pub mask_dilate_px: f64,
    /// Masked frame border, px at 720 px frame height.
    #[arg(long, default_value_t = 10.0, help_heading = "Lines")]
    pub border_px: f64,
    /// Gaussian blur of V-S before Canny, px at 720 px frame height (made odd).
    #[arg(long, default_value_t = 15.0, help_heading = "Lines")]
    pub blur_px: f64,
    /// Canny low threshold.
    #[arg(long, default_value_t = 3.0, help_heading = "Lines")]
    pub canny_low: f64,
    /// Canny high threshold.
    #[arg(long, default_value_t = 40.0, help_heading = "Lines")]
    pub canny_high: f64,
    /// Edges from V-S only, as the thesis (default: also from the grey image, for colour-cast water).
    #[arg(long, help_heading = "Lines")]
    pub no_grey_edges: bool,
    /// Edge chains spanning fewer px than this (at 720 px frame height) in x and y, and about as tall as wide, are dropped: rings of marine snow, speckle (short straight fragments of weak edges stay). 0 = keep all.
    #[arg(long, default_value_t = 15.0, allow_negative_numbers = true, value_parser = non_negative, help_heading = "Lines")]
    pub edge_min_extent_px: f64,
    /// Let thin ridge or groove lines (same surface on both sides: cables, cracks) and lines with under 2.5 grey levels between their sides be the reference edge, as the thesis does.
    #[arg(long, help_heading = "Lines")]
    pub allow_ridges: bool,
    /// Erase long thin yellow or white blobs (beams, pipes: at least a quarter of the frame width long, 8:1) with the labels, as the thesis's mask does (default: they stay, their edges are structure lines).
    #[arg(long, help_heading = "Lines")]
    pub mask_beams: bool,
    /// Video: judge every frame alone, as the thesis (default: a frame whose reference edge jumps away from the edge tracked over the last frames takes its own candidate that continues the track).
    #[arg(long, help_heading = "Guidance")]
    pub independent_frames: bool,
    /// Hough distance resolution, px.
    #[arg(long, default_value_t = 1.0, help_heading = "Lines")]
    pub hough_rho_px: f64,
    /// Hough angle resolution, degrees.
    #[arg(long, default_value_t = 1.0, help_heading = "Lines")]
    pub hough_theta_deg: f64,
    /// Hough accumulator threshold, votes at 720 px frame height (scaled like a length).
    #[arg(long, default_value_t = 60.0, help_heading = "Lines")]
    pub hough_votes: f64,
    /// At most this many Hough lines (strongest first) are merged.
    #[arg(long, default_value_t = 400, help_heading = "Lines")]
    pub hough_max_lines: usize,
    /// Duplicate lines: largest normal-angle difference, radians.
    #[arg(long, default_value_t = 0.25, help_heading = "Lines")]
    pub merge_theta_rad: f64,
    /// Duplicate lines: largest rho difference, px at 720 px frame height.
    #[arg(long, default_value_t = 40.0, help_heading = "Lines")]
    pub merge_rho_px: f64,
    /// Keep Hough's quantised lines instead of fitting them to their edge pixels (thesis behaviour).
    #[arg(long, help_heading = "Lines")]
    pub no_refine: bool,

    /// Label stage: closing ("shadow model") kernel, px at 720 px frame height.
    #[arg(long, default_value_t = 11.0, help_heading = "Labels")]
    pub label_close_px: f64,
    /// Label stage: Gaussian blur before Otsu, px at 720 px frame height (made odd).
    #[arg(long, default_value_t = 47.0, help_heading = "Labels")]
    pub label_blur_px: f64,
    /// Label stage: black-hat responses below this many grey levels are treated as sensor noise.
    #[arg(long, default_value_t = 12.0, help_heading = "Labels")]
    pub label_noise_floor: f64,
    /// Label stage: Weber contrast (closing - V) / closing, scaled to 0-255, that counts as text ink.
    #[arg(long, default_value_t = 35.0, help_heading = "Labels")]
    pub label_ink_level: f64,
    /// Label stage: text regions are where the blurred ink covers at least this fraction.
    #[arg(long, default_value_t = 0.06, help_heading = "Labels")]
    pub label_density: f64,
    /// Label stage: least fraction of ink pixels in a box.
    #[arg(long, default_value_t = 0.04, help_heading = "Labels")]
    pub label_min_ink: f64,
    /// Smallest label box, as a fraction of the frame area.
    #[arg(long, default_value_t = 0.001, help_heading = "Labels")]
    pub label_min_area: f64,
    /// Largest label box, as a fraction of the frame area.
    #[arg(long, default_value_t = 0.12, help_heading = "Labels")]
    pub label_max_area: f64,
    /// Smallest label box aspect (width / height); text lines are wide.
    #[arg(long, default_value_t = 1.2, help_heading = "Labels")]
    pub label_min_aspect: f64,
    /// Largest label box aspect (width / height).
    #[arg(long, default_value_t = 10.0, help_heading = "Labels")]
    pub label_max_aspect: f64,
    /// Overlay text is masked in bands this fraction of the height at the top and bottom.
    #[arg(long, default_value_t = 0.12, help_heading = "Labels")]
    pub overlay_band: f64,
}

impl AnalysisArgs {
    pub fn params(&self) -> Params {
        let p = Params {
            thesis_method: false,
            camera: CameraParams {
                hfov_deg: self.hfov_deg,
                tilt_deg: self.tilt_deg,
                camera_height_m: self.camera_height_m,
            },
            scale_with_frame: !self.no_scale,
            mask_threshold: self.mask_threshold,
            mask_dilate_px: self.mask_dilate_px,
            border_px: self.border_px,
            blur_px: self.blur_px,
            canny_low: self.canny_low,
            canny_high: self.canny_high,
            grey_edges: !self.no_grey_edges,
            edge_min_extent_px: self.edge_min_extent_px,
            reject_ridges: !self.allow_ridges,
            unmask_structure: !self.mask_beams,
            track_reference: !self.independent_frames,
            hough_rho_px: self.hough_rho_px,
            hough_theta_deg: self.hough_theta_deg,
            hough_votes: self.hough_votes,
            hough_max_lines: self.hough_max_lines,
            merge_theta_rad: self.merge_theta_rad,
            merge_rho_px: self.merge_rho_px,
            refine_lines: !self.no_refine,
            reference_min_length: self.reference_min_length,
            yaw_tolerance_deg: self.yaw_tolerance_deg,
            offset_tolerance: self.offset_tolerance,
            maneuver_sway_m: self.maneuver_sway_m,
            label_close_px: self.label_close_px,
            label_blur_px: self.label_blur_px,
            label_noise_floor: self.label_noise_floor,
            label_ink_level: self.label_ink_level,
            label_density: self.label_density,
            label_min_ink: self.label_min_ink,
            label_min_area: self.label_min_area,
            label_max_area: self.label_max_area,
            label_min_aspect: self.label_min_aspect,
            label_max_aspect: self.label_max_aspect,
            overlay_band: self.overlay_band,
            analysis_height: self.analysis_height,
            label_height: self.label_height,
        };
        if self.thesis_method {
            p.thesis()
        } else {
            p
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn defaults_match_the_library_defaults() {
        let cli = Cli::parse_from(["rovvision", "frame", "x.png"]);
        let Command::Frame(f) = cli.command else {
            panic!("not frame")
        };
        assert_eq!(f.analysis.params(), Params::default());
    }
}

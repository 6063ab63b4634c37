//! Command-line definitions: every flag is defined once here and turned
//! into the library's `Params`.

use clap::{Args, Parser, Subcommand};
use rovvision::params::{CameraParams, Departure, Departures, Params};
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
Geometry and output are described in docs/format.md; the method (Chen, NTNU 2018) and this tool's departures from it in docs/method.md.\n\n\
Exit codes: 0 success, 1 internal error, 2 invalid usage or option value, 3 input missing, \
empty, unreadable or not a video/image, 4 output cannot be written, 5 output written but some \
frames could not be decoded or analysed (summary says \"complete\": false), 130/143 guide \
on a file stopped by SIGINT/SIGTERM (frames before it written, summary says \"interrupted\": true; \
a live source ends with 0)."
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
    /// List the departures from the thesis method: the names `--without` takes, why each departs, the test that pins it.
    Departures(ListArgs),
    /// List every analysis parameter: option, default, unit, valid range, scaling with the frame, group, meaning.
    Params(ListArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to stdout, made from these command definitions.
    Completions(CompletionsArgs),
    /// Print the man page (roff) to stdout, or write one page per command into a folder (--dir).
    Man(ManArgs),
}

#[derive(Args, Debug)]
#[command(after_help = "Install, for example:\n  \
rovvision completions bash > /etc/bash_completion.d/rovvision\n  \
rovvision completions zsh > /usr/local/share/zsh/site-functions/_rovvision\n  \
rovvision completions fish > ~/.config/fish/completions/rovvision.fish")]
pub struct CompletionsArgs {
    /// The shell whose completion script to print.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(Args, Debug)]
#[command(after_help = "Install, for example:\n  \
rovvision man > /usr/local/share/man/man1/rovvision.1\n  \
rovvision man --dir /usr/local/share/man/man1   (rovvision.1, rovvision-guide.1, ...)")]
pub struct ManArgs {
    /// Instead of printing the top-level page (which lists the commands), write it as rovvision.1 and a page per command (rovvision-guide.1, rovvision-batch.1, ...) into DIR, created if missing; the paths written are printed.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ListArgs {
    /// Print a Markdown table (as docs/parameters.md and docs/method.md hold it).
    #[arg(long)]
    pub markdown: bool,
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
1 some video failed or is partial, in this run or skipped as such from an earlier one \
(see batch.json), 2 invalid usage, 130/143 interrupted.\n\n\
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
    /// Skip videos finished before with the same options and file size (the default): done, partial (exit 5) and failed ones alike, each listed with its earlier status; interrupted ones are redone.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Redo videos whose earlier run was partial (damaged: unreadable frames or a stream that ended early).
    #[arg(long, conflicts_with = "force")]
    pub retry_partial: bool,
    /// Redo videos whose earlier run failed (not a readable video, output not writable, internal error).
    #[arg(long, conflicts_with = "force")]
    pub retry_failed: bool,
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
    /// Ground-truth JSONL (docs/format.md section 7); pairs with the --guidance of the same position.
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
    /// Scenarios to render (repeatable): rotation_sweep, lateral_sweep, corner_orbit, random_walk, label_closeup, open_water, seabed (no module: a lit seabed with randomised sand, ripples, stones, debris, lamp, water and camera), top_closeup (low over the top plate, no edge in view), or all.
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
    #[arg(long, default_value_t = CameraParams::default().hfov_deg)]
    pub hfov_deg: f64,
    /// Camera tilt below the horizontal, degrees.
    #[arg(long, default_value_t = CameraParams::default().tilt_deg)]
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
#[command(
    after_help = "Live sources: a URL FFmpeg opens (udp://127.0.0.1:5600, tcp://HOST:PORT, \
rtsp://..., http(s)://...), an .sdp file for RTP, `-` for a stream on stdin (e.g. `ffmpeg ... -f mpegts - | \
rovvision guide - --out -`) or a V4L2 device (/dev/video0). A live source runs until it ends, --duration \
passes, it sends nothing for --stall-timeout seconds, or Ctrl-C; each ends the run cleanly (exit 0, the \
summary's \"ended_by\" says which). When the analysis falls behind a live source, the oldest waiting frames \
are dropped for the newest (summary: \"frames_dropped\"); frames of a file are never dropped."
)]
pub struct GuideArgs {
    /// Input: a video file (anything FFmpeg decodes: mp4, mkv, avi, mov, ...), or a live source: a URL, an .sdp file, `-` (stdin) or /dev/videoN (see below).
    pub video: PathBuf,
    /// Output directory (created if missing). Default: <video name>.rovvision in the current directory. `-`: each guidance line to stdout as soon as its frame is done, no files, the summary as one JSON line on stderr.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub live: LiveArgs,
    #[command(flatten)]
    pub run: GuideRunArgs,
}

/// How long a run may last and how long a live source may be silent.
#[derive(Args, Debug, Clone)]
pub struct LiveArgs {
    /// Stop after SECONDS: of wall-clock time on a live source, of video time from --start on a file.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = positive, conflicts_with = "end", help_heading = "Live sources")]
    pub duration: Option<f64>,
    /// A live source that sends no frame for SECONDS (also while waiting for it to start) ends the run, cleanly.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0, allow_negative_numbers = true, value_parser = positive, help_heading = "Live sources")]
    pub stall_timeout: f64,
    /// Analyse every frame of a live source even when the analysis is behind, holding the source back instead of dropping frames (for a pipe of a recorded file; a network stream may then lose packets).
    #[arg(long, help_heading = "Live sources")]
    pub no_drop: bool,
}

impl Default for LiveArgs {
    fn default() -> Self {
        LiveArgs {
            duration: None,
            stall_timeout: 10.0,
            no_drop: false,
        }
    }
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
    /// Also write each analysed frame's intermediate images (what each stage saw: analysed frame, overlay mask, line mask, edges) to DIR/frame_NNNNNN/, as the pipeline ran them.
    #[arg(long, value_name = "DIR")]
    pub debug_stages: Option<PathBuf>,
    /// No progress on stderr (by default a drawn bar on a terminal, else a plain line every 10 s; batch: a line per video), no closing line.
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

fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be more than zero, got {s}"))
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

/// Every analysis option: the declared parameters of `rovvision::params`
/// (one definition each: help, default, range and heading come from the
/// declaration) and the departure switches.
#[derive(Debug, Clone)]
pub struct AnalysisArgs {
    params: Params,
    camera_given: bool,
}

impl AnalysisArgs {
    /// The parameters the options give (not yet validated).
    /// `--read-text` without Tesseract's model is turned off, said once on
    /// stderr: the run goes on without reading (its summary's options say
    /// `read_text: false`).
    pub fn params(&self) -> Params {
        let mut params = self.params.clone();
        if params.labels.read_text {
            if let Some(why) = rovvision::stages::plate_text::unavailable() {
                static SAID: std::sync::Once = std::sync::Once::new();
                SAID.call_once(|| eprintln!("rovvision: warning: {why}; going on without reading"));
                params.labels.read_text = false;
            }
        }
        params
    }

    /// Whether the camera (`--hfov-deg` or `--tilt-deg`) was given on the
    /// command line rather than left at its default.
    pub fn camera_given(&self) -> bool {
        self.camera_given
    }
}

const THESIS_METHOD: &str = "thesis_method";
const WITHOUT: &str = "without";

impl clap::FromArgMatches for AnalysisArgs {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut params = Params::from_matches(m);
        if m.get_flag(THESIS_METHOD) {
            params.departures = Departures::none();
        }
        for name in m.get_many::<String>(WITHOUT).into_iter().flatten() {
            let d = Departures::by_name(name).expect("clap checked the name");
            params.departures = params.departures.without(d);
        }
        let given = |id: &str| m.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
        Ok(AnalysisArgs {
            params,
            camera_given: given("hfov_deg") || given("tilt_deg"),
        })
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(m)?;
        Ok(())
    }
}

impl Args for AnalysisArgs {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let names: Vec<&'static str> = Departure::ALL.iter().map(|d| d.name()).collect();
        cmd.args(Params::args())
            .arg(
                clap::Arg::new(THESIS_METHOD)
                    .long("thesis-method")
                    .action(clap::ArgAction::SetTrue)
                    .help("Run the thesis method alone (with the fixes of its listing's bugs), every departure off: for comparison")
                    .help_heading("Departures"),
            )
            .arg(
                clap::Arg::new(WITHOUT)
                    .long("without")
                    .value_name("DEPARTURE")
                    .action(clap::ArgAction::Append)
                    .value_delimiter(',')
                    .value_parser(clap::builder::PossibleValuesParser::new(names))
                    .hide_possible_values(true)
                    .help("Turn one departure from the thesis off (repeatable or comma-separated), to measure it alone; `rovvision departures` lists them")
                    .help_heading("Departures"),
            )
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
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

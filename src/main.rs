//! The `rovvision` binary: a thin front end over the library.

mod cli;
mod commands;

use clap::Parser;
use cli::{Cli, Command};
use rovvision::error::exit_code_of;

fn main() {
    rovvision::resources::retain_freed_buffers();
    // FFmpeg prints its own errors ("moov atom not found") to stderr; ours
    // say the same in one line. A user who sets the variable sees FFmpeg's.
    if std::env::var_os("OPENCV_FFMPEG_LOGLEVEL").is_none() {
        std::env::set_var("OPENCV_FFMPEG_LOGLEVEL", "-8");
    }
    limit_tesseract_threads();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => usage_exit(err),
    };
    let result = match &cli.command {
        Command::Guide(args) => {
            rovvision::interrupt::install();
            commands::guide(args)
        }
        Command::Frame(args) => commands::frame(args),
        Command::Synth(args) => commands::synth::synth(args),
        Command::Eval(args) => commands::eval::eval(args),
        Command::Sim(args) => commands::sim::sim(args),
        Command::Bench(args) => commands::bench::bench(args),
        Command::Diff(args) => commands::diff::diff(args),
        Command::Departures(args) => commands::departures(args),
        Command::Params(args) => commands::params(args),
        Command::Completions(args) => commands::shell::completions(args),
        Command::Man(args) => commands::shell::man(args),
        Command::Batch(args) => {
            rovvision::interrupt::install();
            commands::batch::batch(args)
        }
    };
    let code = match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("rovvision: error: {}", rovvision::error::one_line(&err));
            exit_code_of(&err)
        }
    };
    std::process::exit(code);
}

/// Tesseract (`--read-text`) runs OpenMP threads of its own for each
/// reading: beside the analysis workers they cost more than they give
/// (+45% wall with reading on a label-rich clip, +10% with one thread).
/// The OpenMP runtime reads `OMP_THREAD_LIMIT` once, when it is loaded
/// with the process, so setting it here is too late: a run that reads
/// plates starts itself again with it set (same pid, arguments and
/// descriptors). A limit the user set is kept.
fn limit_tesseract_threads() {
    const VAR: &str = "OMP_THREAD_LIMIT";
    if std::env::var_os(VAR).is_some() || !std::env::args_os().any(|a| a == "--read-text") {
        return;
    }
    use std::os::unix::process::CommandExt;
    let mut args = std::env::args_os();
    let argv0 = args.next().unwrap_or_default();
    let err = std::process::Command::new("/proc/self/exe")
        .arg0(argv0)
        .args(args)
        .env(VAR, "1")
        .exec();
    // Where the program cannot be started again it runs as it is, slower.
    eprintln!("rovvision: warning: cannot limit Tesseract's threads ({err}); reading may be slow");
}

/// Help and version go out as clap writes them; a usage error is one line
/// like every other error (README "Exit codes"), exit code 2.
fn usage_exit(err: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if !err.use_stderr() || err.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        err.exit();
    }
    eprintln!(
        "rovvision: error: {}",
        one_line_usage_error(&err.render().to_string())
    );
    std::process::exit(rovvision::error::exit::USAGE);
}

/// clap's message (`error: ...`, indented details and tips, then `Usage:`
/// and a pointer to --help) folded into one line.
fn one_line_usage_error(rendered: &str) -> String {
    let mut parts: Vec<&str> = rendered
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    if let Some(first) = parts.first_mut() {
        *first = first.strip_prefix("error:").unwrap_or(first).trim_start();
    }
    let mut line = parts.join(" ");
    line.push_str(" (see --help)");
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clap_errors_fold_into_one_line() {
        let rendered = "error: unexpected argument '-2' found\n\n  tip: to pass '-2' as a value, \
use '-- -2'\n\nUsage: rovvision guide [OPTIONS] <VIDEO>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line_usage_error(rendered),
            "unexpected argument '-2' found tip: to pass '-2' as a value, use '-- -2' (see --help)"
        );
        let missing = "error: the following required arguments were not provided:\n  <VIDEO>\n\n\
Usage: rovvision guide <VIDEO>\n";
        assert_eq!(
            one_line_usage_error(missing),
            "the following required arguments were not provided: <VIDEO> (see --help)"
        );
    }
}

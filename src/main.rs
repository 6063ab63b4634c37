//! The `rovvision` binary: a thin front end over the library.

mod cli;
mod commands;

use clap::Parser;
use cli::{Cli, Command};
use rovvision::error::exit_code_of;

fn main() {
    // FFmpeg prints its own errors ("moov atom not found") to stderr; ours
    // say the same in one line. A user who sets the variable sees FFmpeg's.
    if std::env::var_os("OPENCV_FFMPEG_LOGLEVEL").is_none() {
        std::env::set_var("OPENCV_FFMPEG_LOGLEVEL", "-8");
    }
    let cli = Cli::parse();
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
    };
    let code = match result {
        Ok(code) => code,
        Err(err) => {
            // One line: the chain of causes, outermost first.
            let msg = err
                .chain()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join(": ");
            eprintln!("rovvision: error: {}", msg.replace('\n', " "));
            exit_code_of(&err)
        }
    };
    std::process::exit(code);
}

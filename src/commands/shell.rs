//! `rovvision completions SHELL` and `rovvision man`: made from the clap
//! definitions of `cli.rs`, so they always list the options there are.

use super::print_stdout;
use crate::cli::{Cli, CompletionsArgs, ManArgs};
use anyhow::Result;
use clap::CommandFactory;
use rovvision::error::{exit, output_error};
use std::path::{Path, PathBuf};

const NAME: &str = "rovvision";

/// The completion script for the shell, on stdout.
pub fn completions(args: &CompletionsArgs) -> Result<i32> {
    let mut cmd = Cli::command();
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, NAME, &mut script);
    print_stdout(&String::from_utf8(script)?)?;
    Ok(exit::OK)
}

/// The top-level page on stdout, or with `--dir` a page per command there.
pub fn man(args: &ManArgs) -> Result<i32> {
    match &args.dir {
        None => {
            let mut page = Vec::new();
            clap_mangen::Man::new(Cli::command()).render(&mut page)?;
            print_stdout(&String::from_utf8(page)?)?;
        }
        Some(dir) => {
            let written = write_pages(dir)?;
            let list: String = written
                .iter()
                .map(|p| format!("{}\n", p.display()))
                .collect();
            print_stdout(&list)?;
        }
    }
    Ok(exit::OK)
}

/// `rovvision.1` and `rovvision-<command>.1` for every command (nested
/// ones too), into `dir`; the paths written, the top-level page first.
fn write_pages(dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| output_error(format!("cannot create {}: {e}", dir.display())))?;
    fn pages(cmd: clap::Command, dir: &Path, written: &mut Vec<PathBuf>) -> Result<()> {
        let man = clap_mangen::Man::new(cmd.clone());
        let path = dir.join(man.get_filename());
        let mut page = Vec::new();
        man.render(&mut page)?;
        rovvision::output::write_atomic(&path, &page)
            .map_err(|e| output_error(format!("cannot write {}: {e:#}", path.display())))?;
        written.push(path);
        for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
            pages(sub.clone(), dir, written)?;
        }
        Ok(())
    }
    // Built, the subcommands are named `rovvision-guide` and so on.
    let mut cmd = Cli::command().disable_help_subcommand(true);
    cmd.build();
    let mut written = Vec::new();
    pages(cmd, dir, &mut written)?;
    Ok(written)
}

//! Errors that reach the user, with the exit codes the README documents.

use std::fmt;

/// What went wrong, which decides the exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The input is missing, empty, unreadable or not a video/image.
    Input,
    /// The output cannot be created or written.
    Output,
    /// An option value is invalid.
    Usage,
}

impl ErrorKind {
    pub fn exit_code(self) -> i32 {
        match self {
            ErrorKind::Usage => exit::USAGE,
            ErrorKind::Input => exit::INPUT,
            ErrorKind::Output => exit::OUTPUT,
        }
    }
}

/// Exit codes (README "Exit codes").
pub mod exit {
    pub const OK: i32 = 0;
    pub const INTERNAL: i32 = 1;
    pub const USAGE: i32 = 2;
    pub const INPUT: i32 = 3;
    pub const OUTPUT: i32 = 4;
    /// Output written, but some frames could not be decoded or analysed.
    pub const PARTIAL: i32 = 5;
}

#[derive(Debug)]
pub struct UserError {
    pub kind: ErrorKind,
    pub message: String,
}

impl fmt::Display for UserError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for UserError {}

pub fn input_error(message: impl Into<String>) -> anyhow::Error {
    UserError {
        kind: ErrorKind::Input,
        message: message.into(),
    }
    .into()
}

pub fn output_error(message: impl Into<String>) -> anyhow::Error {
    UserError {
        kind: ErrorKind::Output,
        message: message.into(),
    }
    .into()
}

pub fn usage_error(message: impl Into<String>) -> anyhow::Error {
    UserError {
        kind: ErrorKind::Usage,
        message: message.into(),
    }
    .into()
}

/// Checks that `path` is a non-empty, openable file before a decoder sees
/// it, so the user gets a plain reason; `what` names the expected kind
/// ("video file", "image").
pub fn check_input_file(path: &std::path::Path, what: &str) -> anyhow::Result<()> {
    let shown = path.display();
    let meta =
        std::fs::metadata(path).map_err(|e| input_error(format!("cannot read {shown}: {e}")))?;
    if meta.is_dir() {
        let article = if what.starts_with(['a', 'e', 'i', 'o', 'u']) {
            "an"
        } else {
            "a"
        };
        return Err(input_error(format!(
            "{shown} is a directory, not {article} {what}"
        )));
    }
    if meta.len() == 0 {
        return Err(input_error(format!("{shown} is empty")));
    }
    std::fs::File::open(path).map_err(|e| input_error(format!("cannot open {shown}: {e}")))?;
    Ok(())
}

/// The chain of causes, outermost first, as one line.
pub fn one_line(err: &anyhow::Error) -> String {
    err.chain()
        .map(|e| e.to_string())
        .collect::<Vec<_>>()
        .join(": ")
        .replace('\n', " ")
}

/// The exit code for an error chain: the first [`UserError`] in it decides.
pub fn exit_code_of(err: &anyhow::Error) -> i32 {
    err.chain()
        .find_map(|e| e.downcast_ref::<UserError>())
        .map_or(exit::INTERNAL, |u| u.kind.exit_code())
}

//! `rovvision completions SHELL` and `rovvision man`: made from the clap
//! definitions, checked by the shells' and man's own readers where they
//! are installed.

mod common;

use common::*;
use std::io::Write;
use std::process::{Command, Stdio};

fn stdout_of(args: &[&str]) -> String {
    let o = run(args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    String::from_utf8(o.stdout).unwrap()
}

/// Whether a program can be started at all (`--version`).
fn installed(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

#[test]
fn bash_completion_parses_and_completes_commands_and_options() {
    let script = stdout_of(&["completions", "bash"]);
    assert!(script.contains("guide") && script.contains("--stride"));
    assert!(script.contains("--retry-partial"), "batch's options too");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("rovvision.bash");
    std::fs::write(&file, &script).unwrap();
    let o = Command::new("bash").arg("-n").arg(&file).output().unwrap();
    assert!(o.status.success(), "bash -n: {}", stderr(&o));
    // Sourced, it completes `rovvision guide --str` to --stride.
    let complete = format!(
        "source {}; COMP_WORDS=(rovvision guide --str); COMP_CWORD=2; \
         COMP_LINE='rovvision guide --str'; COMP_POINT=${{#COMP_LINE}}; \
         _rovvision rovvision --str guide; echo \"${{COMPREPLY[@]}}\"",
        file.display()
    );
    let o = Command::new("bash")
        .arg("-c")
        .arg(complete)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "--stride");
}

#[test]
fn zsh_and_fish_completions_name_the_commands() {
    let zsh = stdout_of(&["completions", "zsh"]);
    assert!(zsh.starts_with("#compdef rovvision"), "{}", &zsh[..40]);
    let fish = stdout_of(&["completions", "fish"]);
    for script in [&zsh, &fish] {
        assert!(script.contains("guide") && script.contains("batch"));
        assert!(script.contains("stride"));
    }
    for (shell, script) in [("zsh", &zsh), ("fish", &fish)] {
        if !installed(shell) {
            eprintln!("skipped: {shell} not installed, its script not parsed");
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("script");
        std::fs::write(&file, script).unwrap();
        let o = Command::new(shell).arg("-n").arg(&file).output().unwrap();
        assert!(o.status.success(), "{shell} -n: {}", stderr(&o));
    }
}

#[test]
fn an_unknown_shell_is_a_usage_error() {
    let o = run(&["completions", "tcsh"]);
    assert_fails(&o, 2, "invalid value 'tcsh'");
    let o = run(&["completions"]);
    assert_fails(&o, 2, "<SHELL>");
}

#[test]
fn man_page_is_roff_naming_every_command_and_renders() {
    let page = stdout_of(&["man"]);
    let header = page.lines().take(5).find(|l| l.starts_with(".TH "));
    assert_eq!(
        header.map(|h| h.split_whitespace().take(3).collect::<Vec<_>>()),
        Some(vec![".TH", "rovvision", "1"]),
        "{}",
        &page[..200]
    );
    for command in [
        "guide",
        "frame",
        "batch",
        "diff",
        "synth",
        "eval",
        "sim",
        "bench",
        "departures",
        "params",
        "completions",
        "man",
    ] {
        assert!(
            page.contains(&format!("rovvision\\-{command}(1)")),
            "{command} not listed"
        );
    }
    if !installed("man") {
        eprintln!("skipped: man not installed, the page not rendered");
        return;
    }
    let mut child = Command::new("man")
        .args(["-l", "-"])
        .env("MANPAGER", "cat")
        .env("MANWIDTH", "80")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(page.as_bytes())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "man -l -: {}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for section in ["NAME", "SYNOPSIS", "SUBCOMMANDS"] {
        assert!(text.contains(section), "{section} not rendered: {text}");
    }
    assert!(text.contains("rovvision-guide(1)"), "{text}");
    assert!(!text.contains(".TH"), "roff left as text: {text}");
}

#[test]
fn man_dir_writes_a_page_per_command() {
    let dir = tempfile::tempdir().unwrap();
    let pages = dir.path().join("man1");
    let listed = stdout_of(&["man", "--dir", pages.to_str().unwrap()]);
    let listed: Vec<&str> = listed.lines().collect();
    assert_eq!(listed[0], pages.join("rovvision.1").to_str().unwrap());
    for name in [
        "rovvision.1",
        "rovvision-guide.1",
        "rovvision-batch.1",
        "rovvision-man.1",
    ] {
        let path = pages.join(name);
        assert!(
            listed.contains(&path.to_str().unwrap()),
            "{name} not listed"
        );
        let page = std::fs::read_to_string(&path).unwrap();
        let stem = name.trim_end_matches(".1");
        assert!(
            page.lines()
                .any(|l| l.starts_with(&format!(".TH {stem} 1"))),
            "{name}"
        );
    }
    let guide = std::fs::read_to_string(pages.join("rovvision-guide.1")).unwrap();
    assert!(
        guide.contains("\\-\\-stride"),
        "guide's options on its page"
    );
    assert_eq!(
        std::fs::read_dir(&pages).unwrap().count(),
        listed.len(),
        "exactly the pages listed"
    );
    // A file where the folder should be: exit 4, one line.
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let o = run(&["man", "--dir", file.to_str().unwrap()]);
    assert_fails(&o, 4, "cannot create");
}

//! `rovvision batch`: work list, shards, resume after a kill, a corrupt
//! file among good ones, and the batch summary.

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn batch_json(out: &Path, name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join(name)).unwrap()).unwrap()
}

fn statuses(doc: &Value) -> Vec<(String, String)> {
    doc["videos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            (
                v["video"].as_str().unwrap().to_string(),
                v["status"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Copies of the fixture in `dirs`, all named dive.mp4 (names collide).
fn copies(root: &Path, dirs: &[&str]) -> Vec<PathBuf> {
    dirs.iter()
        .map(|d| {
            let p = root.join(d).join("dive.mp4");
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::copy(fixture("module_sweep.mp4"), &p).unwrap();
            p
        })
        .collect()
}

#[test]
fn corrupt_file_in_the_middle_fails_alone_and_rerun_skips_the_done() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("in");
    copies(&root, &["a", "c"]);
    std::fs::create_dir_all(root.join("b")).unwrap();
    std::fs::write(root.join("b").join("dive.mp4"), b"not a video at all").unwrap();
    std::fs::write(
        root.join("b").join("notes.txt"),
        b"not listed: no video extension",
    )
    .unwrap();
    let out = dir.path().join("out");
    let args = [
        "batch",
        root.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let quick = ["--end", "0.5", "--png-every", "0", "-q"];
    // Two videos at a time: the summary is still in list order.
    let o = Command::new(bin())
        .args(args)
        .args(quick)
        .args(["--jobs", "2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let doc = batch_json(&out, "batch.json");
    let s = statuses(&doc);
    let names: Vec<&str> = s.iter().map(|(v, _)| v.as_str()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert!(names[0].ends_with("a/dive.mp4") && names[1].ends_with("b/dive.mp4"));
    assert_eq!(
        s.iter().map(|(_, st)| st.as_str()).collect::<Vec<_>>(),
        ["done", "failed", "done"]
    );
    let bad = &doc["videos"][1];
    assert_eq!(bad["exit_code"], 3);
    assert!(bad["error"]
        .as_str()
        .unwrap()
        .contains("not a readable video"));
    assert_eq!(doc["videos"][0]["frames_analysed"], 7);
    // Equal file names never share a folder.
    assert_ne!(doc["videos"][0]["folder"], doc["videos"][2]["folder"]);
    assert_eq!(doc["all_done"], false);

    let o = Command::new(bin()).args(args).args(quick).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let s = statuses(&batch_json(&out, "batch.json"));
    assert_eq!(s[0].1, "skipped");
    assert_eq!(s[2].1, "skipped");
    // The output inside the searched directory is not searched, even
    // with annotated videos in it.
    let inner = root.join("results");
    let batch_into_inner = || {
        Command::new(bin())
            .args([
                "batch",
                root.to_str().unwrap(),
                "--out",
                inner.to_str().unwrap(),
            ])
            .args(quick)
            .arg("--video-out")
            .output()
            .unwrap()
    };
    let o = batch_into_inner();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let o = batch_into_inner();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        statuses(&batch_json(&inner, "batch.json")).len(),
        3,
        "outputs not listed"
    );
    // Other options: another folder, so nothing is skipped.
    let o = Command::new(bin())
        .args(args)
        .args(["--end", "0.3", "--png-every", "0", "-q"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let s = statuses(&batch_json(&out, "batch.json"));
    assert_eq!(s[0].1, "done");
    // --force redoes what is done.
    let o = Command::new(bin())
        .args(args)
        .args(quick)
        .arg("--force")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(statuses(&batch_json(&out, "batch.json"))[0].1, "done");
}

#[test]
fn shards_partition_the_sorted_list_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("in");
    copies(&root, &["d1", "d2", "d3", "d4", "d5"]);
    let list = dir.path().join("list.txt");
    std::fs::write(
        &list,
        ["d5", "d3", "d1", "d4", "d2"]
            .iter()
            .map(|d| format!("{}\n", root.join(d).join("dive.mp4").display()))
            .collect::<String>()
            + "# a comment\n\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut all = Vec::new();
    for i in 0..3 {
        let index = i.to_string();
        let o = Command::new(bin())
            .args(["batch", "--files-from", list.to_str().unwrap(), "--out"])
            .arg(&out)
            .args(["--shard-index", &index, "--shard-count", "3"])
            .args(["--end", "0.2", "--png-every", "0", "-q"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let doc = batch_json(&out, &format!("batch.shard-{i}-of-3.json"));
        let mine: Vec<String> = statuses(&doc).into_iter().map(|(v, _)| v).collect();
        assert_eq!(mine.len(), if i < 2 { 2 } else { 1 }, "{mine:?}");
        all.extend(mine);
    }
    let mut expected: Vec<String> = ["d1", "d2", "d3", "d4", "d5"]
        .iter()
        .map(|d| root.join(d).join("dive.mp4").display().to_string())
        .collect();
    expected.sort();
    let mut got = all.clone();
    got.sort();
    assert_eq!(got, expected, "every video exactly once");

    // The same shard from a Slurm array task's variables.
    let o = Command::new(bin())
        .args(["batch", "--files-from", list.to_str().unwrap(), "--out"])
        .arg(dir.path().join("slurm"))
        .args(["--end", "0.2", "--png-every", "0", "-q"])
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let doc = batch_json(&dir.path().join("slurm"), "batch.shard-1-of-3.json");
    let from_env: Vec<String> = statuses(&doc).into_iter().map(|(v, _)| v).collect();
    let from_options: Vec<String> = statuses(&batch_json(&out, "batch.shard-1-of-3.json"))
        .into_iter()
        .map(|(v, _)| v)
        .collect();
    assert_eq!(from_env, from_options);

    // An index from a Kubernetes Indexed Job needs a count.
    let o = Command::new(bin())
        .args(["batch", "--files-from", list.to_str().unwrap(), "--out"])
        .arg(dir.path().join("k8s"))
        .env("JOB_COMPLETION_INDEX", "1")
        .output()
        .unwrap();
    assert_fails(&o, 2, "--shard-count");
}

#[test]
fn resume_after_kill_redoes_only_the_unfinished_video() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("in");
    std::fs::create_dir_all(&root).unwrap();
    std::fs::copy(fixture("module_sweep.mp4"), root.join("a_short.mp4")).unwrap();
    looped_fixture(&root.join("b_long.mp4"), 10);
    let out = dir.path().join("out");
    let mut child = Command::new(bin())
        .args([
            "batch",
            root.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--png-every", "0", "-q", "--jobs", "1"])
        .spawn()
        .unwrap();
    let started = Instant::now();
    let folder_of = |prefix: &str| -> Option<PathBuf> {
        std::fs::read_dir(&out)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix))
    };
    // Kill -9 once the short one is done and the long one has started.
    loop {
        let long_started = folder_of("b_long-").is_some_and(|d| {
            std::fs::read_to_string(d.join("guidance.jsonl")).is_ok_and(|t| t.lines().count() > 3)
        });
        if long_started {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(120), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let short = folder_of("a_short-").unwrap();
    let long = folder_of("b_long-").unwrap();
    assert!(short.join("done.json").exists());
    assert!(!long.join("done.json").exists(), "a killed run is not done");
    assert!(
        !long.join("summary.json").exists(),
        "no summary that looks complete"
    );
    assert!(!out.join("batch.json").exists());

    let o = Command::new(bin())
        .args([
            "batch",
            root.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--png-every", "0", "-q"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let doc = batch_json(&out, "batch.json");
    let s = statuses(&doc);
    assert_eq!(s[0].1, "skipped");
    assert_eq!(s[1].1, "done");
    assert_eq!(doc["videos"][1]["frames_analysed"], 480);
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(long.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true);
}

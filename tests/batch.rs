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
        assert_eq!(stderr(&o), "", "-q: no progress, no table");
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

/// The fixture remuxed with its index in front (faststart) and cut at
/// half: it opens and decodes up to the cut, so its run is partial (exit
/// 5: the stream ends well before the frame count its container reports).
fn truncated_fixture(path: &Path) {
    let whole = path.with_extension("whole.mp4");
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-y", "-i"])
        .arg(fixture("module_sweep.mp4"))
        .args(["-c", "copy", "-movflags", "+faststart"])
        .arg(&whole)
        .output()
        .expect("ffmpeg runs (scripts/setup.sh installs it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&whole).unwrap();
    std::fs::write(path, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::remove_file(whole).unwrap();
}

#[test]
fn resume_keeps_partial_and_failed_results_until_retried() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("in");
    copies(&root, &["a", "b", "d"]);
    std::fs::create_dir_all(root.join("c")).unwrap();
    let cut = root.join("c").join("cut.mp4");
    truncated_fixture(&cut);
    let out = dir.path().join("out");
    let batch = |extra: &[&str]| {
        let started = Instant::now();
        let o = Command::new(bin())
            .args(["batch", root.to_str().unwrap(), "--out"])
            .arg(&out)
            .args(["--png-every", "0", "-q", "--jobs", "2"])
            .args(extra)
            .output()
            .unwrap();
        (o, started.elapsed())
    };
    let (o, first) = batch(&[]);
    assert_eq!(o.status.code(), Some(1), "partial counts: {}", stderr(&o));
    let doc = batch_json(&out, "batch.json");
    let st = |doc: &Value| -> Vec<String> { statuses(doc).into_iter().map(|(_, s)| s).collect() };
    assert_eq!(st(&doc), ["done", "done", "partial", "done"]);
    let cut_entry = doc["videos"][2].clone();
    assert_eq!(cut_entry["exit_code"], 5);
    let frames = cut_entry["frames_analysed"].as_u64().unwrap();
    assert!((10..48).contains(&frames), "{frames}");
    let cut_dir = out.join(cut_entry["folder"].as_str().unwrap());
    let marker: Value =
        serde_json::from_str(&std::fs::read_to_string(cut_dir.join("done.json")).unwrap()).unwrap();
    assert_eq!(
        (&marker["status"], &marker["exit_code"]),
        (&"partial".into(), &5.into())
    );
    let mtime = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let (summary, guidance) = (cut_dir.join("summary.json"), cut_dir.join("guidance.jsonl"));
    let before = (mtime(&summary), mtime(&guidance));

    // Resumed: nothing is analysed again, the partial one is listed as
    // such, with its earlier counts and reason, and still fails the batch.
    let (o, second) = batch(&[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let doc = batch_json(&out, "batch.json");
    assert_eq!(
        st(&doc),
        ["skipped", "skipped", "skipped_partial", "skipped"]
    );
    assert_eq!(doc["all_done"], false);
    let again = &doc["videos"][2];
    assert_eq!(again["exit_code"], 5);
    assert_eq!(again["frames_analysed"], frames);
    assert!(
        again["error"]
            .as_str()
            .unwrap()
            .contains("stream ended after"),
        "{again}"
    );
    assert_eq!((mtime(&summary), mtime(&guidance)), before, "not rewritten");
    eprintln!(
        "first run {:.2} s, resumed run {:.2} s",
        first.as_secs_f64(),
        second.as_secs_f64()
    );

    // --retry-partial redoes just it.
    let (o, _) = batch(&["--retry-partial"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let doc = batch_json(&out, "batch.json");
    assert_eq!(st(&doc), ["skipped", "skipped", "partial", "skipped"]);
    assert_eq!(doc["videos"][2]["frames_analysed"], frames);
    assert_ne!(mtime(&summary), before.0, "rewritten");

    // A failed video (not a video at all) is kept too, until retried;
    // the retry flags are not --force's.
    std::fs::write(root.join("a").join("bad.mp4"), b"not a video").unwrap();
    let (o, _) = batch(&[]);
    assert_eq!(o.status.code(), Some(1));
    let doc = batch_json(&out, "batch.json");
    assert_eq!(
        st(&doc),
        ["failed", "skipped", "skipped", "skipped_partial", "skipped"]
    );
    let (o, _) = batch(&[]);
    assert_eq!(o.status.code(), Some(1));
    let doc = batch_json(&out, "batch.json");
    assert_eq!(doc["videos"][0]["status"], "skipped_failed");
    assert_eq!(doc["videos"][0]["exit_code"], 3);
    assert!(doc["videos"][0]["error"]
        .as_str()
        .unwrap()
        .contains("not a readable video"));
    let (o, _) = batch(&["--retry-failed"]);
    assert_eq!(o.status.code(), Some(1));
    let doc = batch_json(&out, "batch.json");
    assert_eq!(
        st(&doc),
        ["failed", "skipped", "skipped", "skipped_partial", "skipped"]
    );
    let (o, _) = batch(&["--retry-failed", "--force"]);
    assert_fails(&o, 2, "--force");
}

#!/usr/bin/env python3
"""Prints the Markdown tables of docs/results.md from the JSON files in
this folder (written by `rovvision eval --json` and `rovvision bench
--json`): python3 docs/results/tables.py [DIR]."""
import json
import os
import sys

DIR = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
SCENARIOS = ["corner_orbit", "label_closeup", "lateral_sweep", "open_water", "random_walk", "rotation_sweep"]
EVALS = [  # (file, set, method)
    ("eval-7373.json", "7373", "default"),
    ("eval-7373-thesis.json", "7373", "`--thesis-method`"),
    ("eval-2468.json", "2468", "default"),
    ("eval-2468-thesis.json", "2468", "`--thesis-method`"),
]
BENCHES = [("bench-7373-random-walk.json", "default"), ("bench-7373-random-walk-thesis.json", "`--thesis-method`")]


def pct(v):
    return "-" if v is None else f"{100 * v:.1f}%"


def num(v):
    return "-" if v is None else f"{v:.2f}"


def turn(m):
    return "-" if m["turn_accuracy"] is None else f"{pct(m['turn_accuracy'])} ({pct(m['turn_coverage'])})"


def labels(m):
    if m["label_tp"] + m["label_fp"] + m["label_fn"] == 0:
        return "-"
    return f"{pct(m['label_precision'])}/{pct(m['label_recall'])}/{pct(m['label_f1'])}"


def faint(m):
    return f"{m['label_faint_hits']}/{m['label_faint']}" if m["label_faint"] else "-"


def row(m):
    return [turn(m), num(m["yaw_mae_deg"]), pct(m["hold_accuracy"]), pct(m["sway_accuracy"]),
            labels(m), faint(m), pct(m["false_structure_rate"])]


def load(name):
    path = os.path.join(DIR, name)
    return json.load(open(path)) if os.path.exists(path) else None


def md(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


METRICS = ["turn acc (cov)", "yaw MAE deg", "hold", "sway", "label P/R/F1", "faint found", "false structure"]

print("### Headline\n")
rows = []
for f, s, method in EVALS:
    e = load(f)
    if e:
        o = e["overall"]
        r = row(o)
        if o["yaw_mae_deg"] is not None:
            r[1] += f" ({o['yaw_frames']} frames)"
        rows.append([s, method] + r)
print(md(["set", "method"] + METRICS, rows))
for f, s, method in EVALS:
    e = load(f)
    if not e:
        continue
    print(f"\n### Set {s}, {method.strip('`')} (`{f}`)\n")
    rows = [[sc] + row(e["scenarios"][sc]) for sc in SCENARIOS if sc in e["scenarios"]]
    rows.append(["all"] + row(e["overall"]))
    print(md(["scenario"] + METRICS, rows))
print("\n### Speed\n")
rows = []
for f, method in BENCHES:
    b = load(f)
    if not b:
        continue
    v = b["video"]
    for p in b["passes"]:
        rows.append([f"`{f}`", method, p["name"], str(p["threads"]),
                     "-" if p["name"].startswith("decode") else f"{p['analysis_height']}/{p['label_height']}",
                     str(p["frames"]), f"{p['fps']:.1f}", f"{p['fps'] / b['decode_fps']:.2f}",
                     f"{p['cpu_ms_per_frame']:.1f}", f"{p['peak_rss_mb']:.0f}"])
print(md(["file", "method", "pass", "threads", "rows lines/labels", "frames", "frames/s",
          "x decode-only (mean)", "CPU ms/frame", "peak MB"], rows))
print()
stages = None
cols = []
for f, method in BENCHES:
    b = load(f)
    if not b:
        continue
    g = [p for p in b["passes"] if p["name"] == "guide"][0]
    stages = list(g["stage_ms"].keys()) if stages is None else stages
    cols.append((method, g["stage_ms"]))
if cols:
    order = ["preprocess", "line_mask", "edges", "hough", "merge_refine_classify", "guidance", "labels"]
    print(md(["stage (wall ms per frame, per worker)"] + [c[0] for c in cols],
             [[s] + [f"{c[1][s]:.2f}" for c in cols] for s in order]))

# Held-out families (issue 19): per set, the build at the start of the
# issue and the current one on the same clips.
HELDOUT = [  # (set name, start file, current file)
    ("9201", "heldout-9201-start.json", "heldout-9201.json"),
    ("9202", "heldout-9202-start.json", "heldout-9202.json"),
    ("9203-cam", "heldout-9203-cam-start.json", "heldout-9203-cam.json"),
    ("9204-hd", "heldout-9204-hd-start.json", "heldout-9204-hd.json"),
    # The second draw: rendered after the label rules of 2026-12-18's
    # second stop were fixed; "start" is that stop's first build.
    ("9301", "heldout3-9301-start.json", "heldout3-9301.json"),
    ("9302", "heldout3-9302-start.json", "heldout3-9302.json"),
    ("9303-cam", "heldout3-9303-cam-start.json", "heldout3-9303-cam.json"),
    ("9304-hd", "heldout3-9304-hd-start.json", "heldout3-9304-hd.json"),
    # The third and fourth draws (2026-12-18's third stop): "start" is
    # commit b6a25f2, "now" the repetition factor of the reference's
    # confidence. The third was looked at after it was scored.
    ("9501", "heldout5-9501-start.json", "heldout5-9501.json"),
    ("9502", "heldout5-9502-start.json", "heldout5-9502.json"),
    ("9503-cam", "heldout5-9503-cam-start.json", "heldout5-9503-cam.json"),
    ("9504-hd", "heldout5-9504-hd-start.json", "heldout5-9504-hd.json"),
    ("9601", "heldout6-9601-start.json", "heldout6-9601.json"),
    ("9602", "heldout6-9602-start.json", "heldout6-9602.json"),
    ("9603-cam", "heldout6-9603-cam-start.json", "heldout6-9603-cam.json"),
    ("9604-hd", "heldout6-9604-hd-start.json", "heldout6-9604-hd.json"),
    # The fifth draw: scored once, for the start and the build with the
    # repetition factor and the glyph-room rule of plate reading.
    ("9701", "heldout7-9701-start.json", "heldout7-9701.json"),
    ("9702", "heldout7-9702-start.json", "heldout7-9702.json"),
    ("9703-cam", "heldout7-9703-cam-start.json", "heldout7-9703-cam.json"),
    ("9704-hd", "heldout7-9704-hd-start.json", "heldout7-9704-hd.json"),
    # The sixth draw: "start" commit 6124637, "now" the outline's rules
    # of commit 9d05ad4 (edge ink, sheared and cut plate shapes).
    ("9801", "heldout8-9801-start.json", "heldout8-9801.json"),
    ("9802", "heldout8-9802-start.json", "heldout8-9802.json"),
    ("9803-cam", "heldout8-9803-cam-start.json", "heldout8-9803-cam.json"),
    ("9804-hd", "heldout8-9804-hd-start.json", "heldout8-9804-hd.json"),
    # The seventh draw: this stop's start (b6a25f2) against its end
    # (5d2dbe7), scored once.
    ("9901", "heldout9-9901-start.json", "heldout9-9901.json"),
    ("9902", "heldout9-9902-start.json", "heldout9-9902.json"),
    ("9903-cam", "heldout9-9903-cam-start.json", "heldout9-9903-cam.json"),
    ("9904-hd", "heldout9-9904-hd-start.json", "heldout9-9904-hd.json"),
    # The eighth draw, as the seventh.
    ("10001", "heldout10-10001-start.json", "heldout10-10001.json"),
    ("10002", "heldout10-10002-start.json", "heldout10-10002.json"),
    ("10003-cam", "heldout10-10003-cam-start.json", "heldout10-10003-cam.json"),
    ("10004-hd", "heldout10-10004-hd-start.json", "heldout10-10004-hd.json"),
]
HELD_METRICS = ["turn acc (cov)", "yaw MAE deg", "sway", "label P/R/F1", "false structure",
                "reference when blind"]


def held_row(m):
    return [turn(m), num(m["yaw_mae_deg"]), pct(m["sway_accuracy"]), labels(m),
            pct(m["false_structure_rate"]), pct(m.get("reference_when_blind"))]


if any(load(f) for _, f, _ in HELDOUT):
    print("\n### Held-out families\n")
    for name, start_f, now_f in HELDOUT:
        start, now = load(start_f), load(now_f)
        if not (start and now):
            continue
        print(f"\n#### Set {name} (`{start_f}` -> `{now_f}`)\n")
        rows = []
        for sc in sorted(now["scenarios"]):
            for tag, e in (("start", start), ("now", now)):
                if sc in e["scenarios"]:
                    rows.append([sc, tag] + held_row(e["scenarios"][sc]))
        for tag, e in (("start", start), ("now", now)):
            rows.append(["all", tag] + held_row(e["overall"]))
        print(md(["family", "build"] + HELD_METRICS, rows))

# Speed in clutter (issue 20): per clip, the build at the start of the
# issue, the current one, the current one with the label stage on every
# frame, one `bench` run each back to back, and the thesis's listing
# (scripts/thesis_listing.py) on the same clip.
SPEED20 = [  # (clip name, what it is)
    ("fixture", "fixtures/module_sweep.mp4, 720p, clean, 48 frames"),
    ("clutter-720p", "random walk, seed 555, 720p, 120 frames"),
    ("seabed-720p", "open water over a seabed, seed 555, 720p, 120 frames"),
    ("clutter-1080p", "random walk, seed 556, 1080p hfov 70, 120 frames"),
]


def guide_pass(b):
    return next(p for p in b["passes"] if p["name"] == "guide")


if any(load(f"bench20-{c}.json") for c, _ in SPEED20):
    print("\n### Speed in clutter (issue 20)\n")
    rows, stages = [], []
    for clip, what in SPEED20:
        listing = load(f"bench20-{clip}-listing.json")
        for tag, suffix in (("start", "-start"), ("now", ""), ("now, labels every frame", "-every-frame")):
            b = load(f"bench20-{clip}{suffix}.json")
            if not b:
                continue
            g = guide_pass(b)
            over_listing = f"{g['fps'] / listing['fps']:.1f}x" if listing else "-"
            rows.append([clip, tag, f"{b['decode_fps']:.0f}", f"{g['fps']:.1f}",
                         f"{b['guide_over_decode']:.2f}", over_listing,
                         f"{g['cpu_ms_per_frame']:.1f}", f"{g['peak_rss_mb']:.0f}"])
            stages.append((f"{clip} {tag}", g["stage_ms"]))
        if listing:
            rows.append([clip, "thesis listing (Python)", f"{listing['decode_only_fps']:.0f}",
                         f"{listing['fps']:.1f}", f"{listing['fps'] / listing['decode_only_fps']:.2f}",
                         "1.0x", f"{1000 * listing['cpu_s'] / listing['frames']:.1f}", "-"])
    print(md(["clip", "build", "decode-only frames/s", "frames/s", "x decode-only",
              "x thesis listing", "CPU ms/frame", "peak MB"], rows))
    print()
    order = list(stages[0][1])
    print(md(["stage (wall ms per frame, per worker)"] + [s[0] for s in stages],
             [[s] + [f"{c[1][s]:.2f}" for c in stages] for s in order]))
    print()
    for clip, what in SPEED20:
        print(f"- `{clip}`: {what}")

HELDOUT20 = ["9201", "9202", "9203-cam", "9204-hd"]
if any(load(f"heldout20-{s}-fast.json") for s in HELDOUT20):
    print("\n### Label carry against the label stage on every frame (issue 20)\n")
    rows = []
    for s in HELDOUT20:
        for tag, suffix in (("every frame", "slow"), ("carried (default)", "fast")):
            e = load(f"heldout20-{s}-{suffix}.json")
            if e:
                rows.append([s, tag] + held_row(e["overall"]))
    print(md(["set", "labels"] + HELD_METRICS, rows))

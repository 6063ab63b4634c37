#!/usr/bin/env bash
# Regenerates the tables in docs/ that the tool prints itself: the
# parameter table of docs/parameters.md and the departure table of
# docs/method.md (between its "rovvision departures" markers).
# tests/docs_tables.rs fails until they match.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --quiet
bin=${CARGO_TARGET_DIR:-target}/release/rovvision
python3 - "$bin" <<'PY'
import subprocess, sys, re
bin = sys.argv[1]
def out(*args):
    return subprocess.run([bin, *args], check=True, capture_output=True, text=True).stdout

p = "docs/parameters.md"
text = open(p).read()
head = text[: text.index("| option |")]
open(p, "w").write(head + out("params", "--markdown"))

p = "docs/method.md"
text = open(p).read()
start = text.index("| switch | departures |")
end = text.index("<!-- end of rovvision departures -->")
open(p, "w").write(text[:start] + out("departures", "--markdown") + text[end:])
PY
echo "regenerated docs/parameters.md and docs/method.md's departure table"

#!/usr/bin/env bash
# Records every user-visible output of one wholearm build, so that two builds can be
# compared byte for byte (a behaviour-preserving change must leave them identical).
#
#   scripts/outputs.sh WHOLEARM_BINARY OUT_DIR [SCENARIO...]
#   scripts/outputs.sh --compare OLD_BINARY NEW_BINARY [SCENARIO...]
#
# For each scenario (default: every file in scenarios/*.ron) it runs `eval` (base,
# random, and the policy `train` saved), `train`, `sweep --seeds 0..3`, `replay` (.html
# and .svg) and a `serve` transcript (a reset and steps to the end of the episode); once,
# `experiment thesis --seeds 2 --passes 2 --test-grid 5`. Wall-clock columns
# (`train_secs`) and lines naming the output folder are blanked, because they differ
# between any two runs. `--compare` records both builds into a temporary folder and
# diffs them: exit status 0 when every output is identical.
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)

record() {
    local bin=$1 out=$2
    shift 2
    local scenarios=("$@")
    if [ ${#scenarios[@]} -eq 0 ]; then
        scenarios=("$here"/scenarios/*.ron)
    fi
    mkdir -p "$out"
    local log="$out/stdout.txt"
    : >"$log"
    run() {
        # stdout with the output folder's path written as OUT, so that folders compare.
        echo "\$ wholearm $*" | sed "s#$out#OUT#g" >>"$log"
        "$bin" "$@" 2>&1 | sed "s#$out#OUT#g" >>"$log"
    }
    for sc in "${scenarios[@]}"; do
        local name
        name=$(basename "$sc" .ron)
        local d="$out/$name"
        mkdir -p "$d"
        run eval "$sc" --policy base --out "$d/eval-base"
        run eval "$sc" --policy random --out "$d/eval-random"
        run train "$sc" --out "$d/train"
        run eval "$sc" --policy "$d/train/policy.bin" --out "$d/eval-policy"
        run sweep "$sc" --seeds 0..3 --out "$d/sweep"
        run replay "$sc" --policy "$d/train/policy.bin" --start 5 --out "$d/replay.html"
        run replay "$sc" --policy "$d/train/policy.bin" --start 5 --out "$d/replay.svg"
        {
            echo '{"id": 1, "reset": 5}'
            for i in $(seq 2 40); do echo "{\"id\": $i, \"step\": true}"; done
        } | "$bin" serve --policy "$d/train/policy.bin" --scenario "$sc" >"$d/serve.jsonl" 2>&1 || true
    done
    run experiment thesis --seeds 2 --passes 2 --test-grid 5 --out "$out/thesis"
    # Wall-clock figures differ between any two runs: blank them (CSV columns named for
    # seconds, the timing plots, and the numbers and verdicts of text lines that report a
    # time).
    rm -f "$out"/thesis/*_time.svg "$out"/thesis/fig4-1_*.svg
    python3 - "$out" <<'EOF'
import csv, pathlib, re, sys

timed = re.compile(r"secs|seconds|ratio")
clock = re.compile(r"(?i)wall time|seconds|secs|[0-9] s\b|/s\b|×")
number = re.compile(r"[0-9]+(\.[0-9]+)?")
verdict = re.compile(r"\| (not |partly )?reproduced \|")
for path in pathlib.Path(sys.argv[1]).rglob("*"):
    if path.suffix == ".csv":
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            continue
        cols = [i for i, name in enumerate(rows[0]) if timed.search(name)]
        for r in rows[1:]:
            for i in cols:
                if i < len(r):
                    r[i] = ""
        with open(path, "w", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerows(rows)
    elif path.suffix in (".md", ".txt"):
        lines = path.read_text().splitlines(keepends=True)
        # A claim about a time gets its verdict from the clock too.
        masked = [
            verdict.sub("| (a timing verdict) |", number.sub("#", l)) if clock.search(l) else l
            for l in lines
        ]
        path.write_text("".join(masked))
EOF
}

usage() {
    echo "usage: $0 WHOLEARM_BINARY OUT_DIR [SCENARIO...]" >&2
    echo "       $0 --compare OLD_BINARY NEW_BINARY [SCENARIO...]" >&2
    exit 2
}

if [ "${1:-}" = "--compare" ]; then
    [ $# -ge 3 ] || usage
    old=$2
    new=$3
    shift 3
    tmp=$(mktemp -d)
    # Both builds write to the same folder in turn, so that paths inside outputs match.
    record "$old" "$tmp/out" "$@"
    mv "$tmp/out" "$tmp/old"
    record "$new" "$tmp/out" "$@"
    mv "$tmp/out" "$tmp/new"
    if diff -r "$tmp/old" "$tmp/new" >"$tmp/diff.txt"; then
        echo "identical: every output of $new equals $old's"
        rm -rf "$tmp"
    else
        head -50 "$tmp/diff.txt"
        echo "outputs differ: full diff in $tmp/diff.txt" >&2
        exit 1
    fi
else
    [ $# -ge 2 ] || usage
    record "$1" "$2" "${@:3}"
fi

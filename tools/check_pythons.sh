#!/usr/bin/env bash
# Set-up and a short run on every Python version README names (PYTHON_VERSIONS in
# tools/pythons.sh), each found on this machine (pythonX.Y on PATH, or under pyenv): a fresh
# clone of HEAD, `make venv PYTHON=<it>` there exactly as a user would, then `aff-sitl run
# --duration 20`, which must exit 0 and write a bag (metadata.yaml, MCAP) with a summary.json.
# Prints one line per version at the end: passed, FAILED (why) or skipped (not found); exits 1
# if any failed. A few minutes per version; the versions run one after another.
#
# Usage: tools/check_pythons.sh [X.Y ...]      (default: every version README names)
# Only committed work is checked (HEAD); a failed version's directory is kept for its logs.
set -uo pipefail
cd "$(dirname "$0")/.."
. tools/pythons.sh
unset VIRTUAL_ENV PYTHONHOME PYTHONPATH

versions=${*:-$PYTHON_VERSIONS}
duration=20
sha=$(git rev-parse HEAD)
gitdir=$(cd "$(git rev-parse --git-common-dir)" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/aff-check-pythons.XXXXXX")
trap 'echo; echo "interrupted; work left in $work"; exit 130' INT TERM

say() { echo "[check-pythons] $*"; }
# Progress shows pip's output but for its one line per package on a machine whose pip config
# names an index folder that is absent (the full output is in the logs).
quiet() { grep --line-buffered -v 'is ignored: it is neither a file nor a directory'; }
declare -A result
failed=0

first=${PYTHON_VERSIONS%% *}
last=${PYTHON_VERSIONS##* }
if ! grep -q "Python $first-$last" README.md; then
    readme="FAILED (its quick start does not name Python $first-$last, as tools/pythons.sh does)"
    say "README: ${readme#FAILED }"
    failed=1
fi
say "checking $(git log -1 --format='%h %s' "$sha" | cut -c1-80)"
if [ -n "$(git status --porcelain --untracked-files=no)" ]; then
    say "note: uncommitted changes are not part of the check (it clones HEAD)"
fi

for v in $versions; do
    if ! py=$(find_python "$v"); then
        result[$v]="skipped (no Python $v on PATH or under pyenv)"
        say "Python $v: not found, skipped"
        continue
    fi
    dir=$work/py$v
    say "Python $v: $py ($("$py" -c 'import platform; print(platform.python_version())'))"
    t0=$SECONDS
    if ! { git clone --quiet --shared --no-checkout "$gitdir" "$dir/src" &&
           git -C "$dir/src" checkout --quiet --detach "$sha"; } >"$dir.clone.log" 2>&1; then
        result[$v]="FAILED (git clone of HEAD; see $dir.clone.log)"
        failed=1
        continue
    fi
    say "Python $v: make venv in a fresh clone ($dir/src)"
    make --no-print-directory -C "$dir/src" venv PYTHON="$py" 2>&1 | tee "$dir/setup.log" |
        quiet | sed -u "s/^/    [$v] /"
    rc=${PIPESTATUS[0]}
    setup=$((SECONDS - t0))
    got=$("$dir/src/.venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' \
          2>/dev/null)
    if [ "$rc" != 0 ]; then
        quiet <"$dir/setup.log" | tail -n 15 | sed "s/^/    [$v] /"
        result[$v]="FAILED (make venv exited $rc after ${setup} s; log: $dir/setup.log)"
        failed=1
        continue
    fi
    if [ "$got" != "$v" ]; then
        result[$v]="FAILED (the venv is Python ${got:-?}, not $v; log: $dir/setup.log)"
        failed=1
        continue
    fi
    say "Python $v: set-up ${setup} s; aff-sitl run --duration $duration"
    t1=$SECONDS
    (cd "$dir/src" && .venv/bin/aff-sitl run --duration "$duration" --out "$dir/run") 2>&1 |
        tee "$dir/run.log" | sed -u "s/^/    [$v] /"
    rc=${PIPESTATUS[0]}
    run=$((SECONDS - t1))
    why=
    if [ "$rc" != 0 ]; then
        why="aff-sitl run exited $rc"
    elif [ ! -f "$dir/run/metadata.yaml" ] || ! ls "$dir/run/"*.mcap >/dev/null 2>&1; then
        why="no bag (metadata.yaml and MCAP) in $dir/run"
    elif ! "$dir/src/.venv/bin/python" -c \
            'import json, sys; assert json.load(open(sys.argv[1]))' "$dir/run/summary.json" \
            2>/dev/null; then
        why="no readable summary.json in $dir/run"
    fi
    if [ -n "$why" ]; then
        result[$v]="FAILED ($why after ${run} s; log: $dir/run.log)"
        failed=1
        continue
    fi
    result[$v]="passed ($("$py" -c 'import platform; print(platform.python_version())');"
    result[$v]+=" set-up ${setup} s, ${duration} s run ${run} s)"
    rm -rf "$dir" "$dir.clone.log"
done
rmdir "$work" 2>/dev/null

echo
[ -n "${readme:-}" ] && echo "README: $readme"
for v in $versions; do
    echo "Python $v: ${result[$v]}"
done
exit "$failed"

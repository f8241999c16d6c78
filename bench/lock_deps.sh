#!/usr/bin/env bash
# Re-pin the whole dependency tree of requirements.in into requirements.lock, for every Python
# version README names (PYTHON_VERSIONS in tools/pythons.sh). pip's own resolver runs once with
# each interpreter, and the results are merged into the one lock: a pin that is the same on every
# version is written plain, one that differs carries a python_version marker, so
# `pip install -r requirements.lock` installs the set resolved for the Python it runs on.
#
# Pins already in requirements.lock are kept for a version whenever all of them still resolve
# there (adding a dependency then moves nothing else), but for the packages requirements.in
# gives a version itself; otherwise that version is resolved afresh and the script says so.
# --upgrade resolves every version afresh (the newest releases).
#
# Usage: bench/lock_deps.sh [--upgrade]     (needs each interpreter, e.g. under pyenv)
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/pythons.sh

upgrade=0
case "${1:-}" in
    '') ;;
    --upgrade) upgrade=1 ;;
    *) echo "usage: bench/lock_deps.sh [--upgrade]" >&2; exit 2 ;;
esac

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

resolve() {  # resolve PYTHON REPORT [pip args...]
    local py=$1 report=$2
    shift 2
    "$py" -m pip install --dry-run --ignore-installed --quiet --disable-pip-version-check \
        --report "$report" -r requirements.in "$@"
}

# The current pins as constraints, less those of packages requirements.in gives a version.
if [ -f requirements.lock ]; then
    python3 - >"$work/keep.txt" <<'PY'
import re
norm = lambda name: re.sub(r'[-_.]+', '-', name).lower()
spec = re.compile(r'^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^]]*\])?\s*[<>=!~]')
given = {norm(m.group(1)) for m in map(spec.match, open('requirements.in')) if m}
for line in open('requirements.lock'):
    if line.strip() and not line.startswith('#') and norm(re.split('[=; ]', line)[0]) not in given:
        print(line, end='')
PY
fi

for v in $PYTHON_VERSIONS; do
    if ! py=$(find_python "$v"); then
        echo "lock_deps: no Python $v on this machine (PATH, pyenv); each version README names" \
             "needs its own resolution, so the lock is left as it was" >&2
        exit 1
    fi
    echo "[lock] Python $v ($py): resolving" >&2
    if [ "$upgrade" = 0 ] && [ -f requirements.lock ] &&
        resolve "$py" "$work/$v.json" -c "$work/keep.txt" 2>"$work/$v.err"; then
        echo "[lock] Python $v: the current pins hold" >&2
    else
        if [ "$upgrade" = 0 ]; then
            echo "[lock] Python $v: the current pins do not resolve here ($(grep -m1 ERROR \
                "$work/$v.err" 2>/dev/null | cut -c1-120)); resolving afresh" >&2
        fi
        resolve "$py" "$work/$v.json"
    fi
done

python3 - "$work" $PYTHON_VERSIONS <<'PY'
import json
import re
import sys

work, versions = sys.argv[1], sys.argv[2:]
pins = {}  # normalised name -> (name as published, {python version: package version})
for v in versions:
    with open(f'{work}/{v}.json', encoding='utf-8') as f:
        for item in json.load(f)['install']:
            name, version = item['metadata']['name'], item['metadata']['version']
            key = re.sub(r'[-_.]+', '-', name).lower()
            pins.setdefault(key, (name, {}))[1][v] = version


def marker(pythons):
    """Marker for a set of the versions: one range per run of neighbours, open at either end
    of the list, so a newer (older) Python than any named gets the newest (oldest) pins."""
    idx = sorted(versions.index(p) for p in pythons)
    runs, start = [], idx[0]
    for a, b in zip(idx, idx[1:] + [None]):
        if b != a + 1:
            runs.append((start, a))
            start = b
    clauses = []
    for lo, hi in runs:
        parts = []
        if lo > 0:
            parts.append(f'python_version >= "{versions[lo]}"')
        if hi < len(versions) - 1:
            parts.append(f'python_version < "{versions[hi + 1]}"')
        clauses.append(' and '.join(parts))
    return ' or '.join(clauses)


lines = []
for name, by_python in pins.values():
    by_version = {}
    for p in versions:
        if p in by_python:
            by_version.setdefault(by_python[p], []).append(p)
    for version, pythons in by_version.items():
        m = marker(pythons)
        lines.append(f'{name}=={version}' + (f' ; {m}' if m else ''))
with open('requirements.lock', 'w', encoding='utf-8') as f:
    f.write(f'# Generated from requirements.in by bench/lock_deps.sh for Python {" ".join(versions)};'
            ' do not edit by hand.\n')
    f.write('\n'.join(sorted(lines)) + '\n')
PY
echo "[lock] wrote requirements.lock" >&2

#!/usr/bin/env bash
# Re-pin the whole dependency tree of requirements.in into requirements.lock.
set -euo pipefail
cd "$(dirname "$0")/.."
report=$(mktemp)
python3 -m pip install --dry-run --ignore-installed --quiet --report "$report" -r requirements.in
python3 - "$report" <<'PY'
import json, sys
items = json.load(open(sys.argv[1]))['install']
pins = sorted(f"{i['metadata']['name']}=={i['metadata']['version']}" for i in items)
with open('requirements.lock', 'w') as f:
    f.write('# Generated from requirements.in by bench/lock_deps.sh; do not edit by hand.\n')
    f.write('\n'.join(pins) + '\n')
PY
rm -f "$report"

# shellcheck shell=bash
# Sourced by bench/lock_deps.sh and tools/check_pythons.sh: the Python versions README promises
# (its quick start names the same range) and how to find each one on this machine.

PYTHON_VERSIONS='3.10 3.11 3.12 3.13'

# find_python X.Y: print the path of a Python X.Y that runs, or nothing and return 1.
# Tries pythonX.Y on PATH, then pyenv's installed versions (newest patch first). A pyenv shim on
# PATH may exist and still fail (the version is not selected), so each candidate is run, and the
# interpreter it reports is printed rather than the shim.
find_python() {
    local want=$1 cand root got
    local -a cands=()
    cand=$(command -v "python$want" 2>/dev/null) && cands+=("$cand")
    root=$(pyenv root 2>/dev/null) || root=${PYENV_ROOT:-$HOME/.pyenv}
    while IFS= read -r cand; do
        [ -n "$cand" ] && cands+=("$cand")
    done < <(ls -d "$root"/versions/"$want".*/bin/python"$want" 2>/dev/null | sort -V -r)
    for cand in "${cands[@]}"; do
        got=$("$cand" -c 'import sys; print("%d.%d" % sys.version_info[:2], sys.executable)' \
              2>/dev/null) || continue
        if [ "${got%% *}" = "$want" ]; then
            echo "${got#* }"
            return 0
        fi
    done
    return 1
}

# resolve_python NAME: print the interpreter that NAME (a command or a path) runs; a pythonX.Y
# that does not run (not on PATH, or a pyenv shim of a version not selected) is looked for with
# find_python. Return 1 if nothing runs.
resolve_python() {
    local name=$1 want
    "$name" -c 'import sys; print(sys.executable)' 2>/dev/null && return 0
    want=${name##*/}
    want=${want#python}
    [[ $want =~ ^[0-9]+\.[0-9]+$ ]] && find_python "$want"
}

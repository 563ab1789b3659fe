#!/usr/bin/env bash
# Set up the DEG-WEC project in a virtual environment at <repo>/.venv.
#
# Creates .venv/ with Python >= 3.11 (if it is missing), installs the pinned dependencies
# (requirements.txt, or requirements-test.txt with --test; versions from constraints.txt)
# and the eleven packages in editable mode.  Running it again is cheap: when neither the
# requirements nor the packaging files changed since the last successful run, it does nothing.
#
#   ./tools/bootstrap.sh            run time: .venv/bin/degwec and the node executables
#   ./tools/bootstrap.sh --test     also pytest, rosbags, ruff, colcon and dask
#
# Environment: PYTHON=/path/to/python3.x picks the interpreter for a new .venv
# (default: python3.11, else python3).  The full pip output goes to .venv/bootstrap.log.
set -euo pipefail

MIN_PY_MINOR=11 # the pinned numpy/scipy need CPython >= 3.11
PACKAGES=(degwec_ros degwec_plant degwec_mpc degwec_weight_ctrl degwec_estimator degwec_bag degwec_foxglove degwec_system degwec_experiments degwec_cli degwec_bringup)

usage() {
    sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
    echo
    echo "Options: --test (test extras), --force (reinstall even if up to date), -h/--help"
}

die() {
    echo "bootstrap: error: $*" >&2
    exit 1
}

say() {
    echo "bootstrap: $*"
}

mode=run
force=0
for arg in "$@"; do
    case "$arg" in
        --test) mode=test ;;
        --force) force=1 ;;
        -h | --help)
            usage
            exit 0
            ;;
        *) die "unknown option '$arg' (expected --test, --force or --help)" ;;
    esac
done

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
log="$venv/bootstrap.log"
cd "$root"

if [[ $mode == test ]]; then
    requirements=requirements-test.txt
else
    requirements=requirements.txt
fi
for f in "$requirements" requirements.txt constraints.txt; do
    [[ -f $f ]] || die "$root/$f is missing (is this a complete checkout?)"
done

# --- interpreter ------------------------------------------------------------------------
python_version_ok() { # $1: interpreter; true if it is CPython 3.x with x >= MIN_PY_MINOR
    "$1" -c "import sys; sys.exit(0 if sys.version_info[:2] >= (3, $MIN_PY_MINOR) else 1)" \
        2>/dev/null
}

pick_python() {
    local candidate
    if [[ -n ${PYTHON:-} ]]; then
        command -v "$PYTHON" >/dev/null 2>&1 || die "PYTHON=$PYTHON is not an executable"
        python_version_ok "$PYTHON" || die "PYTHON=$PYTHON is older than 3.$MIN_PY_MINOR"
        command -v "$PYTHON"
        return
    fi
    for candidate in python3.11 python3; do
        if command -v "$candidate" >/dev/null 2>&1 && python_version_ok "$candidate"; then
            command -v "$candidate"
            return
        fi
    done
    die "no Python >= 3.$MIN_PY_MINOR found (tried python3.11, python3); install one or set" \
        "PYTHON=/path/to/python3.x"
}

if [[ ! -x $venv/bin/python ]]; then
    if [[ -e $venv ]]; then
        die "$venv exists but has no bin/python; remove it (rm -rf .venv) and run again"
    fi
    base_python="$(pick_python)"
    say "creating .venv with $base_python ($("$base_python" -c 'import platform; print(platform.python_version())'))"
    if ! "$base_python" -m venv "$venv" >/dev/null 2>&1; then
        rm -rf "$venv"
        die "'$base_python -m venv' failed; on Debian/Ubuntu install the python3-venv package" \
            "(e.g. apt-get install python3.11-venv)"
    fi
fi
python="$venv/bin/python"
python_version_ok "$python" ||
    die "$venv uses a Python older than 3.$MIN_PY_MINOR; remove it (rm -rf .venv) and run again"

# --- up to date? --------------------------------------------------------------------------
# The fingerprint covers everything that decides what gets installed.
fingerprint() {
    {
        echo "$1"
        "$python" -c 'import sys; print(sys.version)'
        cat requirements.txt requirements-test.txt constraints.txt
        for pkg in "${PACKAGES[@]}"; do
            cat "src/$pkg/setup.py" "src/$pkg/setup.cfg" "src/$pkg/package.xml"
        done
    } | "$python" -c 'import hashlib, sys; print(hashlib.sha256(sys.stdin.buffer.read()).hexdigest())'
}

stamp_run="$venv/.bootstrap-run.sha256"
stamp_test="$venv/.bootstrap-test.sha256"
want_run="$(fingerprint run)"
want_test="$(fingerprint test)"
if [[ $force == 0 ]]; then
    if [[ -f $stamp_test && "$(cat "$stamp_test")" == "$want_test" ]] ||
        [[ $mode == run && -f $stamp_run && "$(cat "$stamp_run")" == "$want_run" ]]; then
        say ".venv is up to date ($mode); use --force to reinstall"
        exit 0
    fi
fi

# --- install ------------------------------------------------------------------------------
pip_install() { # pip install with the project's pins; output to the log
    echo "+ pip install $*" >>"$log"
    "$python" -m pip install --disable-pip-version-check --no-input -c constraints.txt "$@" \
        >>"$log" 2>&1
}

fail_install() {
    echo "bootstrap: error: $1 failed; last lines of $log:" >&2
    tail -n 25 "$log" >&2
    exit 1
}

: >"$log"
rm -f "$stamp_run" "$stamp_test"
started=$SECONDS

say "installing pinned pip and setuptools (log: .venv/bootstrap.log)"
pip_install pip setuptools || fail_install "installing pip/setuptools"

editable=()
for pkg in "${PACKAGES[@]}"; do
    [[ -f src/$pkg/setup.py ]] || die "src/$pkg/setup.py is missing"
    editable+=(-e "src/$pkg")
done
say "installing $requirements and the packages ${PACKAGES[*]} (editable)"
pip_install -r "$requirements" "${editable[@]}" || fail_install "pip install -r $requirements"

# A short check that the main pieces import (rclpy loads its C libraries here).
check="import rclpy, std_msgs.msg, casadi, mcap, yaml, degwec_plant, degwec_mpc"
check+=", degwec_weight_ctrl, degwec_estimator, degwec_bag, degwec_foxglove, foxglove, degwec_system, degwec_experiments, degwec_cli"
[[ $mode == test ]] && check+=", pytest, rosbags, colcon_core, distributed, websockets"
if ! "$python" -c "$check" >>"$log" 2>&1; then
    fail_install "the import check ($check)"
fi
[[ -x $venv/bin/degwec ]] || die "$venv/bin/degwec was not installed (see $log)"

if [[ $mode == test ]]; then
    echo "$want_test" >"$stamp_test"
fi
echo "$want_run" >"$stamp_run"
say "done in $((SECONDS - started)) s: $venv ($mode)"

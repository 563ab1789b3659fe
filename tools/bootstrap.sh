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
#   ./tools/bootstrap.sh --ros2cli [SOURCE_DIR]
#                                   also the real `ros2` command (topic, node, param, service,
#                                   interface verbs) from its jazzy sources: SOURCE_DIR holds
#                                   the ros2cli and rosidl_runtime_py repositories (default:
#                                   git clones of their jazzy branches into .venv/src/)
#
# Environment: PYTHON=/path/to/python3.x picks the interpreter for a new .venv
# (default: python3.11, else python3).  The full pip output goes to .venv/bootstrap.log.
set -euo pipefail

MIN_PY_MINOR=11 # the pinned numpy/scipy need CPython >= 3.11
PACKAGES=(degwec_ros degwec_plant degwec_mpc degwec_weight_ctrl degwec_estimator degwec_bag degwec_foxglove degwec_system degwec_experiments degwec_cli degwec_bringup)

usage() {
    sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
    echo
    echo "Options: --test (test extras), --force (reinstall even if up to date),"
    echo "         --ros2cli [SOURCE_DIR] (the ros2 command line), -h/--help"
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
ros2cli=0
ros2cli_source=""
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
    arg="${args[i]}"
    case "$arg" in
        --test) mode=test ;;
        --force) force=1 ;;
        --ros2cli)
            ros2cli=1
            next="${args[i + 1]:-}"
            if [[ -n $next && $next != --* ]]; then
                ros2cli_source="$next"
                i=$((i + 1))
            fi
            ;;
        -h | --help)
            usage
            exit 0
            ;;
        *) die "unknown option '$arg' (expected --test, --force, --ros2cli [SOURCE_DIR] or --help)" ;;
    esac
done
if [[ -n $ros2cli_source && ! -d $ros2cli_source ]]; then
    die "--ros2cli $ros2cli_source: no such directory (expected a folder holding the ros2cli" \
        "and rosidl_runtime_py repositories at their jazzy branch)"
fi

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

# --- the ros2 command line (opt-in) -----------------------------------------------------------
# The pure-Python ros2cli packages of jazzy and rosidl_runtime_py, installed from their sources
# into the venv; everything else they need (rclpy, the interfaces, rosidl_parser) is there.
ROS2CLI_PACKAGES=(ros2cli ros2node ros2topic ros2param ros2service ros2interface)
install_ros2cli() {
    local source="$ros2cli_source" repo
    if [[ -z $source ]]; then
        source="$venv/src"
        mkdir -p "$source"
        for repo in ros2cli rosidl_runtime_py; do
            if [[ ! -d $source/$repo ]]; then
                say "cloning ros2/$repo (jazzy) into $source/$repo"
                git clone --quiet --depth 1 --branch jazzy "https://github.com/ros2/$repo.git" \
                    "$source/$repo" >>"$log" 2>&1 ||
                    die "git clone of ros2/$repo failed (no network?); clone it yourself and" \
                        "run ./tools/bootstrap.sh --ros2cli DIR with DIR holding ros2cli/ and" \
                        "rosidl_runtime_py/"
            fi
        done
    fi
    [[ -f $source/rosidl_runtime_py/setup.py ]] ||
        die "--ros2cli $source: no rosidl_runtime_py/setup.py there (expected the" \
            "rosidl_runtime_py repository at its jazzy branch)"
    local paths=("$source/rosidl_runtime_py")
    for repo in "${ROS2CLI_PACKAGES[@]}"; do
        [[ -f $source/ros2cli/$repo/setup.py ]] ||
            die "--ros2cli $source: no ros2cli/$repo/setup.py there (expected the ros2cli" \
                "repository at its jazzy branch)"
        paths+=("$source/ros2cli/$repo")
    done
    say "installing the ros2 command line from $source (${ROS2CLI_PACKAGES[*]}, rosidl_runtime_py)"
    pip_install psutil packaging argcomplete ros-jazzy-rosidl-adapter ||
        fail_install "installing what ros2cli needs"
    pip_install --no-deps "${paths[@]}" || fail_install "installing ros2cli from $source"
    # The interfaces' share/ folders are in the venv: it is the ament prefix `ros2 interface`
    # and `ros2 topic echo` search, so the command sets it where the shell has none.
    cat >"$venv/bin/ros2" <<WRAPPER
#!/bin/sh
# The ros2 command of this virtual environment (written by tools/bootstrap.sh --ros2cli).
: "\${AMENT_PREFIX_PATH:=$venv}"
export AMENT_PREFIX_PATH
exec "$venv/bin/python" -c 'import sys; from ros2cli.cli import main; sys.exit(main())' "\$@"
WRAPPER
    chmod +x "$venv/bin/ros2"
    "$venv/bin/ros2" topic --help >>"$log" 2>&1 ||
        fail_install "the check of the installed ros2 command ($venv/bin/ros2 topic --help)"
    say "ros2 command line installed: $venv/bin/ros2 (topic, node, param, service, interface)"
}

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
        if [[ $ros2cli == 1 ]]; then
            install_ros2cli
        fi
        exit 0
    fi
fi

# --- install ------------------------------------------------------------------------------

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
if [[ $ros2cli == 1 ]]; then
    install_ros2cli
fi

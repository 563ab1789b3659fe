"""The command line's first hour: one-line errors, quiet ends, honest progress and replay.

- Every option that names an output (``--summary``, ``--trace``, ``--out``, ``--bag``, ``-o``,
  ``--json``) is refused before the work when the path cannot be created: one line naming
  the option, the path and the reason, exit status 2, nothing created.  Single files are
  written in one piece; a write that fails afterwards is one line with exit status 1.
- A wave record that is not UTF-8 text (a binary file) is refused naming the file.
- A closed standard output (``| head``) ends the command quietly with status 141.
- The progress line never shows ``nan``.
- ``degwec replay`` says so, in one line with status 1, when it would replay nothing.

The tests run as root here, and root may write where the permission bits say no, so "no
permission" is produced with ``/sys`` (sysfs takes no new file even from root) and with
paths under a regular file, not with chmod.
"""

from __future__ import annotations

import errno
import io
import os
import struct
import subprocess
from pathlib import Path

import pytest
from helpers import degwec_script_process

from degwec_cli.main import BROKEN_PIPE_STATUS
from degwec_cli.main import main as degwec_main
from degwec_cli.paths import OutputError, check_dir, check_file, replacing, writing_into
from degwec_plant.wave_records import RecordFormatError, WaveRecord

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "wave_records_excerpt.csv"
#: A directory in which no process, root included, can create anything.
NO_WRITE = Path("/sys")


def _tree(path: Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    assert "Traceback" not in text
    return lines[0]


@pytest.fixture
def plain_file(tmp_path: Path) -> Path:
    path = tmp_path / "plain.txt"
    path.write_text("a regular file\n")
    return path


@pytest.fixture
def no_write() -> Path:
    if not NO_WRITE.is_dir():
        pytest.skip(f"{NO_WRITE} does not exist on this system")
    return NO_WRITE


# ------------------------------------------------------------------------------------------
# the checks and the writer
# ------------------------------------------------------------------------------------------

def test_check_refuses_each_kind_of_bad_path_naming_option_path_and_reason(
        tmp_path, plain_file, no_write):
    before = _tree(tmp_path)
    cases = [
        (check_file, plain_file / "summary.json", f"{plain_file} is a file, not a directory"),
        (check_file, plain_file / "a" / "b.json", f"{plain_file} is a file, not a directory"),
        (check_file, tmp_path, "is a directory: expected a file name"),
        (check_dir, plain_file, "exists as a file: expected a directory"),
        (check_dir, plain_file / "out", f"{plain_file} is a file, not a directory"),
        (check_file, no_write / "degwec-test" / "s.json", "permission denied in /sys"),
        (check_dir, no_write / "degwec-test", "permission denied in /sys"),
    ]
    for check, path, reason in cases:
        with pytest.raises(OutputError) as exc:
            check(path, "--opt")
        message = str(exc.value)
        assert message.startswith(f"--opt {path}: ") and reason in message, message
        assert exc.value.status == 2
    assert _tree(tmp_path) == before  # the checks create nothing


def test_check_accepts_new_and_existing_paths_and_creates_nothing(tmp_path, plain_file):
    before = _tree(tmp_path)
    assert check_file(tmp_path / "new" / "deeper" / "s.json") == \
        tmp_path / "new" / "deeper" / "s.json"
    assert check_file(plain_file) == plain_file  # replaced later
    assert check_dir(tmp_path / "new_dir") == tmp_path / "new_dir"
    assert check_dir(tmp_path) == tmp_path
    assert _tree(tmp_path) == before


def test_replacing_writes_a_file_whole_or_leaves_everything_as_it_was(tmp_path):
    target = tmp_path / "a" / "b" / "out.txt"
    with replacing(target, "--x") as tmp:
        assert tmp.parent == target.parent and tmp != target
        tmp.write_text("complete\n")
    assert target.read_text() == "complete\n"
    assert _tree(tmp_path / "a" / "b") == ["out.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask

    # A failure inside the block: no temporary file, no directory made for it.
    with pytest.raises(RuntimeError):
        with replacing(tmp_path / "c" / "d" / "out.txt") as tmp:
            tmp.write_text("half")
            raise RuntimeError("the writer failed")
    assert not (tmp_path / "c").exists()

    # An OSError (disk full) becomes one line with status 1; the old file stays as it was.
    with pytest.raises(OutputError) as exc:
        with replacing(target, "--x") as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert str(exc.value) == f"--x {target}: cannot be written: no space left on device"
    assert exc.value.status == 1
    assert target.read_text() == "complete\n"
    assert _tree(tmp_path / "a" / "b") == ["out.txt"]


def test_writing_into_names_the_file_and_leaves_other_errors_alone(tmp_path):
    out = tmp_path / "report"
    with pytest.raises(OutputError) as exc:
        with writing_into(out, "-o"):
            raise IsADirectoryError(errno.EISDIR, "Is a directory", str(out / "summary.json"))
    assert str(exc.value) == f"-o {out}: cannot write {out / 'summary.json'}: is a directory"
    assert exc.value.status == 1
    elsewhere = FileNotFoundError(errno.ENOENT, "No such file", str(tmp_path / "input.mcap"))
    with pytest.raises(FileNotFoundError):
        with writing_into(out, "-o"):
            raise elsewhere  # reading an input is not a write into the directory


# ------------------------------------------------------------------------------------------
# every command that writes refuses a bad output path before it works
# ------------------------------------------------------------------------------------------

BAD_OUTPUTS = [
    (["simulate", "--summary", "{file}/s.json"], "--summary", "is a file, not a directory"),
    (["simulate", "--trace", "{dir}"], "--trace", "is a directory"),
    (["simulate", "--summary", "{ro}/x/s.json"], "--summary", "permission denied"),
    (["run", "--out", "{file}/run"], "--out", "is a file, not a directory"),
    (["run", "--bag", "{file}"], "--bag", "exists as a file"),
    (["run", "--trace", "{ro}/t.csv"], "--trace", "permission denied"),
    (["report", "{tmp}/no_bag", "-o", "{file}/r"], "-o", "is a file, not a directory"),
    (["record", "-o", "{file}/bag"], "-o", "is a file, not a directory"),
    (["record", "-o", "{ro}/bag"], "-o", "permission denied"),
    (["bench", "--json", "{file}/b.json"], "--json", "is a file, not a directory"),
    (["ocp", "--out", "{file}/o"], "--out", "is a file, not a directory"),
    (["horizon-study", "--out", "{file}"], "--out", "exists as a file"),
    (["pareto", "--out", "{ro}/p"], "--out", "permission denied"),
    (["weight-study", "--out", "{file}/w"], "--out", "is a file, not a directory"),
]


@pytest.mark.parametrize("argv, option, reason", BAD_OUTPUTS,
                         ids=[f"{a[0]} {o}:{r.split()[0]}" for a, o, r in BAD_OUTPUTS])
def test_commands_refuse_an_output_path_before_any_work(argv, option, reason, tmp_path,
                                                        plain_file, no_write, capsys):
    names = {"file": str(plain_file), "dir": str(tmp_path), "ro": str(no_write),
             "tmp": str(tmp_path)}
    argv = [a.format(**names) for a in argv]
    path = argv[argv.index(option) + 1]
    before = _tree(tmp_path)
    code = degwec_main(argv)
    captured = capsys.readouterr()
    line = _one_line(captured.err)
    assert code == 2, line
    assert line.startswith(f"degwec {argv[0]}: error: {option} {path}: ") and reason in line
    assert "step" not in captured.err and captured.out == ""  # nothing ran
    assert _tree(tmp_path) == before


def test_a_report_that_cannot_be_written_is_one_line_with_status_1(tmp_path, capsys):
    bag = _write_bag(tmp_path / "bag")
    out = tmp_path / "report"
    (out / "summary.json").mkdir(parents=True)  # the file cannot be written over a directory
    code = degwec_main(["report", str(bag), "-o", str(out), "--no-plots"])
    line = _one_line(capsys.readouterr().err)
    assert code == 1
    assert line == (f"degwec report: error: -o {out}: cannot write {out / 'summary.json'}: "
                    "is a directory")


def test_simulate_writes_summary_and_trace_in_one_piece_into_new_directories(tmp_path, capsys):
    summary = tmp_path / "a" / "b" / "summary.json"
    trace = tmp_path / "c" / "trace.csv"
    code = degwec_main(["simulate", "--quiet", "--horizon", "2", "--duration", "2",
                        "--summary", str(summary), "--trace", str(trace)])
    assert code == 0, capsys.readouterr().err
    assert summary.read_text().startswith("{") and trace.read_text().startswith("time_s,")
    assert _tree(tmp_path) == ["a", "a/b", "a/b/summary.json", "c", "c/trace.csv"]


def test_an_interrupted_command_ends_with_one_line_and_status_130(monkeypatch, capsys):
    from degwec_cli import simulate as cli_simulate

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_simulate, "main", interrupted)
    assert degwec_main(["simulate"]) == 130
    assert _one_line(capsys.readouterr().err) == "degwec simulate: interrupted"


# ------------------------------------------------------------------------------------------
# wave records that are no text
# ------------------------------------------------------------------------------------------

def test_a_binary_wave_record_is_refused_naming_the_file(tmp_path):
    binary = tmp_path / "record.mcap"
    binary.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)))
    with pytest.raises(RecordFormatError) as exc:
        WaveRecord.from_csv(binary, "d")
    assert str(exc.value) == (
        f"wave record {str(binary)!r} is not UTF-8 text (byte 0x89 at offset 0, line 1): "
        "expected a CSV text file of a time column and torque columns, not a binary file")


def test_a_record_in_another_encoding_names_the_line_of_the_first_bad_byte(tmp_path):
    latin1 = tmp_path / "record.csv"
    latin1.write_bytes("time_s,d_Nm\n0,1\n0.5,2 # café\n".encode("latin-1"))
    with pytest.raises(RecordFormatError, match=r"byte 0xe9 at offset 27, line 3"):
        WaveRecord.from_csv(latin1, "d_Nm")


def test_a_file_that_is_no_csv_is_refused_naming_file_and_line(tmp_path):
    blob = tmp_path / "blob.csv"
    blob.write_text("x" * 200_000 + "\n")  # one field longer than the csv module's limit
    with pytest.raises(RecordFormatError) as exc:
        WaveRecord.from_csv(blob)
    assert str(exc.value).startswith(f"{blob}, line 1: not readable as CSV (")


@pytest.mark.parametrize("argv", [
    ["simulate", "--quiet", "--wave-record", "{bin}", "--wave-column", "d"],
    ["run", "--quiet", "--wave-record", "{bin}", "--wave-column", "d"],
    ["pareto", "--wave-record", "{bin}", "--out", "{tmp}/p"],
    ["bench", "--wave-record", "{bin}", "--wave-column", "d"],
], ids=["simulate", "run", "pareto", "bench"])
def test_commands_refuse_a_binary_wave_record_in_one_line(argv, tmp_path, capsys):
    binary = tmp_path / "record.png"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    argv = [a.format(bin=binary, tmp=tmp_path) for a in argv]
    code = degwec_main(argv)
    line = _one_line(capsys.readouterr().err)
    assert code == 2
    assert line.startswith(f"degwec {argv[0]}: ") and f"'{binary}' is not UTF-8 text" in line
    assert _tree(tmp_path) == ["record.png"]


# ------------------------------------------------------------------------------------------
# a closed pipe on standard output
# ------------------------------------------------------------------------------------------

def _write_bag(path: Path) -> Path:
    """A small bag: ``/t/early`` (latched, one message at 0 s), ``/t/steady`` (0..2 s)."""
    from degwec_bag import BagWriter
    from degwec_bag import qos as bag_qos

    def int32(value: int) -> bytes:
        return b"\x00\x01\x00\x00" + struct.pack("<i", value)

    latched = bag_qos.make_profile(depth=1, durability="transient_local")
    with BagWriter(path) as bag:
        bag.add_topic("/t/early", "std_msgs/msg/Int32", [latched])
        bag.write("/t/early", None, int32(7), 0)
        for i in range(21):
            bag.write("/t/steady", "std_msgs/msg/Int32", int32(i), 100_000_000 * i)
    return path


def _into_closed_pipe(argv: list[str]) -> subprocess.CompletedProcess:
    """Run ``degwec argv`` with standard output a pipe whose reader has already gone."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run(degwec_script_process(*argv), stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120, cwd=ROOT)
    finally:
        os.close(write_end)


@pytest.mark.parametrize("argv", [
    ["bag", "info", "{bag}"],
    ["simulate", "--quiet", "--horizon", "2", "--duration", "1"],
], ids=["bag-info", "simulate"])
def test_a_closed_standard_output_ends_quietly_with_status_141(argv, tmp_path):
    bag = _write_bag(tmp_path / "bag")
    result = _into_closed_pipe([a.format(bag=bag) for a in argv])
    assert result.returncode == BROKEN_PIPE_STATUS == 141, result.stderr
    assert result.stderr == ""


# ------------------------------------------------------------------------------------------
# progress
# ------------------------------------------------------------------------------------------

class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_never_shows_nan_and_ends_lines_off_a_terminal():
    from degwec_cli.simulate import Progress

    log = io.StringIO()
    progress = Progress(log)
    for done in (0, 1, 10):
        progress(done, 10)
    lines = log.getvalue().splitlines()
    assert "nan" not in log.getvalue().lower()
    assert lines[0].startswith("  step 0/10") and lines[0].endswith("left      - s")
    assert lines[-1].startswith("  step 10/10") and lines[-1].endswith("left    0.0 s")
    assert log.getvalue().endswith("\n") and "\r" not in log.getvalue()

    terminal = _Terminal()
    progress = Progress(terminal)
    progress(0, 4)
    progress(4, 4)
    assert "nan" not in terminal.getvalue().lower()
    assert terminal.getvalue().count("\r") == 1 and terminal.getvalue().endswith("\n")


def test_the_time_left_leaves_the_start_up_out():
    """A first step that holds a long start-up (build, discovery) does not make the estimate
    of the rest long: 100 s for step 1, then 1 s a step, leaves 7 s after step 3 of 10."""
    from degwec_cli.simulate import Progress

    clock = iter([100.0, 101.0, 102.0])  # the ends of steps 1, 2 and 3
    log = io.StringIO()
    progress = Progress(log)
    progress._time = lambda: next(clock)  # noqa: SLF001 (the clock of the test)
    for done in (1, 2, 3):
        progress(done, 10)
        progress._last = None  # every call prints
    lines = log.getvalue().splitlines()
    assert lines[0].endswith("left      - s")  # nothing timed yet but the start-up
    assert lines[-1].startswith("  step 3/10") and lines[-1].endswith("left    7.0 s")


def test_sweep_progress_never_shows_nan():
    from degwec_experiments.sweep import SweepProgress

    log = io.StringIO()
    progress = SweepProgress(log)
    progress(0, 3, 0, "start")
    progress(2, 3, 2, "stored results")
    progress(3, 3, 2, "case")
    assert "nan" not in log.getvalue().lower() and len(log.getvalue().splitlines()) == 3


# ------------------------------------------------------------------------------------------
# degwec replay when nothing is replayed
# ------------------------------------------------------------------------------------------

def _replay(bag: Path, *options: str) -> subprocess.CompletedProcess:
    return subprocess.run(degwec_script_process("replay", str(bag), "--no-progress", *options),
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.mark.ros
@pytest.mark.parametrize("options, expected", [
    (["--start-offset", "100"], "nothing to replay: start offset 100 s is past the end of "),
    (["--topics", "/t/none"], "nothing to replay: the selection (topics ['/t/none']) selects "
                              "no topic of "),
    (["--regex", "none$"], "nothing to replay: the selection (regex 'none$') selects no "),
], ids=["offset-past-end", "topics", "regex"])
def test_replay_refuses_to_replay_nothing_in_one_line(options, expected, tmp_path):
    bag = _write_bag(tmp_path / "bag")
    result = _replay(bag, *options)
    assert result.returncode == 1, result.stderr
    assert _one_line(result.stderr).startswith(f"degwec replay: error: {expected}")


@pytest.mark.ros
@pytest.mark.parametrize("loop", [False, True], ids=["once", "loop"])
def test_replay_says_so_when_no_message_follows_the_start_offset(loop, tmp_path):
    bag = _write_bag(tmp_path / "bag")
    # /t/early has its one message at 0 s: nothing of it lies after 1 s (and a loop of
    # empty passes must not run for ever).
    result = _replay(bag, "--topics", "/t/early", "--start-offset", "1",
                     *(["--loop"] if loop else []))
    assert result.returncode == 1, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last == ("degwec replay: error: nothing replayed: the selected topics have no "
                    "message at or after the start offset 1 s")
    assert "Traceback" not in result.stderr


@pytest.mark.ros
def test_replay_of_messages_after_the_offset_succeeds(tmp_path):
    bag = _write_bag(tmp_path / "bag")
    result = _replay(bag, "--topics", "/t/steady", "--start-offset", "1", "--rate", "50")
    assert result.returncode == 0, result.stderr
    assert "nothing" not in result.stderr

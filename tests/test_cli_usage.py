"""The command line's usage errors and bag paths: two lines for a usage error, a run directory
stands for its bag, a path without a bag is a bad input (status 2)."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from degwec_bag import BagWriter
from degwec_cli.main import main as degwec_main


def _bag(path: Path) -> Path:
    with BagWriter(path) as bag:
        for i in range(20):
            bag.write("/t/a", "std_msgs/msg/Int32", b"\x00\x01\x00\x00" + struct.pack("<i", i),
                      100_000_000 * i)
    return path


@pytest.mark.parametrize("argv, verb, message", [
    (["simulate", "--duration", "long"], "simulate",
     "argument --duration: invalid float value: 'long'"),
    (["run", "--supervisor", "pid"], "run", "argument --supervisor: invalid choice: 'pid'"),
    (["bag", "info"], "bag info", "the following arguments are required: bag"),
    (["report"], "report", "the following arguments are required: bag"),
    (["frobnicate"], "", "argument COMMAND: invalid choice: 'frobnicate'"),
])
def test_a_usage_error_is_two_lines_without_the_usage_block(argv, verb, message, capsys):
    with pytest.raises(SystemExit) as exc:
        degwec_main(argv)
    assert exc.value.code == 2
    prog = f"degwec {verb}".strip()
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith(f"{prog}: error: {message}"), lines
    assert lines[1] == f"see '{prog} --help'"


def test_a_run_directory_stands_for_its_bag(tmp_path, capsys):
    run = tmp_path / "run"
    _bag(run / "bag")
    assert degwec_main(["bag", "info", str(run)]) == 0
    assert f"bag:        {run / 'bag'}" in capsys.readouterr().out
    assert degwec_main(["report", str(run), "--no-plots"]) == 0
    assert (run / "bag_report" / "summary.json").is_file()  # where degwec run puts it
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("verb", [["bag", "info"], ["bag", "repair"], ["report"]])
def test_a_path_without_a_bag_is_a_bad_input_in_one_line(tmp_path, verb, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no bag here\n")
    prog = "degwec " + " ".join(verb)
    for path, words in ((empty, "holds no bag: expected a bag directory"),
                        (tmp_path / "missing", "no such directory: expected a bag directory"),
                        (empty / "notes.txt", "is a file: expected a bag directory")):
        code = degwec_main([*verb, str(path)])
        err = capsys.readouterr().err
        assert code == 2, err
        (line,) = err.strip().splitlines()
        assert line.startswith(f"{prog}: error: {path}") and words in line, line
        assert "run directory holding bag/" in line
    assert sorted(p.name for p in empty.iterdir()) == ["notes.txt"]  # nothing written

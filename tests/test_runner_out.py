"""``degwec run --out DIR``: a second run is refused with the way out, ``--overwrite``
replaces only what a run writes; bad ``--realtime`` factors and a namespace that would not hold
the run are refused before anything runs.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from helpers import degwec_process

from degwec_cli import main as cli

ROOT = Path(__file__).resolve().parents[1]


def _previous_run(out: Path) -> None:
    """What a run leaves in its directory (enough for the checks, no ROS)."""
    (out / "bag").mkdir(parents=True)
    (out / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (out / "bag" / "bag_0.mcap").write_bytes(b"")
    (out / "logs").mkdir()
    (out / "logs" / "plant.log").write_text("old\n")
    (out / "summary.json").write_text("{}\n")


@pytest.mark.parametrize("factor", ["0", "-2", "nan", "inf"])
def test_a_realtime_factor_that_is_not_positive_is_refused_like_a_negative_one(
        factor, capsys, tmp_path):
    code = cli.main(["run", "--realtime", factor, "--duration", "1", "--quiet",
                     "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"--realtime {float(factor)!r}: expected a factor > 0" in err
    assert not (tmp_path / "run").exists(), "nothing was started or written"


def test_an_out_directory_with_a_previous_run_is_refused_naming_it_and_the_way_out(
        capsys, tmp_path):
    out = tmp_path / "demo"
    _previous_run(out)
    code = cli.main(["run", "--out", str(out), "--duration", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{out} holds a previous run (bag, summary.json, logs)" in err
    assert "--overwrite" in err
    assert (out / "bag" / "bag_0.mcap").exists() and (out / "summary.json").exists()


@pytest.mark.parametrize("foreign", ["bag/notes.txt", "logs/notes.txt", "logs/sub/x.log"])
def test_overwrite_refuses_to_remove_what_a_run_does_not_write(foreign, capsys, tmp_path):
    out = tmp_path / "demo"
    _previous_run(out)
    path = out / foreign
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("mine\n")
    code = cli.main(["run", "--out", str(out), "--overwrite", "--duration", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--overwrite:" in err and "move it away yourself" in err
    assert path.read_text() == "mine\n" and (out / "summary.json").exists()


def test_overwrite_takes_the_old_bags_report_with_it_but_not_a_foreign_file(capsys,
                                                                           tmp_path):
    """``degwec report DIR/bag`` writes ``DIR/bag_report``: a report of the replaced bag must
    not stand next to the new one; a file of the user's in it stops the overwrite."""
    out = tmp_path / "demo"
    _previous_run(out)
    report = out / "bag_report"
    report.mkdir()
    for name in ("overview.png", "mpc_solve_time.png", "summary.json"):
        (report / name).write_bytes(b"old")
    (report / "mine.txt").write_text("mine\n")
    code = cli.main(["run", "--out", str(out), "--overwrite", "--duration", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"--overwrite: {report} holds what a run does not write (mine.txt)" \
        in err
    (report / "mine.txt").unlink()
    from degwec_cli.run import _check_removable

    assert _check_removable([report], str(out / "bag")) == ""


def test_overwrite_with_a_bad_option_removes_nothing(capsys, tmp_path):
    out = tmp_path / "demo"
    _previous_run(out)
    code = cli.main(["run", "--out", str(out), "--overwrite", "--duration", "1", "--quiet",
                     "--pause-at-step", "99"])
    assert code == 2 and "--pause-at-step 99: expected a step 0..1" in capsys.readouterr().err
    assert (out / "bag" / "bag_0.mcap").exists() and (out / "logs" / "plant.log").exists()


def test_the_readme_command_runs_a_second_time_and_keeps_other_files(tmp_path):
    """``degwec run --out runs/demo --overwrite`` (the README's first command) twice."""
    readme = (ROOT / "README.md").read_text()
    assert "./tools/bootstrap.sh && .venv/bin/degwec run --out runs/demo --overwrite" in readme
    out = tmp_path / "demo"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    tag = f"/out_{os.getpid()}"
    command = degwec_process("run", "--out", str(out), "--overwrite", "--duration", "2",
                             "--horizon", "5", "--plant", "nominal", "--topic-prefix", tag,
                             "--quiet")
    for _ in range(2):
        proc = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((out / "summary.json").read_text())
        assert summary["complete"] and summary["mpc_steps"] == 4
        assert (out / "bag" / "metadata.yaml").is_file()
        assert len((out / "trace.csv").read_text().splitlines()) == 5
        (out / "summary.json").write_text('{"previous": true}\n')  # replaced by the next
    assert (out / "notes.txt").read_text() == "mine\n"
    again = subprocess.run([a for a in command if a != "--overwrite"], capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 2 and "holds a previous run" in again.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--namespace", "run1"], "namespace 'run1': expected an absolute ROS namespace"),
    (["--namespace", "/run1", "--topic-prefix", "/degwec"],
     "--topic-prefix '/degwec': expected the namespace '/run1'"),
])
def test_degwec_run_refuses_a_namespace_that_would_not_hold_the_run(args, message, capsys):
    assert cli.main(["run", "--duration", "1", "--quiet", *args]) == 2
    assert message in capsys.readouterr().err

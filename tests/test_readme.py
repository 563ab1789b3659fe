"""The README and the pages of docs/ stay true: the two commands, the generated parameter
tables, the command list, every command example and the numbers they quote.  Wording is not
pinned: a page may be rewritten as long as what it says holds."""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: every page of the user's documentation: the README, docs/*.md and CONTRIBUTING.md
PAGES = {path.relative_to(ROOT).as_posix(): path.read_text()
         for path in [ROOT / "README.md", ROOT / "CONTRIBUTING.md",
                      *sorted((ROOT / "docs").glob("*.md"))]}
PARAMETERS = PAGES["docs/parameters.md"]


def test_readme_starts_with_the_two_commands_and_they_exist():
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1).splitlines()
    # --overwrite: the first command works a second time (tests/test_runner_out.py runs it)
    assert block[0].startswith("./tools/bootstrap.sh && .venv/bin/degwec run --out runs/demo "
                               "--overwrite")
    assert block[1].startswith("./tools/bootstrap.sh --test && .venv/bin/python -m pytest")
    assert (ROOT / "tools" / "bootstrap.sh").stat().st_mode & 0o111
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bootstrap.sh --test" in ci and "-m pytest" in ci


def _param_tables():
    """tools/param_tables.py, which writes the tables of docs/parameters.md."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("param_tables",
                                                  ROOT / "tools" / "param_tables.py")
    module = sys.modules.setdefault("param_tables", importlib.util.module_from_spec(spec))
    spec.loader.exec_module(module)
    return module


def test_every_node_parameter_is_documented():
    tables = _param_tables()
    names = [s.name for node in tables.NODES.values() for s in node.params]
    missing = [n for n in names if f"| `{n}` |" not in PARAMETERS]
    assert not missing, f"docs/parameters.md lacks {missing}: run tools/param_tables.py --write"


def test_the_generated_section_of_the_parameters_page_is_the_generators_output():
    tables = _param_tables()
    assert tables.PARAMETERS_DOC == "docs/parameters.md"
    assert tables.document(PARAMETERS) == PARAMETERS, \
        "docs/parameters.md is out of date: run tools/param_tables.py --write"
    assert not tables.doc_is_stale()


@pytest.mark.parametrize("node", ["plant", "wave", "mpc", "weight_ctrl", "recorder", "replay"])
def test_the_parameters_page_has_the_table_of_each_node(node):
    tables = _param_tables()
    assert node in tables.NODES
    section = tables.markdown_tables().split(f"#### `{node}`\n")[1].split("\n#### ")[0]
    assert f"#### `{node}`\n{section.rstrip()}\n" in PARAMETERS


def test_the_readme_has_no_parameter_tables():
    """The generated tables live in docs/parameters.md only."""
    assert "| parameter | default |" not in README
    for name, text in PAGES.items():
        if name != "docs/parameters.md":
            assert _param_tables().BEGIN not in text, name


def test_the_readme_stays_a_guide():
    assert len(README.splitlines()) <= 300
    for link in ("docs/interfaces.md", "docs/parameters.md", "docs/recording.md",
                 "docs/installation.md", "docs/model.md", "docs/architecture.md",
                 "CONTRIBUTING.md"):
        assert f"({link}" in README, link
        assert (ROOT / link).is_file(), link


def test_every_cli_command_is_documented():
    from degwec_cli.main import COMMANDS

    missing = [c for c in COMMANDS if f"degwec {c}" not in README and f"`{c}`" not in README]
    assert not missing


@pytest.mark.parametrize("placeholder", ["PARAM_TABLES", "EXPERIMENTS", "BENCHMARKS",
                                         "FAILURES", "INSTALL"])
def test_no_placeholder_is_left(placeholder):
    for name, text in PAGES.items():
        assert f"\n{placeholder}\n" not in text, name


# ------------------------------------------------------------------------------------------
# The numbers the pages quote are those of the code
# ------------------------------------------------------------------------------------------

def test_the_readme_quotes_the_scenario_defaults():
    """The step, horizon and duration that the introduction quotes are the defaults."""
    from degwec_system.scenario import Scenario

    default = Scenario()
    intro = README.split("\n## ", 3)
    intro = " ".join(" ".join(intro[:3]).split())  # up to "What you get", lines joined
    step = re.search(r"[Ee]very ([\d.]+) s", intro)
    horizon = re.search(r"([\d.]+) s (?:wave )?forecast", intro)
    duration = re.search(r"([\d.]+) s of simulated time", intro)
    assert step and float(step.group(1)) == default.step_s
    assert horizon and float(horizon.group(1)) == default.horizon_s
    assert duration and float(duration.group(1)) == default.duration_s


def test_the_check_case_figures_are_the_reference_figures():
    """The reference figures are those of tests/data/README.md (which the check case test
    compares the closed loop with)."""
    source = (ROOT / "tests" / "data" / "README.md").read_text()
    reference = re.search(r"J1 = (-\d\.\d+) MJ and J2 = (\d\.\d+)", source)
    REFERENCE_J1_MJ, REFERENCE_J2 = float(reference.group(1)), float(reference.group(2))
    quoted = re.search(r"J1 = −(\d\.\d+) MJ, J2 = (\d\.\d+)", README)
    assert quoted, "the README quotes the check case's reference J1 and J2"
    assert float(quoted.group(1)) == round(-REFERENCE_J1_MJ, 6)
    assert float(quoted.group(2)) == round(REFERENCE_J2, 7)


def test_the_budget_gains_of_the_model_page_are_the_defaults():
    from degwec_weight_ctrl.budget import SupervisorConfig

    default = SupervisorConfig()
    rows = re.findall(r"^\| \S+ \| ([\d.]+)(?: \w+)? \| `(budget_\w+)` \|",
                      PAGES["docs/model.md"], re.M)
    assert {name for _, name in rows} == {f.name for f in dataclasses.fields(default)
                                          if f.name.startswith("budget_")}
    for value, name in rows:
        assert float(value) == getattr(default, name), name


def test_the_run_defaults_the_commands_page_quotes():
    from degwec_system.node_params import RunOptions

    text = PAGES["docs/commands.md"]
    default = RunOptions()
    assert f"`--respawn-delay` ({default.respawn_delay_s:g} s)" in text
    assert f"`--max-restarts` ({default.max_restarts})" in text


# ------------------------------------------------------------------------------------------
# The command examples of the README and docs/ run as written
# ------------------------------------------------------------------------------------------

def _code_blocks(language: str, text: str = README) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, re.S)


def _commands(block: str) -> list[str]:
    """The logical command lines of a shell block: continuations joined, ``$ `` prompts,
    comments and output lines (of console blocks) dropped, ``&&`` chains split."""
    text = block.replace("\\\n", " ")
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("$ "):
            line = line[2:]
        line = re.sub(r"\s+#.*$", "", line)
        out += [part.strip() for part in line.split("&&") if part.strip()]
    return out


def _degwec_argv(command: str) -> list[str] | None:
    """``degwec ...`` (also ``.venv/bin/degwec``, after ``VAR=value``) -> its arguments; None
    for any other line (an output line of a console block need not be shell syntax)."""
    if not re.match(r"(?:[A-Z_]+=\S*\s+)*(?:\.venv/bin/)?degwec(?:\s|$)", command):
        return None
    words = shlex.split(command)
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):
        words = words[1:]
    if words and words[0] in ("degwec", ".venv/bin/degwec"):
        return words[1:]
    return None


def _inline_examples(text: str) -> list[str]:
    """Inline code spans that are complete ``degwec`` commands with options (no ``[...]``,
    ``|``, ``<...>``, ``...`` or upper-case placeholders such as ``FACTOR``)."""
    spans = [" ".join(s.split()) for s in
             re.findall(r"`((?:[A-Z_]+=\S+ )?(?:\.venv/bin/)?degwec [^`]*)`", text)]
    return [s for s in spans if " -" in s and not re.search(r"[\[\]|<>]|\.\.\.", s)
            and not re.search(r" [A-Z][A-Z_]+\b", s)]


def _examples(text: str) -> list[list[str]]:
    """The ``degwec`` commands of a page: its shell blocks and its inline examples."""
    found = [argv for lang in ("bash", "console") for block in _code_blocks(lang, text)
             for argv in map(_degwec_argv, _commands(block)) if argv is not None]
    return found + [argv for argv in map(_degwec_argv, _inline_examples(text))
                    if argv is not None]


EXAMPLES = [argv for text in PAGES.values() for argv in _examples(text)]


def test_the_readme_says_once_how_to_reach_degwec_before_the_examples_use_it():
    activate = README.index("source .venv/bin/activate")
    first_bare = min(README.index(f"\n{start}") for start in ("degwec ", "$ degwec "))
    assert activate < first_bare
    assert "`.venv/bin/`" in README[activate - 400:activate + 400]  # and the other way


def test_the_readme_and_the_docs_have_command_examples():
    readme = _examples(README)
    assert len(readme) >= 10
    assert {argv[0] for argv in readme} >= {"run", "simulate", "record", "replay", "bag",
                                            "report", "bench"}
    assert len(EXAMPLES) >= 30


@pytest.mark.parametrize("argv", EXAMPLES, ids=[" ".join(a)[:60] for a in EXAMPLES])
def test_every_degwec_example_is_a_real_command_with_real_options(argv):
    from degwec_cli.main import COMMANDS, build_parser

    assert argv[0] in COMMANDS
    try:
        build_parser(argv[0]).parse_args(argv)
    except SystemExit as exc:  # argparse refused it (and printed why)
        pytest.fail(f"degwec {' '.join(argv)}: refused by the parser (exit {exc.code})")
    for word in argv:
        if word.startswith(("tests/", "bench/", "src/", "tools/")):
            assert (ROOT / word).exists(), f"degwec {' '.join(argv)}: {word} does not exist"


@pytest.mark.parametrize("page", sorted(PAGES))
def test_every_command_a_page_names_exists(page):
    from importlib.metadata import entry_points

    from degwec_cli.main import COMMANDS

    text = PAGES[page]
    scripts = {e.name for e in entry_points(group="console_scripts")}
    named = set(re.findall(r"(?<![\w/-])degwec ([a-z][a-z-]*)", text))
    named = {n for n in named if n not in ("command", "is")}  # prose ("degwec <command>")
    assert named <= set(COMMANDS), named - set(COMMANDS)
    programs = set(re.findall(r"(?<![\w/.-])(degwec-[a-z-]+)", text))
    assert programs <= scripts, programs - scripts
    if page == "README.md":
        assert programs == {s for s in scripts if s.startswith("degwec-")}, \
            "the README's command table lists every node executable"


BENCH_SCRIPTS = sorted({name for text in PAGES.values()
                        for name in re.findall(r"(?<![\w/])bench/([a-z_]+\.py)", text)})


def test_the_docs_name_every_bench_script():
    scripts = {p.name for p in (ROOT / "bench").glob("*.py") if not p.name.startswith("_")}
    assert scripts <= set(BENCH_SCRIPTS), scripts - set(BENCH_SCRIPTS)


@pytest.mark.parametrize("name", BENCH_SCRIPTS)
def test_bench_scripts_run_as_documented(name):
    """Executable (also in git's index), ``#!/usr/bin/env python3``, so that with the virtual
    environment active ``bench/NAME.py`` runs it with the project's Python."""
    script = ROOT / "bench" / name
    assert script.read_text().startswith("#!/usr/bin/env python3\n")
    assert os.access(script, os.X_OK), f"bench/{name} has no run bit"
    listed = subprocess.run(["git", "ls-files", "-s", f"bench/{name}"], cwd=ROOT,
                            capture_output=True, text=True)
    if listed.returncode == 0 and listed.stdout:  # a git checkout: the mode is committed
        assert listed.stdout.startswith("100755 "), listed.stdout
    venv_bin = str(Path(sys.executable).parent)
    env = {**os.environ, "PATH": venv_bin + os.pathsep + os.environ.get("PATH", ""),
           "VIRTUAL_ENV": str(Path(venv_bin).parent)}  # what `source .venv/bin/activate` does
    result = subprocess.run([f"bench/{name}", "--help"], cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage:")


def test_a_bench_script_outside_the_environment_says_how_to_get_in():
    # -S: no site-packages, so neither rclpy nor the project can be imported
    result = subprocess.run([sys.executable, "-S", "bench/bench_cdr.py", "--help"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bench_cdr.py: cannot import rclpy")
    assert "source .venv/bin/activate" in lines[0]
    assert lines[0].endswith(".venv/bin/python bench/bench_cdr.py")


@pytest.mark.slow
def test_the_check_case_snippet_shows_what_the_command_prints(capsys):
    """The README's console block: its command, run as written, prints its lines (the solve
    and wall times, which vary, compared as numbers of the same kind)."""
    from degwec_cli.main import main as degwec

    block = next(b for b in _code_blocks("console") if "wave_records_excerpt" in b)
    command, *shown = block.replace("\\\n", " ").strip().splitlines()
    argv = _degwec_argv(command.removeprefix("$ "))
    assert argv is not None and argv[0] == "simulate"
    assert degwec(argv) == 0
    printed = capsys.readouterr().out.strip().splitlines()

    def masked(line: str) -> str:
        return re.sub(r"\d+\.\d (ms|s)\b", r"<number> \1", line)

    assert len(printed) == len(shown) == 2
    assert printed[0] == shown[0]  # J1, J2, steps: exactly
    assert masked(printed[1]) == masked(shown[1])

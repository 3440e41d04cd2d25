"""The README's commands are real: every program it shows exists and accepts every flag it shows.

Checked against the README itself (its ``bash`` blocks), not against a copy of them: each command's
program is asked for its ``--help`` (all in one subprocess) and each ``--flag`` of the command
must appear there; ``pytest -m MARK`` must name a declared marker. ``.ci/readme_check.sh`` then
runs the commands a CPU can run in minutes, in a fresh venv, with the README's install line.
"""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

_HELP = r"""
import contextlib, io, json, runpy, sys
from importlib.metadata import entry_points
out = {}
scripts = {e.name: e for e in entry_points(group="console_scripts") if e.name.startswith("sacfae")}
for program in json.loads(sys.argv[1]):
    buf = io.StringIO()
    sys.argv = [program, "--help"]
    with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
        if program in scripts:
            scripts[program].load()(["--help"])
        else:
            runpy.run_path(program, run_name="__main__")
    out[program] = buf.getvalue()
print(json.dumps(out))
"""


def readme_commands() -> list[list[str]]:
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", README, re.S):
        for line in block.splitlines():
            command = line.split("#")[0].strip()
            if command and not command.startswith("pip install"):
                commands.append(shlex.split(command.replace("<", "_").replace(">", "_")))
    return commands


def _program(words: list[str]) -> str | None:
    """The script or console script a command runs (None for ``python -m pytest``)."""
    if words[:3] == ["python", "-m", "pytest"]:
        return None
    if words[0] == "python":
        return words[1]
    return words[0]


def _accepts(help_text: str, word: str) -> bool:
    flag = word.split("=")[0]
    return re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", help_text) is not None


def test_flag_matching_is_whole_word():
    assert _accepts("  --eval-episodes N  --output DIR", "--output=x")
    assert not _accepts("  --eval-episodes N", "--episodes")


def test_the_readme_shows_commands():
    programs = {_program(w) for w in readme_commands()}
    assert {"recipes/train_sac_fae.py", "recipes/evaluate.py", "sacfae-evaluate", None} <= programs


def test_every_readme_command_runs_a_real_program_with_real_flags():
    commands = readme_commands()
    programs = sorted({p for p in map(_program, commands) if p is not None})
    scripts = set(PYPROJECT["project"]["scripts"])
    for program in programs:
        assert program in scripts or (ROOT / program).is_file(), f"the README runs {program!r}, which does not exist"
    out = subprocess.run([sys.executable, "-c", _HELP, json.dumps(programs)], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    helps = json.loads(out.stdout.strip().splitlines()[-1])
    unknown = []
    for words in commands:
        program = _program(words)
        if program is None:
            continue
        assert "usage:" in helps[program], f"{program} --help printed no usage: {helps[program][:200]!r}"
        unknown += [f"{program} {w}" for w in words if w.startswith("--") and not _accepts(helps[program], w)]
    assert not unknown, f"flags the README shows that the program does not accept: {unknown}"


def test_pytest_markers_the_readme_names_are_declared():
    declared = {m.split(":")[0] for m in PYPROJECT["tool"]["pytest"]["ini_options"]["markers"]}
    named = {w[3:][w[3:].index("-m") + 1] for w in readme_commands()
             if w[:3] == ["python", "-m", "pytest"] and "-m" in w[3:]}
    assert named <= declared, named - declared


def test_the_readme_install_line_is_the_one_the_newcomer_check_runs():
    install = re.search(r"```bash\n(pip install [^\n#]*)", README).group(1).strip()
    script = (ROOT / ".ci" / "readme_check.sh").read_text()
    assert install.replace("pip install", "pip install -q") in script


def test_ci_runs_the_integration_step_and_installs_the_export_extra():
    ci = (ROOT / ".ci" / "run").read_text()
    assert '".[test,export]"' in ci and "pytest -q -m integration" in ci
    assert "not integration" in PYPROJECT["tool"]["pytest"]["ini_options"]["addopts"]

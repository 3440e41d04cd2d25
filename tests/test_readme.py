"""The README's commands are exercised by .ci/readme_check.sh (a fresh venv, run by CI)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIPPED = ("--device cuda", "-m slow", "-m gpu")  # a GPU, or the long tests: not for a CPU in minutes


def _readme_commands():
    text = (ROOT / "README.md").read_text()
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            command = line.split("#")[0].strip()
            if command and not command.startswith("pip install"):
                yield command


def test_every_readme_command_is_in_the_ci_check():
    script = (ROOT / ".ci" / "readme_check.sh").read_text()
    assert "pip install -q torch==2.13.0 && pip install -q -e \".[test]\"" in script
    install = re.search(r"```bash\n(pip install [^\n#]*)", (ROOT / "README.md").read_text()).group(1).strip()
    assert install == 'pip install torch==2.13.0 && pip install -e ".[test]"'
    steps = [line for line in script.splitlines() if line.startswith("step ")]
    missing = []
    for command in _readme_commands():
        if any(s in command for s in SKIPPED):
            continue
        words = command.split()
        program, flags = " ".join(words[:2]), {w for w in words if w.startswith("--")}
        # Some step runs the same program with every flag the README shows (values may be smaller).
        if not any(line.startswith(f"step {program}") and flags <= set(line.split()) for line in steps):
            missing.append(command)
    assert not missing, missing
    assert (ROOT / ".ci" / "run").read_text().count("readme_check.sh") == 1

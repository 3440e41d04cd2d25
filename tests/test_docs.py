"""Documentation the code cites exists in the repository (docs/DESIGN.md), and every citation of
it resolves: ``docs/DESIGN.md §n`` names a ``## n.`` section, ``§8.n`` the n-th rule of section 8.
Citations of documents the repository does not contain ("SPEC §n", "STYLE #n") are refused."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = (ROOT / "docs" / "DESIGN.md").read_text()
FOREIGN = re.compile(r"\bSPEC §|\bSTYLE #|\bSTYLE §|\bSPEC\.md\b|\bSTYLE\.md\b")


def _texts():
    for pattern in ("**/*.py", "**/*.md", "**/*.sh", ".ci/*"):
        for path in ROOT.glob(pattern):
            rel = path.relative_to(ROOT).as_posix()
            if path.is_file() and ".egg-info" not in rel and not rel.startswith(".git/"):
                yield rel, path.read_text(errors="replace")


def _sections() -> set[str]:
    found = set(re.findall(r"^## (\d+)\. ", DESIGN, re.M))
    rules = DESIGN.split("\n## 8. ", 1)[1].split("\n## ", 1)[0]
    found |= {f"8.{n}" for n in re.findall(r"^(\d+)\. \*\*", rules, re.M)}
    return found


def test_no_citation_of_documents_the_repository_does_not_hold():
    bad = [f"{rel}:{text[:m.start()].count(chr(10)) + 1}" for rel, text in _texts()
           for m in FOREIGN.finditer(text) if rel != "tests/test_docs.py"]
    assert not bad, bad


def test_every_design_citation_resolves():
    sections = _sections()
    assert {"1", "2", "3", "7", "8.2", "8.13"} <= sections
    missing = []
    for rel, text in _texts():
        for cited in re.findall(r"DESIGN\.md §(\d+(?:\.\d+)?)(?:-§?(\d+(?:\.\d+)?))?", text):
            missing += [f"{rel}: §{c}" for c in cited if c and c not in sections]
    assert not missing, missing

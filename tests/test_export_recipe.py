"""recipes/export_policy.py: a bad checkpoint or output is one line, exit 2, nothing written."""

import pytest
from recipe_loader import load_recipe


def recipe():
    return load_recipe("export_policy")


@pytest.mark.parametrize("case", ["truncated", "under_a_file"])
def test_bad_checkpoint_or_output_is_one_line(tmp_path, capsys, case):
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"PK\x03\x04 cut short")
    (tmp_path / "afile.txt").write_text("mine")
    out = tmp_path / ("export" if case == "truncated" else "afile.txt/sub")
    with pytest.raises(SystemExit) as info:
        recipe().main(["--checkpoint", str(run), "--output", str(out), "--formats", "torchscript"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert ("not a readable checkpoint" if case == "truncated" else "which is a file") in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["afile.txt", "checkpoint.pt", "run"]

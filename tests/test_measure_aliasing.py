"""recipes/measure_aliasing.py: the finest setting misses nothing by construction, one ray per pixel
misses part of a medium forest, more rays miss less; bad input exits 2 and writes nothing."""

import json

import pytest

from recipe_loader import load_recipe

aliasing = load_recipe("measure_aliasing")


def test_more_rays_per_pixel_miss_less_and_the_file_holds_the_command(tmp_path):
    out = tmp_path / "a.json"
    assert aliasing.main(["--envs", "4", "--poses", "2", "--supersample", "3,5", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    missed = {row["supersample"]: row["missed"] for row in result["settings"]}
    assert list(missed) == [1, 3, 5] and missed[5] == 0.0
    assert missed[1] > missed[3] > 0.0  # thin trunks and branches fall between one ray per pixel
    assert result["settings"][0]["rays_per_frame"] == 32 * 24 and result["settings"][2]["rays_per_frame"] == 32 * 24 * 25
    assert result["provenance"]["command"].startswith("python recipes/measure_aliasing.py --envs 4")


@pytest.mark.parametrize("argv", [["--density", "dense"], ["--supersample", "1"], ["--supersample", "x"],
                                  ["--range", "20"], ["--envs", "0"]])
def test_bad_input_exits_2_and_writes_nothing(argv, tmp_path, capsys):
    out = tmp_path / "a.json"
    with pytest.raises(SystemExit) as err:
        aliasing.main([*argv, "--json", str(out)])
    assert err.value.code == 2 and not out.exists()
    assert argv[0] in capsys.readouterr().err


def test_an_existing_file_is_not_overwritten(tmp_path):
    out = tmp_path / "a.json"
    out.write_text("keep")
    with pytest.raises(SystemExit):
        aliasing.main(["--json", str(out)])
    assert out.read_text() == "keep"

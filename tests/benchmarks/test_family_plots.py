"""``c2g-bench scenes``: a PNG of every family of the robot."""

import pytest

from benchmarks.cli import main


@pytest.mark.parametrize("robot", ["planar2", "arm3"])
def test_scenes_figure_is_written(tmp_path, capsys, robot):
    png = tmp_path / f"{robot}.png"
    assert main(["scenes", "--robot", robot, "--seed", "2", "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert f"wrote {png}" in capsys.readouterr().out


def test_a_robot_not_in_the_stores_is_a_usage_error_listing_them(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["scenes", "--robot", "ur5", "--png", str(tmp_path / "x.png")])
    assert exit_info.value.code == 2
    assert "--robot: unknown robot 'ur5'; expected one of: planar2, arm3, gen3" in capsys.readouterr().err

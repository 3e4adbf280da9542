"""`vaeloco paper receptive-field --quick`: finite numbers, a figure, and a map that means
something (masking its most salient input group moves the gait dims more than its least)."""

import json
import math

from click.testing import CliRunner

from vaeloco.cli import main


def test_quick_receptive_field_of_the_shipped_model(tmp_path):
    result = CliRunner().invoke(main, ["paper", "receptive-field", "--quick", "--out",
                                       str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "receptive_field.png").stat().st_size > 10_000
    numbers = json.loads((tmp_path / "receptive_field.json").read_text())
    assert numbers["windows"] == 128
    assert set(numbers["dims"]) == {"drive", "trot"}
    for info in numbers["dims"].values():
        shares = info["group_share"]
        assert all(math.isfinite(v) and v >= 0 for v in shares.values())
        assert abs(sum(shares.values()) - 1.0) < 1e-4
        assert abs(sum(info["window_quarter_share_oldest_to_newest"]) - 1.0) < 1e-4
        top, bottom = info["groups_ranked"][0], info["groups_ranked"][-1]
        assert info["occlusion_shift"][top] > 3 * info["occlusion_shift"][bottom]

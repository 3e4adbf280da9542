"""`vaeloco paper push-latent --quick`: the push drives the ELBO over its threshold, the reactive
run halves the swing and the constant one does not; the figure and numbers are written."""

import json

from vaeloco.paper.cli import paper


def test_quick_push_latent(tmp_path):
    paper(["push-latent", "--quick", "--out", str(tmp_path)], standalone_mode=False)
    assert (tmp_path / "push_latent.png").stat().st_size > 20_000
    runs = json.loads((tmp_path / "push_latent.json").read_text())["runs"]
    for run in runs.values():
        assert run["elbo_before_max"] < run["threshold"] < run["elbo_after_max"]
        assert run["disturbed_after"]
    assert runs["constant"]["min_swing_s"] == 0.25
    assert runs["reactive"]["min_swing_s"] == 0.125

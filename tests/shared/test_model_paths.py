"""Where the shipped models are found, and how results name a file."""

from pathlib import Path

from vaeloco.shared.model_paths import DEFAULT_MODEL, path_for_results


def test_the_default_model_is_named_by_its_path_in_the_repository():
    assert DEFAULT_MODEL.is_absolute() and DEFAULT_MODEL.exists()
    assert path_for_results(DEFAULT_MODEL) == "models/anymal_b_l6_w128/model.pt"


def test_a_file_outside_the_repository_and_the_working_directory_keeps_its_full_path(tmp_path,
                                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    inside = tmp_path / "runs" / "a.mcap"
    assert path_for_results(inside) == "runs/a.mcap"
    outside = Path("/") / "nowhere" / "b.mcap"
    assert path_for_results(outside) == str(outside)

"""The wheel: one `vaeloco` namespace with the shipped models as package data, and a fresh
install that runs from any directory on its own files, never the source tree's."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def source_modules() -> set[str]:
    """Every module of the repository's packages, as the wheel must name it."""
    names = set()
    for folder, package in (("shared", "vaeloco/shared"), ("services", "vaeloco/services"),
                            ("vaeloco", "vaeloco"), ("models", "vaeloco/models")):
        for path in (ROOT / folder).rglob("*.py"):
            names.add(f"{package}/{path.relative_to(ROOT / folder).as_posix()}")
    return names


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "--wheel-dir", str(out), str(ROOT)],
                   check=True, env=os.environ | {"PIP_DISABLE_PIP_VERSION_CHECK": "1"})
    (path,) = out.glob("vaeloco-*.whl")
    return path


def test_wheel_installs_one_namespace_with_every_module_and_the_models(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    tops = {name.split("/")[0] for name in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"vaeloco"}
    missing = source_modules() - names
    assert not missing, f"not in the wheel: {sorted(missing)}"
    for model in ("anymal_b_l6_w128", "anymal_b_l125_w256"):
        for file_name in ("model.pt", "card.json", "monitor.json"):
            assert f"vaeloco/models/{model}/{file_name}" in names
    # the measured cadence map `--cadence-map` needs, beside the checkpoint that has one
    assert "vaeloco/models/anymal_b_l125_w256/cadence_paper.json" in names
    # and the measured envelopes the operator enforces, one per planner set-up
    assert "vaeloco/models/anymal_b_l6_w128/envelope_quadrature.json" in names
    assert ("vaeloco/models/anymal_b_l125_w256/envelope_paper_cadence_twist1_stand0.json"
            in names)
    assert not any("state.pt" in name for name in names)  # training state stays out


@pytest.fixture(scope="module")
def fresh_env(wheel: Path, tmp_path_factory) -> Path:
    """A new venv with only the wheel installed; the dependencies come from this environment's
    site-packages, with this environment's editable finder for the source tree removed."""
    env_dir = tmp_path_factory.mktemp("venv")
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = subprocess.run([str(python), "-c", purelib], capture_output=True, text=True,
                          check=True).stdout.strip()
    deps = next(p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir())
    (Path(site) / "zz_dependencies.pth").write_text(
        f"import site, sys; site.addsitedir({deps!r}); "
        "sys.meta_path[:] = [f for f in sys.meta_path "
        "if not getattr(f, '__module__', '').startswith('__editable__')]\n")
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(site)
    return env_dir


def run_installed(env_dir: Path, cwd: Path, *args: str, timeout_s: float = 240) -> str:
    """Run the installed CLI; past ``timeout_s`` it is asked to stop (SIGTERM: a launcher stops
    the services it started) before the test fails, and 30 s later its whole process group is
    killed, so nothing it started outlives the test (nor holds its output pipes open)."""
    vaeloco = [str(env_dir / "bin" / "python"), "-m", "vaeloco.cli", *args]
    proc = subprocess.Popen(vaeloco, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGTERM)
        try:
            stdout, stderr = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            stdout, stderr = proc.communicate()
        pytest.fail(f"{' '.join(args)} did not end in {timeout_s:g} s:\n{stdout[-2000:]}"
                    f"{stderr[-3000:]}")
    assert proc.returncode == 0, stdout[-2000:] + stderr[-3000:]
    return stdout + stderr


def test_installed_wheel_loads_its_own_files(fresh_env: Path, tmp_path: Path) -> None:
    probe = ("import json, vaeloco, vaeloco.shared.features, vaeloco.services.sim.core;"
             "from vaeloco.shared.model_paths import DEFAULT_MODEL;"
             "print(json.dumps([vaeloco.__file__, vaeloco.shared.features.__file__,"
             "vaeloco.services.sim.core.__file__, str(DEFAULT_MODEL), DEFAULT_MODEL.exists()]))")
    out = subprocess.run([str(fresh_env / "bin" / "python"), "-c", probe], cwd=tmp_path,
                         capture_output=True, text=True, check=True).stdout
    *files, exists = json.loads(out)
    assert exists
    for file_name in files:
        assert Path(file_name).is_relative_to(fresh_env), file_name
        assert not Path(file_name).is_relative_to(ROOT), file_name


def test_installed_wheel_runs_model_info_up_and_calibrate_from_anywhere(
        fresh_env: Path, tmp_path: Path) -> None:
    info = run_installed(fresh_env, tmp_path, "model", "info")
    assert str(fresh_env) in info and "drive dim" in info.lower()
    out = run_installed(fresh_env, tmp_path, "up", "--lockstep", "--duration", "3", "--port", "0",
                        "--scenario", "none", "--record", str(tmp_path / "runs"))
    (mcap,) = (tmp_path / "runs").glob("*.mcap")
    assert mcap.stat().st_size > 10_000, out
    calibrated = run_installed(fresh_env, tmp_path, "calibrate", "--minutes", "0.05",
                               "--commands", "none")
    assert "threshold" in calibrated
    written = list(fresh_env.rglob("vaeloco/models/anymal_b_l6_w128/monitor.json"))
    assert written and json.loads(written[0].read_text())["samples"] > 0

"""Dataset generation: specs, outputs, resuming after SIGKILL, parallel workers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from izbshadow import io
from izbshadow.dataset import SpecError, generate, load_spec

SPEC = """\
seed = 3
frames = {frames}

[output]
dir = "out"

[render]
size = [64, 48]
spp = 1
methods = {methods}
settings = {{ light_resolution = 256, cascades = 2 }}

[[scenes]]
procedural = "wires"
params = {{ triangles = 3000 }}

[[scenes]]
procedural = "ground_sphere"
params = {{ triangles = 2000 }}

[camera]
azimuth = [-20, 20]
elevation = [-5, 5]
distance = [0.9, 1.1]

[light]
azimuth = [0, 360]
elevation = [20, 60]
"""


def _write_spec(folder: Path, frames: int = 12, methods: str = '["izb"]') -> Path:
    path = folder / "spec.toml"
    path.write_text(SPEC.format(frames=frames, methods=methods))
    return path


def _index(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "out" / "index.jsonl").read_text().splitlines()]


def _run_cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "izbshadow", *args], capture_output=True, text=True, **kwargs
    )


@pytest.mark.gl
def test_twelve_frames_with_two_workers(tmp_path, gl_context) -> None:
    spec = _write_spec(tmp_path, frames=12, methods='["izb", "shadow_map"]')
    report = generate(load_spec(spec), workers=2, progress=False)
    assert report.rendered == 12 and report.skipped == 0
    records = _index(tmp_path)
    assert sorted((r["frame"], r["method"]) for r in records) == [
        (i, m) for i in range(12) for m in ("izb", "shadow_map")
    ]
    for rec in records:
        exr = io.read_exr(tmp_path / "out" / rec["files"]["exr"])
        assert exr["visibility"].dtype == np.uint32 and exr["visibility"].shape == (48, 64)
        assert exr["metadata"]["dataset"]["frame"] == rec["frame"]
        assert (tmp_path / "out" / rec["files"]["png"]).stat().st_size > 0
        assert rec["counters"]["pixels"] > 0 and "total" in rec["timings_ms"]
    # Frames alternate between the two scenes and differ from each other.
    assert {r["scene"]["name"] for r in records} == {"wires", "ground_sphere"}
    again = generate(load_spec(spec), workers=2, progress=False)
    assert again.rendered == 0 and again.skipped == 12


@pytest.mark.gl
def test_frames_are_reproducible_across_runs_and_workers(tmp_path, gl_context) -> None:
    one = tmp_path / "one"
    two = tmp_path / "two"
    for folder, workers in ((one, 1), (two, 2)):
        folder.mkdir()
        generate(load_spec(_write_spec(folder, frames=4)), workers=workers, progress=False)
    for i in range(4):
        a = io.read_exr(one / "out" / "frames" / f"{i:06d}_izb.exr")["visibility"]
        b = io.read_exr(two / "out" / "frames" / f"{i:06d}_izb.exr")["visibility"]
        assert np.array_equal(a, b)


@pytest.mark.gl
def test_sigkill_then_resume_leaves_complete_frames_only(tmp_path, gl_context) -> None:
    spec = _write_spec(tmp_path, frames=12)
    proc = subprocess.Popen(
        [sys.executable, "-m", "izbshadow", "dataset", str(spec), "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    index = tmp_path / "out" / "index.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not index.exists() or len(index.read_text().splitlines()) < 3):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(index.read_text().splitlines())
    assert 3 <= done_before < 12, "the kill should land mid-run"
    # A half-written index line, as a kill during a write could leave.
    with open(index, "a") as f:
        f.write('{"frame": 99, "meth')
    result = _run_cli("dataset", str(spec), "--no-progress", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["rendered"] == 12 - summary["skipped"] and summary["skipped"] >= done_before
    records = _index(tmp_path)
    assert sorted(r["frame"] for r in records) == list(range(12))  # each exactly once
    frames = sorted((tmp_path / "out" / "frames").iterdir())
    assert not [p for p in frames if p.name.startswith(".")], "no temporary files left"
    for path in frames:
        if path.suffix == ".exr":
            assert io.read_exr(path)["visibility"].shape == (48, 64)


def test_spec_errors_name_the_key(tmp_path) -> None:
    base = SPEC.format(frames=2, methods='["izb"]')
    cases = {
        "render.methods": base.replace('methods = ["izb"]', 'methods = ["raytrace"]'),
        "frames": base.replace("frames = 2", "frames = 0"),
        "scenes[0].procedural": base.replace('procedural = "wires"', 'procedural = "teapot"'),
        "render.settings": base.replace("cascades = 2", "cascades = 9"),
        "unknown top-level": base + "\n[bogus]\nx = 1\n",
        "camera.azimuth": base.replace("azimuth = [-20, 20]", "azimuth = [20, -20]"),
        "not valid TOML": base.replace("seed = 3", "seed = = 3"),
    }
    for key, text in cases.items():
        path = tmp_path / "spec.toml"
        path.write_text(text)
        with pytest.raises(SpecError, match=key.replace("[", r"\[").replace("]", r"\]")):
            load_spec(path)
        result = _run_cli("dataset", str(path))
        assert result.returncode == 2 and key.split("[")[0] in result.stderr, (key, result.stderr)
    missing = _run_cli("dataset", str(tmp_path / "nope.toml"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr


def test_mesh_entries_resolve_relative_to_the_spec(tmp_path) -> None:
    mesh = tmp_path / "tri.obj"
    mesh.write_text(
        textwrap.dedent("""\
        v 0 0 0
        v 1 0 0
        v 0 1 0
        f 1 2 3
        """)
    )
    text = SPEC.format(frames=1, methods='["izb"]').replace(
        '[[scenes]]\nprocedural = "ground_sphere"\nparams = { triangles = 2000 }',
        '[[scenes]]\nmesh = "tri.obj"',
    )
    (tmp_path / "spec.toml").write_text(text)
    spec = load_spec(tmp_path / "spec.toml")
    assert spec.scenes[1].mesh == mesh
    (tmp_path / "spec.toml").write_text(text.replace("tri.obj", "gone.obj"))
    with pytest.raises(SpecError, match=r"scenes\[1\].mesh"):
        load_spec(tmp_path / "spec.toml")

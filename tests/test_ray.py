"""The dataset runner on a local Ray cluster: the same files as the local path (to a folder or an
fsspec URL), and every frame exactly once even when an actor's process is killed mid-run."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from izbshadow import image_io
from izbshadow.dataset import generate, generate_on_ray, load_index, load_spec
from izbshadow.dataset.storage import FsspecStorage, storage_for
from izbshadow.errors import IzbValueError

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.gl

SPEC = """\
seed = 11
frames = 16

[output]
dir = "{out}"

[render]
size = [48, 32]
spp = 1
methods = ["izb"]
settings = {{ light_resolution = 128, cascades = 1 }}

[[scenes]]
procedural = "wires"
params = {{ triangles = 2000 }}

[[scenes]]
procedural = "hairball"
params = {{ triangles = 2000 }}

[camera]
azimuth = [-15, 15]

[light]
elevation = [25, 60]
"""


@pytest.fixture(scope="module")
def local_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    yield
    ray.shutdown()


def _spec(folder, name, frames: int = 16):
    path = folder / f"{name}.toml"
    path.write_text(SPEC.format(out=name).replace("frames = 16", f"frames = {frames}"))
    return load_spec(path)


def _records(spec) -> list[dict]:
    return [json.loads(line) for line in (spec.out_dir / "index.jsonl").read_text().splitlines()]


def test_ray_matches_the_local_path(tmp_path, local_cluster, gl_context) -> None:
    local = _spec(tmp_path, "local")
    remote = _spec(tmp_path, "ray")
    generate(local, progress=False)
    report = generate_on_ray(remote, actors=2, chunk_size=3, progress=False)
    assert report.rendered == 16
    assert sorted(r["frame"] for r in _records(remote)) == list(range(16))
    for i in range(16):
        a = image_io.read_exr(local.out_dir / "frames" / f"{i:06d}_izb.exr")
        b = image_io.read_exr(remote.out_dir / "frames" / f"{i:06d}_izb.exr")
        assert a["visibility"].tobytes() == b["visibility"].tobytes()
        assert np.array_equal(a["R"], b["R"])
    again = generate_on_ray(remote, actors=2, progress=False)  # resumes: nothing left
    assert again.rendered == 0 and again.skipped == 16


def test_a_killed_actor_is_restarted_and_every_frame_lands_once(tmp_path, local_cluster, gl_context) -> None:
    spec = _spec(tmp_path, "killed")
    killed = {}

    def kill_one(actors) -> None:
        def kill_later() -> None:
            pid = ray.get(actors[0].pid.remote())
            index = spec.out_dir / "index.jsonl"
            deadline = time.time() + 120
            while time.time() < deadline and (not index.exists() or not index.read_text().strip()):
                time.sleep(0.02)
            os.kill(pid, signal.SIGKILL)
            killed["pid"] = pid

        threading.Thread(target=kill_later, daemon=True).start()

    report = generate_on_ray(spec, actors=2, chunk_size=2, progress=False, on_actors=kill_one)
    assert "pid" in killed, "the actor was killed mid-run"
    frames = sorted(r["frame"] for r in _records(spec))
    assert frames == list(range(16)), "every frame exactly once"
    assert report.rendered + report.skipped == 16
    for i in range(16):
        assert image_io.read_exr(spec.out_dir / "frames" / f"{i:06d}_izb.exr")["visibility"].shape == (32, 48)


def test_ray_to_an_fsspec_url_matches_the_local_path(tmp_path, local_cluster, gl_context) -> None:
    pytest.importorskip("fsspec")
    local = _spec(tmp_path, "local", frames=6)
    # A file:// URL goes through FsspecStorage (upload to a temporary name, move) in every actor.
    remote = local.with_output(f"file://{tmp_path}/url")
    assert isinstance(storage_for(remote.location), FsspecStorage) and remote.out_dir is None
    generate(local, progress=False)
    report = generate_on_ray(remote, actors=2, chunk_size=2, progress=False)
    assert report.rendered == 6
    assert sorted(load_index(remote)) == [(i, "izb") for i in range(6)]
    for i in range(6):
        a = image_io.read_exr(local.out_dir / "frames" / f"{i:06d}_izb.exr")
        b = image_io.read_exr(tmp_path / "url" / "frames" / f"{i:06d}_izb.exr")
        assert a["visibility"].tobytes() == b["visibility"].tobytes()
    assert not [p for p in (tmp_path / "url" / "frames").iterdir() if p.name.startswith(".")]
    with pytest.raises(IzbValueError, match="inside this process"):  # actors cannot see memory://
        generate_on_ray(local.with_output("memory://izb-ray-test"), progress=False)

"""Dataset generation: specs, outputs, resuming after SIGKILL, parallel workers, fsspec URLs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from geometry import TRIANGLE_OBJ

from izbshadow import image_io
from izbshadow.dataset import SpecChangedError, SpecError, generate, load_index, load_spec, runner
from izbshadow.dataset.storage import FsspecStorage, LocalStorage, storage_for
from izbshadow.dataset.writer import DEPTH as WRITE_AHEAD
from izbshadow.errors import IzbValueError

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
        exr = image_io.read_exr(tmp_path / "out" / rec["files"]["exr"])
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
        a = image_io.read_exr(one / "out" / "frames" / f"{i:06d}_izb.exr")["visibility"]
        b = image_io.read_exr(two / "out" / "frames" / f"{i:06d}_izb.exr")["visibility"]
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
            assert image_io.read_exr(path)["visibility"].shape == (48, 64)


# -- a changed spec, the background writer ----------------------------------------------------
KEYFRAMES = """
keyframes = [
  { time = 0, eye = [6, 3, 6], target = [0, 0, 0], sun = [30, 40] },
  { time = 1, eye = [-6, 3, 6], target = [0, 0, 0], sun = [60, 50] },
]
"""


def _spec_text(frames: int = 2, **replace: str) -> str:
    text = SPEC.format(frames=frames, methods='["izb", "shadow_map"]')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def _key(tmp_path: Path, text: str, method: str = "izb") -> str:
    path = tmp_path / f"{uuid.uuid4().hex}.toml"
    path.write_text(text)
    return load_spec(path).frame_key(method)


def test_the_frame_key_follows_what_decides_a_frame(tmp_path) -> None:
    mesh = tmp_path / "tri.obj"
    mesh.write_text(TRIANGLE_OBJ)
    with_mesh = {'procedural = "ground_sphere"\nparams = { triangles = 2000 }': 'mesh = "tri.obj"'}
    (tmp_path / "spec.toml").write_text(_spec_text())
    spec = load_spec(tmp_path / "spec.toml")
    base = spec.frame_key("izb")
    # Where the files go, which kinds, and (random views) how many frames: the same frames.
    assert spec.with_output(tmp_path / "elsewhere").frame_key("izb") == base
    assert _key(tmp_path, _spec_text(frames=7)) == base
    assert _key(tmp_path, _spec_text(**{'dir = "out"': 'dir = "out"\npng = false'})) == base
    # Pipelining left to the device keys as the True it was (outputs written then still match).
    assert _key(tmp_path, _spec_text(**{"cascades = 2": "cascades = 2, pipelining = true"})) == base
    # A setting added later, at the value that renders as before it existed: the same key.
    exact = {"cascades = 2": 'cascades = 2, insertion = "exact"'}
    exact_key = _key(tmp_path, _spec_text(**exact))
    footprint = {"cascades = 2": 'cascades = 2, insertion = "exact", exact_texels = "footprint"'}
    samples = {"cascades = 2": 'cascades = 2, insertion = "exact", exact_texels = "samples"'}
    assert _key(tmp_path, _spec_text(**footprint)) == exact_key
    assert _key(tmp_path, _spec_text(**samples)) != exact_key
    changes = {
        "seed": {"seed = 3": "seed = 4"},
        "size": {"size = [64, 48]": "size = [64, 40]"},
        "settings": {"light_resolution = 256": "light_resolution = 512"},
        "another setting": {"cascades = 2": "cascades = 2, pcf = 3"},
        "scene params": {"triangles = 3000": "triangles = 3001"},
        "scene order": {'"wires"': '"hairball"'},
        "camera": {"azimuth = [-20, 20]": "azimuth = [-20, 25]"},
        "light": {"elevation = [20, 60]": "elevation = [20, 61]"},
    }
    keys = {}
    for what, replace in changes.items():
        if what == "spp":  # render.settings given another way: pcf = 2
            replace = {
                "light_resolution = 256, cascades = 2": "light_resolution = 256, cascades = 2, pcf = 2"
            }
        keys[what] = _key(tmp_path, _spec_text(**replace))
    assert base not in keys.values() and len(set(keys.values())) == len(keys), keys
    assert _key(tmp_path, _spec_text(), "shadow_map") != base
    # A mesh by its contents; keyframed views by the frame count too.
    one = _key(tmp_path, _spec_text(**with_mesh))
    mesh.write_text(TRIANGLE_OBJ.replace("v 1 0 0", "v 2 0 0"))
    assert _key(tmp_path, _spec_text(**with_mesh)) not in (one, base)
    # Keyframes set every view and sun: the jitter ranges and [light] go.
    jitter = "[camera]\nazimuth = [-20, 20]\nelevation = [-5, 5]\ndistance = [0.9, 1.1]\n"
    light = "[light]\nazimuth = [0, 360]\nelevation = [20, 60]\n"
    keyed = _spec_text(**{jitter: "[camera]" + KEYFRAMES, light: ""})
    assert _key(tmp_path, keyed) != _key(tmp_path, keyed.replace("frames = 2", "frames = 3"))


def test_the_frame_writer_keeps_order_and_the_frames_written_before_an_error(monkeypatch) -> None:
    from izbshadow.dataset import writer

    def fake_write(spec, index, views, storage):
        time.sleep(0.01 * (index % 2))  # out of step with the caller
        if index == 3:
            raise OSError("disk full")
        return [{"frame": index}]

    monkeypatch.setattr(writer, "write_views", fake_write)
    written: list[dict] = []
    with pytest.raises(OSError, match="disk full"), writer.FrameWriter(None, None, written.extend) as w:
        for i in range(6):
            w.submit(i, [])
    assert [r["frame"] for r in written] == [0, 1, 2, 4, 5]  # 4 and 5 were written after all


@pytest.mark.gl
def test_a_png_only_spec_reads_back_only_the_colour(tmp_path, gl_context) -> None:
    (tmp_path / "both").mkdir()
    (tmp_path / "png").mkdir()
    both = load_spec(_write_spec(tmp_path / "both", frames=2))
    text = SPEC.format(frames=2, methods='["izb"]').replace('dir = "out"', 'dir = "out"\nexr = false')
    (tmp_path / "png" / "spec.toml").write_text(text)
    png = load_spec(tmp_path / "png" / "spec.toml")
    assert both.settings_for("izb").outputs is None and png.settings_for("izb").outputs == ("color",)
    assert png.frame_key("izb") == both.frame_key("izb")  # the same frames, fewer files
    for spec in (both, png):
        generate(spec, progress=False)
    records = [json.loads(line) for line in (png.out_dir / "index.jsonl").read_text().splitlines()]
    assert [r["settings"]["outputs"] for r in records] == [["color"], ["color"]]
    assert sorted(p.name for p in (png.out_dir / "frames").iterdir()) == ["000000_izb.png", "000001_izb.png"]
    for name in ("000000_izb.png", "000001_izb.png"):
        assert (png.out_dir / "frames" / name).read_bytes() == (both.out_dir / "frames" / name).read_bytes()


@pytest.mark.gl
def test_a_changed_spec_is_refused_until_overwrite(tmp_path, gl_context) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(_spec_text().replace('["izb", "shadow_map"]', '["izb"]'))
    assert generate(load_spec(path), progress=False).rendered == 2
    # More frames of the same random views: only the new one renders.
    path.write_text(path.read_text().replace("frames = 2", "frames = 3"))
    report = generate(load_spec(path), progress=False)
    assert (report.rendered, report.skipped) == (1, 2)
    # Another light grid: refused, naming the part, with the index untouched.
    before = (tmp_path / "out" / "index.jsonl").read_text()
    path.write_text(path.read_text().replace("light_resolution = 256", "light_resolution = 128"))
    with pytest.raises(SpecChangedError, match=r"render\.settings differs.*--overwrite") as info:
        generate(load_spec(path), progress=False)
    assert info.value.changed == ("render.settings",) and info.value.records == 3
    assert (tmp_path / "out" / "index.jsonl").read_text() == before
    # --overwrite: every frame again, each listed once, with the new settings.
    report = generate(load_spec(path), progress=False, overwrite=True)
    assert (report.rendered, report.skipped) == (3, 0)
    records = _index(tmp_path)
    assert sorted(r["frame"] for r in records) == [0, 1, 2]
    assert {r["settings"]["light_resolution"] for r in records} == {128}
    for rec in records:
        exr = image_io.read_exr(tmp_path / "out" / rec["files"]["exr"])
        assert exr["metadata"]["settings"]["light_resolution"] == 128
    # A record without a key (written before frame keys) is of no known spec: rendered again.
    lines = (tmp_path / "out" / "index.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    del first["spec_key"]
    (tmp_path / "out" / "index.jsonl").write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    report = generate(load_spec(path), progress=False)
    assert (report.rendered, report.skipped) == (1, 2)
    assert sorted(r["frame"] for r in _index(tmp_path)) == [0, 1, 2]


_BASE = SPEC.format(frames=2, methods='["izb"]')
BAD_SPECS = {
    "render.methods": _BASE.replace('methods = ["izb"]', 'methods = ["raytrace"]'),
    "frames": _BASE.replace("frames = 2", "frames = 0"),
    "scenes[0].procedural": _BASE.replace('procedural = "wires"', 'procedural = "teapot"'),
    "render.settings": _BASE.replace("cascades = 2", "cascades = 9"),
    "render.settings.outputs": _BASE.replace("cascades = 2", 'cascades = 2, outputs = ["color"]'),
    "unknown top-level": _BASE + "\n[bogus]\nx = 1\n",
    "camera.azimuth": _BASE.replace("azimuth = [-20, 20]", "azimuth = [20, -20]"),
    "not valid TOML": _BASE.replace("seed = 3", "seed = = 3"),
}


@pytest.mark.parametrize("key", list(BAD_SPECS))
def test_spec_errors_name_the_key(tmp_path, key: str) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(BAD_SPECS[key])
    with pytest.raises(SpecError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_spec(path)


@pytest.mark.parametrize("key", list(BAD_SPECS))
def test_the_cli_names_the_key_of_a_spec_error(tmp_path, key: str) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(BAD_SPECS[key])
    result = _run_cli("dataset", str(path))
    assert result.returncode == 2 and key.split("[")[0] in result.stderr, (key, result.stderr)


def test_the_cli_says_a_missing_spec_does_not_exist(tmp_path) -> None:
    missing = _run_cli("dataset", str(tmp_path / "nope.toml"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr


def test_mesh_entries_resolve_relative_to_the_spec(tmp_path) -> None:
    mesh = tmp_path / "tri.obj"
    mesh.write_text(TRIANGLE_OBJ)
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


# -- fsspec URLs ---------------------------------------------------------------------------------
UNSTABLE = ("timings_ms", "clock")  # measured per run; everything else must match
# Work counters that depend on the order threads race in: node removal (paper 6.6) costs a
# few extra tests or removals one run and not the next; the masks never change.
RACY_COUNTERS = ("visibility_tests", "nodes_removed", "mask_updates")


@pytest.fixture
def memory_url():
    """A fresh memory:// output, removed afterwards (the memory filesystem is process-global)."""
    fsspec = pytest.importorskip("fsspec")
    name = f"izb-test-{uuid.uuid4().hex[:8]}"
    yield f"memory://{name}"
    fs = fsspec.filesystem("memory")
    if fs.exists(f"/{name}"):
        fs.rm(f"/{name}", recursive=True)


def _stable(record: dict) -> dict:
    stable = {k: v for k, v in record.items() if k not in UNSTABLE}
    stable["counters"] = {k: v for k, v in stable["counters"].items() if k not in RACY_COUNTERS}
    return stable


def _read_exr_bytes(data: bytes, folder: Path) -> dict:
    path = folder / f"{uuid.uuid4().hex}.exr"
    path.write_bytes(data)
    return image_io.read_exr(path)


@pytest.mark.gl
def test_memory_url_matches_the_local_path_and_resumes(tmp_path, gl_context, memory_url) -> None:
    local = load_spec(_write_spec(tmp_path, frames=3))
    remote = local.with_output(memory_url)
    assert remote.out_dir is None and remote.location == memory_url
    assert isinstance(storage_for(remote.location), FsspecStorage)
    generate(local, progress=False)
    report = generate(remote, progress=False)
    assert report.rendered == 3
    fs = storage_for(memory_url).fs
    root = memory_url.removeprefix("memory://")
    by_frame = {r["frame"]: r for r in _index(tmp_path)}
    remote_records = load_index(remote)
    assert sorted(remote_records) == [(i, "izb") for i in range(3)]
    for (i, _), rec in remote_records.items():
        assert _stable(rec) == _stable(by_frame[i])  # same files (relative), inputs, counters
        png = fs.cat_file(f"/{root}/{rec['files']['png']}")
        assert png == (tmp_path / "out" / rec["files"]["png"]).read_bytes()
        a = image_io.read_exr(tmp_path / "out" / rec["files"]["exr"])
        b = _read_exr_bytes(fs.cat_file(f"/{root}/{rec['files']['exr']}"), tmp_path)
        for channel in ("visibility", "R", "G", "B", "lit", "Z", "N.X"):
            assert a[channel].tobytes() == b[channel].tobytes(), channel
        assert a["metadata"]["dataset"] == b["metadata"]["dataset"]
    assert not [p for p in fs.find(f"/{root}") if "/." in p], "no temporaries left"
    again = generate(remote, progress=False)
    assert again.rendered == 0 and again.skipped == 3


@pytest.mark.gl
def test_unflushed_index_records_are_redone_on_resume(tmp_path, gl_context, memory_url, monkeypatch) -> None:
    spec = load_spec(_write_spec(tmp_path, frames=5)).with_output(memory_url)
    storage = storage_for(memory_url)
    assert not storage.supports_append
    real = runner.render_views
    seen: list[int] = []

    def interrupted(renderer, spec_, index, cache):
        if index == 3:  # nothing flushed yet: the index is rewritten only every hour here
            assert storage.read_text("index.jsonl") == ""
            raise KeyboardInterrupt
        return real(renderer, spec_, index, cache)

    monkeypatch.setattr(runner, "render_views", interrupted)
    with pytest.raises(KeyboardInterrupt):
        generate(spec, progress=False, index_flush_s=3600)
    # Frames still being written when the interrupt came are finished and listed too.
    assert sorted(load_index(spec)) == [(i, "izb") for i in range(3)], "flushed on the interrupt"

    # A kill (no chance to flush) loses the records of frames 1 and 2; their files stay.
    text = storage.read_text("index.jsonl")
    storage.write_bytes("index.jsonl", text.splitlines(keepends=True)[0].encode())
    assert storage.files("frames") >= {"frames/000001_izb.png", "frames/000002_izb.exr"}

    def counted(renderer, spec_, index, cache):
        # index_flush_s = 0: every frame before this one is in the index, but for those
        # the background writer may still be writing.
        lines = storage.read_text("index.jsonl").splitlines()
        assert len(seen) - WRITE_AHEAD <= len(lines) - 1 <= len(seen)
        seen.append(index)
        return real(renderer, spec_, index, cache)

    monkeypatch.setattr(runner, "render_views", counted)
    report = generate(spec, progress=False, index_flush_s=0)
    assert seen == [1, 2, 3, 4] and report.rendered == 4 and report.skipped == 1
    lines = storage.read_text("index.jsonl").splitlines()
    assert sorted(json.loads(line)["frame"] for line in lines) == list(range(5)), "each exactly once"


@pytest.fixture
def unrendered_spec(tmp_path, monkeypatch):
    """A 2-frame spec (output: tmp_path/out) whose rendering, should it start, fails the test."""
    pytest.importorskip("fsspec")

    def no_render(*args, **kwargs):
        raise AssertionError("rendering started")

    monkeypatch.setattr(runner, "_init_worker", no_render)
    return load_spec(_write_spec(tmp_path, frames=2))


def test_an_unknown_url_protocol_fails_before_rendering(unrendered_spec, tmp_path) -> None:
    with pytest.raises(IzbValueError, match="'nosuchproto'"):
        generate(unrendered_spec.with_output("nosuchproto://bucket/run"), progress=False)
    assert not (tmp_path / "out").exists()


def test_a_memory_url_with_worker_processes_fails_before_rendering(
    unrendered_spec, memory_url, tmp_path
) -> None:
    with pytest.raises(IzbValueError, match="inside this process"):
        generate(unrendered_spec.with_output(memory_url), workers=2, progress=False)
    assert not (tmp_path / "out").exists()


def test_a_url_without_fsspec_says_how_to_install_it(unrendered_spec, monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "fsspec", None)  # as if fsspec were not installed
    with pytest.raises(IzbValueError, match="pip install fsspec"):
        generate(unrendered_spec.with_output("s3://bucket/run"), progress=False)
    assert not (tmp_path / "out").exists()


def test_a_url_in_a_spec_is_kept_and_refused_by_the_cli(tmp_path) -> None:
    pytest.importorskip("fsspec")
    (tmp_path / "spec.toml").write_text(
        SPEC.format(frames=1, methods='["izb"]').replace('"out"', '"bad://x"')
    )
    assert load_spec(tmp_path / "spec.toml").out_url == "bad://x"  # URLs are not resolved
    result = _run_cli("dataset", str(tmp_path / "spec.toml"), "--no-progress")
    assert result.returncode == 2 and "'bad'" in result.stderr, result.stderr


@pytest.fixture(params=["local", "memory"])
def storage(request, tmp_path, memory_url):
    """Local and memory:// storage, each with an empty frames/ folder."""
    storage = LocalStorage(tmp_path) if request.param == "local" else storage_for(memory_url)
    storage.makedirs("frames")
    return storage


def test_a_failed_write_leaves_no_file(storage) -> None:
    def broken(path: Path) -> None:
        path.write_bytes(b"half a fi")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        storage.write("frames/a.png", broken)
    assert storage.files("frames") == set()


def test_a_second_write_replaces_the_file(storage) -> None:
    storage.write_bytes("frames/a.png", b"whole")
    storage.write_bytes("frames/a.png", b"replaced")
    assert storage.files("frames") == {"frames/a.png"} and storage.read_text("frames/a.png") == "replaced"


def test_a_local_write_syncs_once(tmp_path, monkeypatch) -> None:
    synced: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd) or real(fd))
    storage = LocalStorage(tmp_path)
    storage.write("a.png", lambda path: path.write_bytes(b"whole"))
    assert len(synced) == 1
    # A writer that syncs its file itself (image_io's do) is not synced again.
    storage.write("b.png", lambda path: path.write_bytes(b"whole"), synced=True)
    assert len(synced) == 1 and (tmp_path / "b.png").read_bytes() == b"whole"


def test_reading_a_missing_file_gives_none(storage) -> None:
    assert storage.read_text("frames/missing.png") is None


@pytest.mark.gl
def test_cli_out_accepts_a_file_url(tmp_path, gl_context) -> None:
    pytest.importorskip("fsspec")
    spec = _write_spec(tmp_path, frames=2)
    url = f"file://{tmp_path}/url-out"
    result = _run_cli("dataset", str(spec), "--out", url, "--no-progress", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["out"] == url and summary["rendered"] == 2
    records = [json.loads(line) for line in (tmp_path / "url-out" / "index.jsonl").read_text().splitlines()]
    assert [r["files"]["exr"] for r in records] == ["frames/000000_izb.exr", "frames/000001_izb.exr"]
    assert sorted(p.name for p in (tmp_path / "url-out" / "frames").iterdir()) == [
        f"{i:06d}_izb.{ext}" for i in range(2) for ext in ("exr", "png")
    ]


def test_storage_options_reach_the_filesystem(tmp_path, memory_url, monkeypatch) -> None:
    pytest.importorskip("fsspec")
    import fsspec.core

    seen: list[dict] = []
    real = fsspec.core.url_to_fs

    def spy(url, **options):
        seen.append(options)
        return real(url)

    monkeypatch.setattr(fsspec.core, "url_to_fs", spy)
    text = SPEC.format(frames=1, methods='["izb"]').replace('"out"', f'"{memory_url}"')
    (tmp_path / "spec.toml").write_text(
        text.replace("[output]", "[output]\nstorage_options = { anon = true }")
    )
    spec = load_spec(tmp_path / "spec.toml")
    assert spec.storage_options == {"anon": True}
    assert isinstance(spec.storage(), FsspecStorage) and seen[-1] == {"anon": True}
    assert spec.with_output(tmp_path / "local").storage_options == {}  # options belong to URLs
    (tmp_path / "bad.toml").write_text(
        text.replace(f'"{memory_url}"', '"out"').replace(
            "[output]", "[output]\nstorage_options = { anon = true }"
        )
    )
    with pytest.raises(SpecError, match="storage_options"):
        load_spec(tmp_path / "bad.toml")

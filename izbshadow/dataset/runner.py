"""Generate a dataset on this machine: resumable, atomic, optionally in several processes.

Every file is written to a temporary name and renamed, and a frame's index records are
appended only after its files are in place, so a killed run leaves no truncated image and a
re-run skips exactly the frames that are complete. ``index.jsonl`` holds one JSON record per
(frame, method): its inputs, settings, files, counters and timings.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .frames import SceneCache, frame_files, render_frame
from .spec import DatasetSpec, load_spec

INDEX = "index.jsonl"


@dataclass(frozen=True)
class GenerateReport:
    total: int  # frames in the spec
    rendered: int  # frames rendered by this run
    skipped: int  # frames already complete
    seconds: float

    @property
    def frames_per_second(self) -> float:
        return self.rendered / self.seconds if self.seconds > 0 else 0.0


def load_index(spec: DatasetSpec) -> dict[tuple[int, str], dict[str, Any]]:
    """Complete records of an earlier run, by (frame, method): unreadable lines (a run killed
    mid-write) and records whose files are gone are dropped; the index is rewritten clean."""
    path = spec.out_dir / INDEX
    records: dict[tuple[int, str], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
                key = (int(rec["frame"]), str(rec["method"]))
            except (ValueError, KeyError, TypeError):
                continue
            if all((spec.out_dir / f).exists() for f in rec.get("files", {}).values()):
                records[key] = rec
    _rewrite_index(path, records.values())
    return records


def _rewrite_index(path: Path, records: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w") as f:
        for rec in sorted(records, key=lambda r: (r["frame"], r["method"])):
            f.write(json.dumps(rec) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def append_records(path: Path, records: list[dict[str, Any]]) -> None:
    """Append whole lines and sync them: a kill leaves at most one partial last line."""
    with open(path, "a") as f:
        for rec in records:
            f.write(json.dumps(rec) + "\n")
        f.flush()
        os.fsync(f.fileno())


def clean_stale_temporaries(spec: DatasetSpec) -> int:
    """Remove temporary files a killed run left behind; returns how many."""
    removed = 0
    for folder in (spec.out_dir, spec.out_dir / "frames"):
        if folder.is_dir():
            for path in folder.glob(".*.tmp-*"):
                path.unlink(missing_ok=True)
                removed += 1
    return removed


def pending_frames(spec: DatasetSpec, done: dict[tuple[int, str], dict[str, Any]]) -> list[int]:
    return [
        i
        for i in range(spec.frames)
        if not all(
            (i, m) in done and all(p.exists() for p in frame_files(spec, i, m).values()) for m in spec.methods
        )
    ]


# -- worker processes ---------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def _init_worker(spec: DatasetSpec, backend: str | None) -> None:
    from ..renderer import ShadowRenderer

    _WORKER["renderer"] = ShadowRenderer(*spec.size, backend=backend)
    _WORKER["spec"] = spec
    _WORKER["cache"] = SceneCache()


def _work(index: int) -> list[dict[str, Any]]:
    return render_frame(_WORKER["renderer"], _WORKER["spec"], index, _WORKER["cache"])


def generate(
    spec: DatasetSpec | str | Path | dict[str, Any],
    *,
    workers: int = 1,
    progress: bool = True,
    backend: str | None = None,
) -> GenerateReport:
    """Render every frame of ``spec`` that is not complete yet; see the module docstring.

    ``workers`` > 1 renders in that many processes, each with its own GL context.
    """
    import multiprocessing

    from tqdm import tqdm

    if not isinstance(spec, DatasetSpec):
        spec = load_spec(spec)
    if workers < 1:
        from ..errors import IzbValueError

        raise IzbValueError(f"workers must be >= 1, got {workers}")
    (spec.out_dir / "frames").mkdir(parents=True, exist_ok=True)
    clean_stale_temporaries(spec)
    done = load_index(spec)
    todo = pending_frames(spec, done)
    index_path = spec.out_dir / INDEX
    start = time.perf_counter()
    bar = tqdm(
        total=spec.frames,
        initial=spec.frames - len(todo),
        unit="frame",
        disable=not progress,
        desc=spec.out_dir.name,
    )
    rendered = 0

    def record(records: list[dict[str, Any]]) -> None:
        nonlocal rendered
        fresh = [r for r in records if (r["frame"], r["method"]) not in done]
        append_records(index_path, fresh)
        for r in fresh:
            done[(r["frame"], r["method"])] = r
        rendered += 1
        bar.update(1)
        bar.set_postfix(fps=f"{rendered / (time.perf_counter() - start):.2f}")

    try:
        if workers == 1 or len(todo) <= 1:
            _init_worker(spec, backend)
            try:
                for i in todo:
                    record(_work(i))
            finally:
                _WORKER.pop("renderer").release()
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(
                workers, mp_context=context, initializer=_init_worker, initargs=(spec, backend)
            ) as pool:
                for future in as_completed([pool.submit(_work, i) for i in todo]):
                    record(future.result())
    finally:
        bar.close()
    return GenerateReport(
        total=spec.frames,
        rendered=rendered,
        skipped=spec.frames - len(todo),
        seconds=time.perf_counter() - start,
    )

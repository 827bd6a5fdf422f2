"""A developer tool for refactorings (not a test): record a hash of every mask a command
renders, and compare two recordings, to show that a change left every mask bit for bit as it was.

    python tests/mask_hashes.py record before.jsonl -- python -m pytest -q tests/test_correctness.py
    python tests/mask_hashes.py record before.jsonl -- \
        python bench/ablation.py --size 480x270 --repeats 1 --no-docs
    (change the code, record after.jsonl the same way)
    python tests/mask_hashes.py compare before.jsonl after.jsonl

``record`` runs the command with every ``ShadowRenderer.render`` wrapped (through a
``sitecustomize`` module on PYTHONPATH): one JSON line per render, in call order, with the
sha1 of ``visibility`` and ``valid`` and the work counters. ``compare`` pairs the lines in
order and counts the renders whose masks differ, and those whose counters differ.
Multi-sample renders and the compute walk count their visibility tests in an order the
threads decide, so that counter may differ between two runs of the same code.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
from pathlib import Path

HOOK = """
import hashlib, json, os
import izbshadow

_log = os.environ["IZBSHADOW_MASK_HASHES"]
COUNTERS = ("izb_nodes", "visibility_tests", "max_list_length", "overflow")
_render = izbshadow.ShadowRenderer.render


def render(self, *args, **kwargs):
    res = _render(self, *args, **kwargs)
    record = {
        "test": os.environ.get("PYTEST_CURRENT_TEST", ""),
        "shape": list(res.visibility.shape),
        "visibility": hashlib.sha1(res.visibility.tobytes()).hexdigest(),
        "valid": hashlib.sha1(res.valid.tobytes()).hexdigest(),
        "counters": {k: res.counters[k] for k in COUNTERS},
    }
    with open(_log, "a") as out:
        out.write(json.dumps(record) + "\\n")
    return res


izbshadow.ShadowRenderer.render = render
"""


def record(out: Path, command: list[str]) -> int:
    out = out.resolve()
    out.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory() as hook_dir:
        (Path(hook_dir) / "sitecustomize.py").write_text(HOOK)
        env = dict(os.environ, IZBSHADOW_MASK_HASHES=str(out))
        env["PYTHONPATH"] = os.pathsep.join(p for p in (hook_dir, env.get("PYTHONPATH", "")) if p)
        code = subprocess.call(command, env=env)
    renders = len(out.read_text().splitlines()) if out.exists() else 0
    print(f"recorded {renders} renders to {out} (command exited {code})")
    return code


def compare(before: Path, after: Path) -> int:
    a = [json.loads(line) for line in before.read_text().splitlines()]
    b = [json.loads(line) for line in after.read_text().splitlines()]
    pairs = list(zip(a, b, strict=False))

    def image(r: dict[str, object]) -> tuple[object, ...]:
        return (r["shape"], r["visibility"], r["valid"])

    masks = [i for i, (x, y) in enumerate(pairs) if image(x) != image(y)]
    counters = [i for i, (x, y) in enumerate(pairs) if x["counters"] != y["counters"]]
    names = sorted({k for i in counters for k, v in a[i]["counters"].items() if v != b[i]["counters"][k]})
    print(f"{len(a)} and {len(b)} renders; masks differ in {len(masks)};", end=" ")
    print(f"counters differ in {len(counters)}", names)
    for i in masks[:10]:
        print(f"  render {i}: {a[i]['test'] or '(no test)'}")
    return 1 if masks or len(a) != len(b) else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="action", required=True)
    rec = sub.add_parser("record", help="run a command, hashing every render's masks")
    rec.add_argument("out", type=Path)
    rec.add_argument("command", nargs=argparse.REMAINDER, help="-- then the command")
    cmp = sub.add_parser("compare", help="compare two recordings render by render")
    cmp.add_argument("before", type=Path)
    cmp.add_argument("after", type=Path)
    args = parser.parse_args(argv)
    if args.action == "record":
        command = args.command[1:] if args.command[:1] == ["--"] else args.command
        if not command:
            parser.error("record needs a command after --")
        return record(args.out, command)
    return compare(args.before, args.after)


if __name__ == "__main__":
    raise SystemExit(main())

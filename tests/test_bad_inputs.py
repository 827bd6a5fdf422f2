"""The bad-input corpus (tests/bad_inputs.py): every case renders correctly (against Embree)
or raises a typed error that says what to change; never a crash, a hang or a GL error.

The cases that render are checked against Embree (``reference``); those that must raise are
not, and run without embreex."""

from __future__ import annotations

import numpy as np
import pytest
from bad_inputs import cases

import izbshadow as izb
from izbshadow import errors, reference

pytestmark = [pytest.mark.gl]

CASES = cases()
PARAMS = [
    pytest.param(c, id=c.name, marks=[pytest.mark.reference] if c.expect == "renders" else []) for c in CASES
]


def _exception(name: str) -> type[BaseException]:
    return getattr(errors, name, None) or {"ValueError": ValueError}[name]


def _render(renderer, case, spp: int):
    inputs = case.build()
    renderer.resize(*inputs["size"])
    base = inputs.get("settings")
    if base is None:
        side = max(16, max(inputs["size"]) // 2)
        base = (
            izb.Settings(spp=32, insertion="exact", cascades=1, light_resolution=min(side, 1024))
            if spp > 1
            else izb.Settings(light_resolution=256)
        )
    settings = base.replace(spp=spp) if base.spp != spp else base
    return inputs, renderer.render(inputs["scene"], inputs["camera"], inputs["light"], settings)


@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("case", PARAMS)
def test_bad_input(renderer, case, spp, report_rate) -> None:
    if spp not in case.spp:
        pytest.skip(f"{case.name} is not a multi-sample case")
    if case.expect != "renders":
        with pytest.raises(_exception(case.expect), match=case.match) as info:
            _render(renderer, case, spp)
        report_rate(f"{case.name} ({spp} spp): {type(info.value).__name__}: {info.value}")
        return
    inputs, res = _render(renderer, case, spp)
    truth = reference.visibility(inputs["scene"], res, inputs["light"])
    rate = reference.agreement(res.visibility, truth, res.valid, spp=spp)
    report_rate(f"{case.name} ({spp} spp): renders, {res.valid.sum()} valid px, agreement {rate * 100:.3f} %")
    assert rate >= (0.999 if spp == 1 else 0.995)
    if "dropped" in case.notes:
        assert res.counters["dropped_degenerate"] == case.notes["dropped"]
    if case.notes.get("all_lit"):
        assert (res.visibility == (1 << spp) - 1).all()
    if "same_as" in case.notes:
        twin = next(c for c in CASES if c.name == case.notes["same_as"])
        _, other = _render(renderer, twin, spp)
        assert np.array_equal(other.visibility, res.visibility)

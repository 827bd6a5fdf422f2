"""Golden references live beside the test file that asks, whichever of pytest's default
``python_files`` patterns (``test_*.py``, ``*_test.py``) names it. No GL needed."""

from __future__ import annotations

import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest

from izbshadow.testing import GoldenMismatch, assert_matches_golden, golden_dir_for, is_test_file

pytest_plugins = ["pytester"]

INNER_TEST = """\
import threading
from pathlib import Path

import pytest

from izbshadow.testing import GoldenMismatch, assert_matches_golden, golden_dir_for

import golden_helper

HERE = Path(__file__).resolve().parent / "golden"


def test_direct():
    assert golden_dir_for() == HERE


def test_through_a_helper_module():
    assert golden_helper.where() == HERE


def test_running_item_when_no_frame_names_a_test_file():
    found = []
    thread = threading.Thread(target=golden_helper.collect, args=(found,))
    thread.start()
    thread.join()
    assert found == [HERE]


def test_request(request):
    assert golden_dir_for(request) == HERE


def test_missing_reference_names_the_folder():
    with pytest.raises(GoldenMismatch) as info:
        assert_matches_golden("nothing", object())
    assert str(HERE / "nothing.exr") in str(info.value)
"""

HELPER = """\
from izbshadow.testing import golden_dir_for


def where():
    return golden_dir_for()


def collect(out):
    out.append(golden_dir_for())
"""


@pytest.mark.parametrize("filename", ["test_shapes.py", "shapes_test.py"])
def test_both_default_patterns(pytester: pytest.Pytester, filename: str) -> None:
    sub = pytester.mkdir("suite")
    (sub / filename).write_text(INNER_TEST)
    helpers = pytester.mkdir("helpers")  # elsewhere, and not a test module
    (helpers / "golden_helper.py").write_text(HELPER)
    pytester.syspathinsert(helpers)
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", str(sub / filename))
    result.assert_outcomes(passed=5)
    assert not (Path(str(pytester.path)) / "golden").exists()


def test_configured_python_files(pytester: pytest.Pytester) -> None:
    pytester.makeini("[pytest]\npython_files = check_*.py\n")
    pytester.makepyfile(
        check_custom=textwrap.dedent(
            """\
            from pathlib import Path

            from izbshadow.testing import golden_dir_for


            def test_custom():
                assert golden_dir_for() == Path(__file__).resolve().parent / "golden"
            """
        )
    )
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("test_a.py", True),
        ("a_test.py", True),
        ("conftest.py", True),
        ("helpers.py", False),
        ("a_test.pyc", False),
        ("latest.py", False),
    ],
)
def test_is_test_file(name: str, expected: bool) -> None:
    assert is_test_file(Path("/x") / name, ("test_*.py", "*_test.py")) is expected


HERE = Path(__file__).resolve().parent / "golden"


def test_this_file() -> None:
    assert golden_dir_for() == HERE


def test_this_request(request: pytest.FixtureRequest) -> None:
    assert golden_dir_for(request) == HERE


def test_a_test_files_path(tmp_path: Path) -> None:
    assert golden_dir_for(tmp_path / "pkg" / "x_test.py") == (tmp_path / "pkg").resolve() / "golden"


def test_a_requests_node(tmp_path: Path) -> None:
    node = SimpleNamespace(node=SimpleNamespace(path=tmp_path / "y_test.py"))
    assert golden_dir_for(node) == tmp_path.resolve() / "golden"


def test_assert_matches_golden_takes_a_request(tmp_path: Path) -> None:
    request = SimpleNamespace(path=tmp_path / "sub" / "thing_test.py")
    with pytest.raises(GoldenMismatch) as info:
        assert_matches_golden("absent", object(), request=request, update=False)
    assert str(tmp_path.resolve() / "sub" / "golden" / "absent.exr") in str(info.value)


def test_a_directory_request_has_its_own_golden_folder(tmp_path) -> None:
    """A package- or session-scoped request names a directory, not a file in it."""

    assert golden_dir_for(tmp_path) == tmp_path.resolve() / "golden"

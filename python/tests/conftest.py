"""Shared set-up of the Python module's tests (run by CTest: tests/CMakeLists.txt).

Environment: SINEW_PYTHON_DIR (the built module), SINEW_BINARY (the CLI), SINEW_FIXTURE (the
directory make_fixture.py filled), SINEW_TEST_TMP (scratch space).
"""
import os
import sys

import pytest

sys.path.insert(0, os.environ.get("SINEW_PYTHON_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "build", "python")))


def _env(name):
    value = os.environ.get(name)
    if not value:
        raise RuntimeError("%s is not set (run these tests through ctest)" % name)
    return value


@pytest.fixture(scope="session")
def fixture_dir():
    d = _env("SINEW_FIXTURE")
    if not os.path.exists(os.path.join(d, "fixture.json")):
        raise RuntimeError("%s: no fixture (ctest runs python_fixture first)" % d)
    return d


@pytest.fixture(scope="session")
def sinew_binary():
    return _env("SINEW_BINARY")


@pytest.fixture()
def scratch(tmp_path_factory):
    base = os.environ.get("SINEW_TEST_TMP")
    if base:
        os.makedirs(base, exist_ok=True)
        import tempfile
        return tempfile.mkdtemp(prefix="py_", dir=base)
    return str(tmp_path_factory.mktemp("py"))

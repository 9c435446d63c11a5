import os
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import fmpy_compat  # noqa: E402

fmpy_compat.patch()


@pytest.fixture(scope="session")
def fmu_path():
    p = pathlib.Path(os.environ.get("FMU_PATH", REPO / "target" / "fmu" / "FractionalIsolator.fmu"))
    if not p.exists():
        pytest.fail(f"{p} not found: build it first with scripts/build-fmu (scripts/test does)")
    return str(p)


@pytest.fixture(scope="session")
def fmu3_path(fmu_path):
    """The FMI 3.0 archive scripts/build-fmu writes next to the FMI 2.0 one."""
    p = pathlib.Path(fmu_path).parent / "FractionalIsolator-fmi3.fmu"
    if not p.exists():
        pytest.fail(f"{p} not found: scripts/build-fmu writes it next to {fmu_path}")
    return str(p)


@pytest.fixture(scope="session")
def unzipped3(fmu3_path, tmp_path_factory):
    from fmpy import extract

    return extract(fmu3_path, str(tmp_path_factory.mktemp("fmu3")))


@pytest.fixture(scope="session")
def unzipped(fmu_path, tmp_path_factory):
    from fmpy import extract

    return extract(fmu_path, str(tmp_path_factory.mktemp("fmu")))


def pytest_terminal_summary(terminalreporter):
    """The platform runs' evidence (tests/python/test_platforms.py: which binary ran where and
    whether its output bits equal linux64's), printed even under -q so that CI's log shows it."""
    mod = sys.modules.get("test_platforms")
    lines = getattr(mod, "REPORT", None)
    if lines:
        terminalreporter.section("platforms (issue 23)")
        for line in lines:
            terminalreporter.write_line(line)

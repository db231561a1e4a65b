"""Fixtures of the armpc Python tests: the armpc tool built beside the module and the shipped
examples (tests/python/CMakeLists.txt passes both through the environment)."""
import os
import pathlib
import subprocess

import pytest


@pytest.fixture(scope="session")
def examples():
    return pathlib.Path(os.environ.get("ARMPC_SOURCE_DIR", pathlib.Path(__file__).parents[3])) / "deploy" / "examples"


@pytest.fixture(scope="session")
def armpc_tool():
    """Run `armpc ARGS...`; returns the completed process (stdout, stderr, returncode)."""
    exe = os.environ.get("ARMPC_CLI_EXE")
    if not exe:
        pytest.fail("ARMPC_CLI_EXE is not set (run the suite through ctest)")

    def run(*args, check=True):
        p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"armpc {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
        return p

    return run

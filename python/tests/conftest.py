"""Shared fixtures of the Python tests. Run through CTest (`ctest --test-dir build`), which
sets PYTHONPATH to build/python and DEBUNCH_CLI to the debunch executable; by hand:

    PYTHONPATH=build/python DEBUNCH_CLI=build/debunch /usr/bin/python3 -m pytest -q python/tests
"""
import csv
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest

import debunch

SOURCE_DIR = pathlib.Path(__file__).resolve().parents[2]


def _find_cli():
    path = os.environ.get("DEBUNCH_CLI")
    if path:
        return pathlib.Path(path)
    for candidate in ("build/debunch", "build-py/debunch"):
        p = SOURCE_DIR / candidate
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="session")
def cli():
    path = _find_cli()
    if path is None or not path.is_file():
        pytest.fail("the debunch CLI is not built (set DEBUNCH_CLI to its path)")
    return path


@pytest.fixture(scope="session")
def run_cli(cli):
    def run(*args):
        proc = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
        assert proc.returncode == 0, f"debunch {' '.join(map(str, args))} failed:\n{proc.stderr}"
        return proc
    return run


def read_visits_csv(path):
    """visits.csv as a dict of arrays: ints for the index columns, exact doubles (float()
    reads the shortest round-trip text back to the same double), NaN for empty cells."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    assert tuple(header) in (debunch.VISITS_COLUMNS, debunch.VISITS_COLUMNS + debunch.RIDER_COLUMNS)
    cols = {}
    for c, name in enumerate(header):
        values = [r[c] for r in rows]
        if name in ("bus", "visit", "trip", "station") + debunch.RIDER_COLUMNS:
            cols[name] = np.array([int(v) for v in values], dtype=np.int64)
        else:
            cols[name] = np.array([float(v) if v != "" else math.nan for v in values])
    return cols


def assert_tables_identical(a, b, columns=debunch.VISITS_COLUMNS):
    for name in columns:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.shape == y.shape, f"column {name}: {x.shape} vs {y.shape}"
        same = (x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind == "f" else (x == y)
        if not np.all(same):
            k = int(np.argmin(same))
            raise AssertionError(f"column {name} differs first at row {k}: {x[k]!r} vs {y[k]!r}")

"""Shared fixtures: small formations with known closed-form properties."""

from __future__ import annotations

import copy
import sys
from typing import Any

import pytest

from bearingcert.model import Formation, formation_from_dict

@pytest.fixture(autouse=True)
def _close_figures():
    """Every test starts and ends with no open pyplot figure: a figure left open by one test
    would add up to matplotlib's "more than 20 figures" warning (an error here) in another."""
    yield
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")


SQUARE: dict[str, Any] = {
    "name": "square-diagonals",
    "description": "Unit square with both diagonals, leaders 1 and 2 adjacent.",
    "dimension": 2,
    "robots": [
        {"id": 1, "role": "leader", "target": [0, 0]},
        {"id": 2, "role": "leader", "target": [1, 0]},
        {"id": 3, "role": "follower", "target": [1, 1], "initial": [1.3, 1.4]},
        {"id": 4, "role": "follower", "target": [0, 1], "initial": [-0.2, 1.3]},
    ],
    "edges": [[1, 2], [2, 3], [3, 4], [4, 1], [1, 3], [2, 4]],
    "gains": {"a": 10, "b": 1},
    "simulation": {"horizon": 10},
}


def make_spec(base: dict[str, Any] = SQUARE, **changes: Any) -> dict[str, Any]:
    """Return a deep copy of ``base`` with top-level fields replaced."""
    data = copy.deepcopy(base)
    data.update(copy.deepcopy(changes))
    return data


@pytest.fixture
def square_dict() -> dict[str, Any]:
    """The square-with-diagonals spec as plain data (lambda_min = 1 - 1/sqrt(2))."""
    return make_spec()


@pytest.fixture
def square(square_dict: dict[str, Any]) -> Formation:
    """The square-with-diagonals formation."""
    return formation_from_dict(square_dict)


# certificates the figure tests share (test_plot.py, test_figure_layout.py): computed once a session


@pytest.fixture(scope="session")
def plot_square():
    """The square over 3 s: certified, so its bound is proven."""
    from bearingcert.certificate import certify

    return certify(formation_from_dict(make_spec(gains={"a": 20, "b": 2},
                                                 simulation={"horizon": 3})))


@pytest.fixture(scope="session")
def plot_unproven():
    """paper-case1 over a short horizon: no invariant ball covers its start, the region is empty."""
    from bearingcert.certificate import certify
    from bearingcert.model import load_formation

    return certify(load_formation("paper-case1"), horizon=4)

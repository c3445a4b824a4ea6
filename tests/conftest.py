"""Shared pytest configuration.

`make test` spreads the test files over the machine's cores with pytest-xdist (`-n N --dist loadfile`: every file runs
whole in one process, so a file's tests keep their order and their shared folders). The makespan is then at least the
longest file's time, so a test marked `long` is collected first: its file is handed out first and the other files share
the remaining workers while it runs. The notebooks (nbval's items, in the same session) come next, since each takes
5-15 s, and the short test files fill in behind them. Without xdist the order changes, nothing else.

The fixtures below are what several test files would otherwise set up by hand: a seeded numpy generator (``rng``) and
the fake records builder of ``tests/_fakes.py`` drawing from it (``make_records``).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "long: takes minutes; collected first so that its file starts first under xdist")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    def start(item: pytest.Item) -> tuple[bool, bool]:
        return item.get_closest_marker("long") is None, item.path.suffix != ".ipynb"

    items[:] = sorted(items, key=start)  # stable: the order is kept otherwise


@pytest.fixture
def rng() -> np.random.Generator:
    """A numpy generator seeded 0, fresh for each test: its draws never depend on which tests ran before it."""
    return np.random.default_rng(0)


@pytest.fixture
def make_records(rng):
    """``_fakes.fake_records`` drawing from this test's ``rng``: ``make_records(levels, **options)`` -> setting name ->
    FakeRecords, scores ``(runs, episodes)`` around each level (its docstring says the shapes, units and options)."""
    from _fakes import fake_records

    return functools.partial(fake_records, rng=rng)

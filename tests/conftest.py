"""Shared pytest configuration.

`make test` spreads the test files over the machine's cores with pytest-xdist (`-n N --dist loadfile`: every file runs
whole in one process, so a file's tests keep their order and their shared folders). The makespan is then at least the
longest file's time, so a test marked `long` is collected first: its file is handed out first and the other files share
the remaining workers while it runs. The notebooks (nbval's items, in the same session) come next, since each takes
5-15 s, and the short test files fill in behind them. Without xdist the order changes, nothing else.
"""

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "long: takes minutes; collected first so that its file starts first under xdist")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    def start(item: pytest.Item) -> tuple[bool, bool]:
        return item.get_closest_marker("long") is None, item.path.suffix != ".ipynb"

    items[:] = sorted(items, key=start)  # stable: the order is kept otherwise

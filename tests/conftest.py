"""The ``autopilot`` tests (real SITLs, slow) run only when selected: ``pytest -m autopilot``."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    expr = config.getoption("markexpr") or ""
    if "autopilot" in expr and "not autopilot" not in expr:
        return
    skip = pytest.mark.skip(
        reason="real autopilot SITL (PX4, ArduPilot): run with `pytest -m autopilot` and "
        "MFRL_PX4_BIN / MFRL_ARDUPILOT_BIN set (docs/flying.md)"
    )
    for item in items:
        if item.get_closest_marker("autopilot") is not None:
            item.add_marker(skip)

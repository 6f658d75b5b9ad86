"""Shared fixtures (an isolated Zenoh network and hub per test) and the session's exit hook.

Helpers that tests import by name live in tests/helpers, not here.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator

import pytest
from hypothesis import settings as hypothesis_settings

from tests.helpers.net import Net, free_port

# `ci` (the default) keeps hypothesis's own defaults; `--hypothesis-profile deep` runs ten times
# the examples, and the fuzz test (tests/integration/test_fuzz.py) 10,000 messages per key.
hypothesis_settings.register_profile("ci")
hypothesis_settings.register_profile("deep", max_examples=1000)
hypothesis_settings.load_profile("ci")


@pytest.fixture
def net() -> Net:
    return Net(free_port())


@pytest.fixture
def hub(net: Net) -> Iterator[object]:
    """A router-mode hub session on this test's endpoint, as `deixis up` runs one."""
    from services.runtime.session import open_hub

    settings = net.settings()
    session = open_hub(settings.zenoh)
    yield session
    session.close()


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave without waiting on Zenoh's threads: a session a failed test leaked can otherwise
    block interpreter exit for ever (the most reported zenoh-python shutdown problem)."""
    if _EXIT_STATUS and os.environ.get("DEIXIS_TEST_HARD_EXIT", "1") == "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])

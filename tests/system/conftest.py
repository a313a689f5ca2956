"""What the system tests share: an HTTP client on the API of the test's own `system` (each
module starts its own, on ports and a prefix of its own)."""

from __future__ import annotations

import httpx
import pytest


@pytest.fixture
def http(system):
    with httpx.Client(base_url=system.api_url, timeout=60) as c:
        yield c

"""Fixtures of the detection tests: the shared folder of real logs, located as the ingest tests do
(``COPACC_SHARED_DATA`` or ``<project root>/../shared/data``; skip when absent, fail under
``COPACC_REQUIRE_SHARED_DATA=1``) — see ``tests/data/ingest/conftest.py``."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.data.ingest.conftest import require_path, shared_data_path


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the shared real-data folder (skips, or fails if required, when it is absent)."""
    return require_path(shared_data_path(), "shared data folder")

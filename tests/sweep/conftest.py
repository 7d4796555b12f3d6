"""Fixtures of the sweep tests: one 2-worker local Dask cluster for the whole module set."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

#: Seconds a test waits for a local cluster's workers: starting worker processes takes seconds on
#: an idle machine and can take minutes on a loaded one; a real stall still fails (pytest-timeout).
CLUSTER_START_TIMEOUT = 300


@pytest.fixture(scope="session")
def dask_client() -> Iterator[Any]:
    """A client on a local cluster of 2 worker processes with 1 thread each."""
    from cosim.sweep.execution import dask_client as make_client

    with make_client(workers=2) as client:
        yield client


@pytest.fixture
def client(dask_client: Any) -> Any:
    """The session client, with both workers up (a previous test may have killed one)."""
    dask_client.wait_for_workers(2, timeout=CLUSTER_START_TIMEOUT)
    return dask_client


@pytest.fixture
def own_client() -> Iterator[Any]:
    """A client on a new 2-worker local cluster, for tests that kill workers on purpose."""
    from cosim.sweep.execution import dask_client as make_client

    with make_client(workers=2) as client:
        client.wait_for_workers(2, timeout=CLUSTER_START_TIMEOUT)
        yield client

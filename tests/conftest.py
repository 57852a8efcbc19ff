"""Test-suite wide set-up: host-only DDS for every process, one ROS_DOMAIN_ID per test, and a
SIGINT the child processes can receive."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest

from tow_common.middleware import DomainLease, apply_host_only

apply_host_only()

# A shell without job control starts a background command with SIGINT ignored, and an ignored
# signal stays ignored across exec: every node and CLI the tests start would then ignore the
# SIGINT by which the tests stop them (Ctrl-C), and Python would not install its KeyboardInterrupt
# handler in them. Seen when the suite ran as `cmd &` from a script: `tow launch --live` and
# `tow sweep` ran on after SIGINT. With a handler here the children start with SIGINT at default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch, tmp_path) -> Iterator[int]:
    """A ROS_DOMAIN_ID of this test's own (1-100), exported so child processes inherit it.

    Leased (:class:`DomainLease`, a file lock per domain) for the test's length, so two test
    sessions on one host (two checkouts, or helpers beside CI) never share a domain: a pid-based
    pick did, and one session's graph read the other's ``/ship/pose``. ``tow launch`` leases its
    graphs' domains from 101-199."""
    with DomainLease(first=1, last=100) as lease:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain))
        monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
        yield lease.domain

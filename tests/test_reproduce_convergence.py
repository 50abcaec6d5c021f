"""The convergence rule (``exogait.server.reproduce.convergence``): Table 2's updates to
converge."""

import pytest

from exogait.server import reproduce as rp


def test_updates_to_converge_rule() -> None:
    assert rp.updates_to_converge([5.0, 3.0, 0.10, 0.104, 0.1], [0, 2, 6, 6, 6], 6) == 2
    assert rp.updates_to_converge([0.2, 0.106, 0.1], [6, 6, 6], 6) == 2  # 6% above the best
    assert rp.updates_to_converge([0.2, 0.104, 0.1], [6, 6, 6], 6) == 1  # within 5%
    assert rp.updates_to_converge([0.1, 0.2, 0.1], [6, 6, 6], 6) == 0  # a later stray
    assert rp.updates_to_converge([0.1, 3.0, 0.1], [5, 3, 6], 6) == 2  # first stable one
    assert rp.updates_to_converge([0.3, 0.1, 2.0], [6, 6, 3], 6) == 1  # the last fell
    assert rp.updates_to_converge([5.0, 4.0, 4.0], [0, 1, 1], 6) == 2  # never stable: stop
    with pytest.raises(ValueError):
        rp.updates_to_converge([], [], 6)

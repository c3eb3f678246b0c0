"""Today's campaign results, held bit for bit (see test_held_results): a 200-member batched campaign's
members and a ``--compare`` result of every law with its fault cases, margins and sweep; and within 1e-9
of the results before the law was written once over the member axis, but where members fly at the edge
of control (``held.EDGE_DEG``, ``held.FAULT_RTOL``)."""

import pytest

from support import held


@pytest.mark.parametrize("name", (held.CAMPAIGN, held.COMPARE))
def test_campaigns_give_their_held_results(name):
    held.check(name)

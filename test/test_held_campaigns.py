"""Today's campaign results, held bit for bit (see test_held_results): a 200-member batched campaign's
members and a ``--compare`` result of every law with its fault cases, margins and sweep."""

import pytest

from support import held


@pytest.mark.parametrize("name", (held.CAMPAIGN, held.COMPARE))
def test_campaigns_give_their_held_results(name):
    held.check(name)

"""Today's results, held bit for bit: every shipped scenario through run_sampled gives exactly the
record recorded in test/held/results.json (``python test/support/held.py --write`` records them).

A change that moves code between modules must leave every number where it was; one that is meant to
change results records them again and says which moved and why.
"""

import pytest

from support import held


@pytest.mark.parametrize("name", held.SCENARIOS)
def test_every_shipped_scenario_gives_its_held_record(name):
    held.check(name)

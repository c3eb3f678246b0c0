"""Today's results, held bit for bit: every shipped scenario through run_sampled gives exactly the
record recorded in test/held/results.json (``python test/support/held.py --write`` records them), and
stays within 1e-9 of what it gave before the law was written once over the member axis
(``held.BEFORE_ONE_LAW``: the sums' order moved them by rounding, 5e-12 at most).

A change that moves code between modules must leave every number where it was; one that is meant to
change results records them again and says which moved and why.
"""

import pytest

from support import held


@pytest.mark.parametrize("name", held.SCENARIOS)
def test_every_shipped_scenario_gives_its_held_record(name):
    held.check(name)

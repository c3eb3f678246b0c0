"""Today's ROS runs, held bit for bit (see test_held_results): ``run_all --in-process`` of the paper's
disturbed case and of the spacecraft, read back from the recording."""

import pytest

from support import held


@pytest.mark.parametrize("name", [f"in_process:{n}" for n in held.IN_PROCESS])
def test_the_in_process_stack_gives_its_held_recording(name):
    held.check(name)

"""The topics of a scenario's run, as its nodes and run_all's recorder have them."""

from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.systems import system_of


def topics_of(sc) -> SystemTopics:
    """``SystemTopics`` of a run of ``sc`` (its system's names, types and layouts)."""
    system = system_of(sc)
    return SystemTopics.of_run(system, system.build(sc))

"""The topics of a scenario's run, as its nodes and run_all's recorder have them."""

from smrac_ros.ros.system_topics import SystemTopics
from smrac_ros.systems import system_of


def topics_of(sc) -> SystemTopics:
    """``SystemTopics`` of a run of ``sc`` (its system's names, types and layouts)."""
    system = system_of(sc)
    return SystemTopics.of_run(system, system.build(sc))


def _aircraft() -> SystemTopics:
    from pathlib import Path

    from smrac_ros.scenario import Scenario
    return topics_of(Scenario.from_yaml(Path(__file__).resolve().parents[2] / "config" / "paper_disturbed.yaml"))


AIRCRAFT = _aircraft()                          # the paper's airplane's topics
WIRE = AIRCRAFT.codecs()                        # {topic: codec}, every topic but /clock
STATE_LAYOUT = AIRCRAFT.state_layout()
REFERENCE_LAYOUT = AIRCRAFT.reference_layout()

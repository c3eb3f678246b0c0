"""The Fast DDS profile of the node stack (config/fastdds_lockstep.xml), applied through the environment.

Fast DDS reads its XML profiles file from an environment variable when the process creates its
first participant, i.e. in ``rclpy.init()``. So the profile is chosen before that, in this
process's environment, which the node processes started by run_all inherit. A profile the user
has in place is always kept: the variable present in the environment (even empty), or, with the
variable unset, the file Fast DDS then loads from the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from smrac_ros.scenario import shipped_config

# Fast DDS 2.x (ROS 2 Jazzy) reads the first, Fast DDS 3.x the second; both are set alike.
PROFILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
LOCKSTEP_PROFILE = "fastdds_lockstep.xml"
# what Fast DDS 2.x / 3.x load from the working directory when the variable is unset
CWD_PROFILES = ("DEFAULT_FASTRTPS_PROFILES.xml", "DEFAULT_FASTDDS_PROFILES.xml")


class DdsProfileError(ValueError):
    """A DDS profile that cannot be used (names the option and the value)."""


def lockstep_profile() -> str:
    """Path of the shipped lockstep profile (source tree or ``share/smrac_ros/config``)."""
    return shipped_config(LOCKSTEP_PROFILE)


def use_dds_profile(choice: Optional[str] = None) -> Optional[str]:
    """Choose the Fast DDS profile of this process (and of the processes it starts).

    Parameters
    ----------
    choice : str, optional
        ``None``: keep a profile already set in the environment (or a ``CWD_PROFILES`` file
        in the working directory), else use the shipped lockstep profile. A path: use that file. ``"none"``: Fast DDS's own defaults (the
        variables are set empty, so that the nodes started from here keep them so).

    Returns
    -------
    str or None
        The profile file in effect ("" or None: Fast DDS's defaults).

    Raises
    ------
    DdsProfileError
        ``choice`` (or the shipped profile) is not a readable file.
    """
    option = "--dds-profile"          # where ``choice`` came from, for the error message
    if choice is None:
        for name in PROFILE_ENV:
            if name in os.environ:
                return os.environ[name]
        for name in CWD_PROFILES:
            if Path(name).is_file():
                return str(Path(name).resolve())
        choice, option = lockstep_profile(), "the shipped profile"
    elif choice == "none":
        for name in PROFILE_ENV:
            os.environ[name] = ""             # present: the node processes leave it alone
        return None
    path = Path(choice)
    if not path.is_file():
        raise DdsProfileError(f"{option}: no such file: {choice!r} (a Fast DDS XML profile, or 'none')")
    resolved = str(path.resolve())
    for name in PROFILE_ENV:
        os.environ[name] = resolved
    return resolved

"""ament_python package definition of smrac_ros.

Runtime dependencies are declared in package.xml (for rosdep / a ROS install) and pinned, for the
pip path, in requirements.txt, which scripts/_bootstrap and CI install.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "smrac_ros"

NODES = ["reference_node", "plant_node", "controller_node"]
TOOLS = ["run_all", "simulate", "replay", "report", "campaign"]
SYSTEM_TOOLS = {"identify": "aircraft.identify"}       # a system's own tools live in its folder


def _entry(name, module):
    return f"{name} = {PACKAGE}.{module}:main"


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={f"{PACKAGE}.aircraft": ["sets.yaml"]},        # the parameter sets, read at runtime
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="smrac_ros team",
    maintainer_email="smrac-ros@example.com",
    description="Structured Model Reference Adaptive Control (Subbarao & Junkins) as a ROS 2 node stack.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [_entry(n, f"nodes.{n}") for n in NODES]
        + [_entry(t, f"tools.{t}") for t in TOOLS] + [_entry(t, m) for t, m in SYSTEM_TOOLS.items()],
    },
)

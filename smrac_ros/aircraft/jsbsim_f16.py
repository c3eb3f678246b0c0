"""JSBSim's F-16 with its surfaces commanded directly (issue #12 groundwork).

JSBSim (PyPI ``jsbsim``, LGPL) ships an F-16 (``aircraft/f16/f16.xml``, labelled GPL, built on NASA
TP-1538 wind-tunnel tables). Its stock flight-control system (a stability augmentation with PIDs)
runs inside every ``run()`` and overwrites written surface positions. ``direct_model`` derives,
at run time from the installed file, a copy whose Roll, Pitch and Yaw channels are replaced by a
direct path ``position = clip(smrac/<surface>-cmd-rad)``, and adds three body moments for the
scenario's disturbance; aerodynamics, mass balance, propulsion, ground reactions, the stock
external forces and the other channels (flaps, leading-edge flap, gear, throttle, speedbrake)
stay as installed (a test compares them). **Nothing derived from f16.xml is in this repository**:
the copy is written into a cache folder (``$SMRAC_CACHE`` or ``~/.cache/smrac_ros``), keyed by a
hash of the installed file.

The stock Roll channel also writes ``fcs/flaperon-mix-rad``, which the lift and drag tables read:
there it is -2.86 x the aileron (the left and right flaperon sums cancel the trailing-edge flap
and double the aileron: symmetric lift from a roll input, which looks like a sign error in the
file). The direct channel writes 0 (the trailing-edge flap is retracted above 250 kt, where we fly).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, Optional

MODEL = "f16_direct"
TRANSFORM_VERSION = 2            # bump when the derived file changes: a new cache entry
SURFACES = ("aileron", "rudder", "elevator")           # our order (u = [aileron, rudder, elevator])
# the stock channels' ranges [rad] (the aerosurface_scale ranges of f16.xml), the hard stops
STOCK_RANGE = {"aileron": 0.375, "elevator": 0.436, "rudder": 0.524}
REPLACED_CHANNELS = ("Roll", "Pitch", "Yaw")
UNTOUCHED_SECTIONS = ("metrics", "mass_balance", "propulsion", "aerodynamics", "ground_reactions")
# the scenario's disturbance d (rad/s^2 on p', q', r') enters as body moments I d, three
# <moment> elements added after the stock external forces (pushback, hook), which stay as they are
DISTURBANCE_AXES = ("roll", "pitch", "yaw")


class JSBSimModelError(RuntimeError):
    """The installed JSBSim or its F-16 cannot be used (one-line message)."""


def installed_root() -> Path:
    """JSBSim's data folder in the installed wheel."""
    try:
        import jsbsim
    except ImportError as exc:
        raise JSBSimModelError(f"plant.backend jsbsim: the jsbsim package is not installed ({exc})") from None
    return Path(jsbsim.get_default_root_dir())


SUPPORTED_AIRCRAFT = ("f16",)


def check_aircraft(name: str) -> None:
    """Refuse (``JSBSimModelError``) an aircraft this backend cannot fly, saying whether JSBSim has it at all."""
    if name in SUPPORTED_AIRCRAFT:
        return
    installed = sorted(p.name for p in (installed_root() / "aircraft").iterdir() if (p / f"{p.name}.xml").is_file())
    if name in installed:
        raise JSBSimModelError(f"plant.aircraft: {name!r} is installed with JSBSim, but only {list(SUPPORTED_AIRCRAFT)} "
                               f"has a direct-surface model and an identified structured model here")
    raise JSBSimModelError(f"plant.aircraft: {name!r} is not an aircraft of the installed JSBSim "
                           f"({installed_root() / 'aircraft'}: {', '.join(installed[:12])}{', ...' if len(installed) > 12 else ''}); "
                           f"supported: {list(SUPPORTED_AIRCRAFT)}")


def cache_root() -> Path:
    base = os.environ.get("SMRAC_CACHE") or os.path.join(os.environ.get("XDG_CACHE_HOME") or
                                                       os.path.expanduser("~/.cache"), "smrac_ros")
    return Path(base)


def _direct_channel(name: str, surface: str, extra=()) -> ET.Element:
    """``<channel>`` whose ``fcs/<surface>-pos-rad`` is the clipped external command."""
    ch = ET.Element("channel", name=f"{name} (smrac_ros: direct {surface} command)")
    g = ET.SubElement(ch, "pure_gain", name=f"fcs/{surface}-pos-rad")
    ET.SubElement(g, "input").text = f"smrac/{surface}-cmd-rad"
    ET.SubElement(g, "gain").text = "1.0"
    clip = ET.SubElement(g, "clipto")
    ET.SubElement(clip, "min").text = repr(-STOCK_RANGE[surface])
    ET.SubElement(clip, "max").text = repr(STOCK_RANGE[surface])
    for prop, source, gain in extra:        # properties other parts of the file read from this channel
        e = ET.SubElement(ch, "pure_gain", name=prop)
        ET.SubElement(e, "input").text = source
        ET.SubElement(e, "gain").text = repr(gain)
    return ch


def derive(stock_text: str) -> str:
    """The direct-surface aircraft file from the text of the installed f16.xml."""
    root = ET.fromstring(stock_text)
    fcs = root.find("flight_control")
    if fcs is None:
        raise JSBSimModelError("f16.xml: no <flight_control> section (an unexpected JSBSim version)")
    channels = {c.get("name"): c for c in fcs.findall("channel")}
    missing = [n for n in REPLACED_CHANNELS if n not in channels]
    if missing:
        raise JSBSimModelError(f"f16.xml: no flight-control channel {missing[0]!r} (an unexpected JSBSim version)")
    replacements = {
        "Roll": _direct_channel("Roll", "aileron", [("fcs/flaperon-mix-rad", "fcs/aileron-pos-rad", 0.0),
                                                   ("fcs/left-aileron-pos-rad", "fcs/aileron-pos-rad", 1.0),
                                                   ("fcs/right-aileron-pos-rad", "fcs/aileron-pos-rad", -1.0)]),
        "Pitch": _direct_channel("Pitch", "elevator", [("fcs/elevator-pos-norm", "fcs/elevator-pos-rad",
                                                        1.0 / STOCK_RANGE["elevator"])]),
        "Yaw": _direct_channel("Yaw", "rudder", [("fcs/rudder-pos-norm", "fcs/rudder-pos-rad", 1.0 / STOCK_RANGE["rudder"])]),
    }
    children = list(fcs)
    for i, child in enumerate(children):
        if child.tag == "channel" and child.get("name") in replacements:
            fcs.remove(child)
            fcs.insert(i, replacements[child.get("name")])
    ext = root.find("external_reactions")
    if ext is None:
        ext = ET.SubElement(root, "external_reactions")
    for axis, direction in zip(DISTURBANCE_AXES, ("1 0 0", "0 1 0", "0 0 1")):
        m = ET.SubElement(ext, "moment", name=f"smrac_disturbance_{axis}", frame="BODY")
        d = ET.SubElement(m, "direction")
        for tag, v in zip("xyz", direction.split()):
            ET.SubElement(d, tag).text = v
    for prop in ("smrac/aileron-cmd-rad", "smrac/elevator-cmd-rad", "smrac/rudder-cmd-rad"):
        ET.SubElement(fcs, "property").text = prop
    fcs.insert(0, ET.Comment(" Roll, Pitch and Yaw replaced by smrac_ros: surfaces commanded directly "))
    return ET.tostring(root, encoding="unicode")


def section_texts(text: str) -> Dict[str, str]:
    """The canonical XML of each untouched section (what a test holds equal to the installed file's)."""
    root = ET.fromstring(text)
    return {tag: ET.tostring(el, encoding="unicode") for tag in UNTOUCHED_SECTIONS for el in [root.find(tag)]
            if el is not None}


def direct_model(check: bool = True) -> Path:
    """A JSBSim root folder holding ``aircraft/f16_direct`` (built once per installed f16.xml).

    The rest (engine, systems, the F-16's own Systems folder) links to the installed wheel.
    ``check``: load the new file in a subprocess first (a JSBSim abort there cannot take this
    process down).
    """
    src = installed_root()
    stock = src / "aircraft" / "f16" / "f16.xml"
    try:
        stock_text = stock.read_text()
    except OSError as exc:
        raise JSBSimModelError(f"plant.backend jsbsim: cannot read {stock} ({exc.strerror})") from None
    key = hashlib.sha256(stock_text.encode() + str(TRANSFORM_VERSION).encode()).hexdigest()[:16]
    root = cache_root() / "jsbsim" / key
    target = root / "aircraft" / MODEL / f"{MODEL}.xml"
    if target.is_file():
        return root
    tmp = root.with_name(root.name + f".tmp{os.getpid()}")
    (tmp / "aircraft" / MODEL).mkdir(parents=True, exist_ok=True)
    for name in ("engine", "systems"):
        _link(src / name, tmp / name)
    if (src / "aircraft" / "f16" / "Systems").is_dir():
        _link(src / "aircraft" / "f16" / "Systems", tmp / "aircraft" / MODEL / "Systems")
    (tmp / "aircraft" / MODEL / f"{MODEL}.xml").write_text(derive(stock_text))
    if check:
        _check_loads(tmp)
    try:
        os.replace(tmp, root)
    except OSError:               # another process made it first
        pass
    return root


def _link(src: Path, dst: Path) -> None:
    if not dst.exists():
        dst.symlink_to(src, target_is_directory=True)


def _check_loads(root: Path) -> None:
    code = ("import jsbsim, sys; f = jsbsim.FGFDMExec(sys.argv[1]); f.set_debug_level(0); "
            f"assert f.load_model({MODEL!r}); f['ic/h-sl-ft'] = 5000; f['ic/vt-fps'] = 900; assert f.run_ic(); "
            "f.run()")
    r = subprocess.run([sys.executable, "-c", code, str(root)], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise JSBSimModelError(f"plant.backend jsbsim: the derived F-16 does not load in JSBSim ({last})")


def new_fdm(dt: float, root: Optional[Path] = None):
    """An FGFDMExec of the direct-surface F-16 at time step ``dt`` [s], fuel frozen, quiet."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")       # no start-up banner on stdout
    import jsbsim
    root = root or direct_model()
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    if not fdm.load_model(MODEL):
        raise JSBSimModelError(f"plant.backend jsbsim: JSBSim could not load {MODEL} from {root}")
    fdm.set_dt(dt)
    fdm["propulsion/fuel_freeze"] = 1
    fdm["gear/gear-cmd-norm"] = 0.0          # in flight: gear up (the file starts it down, on the ground)
    fdm["gear/gear-pos-norm"] = 0.0
    return fdm

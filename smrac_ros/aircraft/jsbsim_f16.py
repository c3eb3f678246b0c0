"""JSBSim's F-16 with its surfaces commanded directly (the jsbsim plant backend).

JSBSim (PyPI ``jsbsim``, LGPL) ships an F-16 (``aircraft/f16/f16.xml``, labelled GPL, built on NASA
TP-1538 wind-tunnel tables). Its stock flight-control system (a stability augmentation with PIDs)
runs inside every ``run()`` and overwrites written surface positions. ``direct_model`` derives,
at run time from the installed file, a copy whose Roll, Pitch and Yaw channels are replaced by a
direct path ``position = clip(smrac/<surface>-cmd-rad)``, and adds three body moments for the
scenario's disturbance; aerodynamics, mass balance, propulsion, ground reactions, the stock
external forces and the other channels (flaps, leading-edge flap, gear, throttle, speedbrake)
stay as installed (a test compares them). **Nothing derived from f16.xml is in this repository**:
the copy is written into a cache folder (``$SMRAC_CACHE`` or ``~/.cache/smrac_ros``), with copies of
the engine and system files it reads, keyed by a hash of all of them: an entry depends on no
installation, so deleting or rebuilding a venv never breaks it.

The stock Roll channel also writes ``fcs/flaperon-mix-rad``, which the lift and drag tables read:
there it is -2.86 x the aileron (the left and right flaperon sums cancel the trailing-edge flap
and double the aileron: symmetric lift from a roll input, which looks like a sign error in the
file). The direct channel writes 0 (the trailing-edge flap is retracted above 250 kt, where we fly).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict

from smrac_ros.errors import SetupError

MODEL = "f16_direct"
TRANSFORM_VERSION = 3            # bump when the derived entry changes: a new cache entry (3: copies, no links)
COMPLETE_MARKER = ".smrac_complete"
SURFACES = ("aileron", "rudder", "elevator")           # our order (u = [aileron, rudder, elevator])
# the stock channels' ranges [rad] (the aerosurface_scale ranges of f16.xml), the hard stops
STOCK_RANGE = {"aileron": 0.375, "elevator": 0.436, "rudder": 0.524}
REPLACED_CHANNELS = ("Roll", "Pitch", "Yaw")
UNTOUCHED_SECTIONS = ("metrics", "mass_balance", "propulsion", "aerodynamics", "ground_reactions")
# the scenario's disturbance d (rad/s^2 on p', q', r') enters as body moments I d, three
# <moment> elements added after the stock external forces (pushback, hook), which stay as they are
DISTURBANCE_AXES = ("roll", "pitch", "yaw")


class JSBSimSetupError(SetupError):
    """The installed JSBSim, its F-16 or the cache of the derived file cannot be used (one-line message).

    An environment problem, never a scenario's: the message names what failed and what to do.
    """


def _jsbsim():
    """The jsbsim module, or a ``JSBSimSetupError`` naming the package and the fix."""
    try:
        import jsbsim
    except ImportError as exc:
        raise JSBSimSetupError(f"plant.backend jsbsim: the jsbsim package is not installed ({exc}); "
                               f"install the pinned requirements (pip install -r requirements.txt -c constraints.txt; "
                               f"every scripts/ command does it on first use)") from None
    return jsbsim


def installed_root() -> Path:
    """JSBSim's data folder in the installed wheel."""
    return Path(_jsbsim().get_default_root_dir())


SUPPORTED_AIRCRAFT = ("f16",)


def check_aircraft(name: str) -> None:
    """Refuse (``ScenarioError``: bad input) an aircraft this backend cannot fly, saying whether JSBSim has it at all."""
    if name in SUPPORTED_AIRCRAFT:
        return
    from smrac_ros.scenario import ScenarioError     # here: the cache code needs no more than jsbsim and numpy
    installed = sorted(p.name for p in (installed_root() / "aircraft").iterdir() if (p / f"{p.name}.xml").is_file())
    if name in installed:
        raise ScenarioError(f"plant.aircraft: {name!r} is installed with JSBSim, but only {list(SUPPORTED_AIRCRAFT)} "
                               f"has a direct-surface model and an identified structured model here")
    raise ScenarioError(f"plant.aircraft: {name!r} is not an aircraft of the installed JSBSim "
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
        raise JSBSimSetupError("f16.xml: no <flight_control> section (an unexpected JSBSim version)")
    channels = {c.get("name"): c for c in fcs.findall("channel")}
    missing = [n for n in REPLACED_CHANNELS if n not in channels]
    if missing:
        raise JSBSimSetupError(f"f16.xml: no flight-control channel {missing[0]!r} (an unexpected JSBSim version)")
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


def _copied_files(src: Path) -> Dict[str, Path]:
    """What an entry copies from the installed wheel, by its path inside the entry.

    Everything JSBSim reads for the F-16 besides its own file: the engine and system folders and
    the F-16's Systems folder (pushback, hook). About 0.8 MB, copied rather than linked, so that
    an entry never depends on the installation that made it (a deleted venv, a rebuilt one).
    """
    files: Dict[str, Path] = {}
    for folder, dst in (("engine", "engine"), ("systems", "systems"),
                        ("aircraft/f16/Systems", f"aircraft/{MODEL}/Systems")):
        base = src / folder
        if base.is_dir():
            for f in sorted(base.rglob("*")):
                if f.is_file():
                    files[f"{dst}/{f.relative_to(base).as_posix()}"] = f
    return files


def _entry_key(stock_text: str, files: Dict[str, Path]) -> str:
    """Hash of everything an entry holds: the same installed data (any installation) -> the same entry."""
    h = hashlib.sha256(f"transform {TRANSFORM_VERSION}\n".encode())
    h.update(stock_text.encode())
    for rel, path in files.items():
        h.update(f"\n{rel}\n".encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _is_complete(root: Path) -> bool:
    """An entry is usable once its marker is there (written last, before the atomic rename)."""
    return (root / COMPLETE_MARKER).is_file() and (root / "aircraft" / MODEL / f"{MODEL}.xml").is_file()


def _cache_error(root: Path, exc: OSError) -> JSBSimSetupError:
    return JSBSimSetupError(f"plant.backend jsbsim: cannot write the derived F-16 into the cache folder {root.parent} "
                            f"({exc.strerror}); set SMRAC_CACHE to a writable folder")


def direct_model() -> Path:
    """A JSBSim root folder holding ``aircraft/f16_direct`` (built once per installed JSBSim data).

    The entry is self-contained: the derived file plus copies of the engine, system and F-16
    Systems folders it needs, keyed by a hash of all of them, so any installation with the same
    data shares it and none can break it by going away. It is built in a private temporary folder
    and renamed into place (atomic), so concurrent runs never see half an entry; the first rename
    wins and the others drop their copy. The new file is loaded in a subprocess first (a JSBSim
    abort there cannot take this process down).

    Raises
    ------
    JSBSimSetupError
        jsbsim is not installed, its F-16 is not the expected one, or the cache cannot be written.
    """
    src = installed_root()
    stock = src / "aircraft" / "f16" / "f16.xml"
    try:
        stock_text = stock.read_text()
        files = _copied_files(src)
        key = _entry_key(stock_text, files)
    except OSError as exc:
        raise JSBSimSetupError(f"plant.backend jsbsim: cannot read the installed JSBSim data "
                               f"({exc.filename}: {exc.strerror}); reinstall the pinned jsbsim (pip install --force-reinstall -c constraints.txt jsbsim)") from None
    root = cache_root() / "jsbsim" / key
    if _is_complete(root):
        return root
    if root.exists():
        _discard(root)            # a damaged entry (no marker): rebuilt below
    tmp = root.with_name(f"{root.name}.tmp{os.getpid()}")
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        (tmp / "aircraft" / MODEL).mkdir(parents=True)
        for rel, path in files.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, tmp / rel)
        (tmp / "aircraft" / MODEL / f"{MODEL}.xml").write_text(derive(stock_text))
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _cache_error(root, exc) from None
    try:
        _check_loads(tmp)
        (tmp / COMPLETE_MARKER).write_text(f"derived from {stock}\n")
        os.replace(tmp, root)
    except OSError:
        if not _is_complete(root):   # not another process's entry that got there first: a real failure
            shutil.rmtree(tmp, ignore_errors=True)
            raise _cache_error(root, OSError(0, "the entry could not be renamed into place")) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return root


def _discard(root: Path) -> None:
    """Move an entry aside (atomic, so a concurrent reader sees it whole or not at all), then delete it."""
    aside = root.with_name(f"{root.name}.broken{os.getpid()}")
    try:
        os.replace(root, aside)
    except OSError:              # another process moved it first, or it is already gone
        return
    shutil.rmtree(aside, ignore_errors=True)


def _check_loads(root: Path) -> None:
    code = ("import jsbsim, sys; f = jsbsim.FGFDMExec(sys.argv[1]); f.set_debug_level(0); "
            f"assert f.load_model({MODEL!r}); f['ic/h-sl-ft'] = 5000; f['ic/vt-fps'] = 900; assert f.run_ic(); "
            "f.run()")
    r = subprocess.run([sys.executable, "-c", code, str(root)], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise JSBSimSetupError(f"plant.backend jsbsim: the derived F-16 does not load in JSBSim ({last})")


def new_fdm(dt: float):
    """An FGFDMExec of the direct-surface F-16 at time step ``dt`` [s], fuel frozen, quiet.

    It loads the cache entry of :func:`direct_model`; an entry that no longer loads (damaged by hand,
    say) is rebuilt once.

    Raises
    ------
    JSBSimSetupError
        the F-16 does not load, naming the folder and what to do.
    """
    os.environ.setdefault("JSBSIM_DEBUG", "0")       # no start-up banner on stdout
    jsbsim = _jsbsim()
    root = direct_model()
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    loaded = fdm.load_model(MODEL)
    if not loaded:
        _discard(root)
        root = direct_model()
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        loaded = fdm.load_model(MODEL)
    if not loaded:
        raise JSBSimSetupError(f"plant.backend jsbsim: JSBSim could not load {MODEL} from the cache folder {root}"
                               f" even after rebuilding it; delete {root.parent} or set SMRAC_CACHE to another folder")
    fdm.set_dt(dt)
    fdm["propulsion/fuel_freeze"] = 1
    fdm["gear/gear-cmd-norm"] = 0.0          # in flight: gear up (the file starts it down, on the ground)
    fdm["gear/gear-pos-norm"] = 0.0
    return fdm

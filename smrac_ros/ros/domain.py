"""One run, one DDS domain: a lease on the domain, and a check for foreign publishers.

Two runs on one ``ROS_DOMAIN_ID`` read each other's topics. ``lease_domain`` gives a run a domain
that no other run of ours on this machine holds: an advisory ``flock`` on a per-domain file, held
for the whole run and released by the kernel when the process ends, however it ends. A domain the
user set is leased too, and refused if another run holds it. Anything else on the domain (a run
started some other way, a stray node) is caught by :class:`ForeignPublishers`: every lockstep topic
has exactly one publisher.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
from pathlib import Path
from typing import Iterable, List, Optional

DOMAINS = range(1, 102)              # Fast DDS's default port mapping is valid for 0..232; 1..101 here
DOMAINS_ENV = "SMRAC_DOMAINS"        # "lo-hi": the domains a run may pick from (a site's share, a test worker's)


def domains(environ=None) -> range:
    """The domains ``lease_domain`` picks from: ``$SMRAC_DOMAINS`` ("lo-hi", inclusive), else 1..101."""
    text = (os.environ if environ is None else environ).get(DOMAINS_ENV, "").strip()
    if not text:
        return DOMAINS
    try:
        lo, hi = (int(v) for v in text.split("-"))
    except ValueError:
        raise DomainInUse(f"{DOMAINS_ENV}: expected 'lo-hi' (domain numbers), got {text!r}") from None
    if not 0 <= lo <= hi <= 232:
        raise DomainInUse(f"{DOMAINS_ENV}: {text!r} is not a range within 0..232")
    return range(lo, hi + 1)


class DomainInUse(RuntimeError):
    """The domain asked for is held by another run (the message names it and the holder)."""


def lock_dir() -> Path:
    """Where the per-domain lock files live (``SMRAC_LOCK_DIR`` or the system temp dir)."""
    return Path(os.environ.get("SMRAC_LOCK_DIR") or tempfile.gettempdir()) / "smrac_ros_domains"


class DomainLease:
    """A held domain: ``domain``; ``release()`` (or process exit) frees it."""

    def __init__(self, domain: int, handle, chosen: bool) -> None:
        self.domain = domain
        self.chosen = chosen             # True when run_all picked it (the user set none)
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()         # closing the descriptor drops the flock
            self._handle = None


def _try_lock(domain: int):
    """(handle, None) with the lock taken, or (None, holder pid text) when another run holds it."""
    d = lock_dir()
    d.mkdir(parents=True, exist_ok=True)
    handle = open(d / f"domain-{domain}.lock", "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "unknown"
        handle.close()
        return None, holder
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()
    return handle, None


def lease_domain(environ=None) -> DomainLease:
    """Lease the run's domain and put it in ``environ["ROS_DOMAIN_ID"]`` (children inherit it).

    Parameters
    ----------
    environ : mapping, optional
        The environment to read and update (``os.environ``).

    Raises
    ------
    DomainInUse
        ``ROS_DOMAIN_ID`` is set and another run holds it, or it is not a domain number, or every
        domain is held.
    """
    env = os.environ if environ is None else environ
    asked = env.get("ROS_DOMAIN_ID", "").strip()
    if asked:
        try:
            domain = int(asked)
        except ValueError:
            raise DomainInUse(f"ROS_DOMAIN_ID: expected a domain number, got {asked!r}") from None
        handle, holder = _try_lock(domain)
        if handle is None:
            raise DomainInUse(f"ROS_DOMAIN_ID={domain}: another smrac_ros run (pid {holder}) is using this domain, "
                              f"and two runs on one domain read each other's topics; unset ROS_DOMAIN_ID (run_all "
                              f"then picks a free one) or set another")
        return DomainLease(domain, handle, chosen=False)
    pool = domains(env)
    start = os.getpid() % len(pool)
    for i in range(len(pool)):
        domain = pool[(start + i) % len(pool)]
        handle, _ = _try_lock(domain)
        if handle is not None:
            env["ROS_DOMAIN_ID"] = str(domain)
            return DomainLease(domain, handle, chosen=True)
    raise DomainInUse(f"every DDS domain {pool.start}..{pool.stop - 1} is held by another smrac_ros run")


def publisher_nodes(infos) -> List[str]:
    """The fully qualified names (``/ns/name``) of the nodes of ``get_publishers_info_by_topic``'s entries."""
    return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos]


# Discovery can show an endpoint before its node's name (rmw's placeholder until the participant's
# ros_discovery_info arrives): the check waits this long for the name before it reports without it.
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
NAME_WAIT_S = 10.0


class ForeignPublishers:
    """The one-publisher check of a run: ``check(topics)`` gives a message naming the first of the
    run's ``topics`` with more than one publisher, or None.

    Each lockstep topic has exactly one publisher in a run (in a lockstep replay: the replay).
    A second one is another run on the same domain or a stray node: the message names the topic,
    every publisher's node and the domain. While discovery has not yet told a publisher's node name,
    the report waits for it, at most ``name_wait_s`` of wall time from the first sighting; after
    that it says the node is unnamed (a node whose name never comes, e.g. another ROS distribution's).
    """

    def __init__(self, node, name_wait_s: float = NAME_WAIT_S) -> None:
        self._node = node
        self._name_wait_s = name_wait_s
        self._unnamed_since: Optional[float] = None

    def check(self, topics: Iterable[str]) -> Optional[str]:
        waiting = False
        for topic in topics:
            infos = self._node.get_publishers_info_by_topic(topic)
            if len(infos) > 1:
                if any(i.node_name == UNKNOWN_NODE_NAME for i in infos):
                    now = time.monotonic()
                    if self._unnamed_since is None:
                        self._unnamed_since = now
                    if now - self._unnamed_since < self._name_wait_s:
                        waiting = True
                        continue
                names = ", ".join(sorted("a node discovery has not named" if i.node_name == UNKNOWN_NODE_NAME
                                         else name for i, name in zip(infos, publisher_nodes(infos))))
                domain = os.environ.get("ROS_DOMAIN_ID", "0")
                return (f"foreign traffic: {topic} has {len(infos)} publishers ({names}) on ROS_DOMAIN_ID={domain}; "
                        f"another run or a stray node publishes on this run's topics")
        if not waiting:
            self._unnamed_since = None
        return None

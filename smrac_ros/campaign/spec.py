"""A Monte Carlo campaign: one YAML file, validated like a scenario before anything runs.

File format (``config/campaign_paper.yaml``)::

    campaign:
      name: paper
      base: paper_disturbed.yaml          # a shipped config, or a path (relative to this file); or a list
                                          # layered in order: [paper_disturbed_actuators.yaml, sensors_mems.yaml]
      overrides: {scenario.duration: 20.0} # flat scenario keys applied to the base
      runs: 10000
      master_seed: 2026
      sampler: random                      # random | lhs | sobol
      rank_by: all.attitude.peak           # what "worst" means (largest first; a departure is worst)
      worst_k: 5
      tdm_max_extra_steps: 40              # --time-delay-margin searches 0 .. this many extra steps
      tdm_resolution_s: 0.001              # ... on this grid (default 0: whole control steps; below a step the
                                           # fraction is actuators.delay_fraction; the sensor latency stays whole)
      frozen_members: 24                   # --compare: the first this many members get the frozen loop's margins
      frozen_instants_s: [4, 8, 12, 16]    # ... at these instants (default: four evenly inside the run)
    dispersions:
      perturbation.seed: {dist: seed}
      initial_errors.attitude_deg: {dist: uniform, low: [-5, -5, -5], high: [5, 5, 5]}
      disturbance.accel_dps2: {dist: direction}
    criteria:
      - {metric: departed, max: 0}
      - {metric: all.attitude.peak, max: 8.0}

Member 0 is the base scenario, undispersed. Member i >= 1 takes its draws from (master seed, i)
alone (``member_overrides``): the same whatever the worker count, chunking, engine or resume.

Distributions (every one maps a uniform u in [0, 1) of the sampler to a value):

- ``uniform`` (low, high), ``normal`` (mean, std; optional low/high clip), ``choice`` (values),
  ``seed`` (an integer in [0, 2**31 - 1)), ``integer`` (low, high inclusive);
- ``direction`` for a 3-vector key: the base vector's length along a uniformly random direction.

A list-valued key takes list bounds (one draw per element) or a scalar spec for every element;
``key[i]`` disperses one element. The samplers: ``random`` draws each dimension from its own
generator seeded by (master seed, member, dimension name), so adding a dispersion leaves the
others' draws alone; ``lhs`` and ``sobol`` (``scipy.stats.qmc``, scrambled, seeded by the master
seed) take row i - 1 of one design over all dimensions, which for ``lhs`` depends on ``runs``.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from smrac_ros.scenario import Scenario, ScenarioError, check_field, fields_of, keys_read, refusal, shipped_config


class CampaignError(ValueError):
    """An invalid campaign file or option: the message names the key and the value."""


SAMPLERS = ("random", "lhs", "sobol")
DISTRIBUTIONS = ("uniform", "normal", "choice", "seed", "integer", "direction")
SEED_HIGH = 2**31 - 1
CAMPAIGN_KEYS = {"name", "base", "overrides", "runs", "master_seed", "sampler", "rank_by", "worst_k",
                 "tdm_max_extra_steps", "tdm_resolution_s", "chunk_size", "frozen_members", "frozen_instants_s"}


@dataclass(frozen=True)
class Dimension:
    """One scalar of the sampler's unit cube: which scenario key (and element) it sets, and how."""

    name: str                 # "key" or "key[i]"
    key: str
    index: Optional[int]      # element of a list-valued key, or None
    dist: str
    params: Tuple[Tuple[str, Any], ...]
    width: int = 1            # uniforms it takes (2 for a direction)

    def value(self, u: np.ndarray, base: Any):
        """The dispersed value of this dimension from its uniforms ``u`` (``width`` of them)."""
        p = dict(self.params)
        x = float(u[0])
        if self.dist == "uniform":
            return p["low"] + (p["high"] - p["low"]) * x
        if self.dist == "normal":
            from scipy.stats import norm
            v = p["mean"] + p["std"] * float(norm.ppf(min(max(x, 1e-12), 1.0 - 1e-12)))
            return min(max(v, p.get("low", -math.inf)), p.get("high", math.inf))
        if self.dist == "choice":
            values = p["values"]
            return values[min(int(x * len(values)), len(values) - 1)]
        if self.dist == "seed":
            return min(int(x * SEED_HIGH), SEED_HIGH - 1)
        if self.dist == "integer":
            lo, hi = p["low"], p["high"]
            return min(lo + int(x * (hi - lo + 1)), hi)
        # direction: the base vector's length along a uniform direction on the sphere
        z = 2.0 * x - 1.0
        az = 2.0 * math.pi * float(u[1])
        rho = math.sqrt(max(0.0, 1.0 - z * z))
        length = float(np.linalg.norm(base))
        return [length * rho * math.cos(az), length * rho * math.sin(az), length * z]


@dataclass(frozen=True)
class Criterion:
    metric: str
    low: Optional[float] = None
    high: Optional[float] = None

    def passes(self, value: float) -> bool:
        if value is None or not math.isfinite(value):
            return False
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def describe(self) -> str:
        parts = ([f">= {self.low:g}"] if self.low is not None else []) + ([f"<= {self.high:g}"] if self.high is not None else [])
        return f"{self.metric} {' and '.join(parts)}"


@dataclass
class CampaignSpec:
    """A validated campaign (see the module docstring for the file format)."""

    name: str
    base_source: str
    base_values: Dict[str, Any]
    overrides: Dict[str, Any]
    runs: int
    master_seed: int
    sampler: str
    dimensions: List[Dimension]
    criteria: List[Criterion]
    rank_by: str = "all.attitude.peak"
    worst_k: int = 5
    tdm_max_extra_steps: int = 40
    tdm_resolution_s: float = 0.0
    chunk_size: int = 0
    frozen_members: int = 24
    frozen_instants_s: Tuple[float, ...] = ()
    source_text: str = field(default="", repr=False)

    # -- members --------------------------------------------------------------------------
    def base(self) -> Scenario:
        return Scenario.from_flat(self.base_values, self.overrides)

    def unit_draws(self, indices: Sequence[int]) -> np.ndarray:
        """(len(indices), total width) uniforms of members ``indices`` (>= 1) in [0, 1)."""
        width = sum(d.width for d in self.dimensions)
        out = np.empty((len(indices), width))
        if self.sampler == "random":
            for r, i in enumerate(indices):
                col = 0
                for d in self.dimensions:
                    rng = np.random.default_rng([self.master_seed, int(i), zlib.crc32(d.name.encode())])
                    out[r, col:col + d.width] = rng.random(d.width)
                    col += d.width
            return out
        design = self._design(width)
        return design[np.asarray(indices, dtype=int) - 1]

    def _design(self, width: int) -> np.ndarray:
        from scipy.stats import qmc
        n = max(1, self.runs - 1)
        if self.sampler == "lhs":
            return qmc.LatinHypercube(d=width, seed=self.master_seed).random(n)
        m = max(1, math.ceil(math.log2(n)))
        return qmc.Sobol(d=width, scramble=True, seed=self.master_seed).random_base2(m)[:n]

    def member_overrides(self, indices: Sequence[int]) -> List[Dict[str, Any]]:
        """The dispersed scenario keys of each member (member 0: none)."""
        base = self.base()
        dispersed = [i for i in indices if i != 0]
        draws = dict(zip(dispersed, self.unit_draws(dispersed))) if dispersed and self.dimensions else {}
        out = []
        for i in indices:
            ov: Dict[str, Any] = {}
            if i in draws:
                u, col = draws[i], 0
                for d in self.dimensions:
                    v = d.value(u[col:col + d.width], base[d.key])
                    col += d.width
                    if d.index is None:
                        ov[d.key] = v
                    else:
                        vec = list(ov.get(d.key, base[d.key]))
                        vec[d.index] = v
                        ov[d.key] = vec
            out.append(ov)
        return out

    def member_scenarios(self, indices: Sequence[int]) -> List[Scenario]:
        """The effective scenario of each member (base, overrides, draws), validated."""
        merged = dict(self.base_values)
        merged.update(self.overrides)
        out = []
        for i, ov in zip(indices, self.member_overrides(indices)):
            try:
                sc = Scenario.from_flat(merged, ov)
            except ScenarioError as exc:
                raise CampaignError(f"member {i}: its draws make an invalid scenario: {exc}") from None
            sc.values["scenario.name"] = f"{self.name}_member_{i}"
            out.append(sc)
        return out

    def draw_columns(self, scenarios: Sequence[Scenario]) -> Dict[str, list]:
        """One column per dispersed scalar (``key`` or ``key[i]``; a direction gives 3): the value each
        member's scenario (``member_scenarios``) holds."""
        cols: Dict[str, list] = {}
        for sc in scenarios:
            for d in self.dimensions:
                value = sc[d.key]
                if d.dist == "direction":
                    for j in range(3):
                        cols.setdefault(f"{d.key}[{j}]", []).append(float(value[j]))
                elif d.index is not None:
                    cols.setdefault(d.name, []).append(float(value[d.index]))
                else:
                    # numbers stay numbers (int or float), a choice of strings stays strings (a system's choice of options)
                    cols.setdefault(d.name, []).append(value if isinstance(value, (int, float, str)) else float(value))
        return cols

    def with_overrides(self, extra: Dict[str, Any], name: Optional[str] = None) -> "CampaignSpec":
        """The same campaign with more base overrides (a resilience point, a variant)."""
        for key in extra:
            if key in {d.key for d in self.dimensions}:
                raise CampaignError(f"{key}: is dispersed in this campaign; it cannot also be set to one value")
        ov = dict(self.overrides)
        ov.update(extra)
        spec = CampaignSpec(**{**self.__dict__, "overrides": ov, "name": name or self.name})
        try:
            spec.base()                               # validate now
        except ScenarioError as exc:
            raise CampaignError(f"{exc}") from None
        return spec

    def payload(self) -> dict:
        """Everything a worker needs, as plain data (no file paths: remote workers may not share them)."""
        return {"name": self.name, "base_values": self.base_values, "overrides": self.overrides, "runs": self.runs,
                "master_seed": self.master_seed, "sampler": self.sampler,
                "dimensions": [d.__dict__ for d in self.dimensions],
                "criteria": [c.__dict__ for c in self.criteria], "rank_by": self.rank_by, "worst_k": self.worst_k,
                "tdm_max_extra_steps": self.tdm_max_extra_steps, "tdm_resolution_s": self.tdm_resolution_s,
                "chunk_size": self.chunk_size, "frozen_members": self.frozen_members, "frozen_instants_s": list(self.frozen_instants_s)}

    @classmethod
    def from_payload(cls, p: dict) -> "CampaignSpec":
        dims = [Dimension(**{**d, "params": tuple(tuple(x) for x in d["params"])}) for d in p["dimensions"]]
        return cls(name=p["name"], base_source="<payload>", base_values=p["base_values"], overrides=p["overrides"],
                   runs=p["runs"], master_seed=p["master_seed"], sampler=p["sampler"], dimensions=dims,
                   criteria=[Criterion(**c) for c in p["criteria"]], rank_by=p["rank_by"], worst_k=p["worst_k"],
                   tdm_max_extra_steps=p["tdm_max_extra_steps"], tdm_resolution_s=p.get("tdm_resolution_s", 0.0),
                   chunk_size=p["chunk_size"], frozen_members=p["frozen_members"], frozen_instants_s=tuple(p["frozen_instants_s"]))

    def frozen_at(self) -> Tuple[float, ...]:
        """The instants [s] at which ``--compare`` freezes and linearises a member's loop:
        ``frozen_instants_s``, or four evenly inside the run (``frozen_loop.instants``)."""
        from smrac_ros.campaign.frozen_loop import instants
        if self.frozen_instants_s:
            return tuple(self.frozen_instants_s)
        sc = self.base()
        return tuple(instants(sc.steps * sc.dt_ns * 1e-9, sc.dt_ns * 1e-9))

    # -- reading ---------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path, runs: Optional[int] = None) -> "CampaignSpec":
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise CampaignError(f"{path}: cannot read campaign file ({exc.strerror})") from None
        return cls.from_text(text, str(path), base_dir=path.parent, runs=runs)

    @classmethod
    def from_text(cls, text: str, source: str = "<text>", base_dir: Optional[Path] = None,
                  runs: Optional[int] = None) -> "CampaignSpec":
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise CampaignError(f"{source}: not valid YAML ({exc.__class__.__name__})") from None
        if not isinstance(doc, dict) or "campaign" not in doc:
            raise CampaignError(f"{source}: expected a 'campaign:' section (see smrac_ros.campaign.spec)")
        unknown = set(doc) - {"campaign", "dispersions", "criteria"}
        if unknown:
            raise CampaignError(f"{sorted(unknown)[0]}: unknown top-level section (known: campaign, dispersions, criteria)")
        c = doc["campaign"]
        if not isinstance(c, dict):
            raise CampaignError("campaign: must be a mapping")
        for key in c:
            if key not in CAMPAIGN_KEYS:
                raise CampaignError(f"campaign.{key}: unknown key (known: {', '.join(sorted(CAMPAIGN_KEYS))})")
        base_source = c.get("base")
        layers = base_source if isinstance(base_source, list) else [base_source]
        if not layers or not all(isinstance(b, str) and b for b in layers):
            raise CampaignError(f"campaign.base: expected a config name or path, or a list of them layered in "
                                f"order (a base and fragments such as a sensor preset), got {base_source!r}")
        base_paths = [_resolve_base(b, base_dir) for b in layers]
        try:
            base = Scenario.from_files(base_paths)
        except ScenarioError as exc:
            raise CampaignError(f"campaign.base: {exc}") from None
        overrides = c.get("overrides") or {}
        if not isinstance(overrides, dict):
            raise CampaignError(f"campaign.overrides: expected a mapping of scenario keys, got {overrides!r}")
        try:
            Scenario.from_flat(base.values, overrides)
        except ScenarioError as exc:
            raise CampaignError(f"campaign.overrides.{exc}") from None
        runs = _int(c, "runs", 100, 1, 10_000_000) if runs is None else _check_int("--runs", runs, 1, 10_000_000)
        from smrac_ros.campaign.metrics import metric_names
        from smrac_ros.systems import system_of
        spec = cls(name=_str(c, "name", Path(source).stem), base_source=" + ".join(layers), base_values=dict(base.values),
                   overrides=dict(overrides), runs=runs, master_seed=_int(c, "master_seed", 0, 0, 2**63 - 1),
                   sampler=_choice(c, "sampler", "random", SAMPLERS), dimensions=[], criteria=[],
                   rank_by=_str(c, "rank_by", system_of(base).rank_by or metric_names(base)[2]), worst_k=_int(c, "worst_k", 5, 0, 1000),
                   tdm_max_extra_steps=_int(c, "tdm_max_extra_steps", 40, 1, 10000),
                   tdm_resolution_s=_resolution(c),
                   chunk_size=_int(c, "chunk_size", 0, 0, 1_000_000),
                   frozen_members=_int(c, "frozen_members", 24, 0, 10_000_000),
                   frozen_instants_s=_instants(c, base, overrides), source_text=text)
        spec.dimensions = _dimensions(doc.get("dispersions") or {}, spec.base())
        spec.criteria = _criteria(doc.get("criteria") or [], spec.base())
        if spec.rank_by not in metric_names(spec.base()):
            raise CampaignError(f"campaign.rank_by: unknown metric {spec.rank_by!r} ({_known_metrics(spec.base())})")
        spec.member_scenarios([1] if spec.runs > 1 else [0])        # a first member must validate
        return spec


def _resolve_base(name: str, base_dir: Optional[Path]) -> str:
    for candidate in ([Path(base_dir) / name] if base_dir else []) + [Path(name)]:
        if candidate.is_file():
            return str(candidate)
    shipped = shipped_config(name)
    if Path(shipped).is_file():
        return shipped
    raise CampaignError(f"campaign.base: {name!r} is neither a shipped config nor a readable file")


def _check_int(key, value, low, high):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise CampaignError(f"{key}: expected an integer in [{low}, {high}], got {value!r}")
    return value


def _int(c, key, default, low, high):
    return _check_int(f"campaign.{key}", c.get(key, default), low, high)


def _resolution(c) -> float:
    """``campaign.tdm_resolution_s``: the input-delay margin's grid [s], 0 (whole control steps) to 1 s."""
    v = _number("campaign.tdm_resolution_s", c.get("tdm_resolution_s", 0.0))
    if not 0.0 <= v <= 1.0:
        raise CampaignError(f"campaign.tdm_resolution_s: expected 0 (whole control steps) to 1 s, got {v!r}")
    return v


def _instants(c, base, overrides) -> Tuple[float, ...]:
    """``campaign.frozen_instants_s``: instants inside the run, each a frozen loop's window before its end."""
    v = c.get("frozen_instants_s", [])
    if not isinstance(v, list):
        raise CampaignError(f"campaign.frozen_instants_s: expected a list of instants [s], got {v!r}")
    from smrac_ros.campaign.frozen_loop import window_steps
    sc = Scenario.from_flat(base.values, overrides)
    dt = sc.dt_ns * 1e-9
    last = sc.steps * dt - window_steps(dt) * dt
    for t in v:
        if not 0.0 <= _number("campaign.frozen_instants_s", t) <= last:
            raise CampaignError(f"campaign.frozen_instants_s: {t!r} is not in [0, {last:g}] s (the run's "
                                f"{sc.steps * dt:g} s less the frozen loop's window)")
    return tuple(float(t) for t in v)


def _str(c, key, default):
    v = c.get(key, default)
    if not isinstance(v, str) or not v:
        raise CampaignError(f"campaign.{key}: expected a non-empty string, got {v!r}")
    return v


def _choice(c, key, default, choices):
    v = c.get(key, default)
    if v not in choices:
        raise CampaignError(f"campaign.{key}: must be one of {list(choices)}, got {v!r}")
    return v


def _number(where, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CampaignError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


_INDEXED = re.compile(r"^(?P<key>[A-Za-z0-9_.]+)\[(?P<i>\d+)\]$")
_PARAMS = {"uniform": {"low", "high"}, "normal": {"mean", "std", "low", "high"}, "choice": {"values"},
           "seed": set(), "integer": {"low", "high"}, "direction": set()}
_REQUIRED = {"uniform": {"low", "high"}, "normal": {"mean", "std"}, "choice": {"values"}, "integer": {"low", "high"}}


def _dimensions(tree: Any, base: Scenario) -> List[Dimension]:
    if not isinstance(tree, dict):
        raise CampaignError("dispersions: expected a mapping of scenario key -> {dist: ...}")
    dims: List[Dimension] = []
    fields = fields_of(base)              # a plug-in system's own keys disperse like any other
    reads = keys_read(base.values)        # ... and only the keys the system reads
    for name, spec in tree.items():
        where = f"dispersions.{name}"
        m = _INDEXED.match(str(name))
        key, index = (m["key"], int(m["i"])) if m else (str(name), None)
        if key not in fields or key not in reads:
            raise CampaignError(refusal(key, base.values, where=where))
        fld = fields[key]
        if not isinstance(spec, dict) or "dist" not in spec:
            raise CampaignError(f"{where}: expected {{dist: one of {list(DISTRIBUTIONS)}, ...}}, got {spec!r}")
        dist = spec["dist"]
        if dist not in DISTRIBUTIONS:
            raise CampaignError(f"{where}.dist: must be one of {list(DISTRIBUTIONS)}, got {dist!r}")
        extra = set(spec) - {"dist"} - _PARAMS[dist]
        if extra:
            raise CampaignError(f"{where}.{sorted(extra)[0]}: not a parameter of {dist} (takes {sorted(_PARAMS[dist])})")
        missing = _REQUIRED.get(dist, set()) - set(spec)
        if missing:
            raise CampaignError(f"{where}: {dist} needs {sorted(missing)[0]}")
        if index is not None:
            if fld.kind != "floats" or index >= len(base[key]):
                raise CampaignError(f"{where}: {key} has no element {index}")
        if dist == "direction":
            if fld.kind != "floats" or fld.length != 3 or index is not None:
                raise CampaignError(f"{where}: direction needs a 3-vector key, {key} is not one")
            dims.append(Dimension(str(name), key, None, dist, (), 2))
            continue
        if dist in ("seed", "integer") and fld.kind != "int":
            raise CampaignError(f"{where}: {dist} draws integers, {key} is {fld.kind}")
        if dist in ("uniform", "normal") and fld.kind not in ("float", "floats"):
            raise CampaignError(f"{where}: {dist} draws numbers, {key} is {fld.kind}")
        if fld.kind == "floats" and index is None:
            n = len(base[key])
            for j in range(n):
                params = {}
                for p in _PARAMS[dist] & set(spec):
                    v = spec[p]
                    if p != "values" and isinstance(v, list):
                        if len(v) != n:
                            raise CampaignError(f"{where}.{p}: expected {n} values (one per element), got {v!r}")
                        v = v[j]
                    params[p] = v
                dims.append(_scalar_dim(f"{key}[{j}]", fld, j, dist, params, where))
        else:
            dims.append(_scalar_dim(str(name), fld, index, dist, {p: spec[p] for p in _PARAMS[dist] & set(spec)}, where))
    names = [d.key for d in dims if d.index is None]
    if len(set(names)) != len(names):
        raise CampaignError("dispersions: a key is dispersed twice")
    return dims


def _scalar_dim(name, fld, index, dist, params, where) -> Dimension:
    key = fld.key
    out = {}
    for p, v in params.items():
        if p == "values":
            if not isinstance(v, list) or not v:
                raise CampaignError(f"{where}.values: expected a non-empty list, got {v!r}")
            out[p] = [v_ if isinstance(v_, (str, bool, int)) else _number(f"{where}.values", v_) for v_ in v]
        elif dist == "integer":
            out[p] = _check_int(f"{where}.{p}", v, -2**63, 2**63 - 1)
        else:
            out[p] = _number(f"{where}.{p}", v)
    if dist in ("uniform", "integer") and out["low"] > out["high"]:
        raise CampaignError(f"{where}: low {out['low']} is above high {out['high']}")
    if dist == "normal" and out["std"] < 0:
        raise CampaignError(f"{where}.std: must be >= 0, got {out['std']}")
    if dist == "normal":                  # clipped to the key's range unless a narrower clip is given
        out.setdefault("low", fld.low if fld.low is not None else -math.inf)
        out.setdefault("high", fld.high if fld.high is not None else math.inf)
    probe = {"uniform": ("low", "high"), "integer": ("low", "high"), "normal": ("mean",)}.get(dist, ())
    values = [out[p] for p in probe] + list(out.get("values", [])) + ([0, SEED_HIGH - 1] if dist == "seed" else [])
    for v in values:                      # every value a dispersion can produce must be valid for its key
        _probe(fld, v, where)
    return Dimension(name, key, index, dist, tuple(sorted(out.items())))


def _probe(fld, v, where) -> None:
    if fld.kind != "floats":
        try:
            check_field(fld, v)
        except ScenarioError as exc:
            raise CampaignError(f"{where}: {exc}") from None
    elif isinstance(v, (bool, str)) or (fld.low is not None and v < fld.low) or (fld.high is not None and v > fld.high):
        raise CampaignError(f"{where}: {v!r} is outside [{fld.low}, {fld.high}] (the range of {fld.key})")


def _known_metrics(base: Scenario) -> str:
    """What a hint lists of the metrics of ``base``'s system: all of them, or the first few of many."""
    from smrac_ros.campaign.metrics import metric_names
    from smrac_ros.systems import system_of
    names = metric_names(base)
    shown = ", ".join(names if len(names) <= 12 else names[:12] + ["..."])
    return f"system {system_of(base).name}'s metrics: {shown}"


def _criteria(items: Any, base: Scenario) -> List[Criterion]:
    from smrac_ros.campaign.metrics import metric_names
    if not isinstance(items, list):
        raise CampaignError("criteria: expected a list of {metric: NAME, max: X} / {metric: NAME, min: X}")
    out = []
    known = metric_names(base)
    for j, item in enumerate(items):
        where = f"criteria[{j}]"
        if not isinstance(item, dict) or "metric" not in item:
            raise CampaignError(f"{where}: expected {{metric: NAME, max: X}}, got {item!r}")
        extra = set(item) - {"metric", "min", "max"}
        if extra:
            raise CampaignError(f"{where}.{sorted(extra)[0]}: unknown (a criterion has metric, min, max)")
        if item["metric"] not in known:
            raise CampaignError(f"{where}.metric: unknown metric {item['metric']!r} ({_known_metrics(base)})")
        if "min" not in item and "max" not in item:
            raise CampaignError(f"{where}: needs min or max")
        low = _number(f"{where}.min", item["min"]) if "min" in item else None
        high = _number(f"{where}.max", item["max"]) if "max" in item else None
        out.append(Criterion(item["metric"], low, high))
    return out

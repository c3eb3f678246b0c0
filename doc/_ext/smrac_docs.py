"""Sphinx directives of the smrac_ros manual: tables generated from the code, so they cannot drift.

``scenario-keys``: the scenario keys of the class (:data:`smrac_ros.scenario.SCHEMA`, option ``:system:
class``, the default) or of a shipped system's own (``:system: aircraft``: its ``System.fields``), with
their type, default, range and description, and the plant backends' own defaults
(``System.backend_defaults``). Option ``:prefix:`` limits the table to the keys starting with it.
"""

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from docutils.statemachine import StringList


def _kind(field) -> str:
    if field.kind == "floats":
        return f"{field.length} numbers" if field.length else "list of numbers"
    return {"float": "number", "int": "integer", "bool": "true/false", "str": "string"}[field.kind]


def _range(field) -> str:
    if field.choices:
        return " | ".join(f"``{c}``" for c in field.choices)
    if field.low is None and field.high is None:
        return ""
    return f"[{field.low:g}, {field.high:g}]"


def _default(value) -> str:
    if isinstance(value, bool):
        return "``true``" if value else "``false``"
    if isinstance(value, str):
        return f"``{value}``" if value else "(empty)"
    if isinstance(value, list):
        return "``[" + ", ".join(f"{v:g}" for v in value) + "]``"
    return f"``{value:g}``" if isinstance(value, float) else f"``{value}``"



class ScenarioKeys(Directive):
    has_content = False
    option_spec = {"prefix": directives.unchanged, "system": directives.unchanged}

    def run(self):
        from smrac_ros import systems
        from smrac_ros.scenario import all_fields

        prefix, system = self.options.get("prefix", ""), self.options.get("system", "class")
        listed = dict(all_fields())
        if system not in listed:
            raise self.error(f"scenario-keys: system {system!r} is none of {', '.join(listed)}")
        fields = [f for f in listed[system] if f.key.startswith(prefix)]
        if not fields:
            raise self.error(f"scenario-keys: no key of {system} starts with {prefix!r}")
        backend_defaults = systems.shipped(system).backend_defaults if system != "class" else {}
        rows = [".. list-table::", "   :header-rows: 1", "   :widths: 22 10 14 14 40", "",
                "   * - key", "     - type", "     - default", "     - range", "     - what it sets"]
        for f in fields:
            backend = "; ".join(f"{name} backend: {_default(d[f.key])}" for name, d in backend_defaults.items()
                                if f.key in d)
            rows += [f"   * - ``{f.key}``", f"     - {_kind(f)}",
                     f"     - {_default(f.default)}" + (f" ({backend})" if backend else ""),
                     f"     - {_range(f) or ' '}", f"     - {_escape(f.description)}"]
        container = nodes.container()
        self.state.nested_parse(StringList(rows, source=f"scenario keys of {system}"), self.content_offset, container)
        return container.children


def _escape(text: str) -> str:
    """A description as plain reStructuredText text (its *, _ and | are literal)."""
    for ch in ("\\", "*", "_", "|", "`"):
        text = text.replace(ch, "\\" + ch)
    return text


def setup(app):
    app.add_directive("scenario-keys", ScenarioKeys)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

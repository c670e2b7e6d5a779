"""``index.html`` of ``porpoise report``, written from the report's JSON summary.

The page is rendered from the same summary that ``--json`` prints, so the two never
disagree. The markup is the Jinja2 template ``templates/index.html`` (package data of
:mod:`hil.study`), rendered with autoescape: every piece of text is HTML-escaped, only the
template's own markup is not. This module prepares the tables' rows (numbers formatted
here) and the list of what is not reproduced.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, StrictUndefined, Template, select_autoescape

from hil.formatting import mm
from hil.study.environments import (
    EFFECT_HEAD,
    ROW_HEAD,
    STARTUP_HEAD,
    effect_cells,
    row_cells,
    scheduling_effect,
    startup_cells,
)

TEMPLATE = "index.html"
"""The page's template, in ``hil/study/templates/``."""


@dataclass(frozen=True)
class Verdict:
    """A verdict cell: green ``yes`` text when ``ok``, else red ``no`` text."""

    ok: bool
    yes: str = "reproduced"
    no: str = "not reproduced"

    @property
    def text(self) -> str:
        """What the cell says."""
        return self.yes if self.ok else self.no

    @property
    def css(self) -> str:
        """The cell's class (``yes`` or ``no``)."""
        return "yes" if self.ok else "no"


@dataclass(frozen=True)
class Table:
    """A table: its head and its rows of cells (values, or :class:`Verdict`)."""

    head: tuple[str, ...]
    rows: list[Sequence[object]]


@lru_cache(maxsize=1)
def _template() -> Template:
    env = Environment(loader=PackageLoader("hil.study", "templates"),
                      autoescape=select_autoescape(("html",)), undefined=StrictUndefined,
                      keep_trailing_newline=True)
    env.tests["verdict"] = lambda value: isinstance(value, Verdict)
    return env.get_template(TEMPLATE)


def _measured(c: dict[str, Any]) -> str:
    return f"{c['measured']} {c['unit']}".strip()


def _checks_table(checks: Iterable[dict[str, Any]]) -> Table:
    return Table(("figure", "study", "measured", "verdict", "note"),
                 [(c["name"], c["study"], _measured(c), Verdict(c["reproduced"]), c["note"])
                  for c in checks])


def all_checks(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Every study figure of a report summary: scenarios, robustness tests, sweep."""
    scenario_checks = [c for sc in summary["scenarios"] for c in sc["checks"]]
    return scenario_checks + summary["robustness"] + summary["sweep"]


def _missed(s: dict[str, Any]) -> list[str]:
    """What is not reproduced or does not pass, with the measured values."""
    items = [f"{c['name']}: study {c['study']}, measured {_measured(c)}"
             for c in all_checks(s) if not c["reproduced"]]
    items += [f"{r['check']}, {r['figure']}: tolerance {r['tolerance']}, "
              f"measured {r['measured']}"
              for r in s["offline_checks"]["rows"] if not r["passed"]]
    return items


def _mode(s: dict[str, Any]) -> str:
    names = ", ".join(sc["name"] for sc in s["scenarios"])
    return f"--quick: {names} only" if s["quick"] else "every flying lap and straight"


def _scenario_table(s: dict[str, Any]) -> Table:
    rows: list[Sequence[object]] = []
    for sc in s["scenarios"]:
        o, c = sc["open_loop"], sc["closed_loop"]
        freq = o["porpoising_frequency_hz"]
        rows.append((sc["name"], mm(o["min_floor_height_m"]), f"{o['accel_amplitude_g']:.2f}",
                     f"{freq:.2f}" if freq else "none", mm(c["min_floor_height_m"]),
                     f"{c['accel_amplitude_g']:.3f}", "yes" if c["stalled"] else "no",
                     f"{c['max_force_n'] / 1e3:.1f}"))
    return Table(("scenario", "OL min floor [mm]", "OL peak accel [g]", "OL porpoising [Hz]",
                  "CL min floor [mm]", "CL peak accel [g]", "CL stalled",
                  "CL max force [kN]"), rows)


def _robustness_table(s: dict[str, Any]) -> Table:
    return Table(("test", "study", "measured", "margin to z_stall", "peak accel", "verdict",
                  "note"),
                 [(c["name"], c["study"], _measured(c),
                   f"{c['margin_to_stall_m'] * 1e3:+.3f} mm", f"{c['peak_accel_g']:.3f} g",
                   Verdict(c["reproduced"]), c["note"]) for c in s["robustness"]])


def _sweep_table(s: dict[str, Any]) -> Table:
    return Table(("weight", "factor", "study", "measured", "min floor [mm]", "peak accel [g]",
                  "verdict", "note"),
                 [(c["parameter"], f"x{c['factor']:g}", c["study"], _measured(c),
                   mm(c["min_floor_height_m"]), f"{c['peak_accel_g']:.2f}",
                   Verdict(c["reproduced"]), c["note"]) for c in s["sweep"]])


def _offline_table(s: dict[str, Any]) -> Table:
    return Table(("check", "figure", "tolerance", "measured", "verdict"),
                 [(r["check"], r["figure"], r["tolerance"], r["measured"],
                   Verdict(r["passed"], "pass", "FAIL")) for r in s["offline_checks"]["rows"]])


def _environments_table(s: dict[str, Any]) -> Table:
    return Table(ROW_HEAD, [row_cells(r) for r in s.get("environments", [])])


def _effect_table(s: dict[str, Any]) -> Table:
    return Table(EFFECT_HEAD, [effect_cells(e)
                               for e in scheduling_effect(s.get("environments", []))])


def _startup_table(s: dict[str, Any]) -> Table:
    return Table(STARTUP_HEAD, [startup_cells(r) for r in s.get("startup", [])])


def _tables(s: dict[str, Any]) -> dict[str, Table]:
    return {"environments": _environments_table(s), "startup": _startup_table(s),
            "scheduling_effect": _effect_table(s),
            "scenarios": _scenario_table(s),
            "scenario_checks": _checks_table(c for sc in s["scenarios"] for c in sc["checks"]),
            "robustness": _robustness_table(s), "sweep": _sweep_table(s),
            "offline": _offline_table(s)}


def render_index(summary: dict[str, Any]) -> str:
    """The whole page for a report summary (see :func:`hil.study.report.build_report`)."""
    figures = {f["file"]: f for f in summary["figures"]}
    sections = {name: [f for f in summary["figures"] if f["section"] == name]
                for name in ("robustness", "sweep", "offline")}
    scenarios = [(sc, [figures[f] for f in sc["figures"]]) for sc in summary["scenarios"]]
    return _template().render(s=summary, mode=_mode(summary), missed=_missed(summary),
                              tables=_tables(summary), scenarios=scenarios,
                              sections=sections)


def write_index(summary: dict[str, Any], path: Path) -> Path:
    """Write :func:`render_index` of ``summary`` to ``path``."""
    path.write_text(render_index(summary), encoding="utf-8")
    return path

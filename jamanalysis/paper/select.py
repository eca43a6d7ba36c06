"""The runs of a paper sweep by figure, and their statistics over seeds as series of points.

A paper sweep is a sweep of ``[[block]]`` tables; the runs of ``figX`` and of every block
named ``figX-...`` feed Fig. X (:meth:`PaperData.figure`). Within one figure's runs, groups
are the runs that share every parameter but the seed (and ``timeout``) — the report's
aggregation, :func:`jamanalysis.report.aggregate.ensemble` — and a series is the groups that
share every grouping parameter but the one on the figure's x axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from jamanalysis.report.aggregate import PARAM_LABELS, ensemble, members
from jamanalysis.report.packing import Packing, fmt, num

__all__ = ["PaperData", "Point", "series", "series_name", "cycle_series", "step_series", "figure_blocks"]


@dataclass
class Point:
    """One group of runs (all parameters equal but the seed) as a point of a series.

    ``mean``/``std`` are over the group's runs (sample std, ddof = 1; ``None`` for one run),
    ``n`` the number of finite values, ``n_runs``/``n_jammed`` the complete runs and those that
    met the jammed criterion.
    """

    x: float
    mean: float | None
    std: float | None
    n: int
    n_runs: int
    n_jammed: int
    params: dict = field(default_factory=dict)
    labels: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {"x": self.x, "mean": self.mean, "std": self.std, "n": self.n, "n_runs": self.n_runs,
                "n_jammed": self.n_jammed, "params": self.params}


def figure_blocks(blocks: list[str], fig: str) -> bool:
    """Whether a run of ``blocks`` feeds Fig. ``fig`` (a block ``fig{fig}`` or ``fig{fig}-...``)."""
    name = f"fig{fig}"
    return any(b == name or b.startswith(name + "-") for b in blocks)


@dataclass
class PaperData:
    """The packings of a paper sweep and the blocks of each run (by run name)."""

    packings: list[Packing]
    blocks: dict = field(default_factory=dict)  # run name -> [block names]

    @classmethod
    def load(cls, packings: list[Packing], runs) -> "PaperData":
        """The packings and the blocks of the sweep's ``runs``
        (:class:`~jamanalysis.runs.sweep.SweepRun` list)."""
        return cls(packings, {r.name: list(r.blocks) for r in runs})

    def run_name(self, pk: Packing) -> str:
        return Path(pk.source).name

    def figure(self, fig: str, block: str | None = None) -> list[Packing]:
        """The complete runs that feed Fig. ``fig`` (only block ``block``, if given)."""
        out = []
        for pk in self.packings:
            if pk.kind != "run" or (pk.status or "complete") != "complete":
                continue
            bl = self.blocks.get(self.run_name(pk), [])
            if block is not None:
                if block in bl:
                    out.append(pk)
            elif figure_blocks(bl, fig):
                out.append(pk)
        return out


def _value(row: dict, q: str):
    return num(row.get(f"{q}_mean")), num(row.get(f"{q}_std")), int(row.get(f"{q}_n") or 0)


def series(pks: list[Packing], x: str, y: str, *, where: dict | None = None) -> dict[tuple, list[Point]]:
    """Series of ``y`` (a recorded field: phi, Z, phi_all, f_slide, …) against ``x`` (a run
    parameter, e.g. ``pressure``, or a recorded field, e.g. ``f_slide``).

    Groups are the runs equal in every parameter but the seed; a series is keyed by the
    grouping parameters other than ``x`` (``((name, value), ...)``, sorted by name), its
    points sorted by x. ``where``: keep only runs whose parameters have these values.
    """
    if where:
        pks = [pk for pk in pks if all(_same(pk.params.get(k), v) for k, v in where.items())]
    if not pks:
        return {}
    ens = ensemble(pks)
    out: dict[tuple, list[Point]] = {}
    for row in ens.rows:
        mem = members(row, pks)
        if not mem:
            continue
        if x in ens.params or x in mem[0].params:
            xv = num(row.get(x)) if x in ens.params else num(mem[0].params.get(x))
        else:
            xv = num(row.get(f"{x}_mean"))
        m, s, n = _value(row, y)
        if xv is None:
            continue
        key = tuple(sorted((p, row.get(p)) for p in ens.params if p != x))
        params = {p: row.get(p) for p in ens.params}
        out.setdefault(key, []).append(Point(xv, m, s, n, int(row["n_runs"]), int(row["n_jammed"]), params,
                                             list(row["labels"])))
    for pts in out.values():
        pts.sort(key=lambda p: p.x)
    return out


def _same(a, b) -> bool:
    fa, fb = num(a), num(b)
    if fa is not None and fb is not None:
        return math.isclose(fa, fb, rel_tol=1e-9, abs_tol=0.0)
    return a == b


def series_name(key: tuple, skip=()) -> str:
    """A series' legend text from its key, e.g. ``method II, P₀=0.01`` (``skip``: names left out)."""
    bits = []
    for p, v in key:
        if p in skip or v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        if p == "method":
            bits.insert(0, f"method {v}")
        else:
            bits.append(f"{PARAM_LABELS.get(p, p)}={fmt(v, '{:.3g}')}")
    return ", ".join(bits) or "all runs"


def cycle_series(pks: list[Packing]) -> dict[tuple, dict]:
    """Method III runs: per group (all parameters equal but the seed), φ after every cycle
    over the group's seeds: ``{key: {"pressure", "n_cycle": [...], "points": [Point per cycle]}}``
    (a cycle's point: x = N_cycle, mean ± std of φ over the seeds that reached it)."""
    pks = [pk for pk in pks if pk.cycles]
    if not pks:
        return {}
    ens = ensemble(pks)
    out = {}
    for row in ens.rows:
        mem = members(row, pks)
        if not mem:
            continue
        by_cycle: dict[int, list[float]] = {}
        for pk in mem:
            for n, ph in pk.cycles:
                if ph is not None and math.isfinite(ph):
                    by_cycle.setdefault(int(n), []).append(float(ph))
        pts = []
        for n in sorted(by_cycle):
            v = by_cycle[n]
            mean = sum(v) / len(v)
            std = (math.sqrt(sum((a - mean) ** 2 for a in v) / (len(v) - 1)) if len(v) > 1 else None)
            pts.append(Point(float(n), mean, std, len(v), len(mem), int(row["n_jammed"]),
                             {p: row.get(p) for p in ens.params}, [pk.label for pk in mem]))
        key = tuple(sorted((p, row.get(p)) for p in ens.params))
        out[key] = {"pressure": num(mem[0].params.get("pressure")), "points": pts}
    return out


#: Parameters that do not make a method V run another trajectory: the seed picks the
#: trajectory, the target pressure only where the decompression would stop (it stops at
#: the last stable step whatever the target), the timeout nothing.
_STEP_FREE = ("seed", "pressure", "timeout")


def step_series(pks: list[Packing], y: str) -> dict[tuple, list[Point]]:
    """Method V runs as the paper draws them: ``y`` against the measured pressure after each
    jammed stage of a run (the initial P_0 and every decompression step that kept a stable
    packing), a point per step averaged over the seeds (x = the mean measured P of that
    step, mean ± std of ``y``).

    A group is the runs equal in every parameter but the seed and the target pressure; of the
    runs of one seed in a group (the same trajectory, stopped at different targets) the one
    with the most jammed stages counts, once. Series keyed like :func:`series`'s (the group's
    parameters without ``pressure``), points sorted by x."""
    groups: dict[tuple, dict] = {}
    pks = [pk for pk in pks if pk.params.get("method") == "V"]
    # the key names the parameters that differ between the runs (and the method), as a
    # series of series() is named
    names = {k for pk in pks for k, v in pk.params.items()
             if k not in _STEP_FREE and (v is None or isinstance(v, (str, int, float, bool)))}
    differ = {k for k in names if len({repr(pk.params.get(k)) for pk in pks}) > 1} | {"method"}
    for pk in pks:
        steps = [s for s in (pk.stages or []) if isinstance(s, dict) and s.get("jammed")
                 and num(s.get("pressure")) is not None]
        key = tuple(sorted((k, pk.params.get(k)) for k in differ))
        seed = pk.params.get("seed")
        have = groups.setdefault(key, {})
        if seed not in have or len(steps) > len(have[seed][1]):
            have[seed] = (pk, steps)
    out: dict[tuple, list[Point]] = {}
    for key, by_seed in groups.items():
        runs = list(by_seed.values())
        longest = max((len(st) for _, st in runs), default=0)
        pts = []
        for k in range(longest):
            at = [(num(st[k].get("pressure")), num(st[k].get(y))) for _, st in runs if len(st) > k]
            xs = [a for a, _ in at if a is not None]
            ys = [b for _, b in at if b is not None and math.isfinite(b)]
            if not xs:
                continue
            mean = sum(ys) / len(ys) if ys else None
            std = (math.sqrt(sum((v - mean) ** 2 for v in ys) / (len(ys) - 1)) if len(ys) > 1 else None)
            pts.append(Point(sum(xs) / len(xs), mean, std, len(ys), len(runs), len(at), dict(key) | {"step": k},
                             [pk.label for pk, st in runs if len(st) > k]))
        pts.sort(key=lambda p: p.x)
        out[key] = pts
    return out

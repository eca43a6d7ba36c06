"""The paper's claims, judged from the runs of a paper sweep.

Each claim is a function of the sweep's data (:class:`~jamanalysis.paper.select.PaperData`)
returning ``{id, claim, figure, verdict, rule, evidence}``: ``verdict`` is ``holds``,
``fails`` or ``inconclusive`` by the stated ``rule`` (:mod:`jamanalysis.paper.rules`), and
``evidence`` carries the points (x, mean, std over seeds, n) and the reason the verdict came
from. A claim the runs cannot test (a figure's runs absent, too few pressures or seeds,
pressures outside the claim's range) is ``inconclusive`` with the reason. Nothing is written
in: a verdict is whatever the rule gives on the numbers.
"""

from __future__ import annotations

import math
from typing import Callable

from .rules import FAILS, HOLDS, INCONCLUSIVE, K, RULE_TEXT, minimum, trend
from .select import PaperData, Point, cycle_series, series, series_name, step_series

__all__ = ["CLAIMS", "evaluate", "Claim"]

Claim = dict
_REGISTRY: list[tuple[str, str, str, Callable]] = []


def claim(cid: str, figure: str, text: str):
    def deco(fn):
        _REGISTRY.append((cid, figure, text, fn))
        return fn
    return deco


def _pts(points: list[Point]) -> list[dict]:
    return [{"x": p.x, "mean": p.mean, "std": p.std, "n": p.n, "n_jammed": p.n_jammed} for p in points]


def _ser(d: dict, x: str, skip=()) -> list[dict]:
    return [{"series": series_name(k, skip), "x": x, "points": _pts(v)} for k, v in d.items()]


def _reasons(s: dict, res: list) -> dict:
    """Each series' reason, by its name (``s``'s keys and ``res`` in the same order)."""
    return {series_name(k): r[1] for k, r in zip(s, res)}


def _combine(verdicts: list[str]) -> str:
    """All hold → holds; any fails → fails; else inconclusive."""
    if not verdicts:
        return INCONCLUSIVE
    if any(v == FAILS for v in verdicts):
        return FAILS
    return HOLDS if all(v == HOLDS for v in verdicts) else INCONCLUSIVE


def _absent(fig: str) -> tuple[str, dict]:
    return INCONCLUSIVE, {"reason": f"no complete runs of Fig. {fig}'s blocks (fig{fig}, fig{fig}-...)"}


def _by(d: dict, name: str):
    """Series of ``d`` grouped by the value of parameter ``name`` in their key."""
    out = {}
    for k, pts in d.items():
        out[dict(k).get(name)] = (k, pts)
    return out


# ------------------------------------------------------------------------------ Fig. 3
@claim("I_phi_monotonic", "3A", "Method I: phi decreases monotonically with decreasing pressure.")
def _i_mono(data: PaperData, q):
    pks = [pk for pk in data.figure("3A") if pk.params.get("method") == "I"]
    if not pks:
        return _absent("3A") + (RULE_TEXT["trend"],)
    s = series(pks, "pressure", q)
    res = [trend(v, +1) for v in s.values()]
    return _combine([r[0] for r in res]), {"series": _ser(s, "pressure"), "reasons": _reasons(s, res)}, \
        RULE_TEXT["trend"] + " (phi increasing with P)"


@claim("II_phi_minimum", "3A", "Method II: phi(P_a) has a minimum (it is non-monotonic in pressure).")
def _ii_min(data: PaperData, q):
    pks = [pk for pk in data.figure("3A") if pk.params.get("method") == "II"]
    if not pks:
        return _absent("3A") + (RULE_TEXT["minimum"],)
    s = series(pks, "pressure", q)
    res = [minimum(v) for v in s.values()]
    vs = [r[0] for r in res]
    v = HOLDS if HOLDS in vs else (FAILS if vs and all(x == FAILS for x in vs) else INCONCLUSIVE)
    return v, {"series": _ser(s, "pressure"), "reasons": _reasons(s, res)}, \
        RULE_TEXT["minimum"] + "; holds if any method II series has one"


@claim("III_phi_minimum_ncycle", "3B",
       "Method III: no minimum in phi(P_a) at N_cycle = 1; a minimum appears for 5 < N_cycle < 100.")
def _iii_min(data: PaperData, q):
    pks = [pk for pk in data.figure("3B") if pk.params.get("method") == "III"]
    rule = RULE_TEXT["minimum"] + "; at each N_cycle, phi(P) over the runs' pressures (phi after that cycle)"
    cs = cycle_series(pks)
    if not cs:
        return _absent("3B") + (rule,)
    curves = _phi_p_at_cycles(cs)
    ev = {"phi_vs_P_at_cycle": {str(n): _pts(p) for n, p in curves.items()}, "reasons": {}}
    res = {n: minimum(p) for n, p in curves.items()}
    ev["reasons"] = {str(n): r[1] for n, r in res.items()}
    first = res.get(1, (INCONCLUSIVE, "no N_cycle = 1 data"))[0]
    mid = [r[0] for n, r in res.items() if 5 < n < 100]
    if not mid:
        ev["reason"] = f"the runs reach N_cycle = {max(curves) if curves else 0}; the minimum is claimed for 5 < N_cycle < 100"
        return INCONCLUSIVE, ev, rule
    if first == HOLDS:
        return FAILS, ev, rule
    if HOLDS in mid and first == FAILS:
        return HOLDS, ev, rule
    if all(m == FAILS for m in mid):
        return FAILS, ev, rule
    return INCONCLUSIVE, ev, rule


def _phi_p_at_cycles(cs: dict) -> dict[int, list[Point]]:
    """φ(P) after each cycle: one point per group (P), for each N_cycle every group reached."""
    curves: dict[int, list[Point]] = {}
    for info in cs.values():
        if info["pressure"] is None:
            continue
        for p in info["points"]:
            curves.setdefault(int(p.x), []).append(Point(info["pressure"], p.mean, p.std, p.n, p.n_runs, p.n_jammed))
    for pts in curves.values():
        pts.sort(key=lambda p: p.x)
    return dict(sorted(curves.items()))


@claim("IV_V_no_minimum", "3C", "Neither method IV nor method V has a minimum in phi(P_a).")
def _iv_v(data: PaperData, q):
    pks = [pk for pk in data.figure("3C") if pk.params.get("method") in ("IV", "V")]
    rule = (RULE_TEXT["minimum"] + "; method IV: phi against the target P_a of its runs; method V: phi against "
            "the measured P after each stable decompression step (a point per step over the seeds); the claim "
            "holds when every series is monotonic, fails when any has a minimum")
    if not pks:
        return _absent("3C") + (rule,)
    s = {tuple(sorted({**dict(k), "method": "IV"}.items())): v
         for k, v in series([pk for pk in pks if pk.params.get("method") == "IV"], "pressure", q).items()}
    s.update(step_series(pks, q))
    res = [minimum(v) for v in s.values()]
    vs = [r[0] for r in res]
    # the claim is the absence of a minimum: it holds when every series *fails* the minimum rule
    v = FAILS if HOLDS in vs else (HOLDS if vs and all(x == FAILS for x in vs) else INCONCLUSIVE)
    ser = [{"series": series_name(k), "x": "measured P" if dict(k).get("method") == "V" else "pressure",
            "points": _pts(pts)} for k, pts in s.items()]
    return v, {"series": ser, "reasons": _reasons(s, res)}, rule


@claim("V_no_stable_below_0599", "3C",
       "Method V forms no stable packing with phi < 0.599 at P < 5e-4.")
def _v_limit(data: PaperData, q):
    rule = ("every method V run whose target P_f < 5e-4: its final stable packing (the last step that jammed) "
            "with measured P < 5e-4 must have phi >= 0.599; inconclusive without such a run")
    pks = [pk for pk in data.figure("3C") if pk.params.get("method") == "V"]
    if not pks:
        return _absent("3C") + (rule,)
    low = [pk for pk in pks if (pk.params.get("pressure") or 1.0) < 5e-4]
    rows = []
    for pk in pks:
        r = pk.record or {}
        rows.append({"run": data.run_name(pk), "target": pk.params.get("pressure"), "P": r.get("pressure"),
                     "phi": r.get(q), "phi_all": r.get("phi_all"), "jammed": pk.jammed})
    ev = {"runs": rows}
    if not low:
        ev["reason"] = "no method V run targets P_f < 5e-4"
        return INCONCLUSIVE, ev, rule
    bad = [r for r in rows if r["jammed"] and r["P"] is not None and r["P"] < 5e-4
           and r["phi"] is not None and r["phi"] < 0.599]
    if bad:
        ev["reason"] = f"{len(bad)} stable packing(s) with phi < 0.599 at P < 5e-4"
        return FAILS, ev, rule
    return HOLDS, ev, rule


# ------------------------------------------------------------------------------ Fig. 4
@claim("III_phi_increases_with_ncycle", "4", "Method III: at each P_a, phi(N_cycle) increases monotonically with N_cycle.")
def _iii_cycles(data: PaperData, q):
    cs = cycle_series([pk for pk in data.figure("4") + data.figure("3B") if pk.params.get("method") == "III"])
    if not cs:
        return _absent("4") + (RULE_TEXT["trend"],)
    res = {k: trend(v["points"], +1) for k, v in cs.items()}
    ev = {"series": [{"series": series_name(k), "x": "n_cycle", "points": _pts(v["points"])} for k, v in cs.items()],
          "reasons": {series_name(k): r[1] for k, r in res.items()}}
    return _combine([r[0] for r in res.values()]), ev, RULE_TEXT["trend"] + " (phi increasing with N_cycle)"


# ------------------------------------------------------------------------------ Fig. 5
def _kinetic_series(data: PaperData, q):
    pks = [pk for pk in data.figure("5") if pk.params.get("method") == "I"]
    return pks, series(pks, "pressure", q)


@claim("Z_monotonic_any_kinetic", "5B", "Z decreases monotonically with decreasing pressure, whatever the initial kinetic pressure.")
def _z_mono(data: PaperData, q):
    pks, _ = _kinetic_series(data, q)
    if not pks:
        return _absent("5") + (RULE_TEXT["trend"],)
    s = series(pks, "pressure", "Z")
    res = [trend(v, +1) for v in s.values()]
    return _combine([r[0] for r in res]), {"series": _ser(s, "pressure"), "reasons": _reasons(s, res)}, \
        RULE_TEXT["trend"] + " (Z increasing with P, every initial kinetic pressure)"


@claim("kinetic_phi_minimum", "5A",
       "Method I: with initial kinetic pressure > 0, phi(P_a) has a minimum; from rest it is monotonic.")
def _kin_min(data: PaperData, q):
    pks, s = _kinetic_series(data, q)
    rule = (RULE_TEXT["minimum"] + "; holds if some series with P_i^kinetic > 0 has a minimum and the series from "
            "rest (P_i^kinetic = 0) has none")
    if not pks:
        return _absent("5") + (rule,)
    by = _by(s, "kinetic")
    zero = [minimum(pts) for kin, (k, pts) in by.items() if not kin]
    hot = [minimum(pts) for kin, (k, pts) in by.items() if kin]
    ev = {"series": _ser(s, "pressure"),
          "reasons": {series_name(k): minimum(pts)[1] for kin, (k, pts) in by.items()}}
    if not hot or not zero:
        ev["reason"] = "needs series with and without initial kinetic pressure"
        return INCONCLUSIVE, ev, rule
    zv, hv = zero[0][0], [h[0] for h in hot]
    if HOLDS in hv and zv == FAILS:
        return HOLDS, ev, rule
    if zv == HOLDS or all(h == FAILS for h in hv):
        return FAILS, ev, rule
    return INCONCLUSIVE, ev, rule


@claim("kinetic_phi_rises_at_low_P", "5A inset",
       "At the lowest pressure, phi increases with the initial kinetic pressure, by at most about 0.03.")
def _kin_inset(data: PaperData, q):
    pks, _ = _kinetic_series(data, q)
    rule = (RULE_TEXT["trend"] + " (phi increasing with P_i^kinetic at the lowest P); and the rise from the "
            f"lowest to the highest P_i^kinetic at most 0.03 + {K:g} combined sigma")
    if not pks:
        return _absent("5") + (rule,)
    pmin = min(pk.params["pressure"] for pk in pks)
    s = series([pk for pk in pks if math.isclose(pk.params["pressure"], pmin, rel_tol=1e-9)], "kinetic", q)
    ev = {"pressure": pmin, "series": _ser(s, "kinetic")}
    if len(s) != 1:
        ev["reason"] = "the runs at the lowest pressure differ in more than the initial kinetic pressure"
        return INCONCLUSIVE, ev, rule
    pts = next(iter(s.values()))
    v, why = trend(pts, +1)
    ev["reason"] = why
    if v == HOLDS:
        from .rules import sigma

        rise = pts[-1].mean - pts[0].mean
        ev["rise"] = rise
        if rise > 0.03 + K * sigma(pts[0], pts[-1]):
            ev["reason"] = f"rise {rise:.4f} exceeds 0.03"
            return FAILS, ev, rule
    return v, ev, rule


# ------------------------------------------------------------------------------ Fig. 6
@claim("phi_decreases_with_mu", "6", "phi decreases with the friction coefficient mu_s at every pressure.")
def _mu(data: PaperData, q):
    pks = [pk for pk in data.figure("6") if pk.params.get("method") == "I"]
    if not pks:
        return _absent("6") + (RULE_TEXT["trend"],)
    s = series(pks, "mu", q)
    res = [trend(v, -1) for v in s.values()]
    return _combine([r[0] for r in res]), {"series": _ser(s, "mu"), "reasons": _reasons(s, res)}, \
        RULE_TEXT["trend"] + " (phi decreasing with mu, per pressure and initial kinetic pressure)"


# ------------------------------------------------------------------------------ Fig. 7
def _drag_series(data: PaperData, q, hot: bool):
    pks = [pk for pk in data.figure("7") if pk.params.get("method") == "I"
           and bool(pk.params.get("kinetic")) == hot]
    return pks, series(pks, "pressure", q)


@claim("drag_minimum_all", "7", "With initial kinetic pressure 9.5e-4, phi(P_a) has a minimum for every drag f_drag.")
def _drag_min(data: PaperData, q):
    pks, s = _drag_series(data, q, True)
    if not pks:
        return _absent("7") + (RULE_TEXT["minimum"],)
    res = [minimum(v) for v in s.values()]
    return _combine([r[0] for r in res]), {"series": _ser(s, "pressure"), "reasons": _reasons(s, res)}, \
        RULE_TEXT["minimum"] + "; every drag's series"


@claim("phi_limit_063_all_drags", "7", "phi(P_a -> 0) tends to about 0.63 with every drag.")
def _drag_limit(data: PaperData, q):
    rule = ("at the lowest pressure (which must be <= 1e-4 for a limit P -> 0), every drag's mean phi within "
            f"0.01 + {K:g} sigma of 0.63")
    pks, s = _drag_series(data, q, True)
    if not pks:
        return _absent("7") + (rule,)
    ends = []
    for k, pts in s.items():
        good = [p for p in pts if p.mean is not None]
        if good:
            ends.append((series_name(k), good[0]))
    ev = {"lowest": [{"series": n, "pressure": p.x, "mean": p.mean, "std": p.std, "n": p.n} for n, p in ends]}
    if not ends:
        return INCONCLUSIVE, ev, rule
    pmin = max(p.x for _, p in ends)
    if pmin > 1e-4:
        ev["reason"] = f"the lowest pressure run is {pmin:.3g} > 1e-4: the limit P -> 0 is out of reach"
        return INCONCLUSIVE, ev, rule
    off = [(n, p) for n, p in ends if abs(p.mean - 0.63) > 0.01 + K * (p.std or 0.0)]
    if any(p.std is None for _, p in ends):
        ev["reason"] = "some drag has a single seed at the lowest pressure"
        return INCONCLUSIVE, ev, rule
    return (FAILS if off else HOLDS), ev, rule


@claim("drag_small_effect_from_rest", "7 inset", "From rest (P_i^kinetic = 0), the drag has a small effect on phi.")
def _drag_rest(data: PaperData, q):
    rule = ("at every pressure the spread (max - min) of mean phi over the drags is <= 0.01 (holds); fails if a "
            f"spread exceeds 0.01 by more than {K:g} combined sigma of the two extreme drags")
    pks = [pk for pk in data.figure("7") if pk.params.get("method") == "I" and not pk.params.get("kinetic")]
    if not pks:
        return _absent("7") + (rule,)
    s = series(pks, "drag", q)
    ev = {"series": _ser(s, "drag"), "spreads": []}
    vs, why = [], []
    for k, pts in s.items():
        good = [p for p in pts if p.mean is not None]
        if len(good) < 2:
            continue
        lo, hi = min(good, key=lambda p: p.mean), max(good, key=lambda p: p.mean)
        spread = hi.mean - lo.mean
        from .rules import sigma

        sg = sigma(lo, hi)
        name = series_name(k)
        ev["spreads"].append({"series": name, "spread": spread, "sigma": sg})
        if spread <= 0.01:
            vs.append(HOLDS)
            why.append(f"{name}: spread {spread:.4f} <= 0.01")
        elif lo.std is None or hi.std is None:
            vs.append(INCONCLUSIVE)
            why.append(f"{name}: spread {spread:.4f} > 0.01, but a single seed per point: the scatter is unknown")
        elif spread - 0.01 > K * sg:
            vs.append(FAILS)
            why.append(f"{name}: spread {spread:.4f} exceeds 0.01 by more than {K:g} combined sigma ({sg:.4f})")
        else:
            vs.append(INCONCLUSIVE)
            why.append(f"{name}: spread {spread:.4f} > 0.01 within {K:g} combined sigma ({sg:.4f})")
    ev["reason"] = "; ".join(why) if why else "no pressure with runs at two or more drags"
    return _combine(vs), ev, rule


# ------------------------------------------------------------------------------ Fig. 8
@claim("phi_monotonic_in_fslide", "8C", "phi is monotonic (decreasing) in f_slide, within uncertainty.")
def _fslide(data: PaperData, q):
    pks = [pk for pk in data.figure("8") if pk.params.get("method") == "I"]
    rule = RULE_TEXT["trend"] + " (phi decreasing with mean f_slide, all of Fig. 8's groups pooled)"
    if not pks:
        return _absent("8") + (rule,)
    s = series(pks, "pressure", q)
    fs = series(pks, "pressure", "f_slide")
    pts = []
    for k, v in s.items():
        for p, f in zip(v, fs.get(k, [])):
            if f.mean is not None and p.mean is not None:
                pts.append(Point(f.mean, p.mean, p.std, p.n, p.n_runs, p.n_jammed, p.params))
    pts.sort(key=lambda p: p.x)
    v, why = trend(pts, -1)
    return v, {"points": [{**d, "params": p.params} for d, p in zip(_pts(pts), pts)], "reason": why}, rule


def near_coulomb(record: dict | None, threshold: float = 0.94) -> float | None:
    """The fraction of backbone contacts with ξ = F_s/μ_s F_n above ``threshold`` (the sum of
    the mobilization histogram's bins whose left edge is at least ``threshold``)."""
    m = (record or {}).get("mobilization") or {}
    edges, p = m.get("edges"), m.get("p")
    if not edges or not p:
        return None
    vals = [pi for e, pi in zip(edges[:-1], p) if e >= threshold - 1e-12 and pi is not None]
    return float(sum(vals)) if vals else None


@claim("near_coulomb_rises_as_P_falls_from_rest", "8A",
       "From rest, contacts near the Coulomb criterion (xi > 0.94) become more likely as the pressure decreases.")
def _near_coulomb(data: PaperData, q):
    rule = RULE_TEXT["trend"] + " (the fraction of backbone contacts with xi >= 0.94 decreasing with P, runs from rest)"
    pks = [pk for pk in data.figure("8") if pk.params.get("method") == "I" and not pk.params.get("kinetic")]
    if not pks:
        return _absent("8") + (rule,)
    by: dict[float, list[float]] = {}
    for pk in pks:
        v = near_coulomb(pk.record)
        if v is not None:
            by.setdefault(float(pk.params["pressure"]), []).append(v)
    pts = []
    for pr in sorted(by):
        v = by[pr]
        m = sum(v) / len(v)
        sd = math.sqrt(sum((a - m) ** 2 for a in v) / (len(v) - 1)) if len(v) > 1 else None
        pts.append(Point(pr, m, sd, len(v), len(v), len(v)))
    v, why = trend(pts, -1)
    return v, {"points": _pts(pts), "reason": why}, rule


# ------------------------------------------------------------------------------ Z everywhere
@claim("Z_no_minimum", "3A, 5B", "Z has no minimum in pressure, in any protocol (method I and II, any initial kinetic pressure).")
def _z_nomin(data: PaperData, q):
    pks = [pk for pk in data.figure("3A") + data.figure("5") if pk.params.get("method") in ("I", "II")]
    pks = list({id(pk): pk for pk in pks}.values())
    rule = RULE_TEXT["minimum"] + " applied to Z; the claim holds when no series has a minimum and all are monotonic"
    if not pks:
        return _absent("3A") + (rule,)
    s = series(pks, "pressure", "Z")
    res = [minimum(v) for v in s.values()]
    vs = [r[0] for r in res]
    v = FAILS if HOLDS in vs else (HOLDS if vs and all(x == FAILS for x in vs) else INCONCLUSIVE)
    return v, {"series": _ser(s, "pressure"), "reasons": _reasons(s, res)}, rule


CLAIMS = tuple(c[0] for c in _REGISTRY)


def evaluate(data: PaperData, quantity: str = "phi") -> list[Claim]:
    """Every claim's verdict on ``data`` (``quantity``: the φ that is judged, ``phi`` under the
    rattler rule in use or ``phi_all``)."""
    out = []
    for cid, fig, text, fn in _REGISTRY:
        verdict, evidence, rule = fn(data, quantity)
        out.append({"id": cid, "claim": text, "figure": f"Fig. {fig}", "verdict": verdict, "rule": rule,
                    "quantity": quantity, "evidence": evidence})
    return out

"""Claims and figures of a paper sweep on made-up packings whose verdicts are known by construction."""

import json

import numpy as np
import pytest

from jamanalysis.paper.claims import CLAIMS, evaluate
from jamanalysis.paper.select import PaperData, figure_blocks, series
from jamanalysis.report.packing import Packing

BASE = {"backend": "lammps", "n": 200, "mu": 0.2, "drag": 0.0, "kinetic": 0.0, "stress": "i", "pdamp": 2.25}


def pk(name, phi, z=5.0, jammed=True, fslide=0.1, **params):
    p = {**BASE, **params}
    rec = {"phi": phi, "phi_all": phi + 0.01, "Z": z, "Z_all": z - 0.2, "f_slide": fslide, "rattler_fraction": 0.02,
           "pressure": p["pressure"], "rattler_rule": "backbone", "rattler_cascade": False}
    return Packing(label=name, kind="run", source=f"runs/{name}", params=p, record=rec, jammed=jammed,
                   status="complete")


def family(block, values, *, seeds=(1, 2, 3), scatter=0.001, zs=None, **params):
    """One run per (pressure, seed): phi = values[P] + a seed offset of +-scatter."""
    out, blocks = [], {}
    off = {1: -scatter, 2: 0.0, 3: scatter}
    for k, (p, v) in enumerate(values.items()):
        for s in seeds:
            name = f"{block}_{params.get('method', 'I')}_{p:g}_{params.get('kinetic', 0):g}_{params.get('drag', 0):g}_s{s}"
            out.append(pk(name, v + off[s], z=(zs or {}).get(p, 4.5 + k), seed=s, pressure=p, **params))
            blocks[name] = [block]
    return out, blocks


def data_of(*fams):
    pks, blocks = [], {}
    for p, b in fams:
        pks += p
        for k, v in b.items():
            blocks.setdefault(k, []).extend(v)
    return PaperData(pks, blocks)


def verdicts(data):
    return {c["id"]: c for c in evaluate(data)}


def test_figure_blocks_by_name():
    assert figure_blocks(["fig3A-II"], "3A") and figure_blocks(["fig3A"], "3A")
    assert not figure_blocks(["fig3AB"], "3A") and not figure_blocks(["fig3B"], "3A")


def test_every_claim_is_inconclusive_without_runs_and_says_why():
    cs = verdicts(PaperData([], {}))
    assert set(cs) == set(CLAIMS)
    for c in cs.values():
        assert c["verdict"] == "inconclusive", c
        assert "no complete runs" in json.dumps(c["evidence"])
        assert c["rule"]


def test_method_i_monotonic_and_method_ii_minimum_hold_when_the_data_say_so():
    d = data_of(family("fig3A", {1e-3: 0.60, 3e-3: 0.61, 1e-2: 0.62}, method="I"),
                family("fig3A-II", {1e-3: 0.61, 2e-3: 0.59, 5e-3: 0.60}, method="II", p0=1e-2))
    cs = verdicts(d)
    assert cs["I_phi_monotonic"]["verdict"] == "holds"
    assert cs["II_phi_minimum"]["verdict"] == "holds"
    pts = cs["I_phi_monotonic"]["evidence"]["series"][0]["points"]
    assert [p["x"] for p in pts] == [1e-3, 3e-3, 1e-2] and all(p["n"] == 3 for p in pts)
    assert np.isclose(pts[0]["std"], 0.001)


def test_claims_fail_when_the_data_contradict_them():
    d = data_of(family("fig3A", {1e-3: 0.62, 3e-3: 0.60, 1e-2: 0.63}, method="I"),
                family("fig3A-II", {1e-3: 0.59, 2e-3: 0.60, 5e-3: 0.61}, method="II", p0=1e-2))
    cs = verdicts(d)
    assert cs["I_phi_monotonic"]["verdict"] == "fails"
    assert cs["II_phi_minimum"]["verdict"] == "fails"


def test_kinetic_minimum_and_z_monotonic():
    rest = family("fig5", {1e-3: 0.60, 3e-3: 0.61, 1e-2: 0.62}, method="I", kinetic=0.0)
    hot = family("fig5", {1e-3: 0.61, 3e-3: 0.595, 1e-2: 0.62}, method="I", kinetic=0.095)
    cs = verdicts(data_of(rest, hot))
    assert cs["kinetic_phi_minimum"]["verdict"] == "holds"
    assert cs["Z_monotonic_any_kinetic"]["verdict"] == "holds"  # Z = 4.5, 5.5, 6.5 in P order
    # two initial kinetic pressures are too few for a trend in P_i^kinetic
    assert cs["kinetic_phi_rises_at_low_P"]["verdict"] == "inconclusive"
    hotter = family("fig5", {1e-3: 0.62, 3e-3: 0.60, 1e-2: 0.62}, method="I", kinetic=0.47)
    cs = verdicts(data_of(rest, hot, hotter))
    # the lowest pressure: phi 0.60, 0.61, 0.62 with P_i^kinetic: a rise of 0.02 (<= 0.03)
    assert cs["kinetic_phi_rises_at_low_P"]["verdict"] == "holds"
    much = family("fig5", {1e-3: 0.66, 3e-3: 0.60, 1e-2: 0.62}, method="I", kinetic=0.47)
    assert verdicts(data_of(rest, hot, much))["kinetic_phi_rises_at_low_P"]["verdict"] == "fails"


def test_runs_that_differ_in_more_than_the_seed_are_never_pooled():
    a, ba = family("fig7", {1e-3: 0.60, 1e-2: 0.62}, method="I", kinetic=9.5e-4, drag=0.0)
    b, bb = family("fig7", {1e-3: 0.58, 1e-2: 0.64}, method="I", kinetic=9.5e-4, drag=1.0)
    s = series(a + b, "pressure", "phi")
    assert len(s) == 2  # one series per drag
    for key, pts in s.items():
        assert all(p.n == 3 for p in pts)
        assert dict(key)["drag"] in (0.0, 1.0)


def test_method_v_limit_fails_on_a_stable_loose_packing_and_is_inconclusive_without_low_targets():
    fam = family("fig3C-V", {1e-3: 0.61, 2e-3: 0.615, 5e-3: 0.62}, method="V", p0=1e-2)
    assert verdicts(data_of(fam))["V_no_stable_below_0599"]["verdict"] == "inconclusive"
    low = family("fig3C-V", {1e-4: 0.595}, method="V", p0=1e-2)
    assert verdicts(data_of(fam, low))["V_no_stable_below_0599"]["verdict"] == "fails"
    ok = family("fig3C-V", {1e-4: 0.605}, method="V", p0=1e-2)
    assert verdicts(data_of(fam, ok))["V_no_stable_below_0599"]["verdict"] == "holds"


def test_phi_limit_needs_low_pressures():
    fam = family("fig7", {1e-3: 0.63, 1e-2: 0.62, 3e-3: 0.625}, method="I", kinetic=9.5e-4)
    c = verdicts(data_of(fam))["phi_limit_063_all_drags"]
    assert c["verdict"] == "inconclusive" and "out of reach" in c["evidence"]["reason"]
    fam2 = family("fig7", {1e-4: 0.63, 1e-3: 0.62, 1e-2: 0.625}, method="I", kinetic=9.5e-4)
    assert verdicts(data_of(fam2))["phi_limit_063_all_drags"]["verdict"] == "holds"
    fam3 = family("fig7", {1e-4: 0.60, 1e-3: 0.62, 1e-2: 0.625}, method="I", kinetic=9.5e-4)
    assert verdicts(data_of(fam3))["phi_limit_063_all_drags"]["verdict"] == "fails"


def test_paper_figures_are_drawn_from_the_blocks(tmp_path):
    from jamanalysis.paper.figures import draw_paper_figures

    d = data_of(family("fig3A", {1e-3: 0.60, 3e-3: 0.61, 1e-2: 0.62}, method="I"),
                family("fig5", {1e-3: 0.61, 3e-3: 0.595, 1e-2: 0.62}, method="I", kinetic=0.095),
                family("fig6", {1e-3: 0.61, 1e-2: 0.62}, method="I", mu=1.0))
    figdir = tmp_path / "figures"
    figdir.mkdir()
    figs, skipped = draw_paper_figures(d, figdir)
    names = {f.name for f in figs}
    assert {"fig3A", "fig5", "fig6"} <= names
    assert {s["name"] for s in skipped} >= {"fig2", "fig3B", "fig4", "fig7", "fig8"}
    cap = {f.name: f.caption for f in figs}
    assert cap["fig3A"].startswith("Fig. 3A")
    assert (figdir / "fig3A.png").stat().st_size > 1000


def test_drag_effect_from_rest_needs_the_scatter_to_fail():
    pks, blocks = [], {}
    for drag, phi in ((0.0, 0.60), (1.0, 0.62)):
        p, b = family("fig7-inset", {1e-3: phi, 1e-2: phi + 0.02}, seeds=(1,), method="I", kinetic=0.0, drag=drag)
        pks += p
        blocks.update(b)
    c = verdicts(PaperData(pks, blocks))["drag_small_effect_from_rest"]
    assert c["verdict"] == "inconclusive" and "single seed" in c["evidence"]["reason"], c
    pks, blocks = [], {}
    for drag, phi in ((0.0, 0.60), (1.0, 0.62)):
        p, b = family("fig7-inset", {1e-3: phi, 1e-2: phi + 0.02}, method="I", kinetic=0.0, drag=drag)
        pks += p
        blocks.update(b)
    assert verdicts(PaperData(pks, blocks))["drag_small_effect_from_rest"]["verdict"] == "fails"
    pks, blocks = [], {}
    for drag, phi in ((0.0, 0.600), (1.0, 0.605)):
        p, b = family("fig7-inset", {1e-3: phi, 1e-2: phi + 0.02}, method="I", kinetic=0.0, drag=drag)
        pks += p
        blocks.update(b)
    assert verdicts(PaperData(pks, blocks))["drag_small_effect_from_rest"]["verdict"] == "holds"


def test_near_coulomb_fraction_from_the_histogram():
    from jamanalysis.paper.claims import near_coulomb

    edges = [round(0.01 * k, 2) for k in range(100)] + [1.0]
    p = [0.0] * 100
    p[94], p[99], p[10] = 0.05, 0.02, 0.93  # bins [0.94, 0.95), [0.99, 1], [0.10, 0.11)
    assert near_coulomb({"mobilization": {"edges": edges, "p": p}}) == pytest.approx(0.07)
    assert near_coulomb({"mobilization": None}) is None


def v_runs(phis, pressures, *, targets=(1e-3, 3e-4), seeds=(1, 2, 3), block="fig3C-V"):
    """Method V runs whose stages are given: stage k jammed at measured pressure
    pressures[k] (+ a seed offset of 1e-5) with phi phis[k] (+ a seed offset), then a step
    that lost its contacts. Runs of one seed at several targets are the same trajectory."""
    out, blocks = [], {}
    for t in targets:
        for s in seeds:
            name = f"{block}_V_{t:g}_s{s}"
            stages = [{"name": f"dec{k:03d}", "jammed": True, "pressure": p + 1e-5 * s,
                       "phi": phi + 0.001 * (s - 2), "Z": 5.0 + k}
                      for k, (phi, p) in enumerate(zip(phis, pressures))]
            stages.append({"name": "lost", "jammed": False, "pressure": 0.0, "phi": 0.5})
            p = pk(name, phis[-1], seed=s, pressure=t, method="V", p0=1e-2, dphi=0.01)
            p.stages = stages
            out.append(p)
            blocks[name] = [block]
    return out, blocks


def test_method_v_series_follows_the_steps_of_each_seed_once():
    from jamanalysis.paper.select import step_series

    pks, _ = v_runs([0.63, 0.62, 0.61], [1e-2, 5e-3, 2e-4])
    s = step_series(pks, "phi")
    assert len(s) == 1  # the target pressure does not split the runs
    (key, pts), = s.items()
    assert dict(key)["method"] == "V" and "pressure" not in dict(key) and "seed" not in dict(key)
    # one point per stable step, x ascending: the mean measured P of the three seeds
    assert [p.n for p in pts] == [3, 3, 3]  # six runs, three trajectories
    assert np.allclose([p.x for p in pts], [2e-4 + 2e-5, 5e-3 + 2e-5, 1e-2 + 2e-5])
    assert np.allclose([p.mean for p in pts], [0.61, 0.62, 0.63])
    assert np.allclose([p.std for p in pts], [0.001] * 3)


def test_iv_v_claim_judges_method_v_along_its_steps():
    iv = family("fig3C-IV", {1e-3: 0.60, 3e-3: 0.61, 1e-2: 0.62}, method="IV", p0=1e-2)
    mono = v_runs([0.63, 0.62, 0.61], [1e-2, 5e-3, 2e-4])
    c = verdicts(data_of(iv, mono))["IV_V_no_minimum"]
    assert c["verdict"] == "holds", c
    xs = {s["series"]: s["x"] for s in c["evidence"]["series"]}
    assert any(v == "measured P" for v in xs.values()) and any(v == "pressure" for v in xs.values())
    dip = v_runs([0.63, 0.60, 0.62], [1e-2, 5e-3, 2e-4])  # phi has a minimum along the steps
    assert verdicts(data_of(iv, dip))["IV_V_no_minimum"]["verdict"] == "fails"
    # two stable steps are too few for the rule: inconclusive, not a verdict
    short = v_runs([0.63, 0.62], [1e-2, 5e-3])
    assert verdicts(data_of(iv, short))["IV_V_no_minimum"]["verdict"] == "inconclusive"


def test_fig3c_draws_method_v_along_its_steps(tmp_path):
    from jamanalysis.paper.figures import draw_paper_figures

    d = data_of(family("fig3C-IV", {1e-3: 0.60, 3e-3: 0.61, 1e-2: 0.62}, method="IV", p0=1e-2),
                v_runs([0.63, 0.62, 0.61], [1e-2, 5e-3, 2e-4]))
    figs, _ = draw_paper_figures(d, tmp_path)
    f = {f.name: f for f in figs}["fig3C"]
    assert "stable decompression step" in f.caption
    assert (tmp_path / "fig3C.png").stat().st_size > 1000

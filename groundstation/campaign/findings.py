"""The paper's numbers (its section 3, Results: the centre-vehicle, bottom-vehicle and
tight I-stack studies) and its qualitative findings, checked against a
campaign's aggregates.

Studies are found by their ``paper`` tag (``centre``, ``bottom``, ``tight``) and read on their
``vary`` role. Relative improvements are ``100 (1 - a / b)`` of the mean over the study's
scenarios of each case's mean, as the paper's "on average" (a: the better variant, b: the
baseline). Two cases "match" when their mean +- std error bars overlap (how one reads the
paper's Figs. 2 and 3; with fewer than two trials a case has no error bar, and the match is
not checked). Every check says what it compared; a check without the data it needs
is reported as not checked (``holds = None``), never as holding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.campaign.records import Aggregate

PAPER_IMPROVEMENTS = {
    # (study, better, baseline): (RMSE %, z_max %)
    ("centre", "l1_knode_dw_mpc", "knode_dw_mpc"): (47.9, 40.4),
    ("centre", "l1_mpc", "knode_dw_mpc"): (28.5, 26.3),
    ("bottom", "l1_knode_dw_mpc", "knode_dw_mpc"): (15.0, 6.6),
}
PAPER_TIGHT = {  # role: (RMSE m, z_max m), tight I-stack, all three L1 KNODE-DW MPC
    "top": (0.034, 0.069),
    "centre": (0.057, 0.179),
    "bottom": (0.049, 0.115),
}
BASES = ("mpc", "dw_mpc", "knode_dw_mpc")
TIGHT_VARIANT = "l1_knode_dw_mpc"
BODY_LENGTH_M = 0.1


@dataclass(frozen=True)
class Improvement:
    study: str
    better: str
    baseline: str
    ours: tuple[float, float]  # RMSE %, z_max %
    paper: tuple[float, float]
    per_scenario: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class Finding:
    claim: str
    holds: bool | None
    evidence: str


class Table:
    """The aggregates of one study on one role: ``get(scenario, variant)``."""

    def __init__(self, aggs: list[Aggregate], study: str, role: str) -> None:
        self.rows = {
            (a.scenario, a.variant): a for a in aggs if a.study == study and a.role == role
        }
        self.scenarios = list(dict.fromkeys(s for s, _ in self.rows))
        self.variants = list(dict.fromkeys(v for _, v in self.rows))

    def get(self, scenario: str, variant: str) -> Aggregate | None:
        return self.rows.get((scenario, variant))

    def any_case(self, scenario: str) -> Aggregate | None:
        return next((a for (s, _), a in self.rows.items() if s == scenario), None)

    def z2(self, scenario: str) -> float:
        a = self.any_case(scenario)
        return a.geometry.get("z2_m", math.nan) if a else math.nan

    def mean(self, scenario: str, variant: str, key: str) -> float:
        a = self.get(scenario, variant)
        return a.mean.get(key, math.nan) if a else math.nan

    def average(self, variant: str, key: str, scenarios=None) -> float:
        """Mean over scenarios of the case means (nan when a scenario is missing)."""
        vals = [self.mean(s, variant, key) for s in scenarios or self.scenarios]
        return sum(vals) / len(vals) if vals else math.nan

    def overlap(self, a: tuple[str, str], b: tuple[str, str], key: str) -> bool | None:
        x, y = self.get(*a), self.get(*b)
        if x is None or y is None or not _finite(x.mean[key], y.mean[key]):
            return None
        if min(x.ok, y.ok) < 2:
            return None  # no spread to compare with
        return abs(x.mean[key] - y.mean[key]) <= x.std[key] + y.std[key]


def relative(better: float, baseline: float) -> float:
    """Improvement of ``better`` over ``baseline`` [%] (positive: smaller error)."""
    if not _finite(better, baseline) or baseline == 0.0:
        return math.nan
    return 100.0 * (1.0 - better / baseline)


def paper_tables(aggs: list[Aggregate], studies) -> dict[str, Table]:
    """paper tag -> Table of the study carrying it (on its vary role)."""
    return {
        st.paper: Table(aggs, st.name, st.vary) for st in studies if st.paper and st.vary != "all"
    }


def improvements(aggs: list[Aggregate], studies) -> list[Improvement]:
    tables = paper_tables(aggs, studies)
    out = []
    for (study, better, base), paper in PAPER_IMPROVEMENTS.items():
        t = tables.get(study)
        if t is None:
            continue
        ours = tuple(relative(t.average(better, k), t.average(base, k)) for k in _KEYS)
        per = {
            s: tuple(relative(t.mean(s, better, k), t.mean(s, base, k)) for k in _KEYS)
            for s in t.scenarios
        }
        out.append(Improvement(study, better, base, ours, paper, per))
    return out


def findings(aggs: list[Aggregate], studies) -> list[Finding]:
    """The paper's qualitative claims, each checked on the studies tagged with ``paper``."""
    tables = paper_tables(aggs, studies)
    out: list[Finding] = []
    if "centre" in tables:
        out += _centre(tables["centre"])
    if "bottom" in tables:
        out += _bottom(tables["bottom"])
    if "centre" in tables and "bottom" in tables:
        out.append(_bottom_beats_centre(tables["centre"], tables["bottom"]))
    for tag in ("centre", "bottom"):
        if tag in tables:
            out.append(_l1_ladder(tables[tag], tag))
    if "transient" in tables:
        out.append(_transient(tables["transient"]))
    tight = next((st for st in studies if st.paper == "tight"), None)
    if tight is not None:
        out += _tight(tables.get("tight"), tight_roles(aggs, tight.name, TIGHT_VARIANT))
    return out


_KEYS = ("rmse_m", "z_max_m")


def _centre(t: Table) -> list[Finding]:
    out = [_best(t, "centre", "L1 KNODE-DW MPC is the best controller for the centre vehicle")]
    out.append(_l1_improves(t, "centre"))
    mpc = [t.get(s, "mpc") for s in t.scenarios if t.get(s, "mpc") is not None]
    if mpc:
        hits = sum(a.collided for a in mpc)
        close = min(a.min_separation_m for a in mpc)
        out.append(
            Finding(
                "Nominal MPC on the centre vehicle collides with the bottom vehicle",
                hits > 0,
                f"{hits} of {sum(a.ok for a in mpc)} nominal-MPC trials collided; closest "
                f"approach {close:.3f} m (one body length is {BODY_LENGTH_M} m)",
            )
        )
    return out


def _bottom(t: Table) -> list[Finding]:
    out = []
    fails = [
        f"{v} in {s} ({k})"
        for s in t.scenarios
        for v in t.variants
        if v != "mpc"
        for k in _KEYS
        if not t.mean(s, v, k) < t.mean(s, "mpc", k)
    ]
    checked = bool(t.get(t.scenarios[0], "mpc")) if t.scenarios else False
    out.append(
        Finding(
            "Every controller improves the bottom vehicle's tracking over nominal MPC",
            (not fails) if checked else None,
            "no exception" if not fails else "not better than nominal MPC: " + ", ".join(fails),
        )
    )
    out.append(_best(t, "bottom", "L1 KNODE-DW MPC is the best controller for the bottom vehicle"))
    wide = [s for s in t.scenarios if math.isclose(t.z2(s), 0.4)]
    narrow = [s for s in t.scenarios if math.isclose(t.z2(s), 0.3)]
    others = ("knode_dw_mpc", "l1_dw_mpc", "l1_mpc")
    pairs = [(s, v) for s in wide for v in others]
    overlaps = [t.overlap((s, v), (s, "l1_knode_dw_mpc"), "rmse_m") for s, v in pairs]
    out.append(
        Finding(
            "At z2 = 0.4 m, KNODE-DW, L1 DW and L1 MPC match L1 KNODE-DW on the bottom vehicle "
            "(RMSE error bars overlap)",
            None if not pairs or None in overlaps else all(overlaps),
            ", ".join(f"{v} in {s}: {_yes(o)}" for (s, v), o in zip(pairs, overlaps, strict=True))
            or "no z2 = 0.4 m scenario",
        )
    )
    out.append(_keeps_performance(t, wide, narrow))
    return out


def _keeps_performance(t: Table, wide: list[str], narrow: list[str]) -> Finding:
    """z2 0.3 vs 0.4 in the same formation: only L1 KNODE-DW keeps its RMSE."""
    formations: dict[str, dict[float, str]] = {}
    for s in wide + narrow:
        a = t.any_case(s)
        formations.setdefault(a.formation, {})[0.4 if s in wide else 0.3] = s
    parts, verdicts = [], []
    for name, by_z2 in formations.items():
        s4, s3 = by_z2.get(0.4), by_z2.get(0.3)
        if s4 is None or s3 is None:
            continue
        for v in ("l1_knode_dw_mpc", "knode_dw_mpc", "l1_dw_mpc", "l1_mpc"):
            kept = t.overlap((s3, v), (s4, v), "rmse_m")
            ratio = t.mean(s3, v, "rmse_m") / t.mean(s4, v, "rmse_m")
            parts.append(f"{name} {v}: RMSE x{ratio:.2f} ({_kept(kept)})")
            verdicts.append(kept == (v == "l1_knode_dw_mpc") if kept is not None else None)
    return Finding(
        "At z2 = 0.3 m only L1 KNODE-DW MPC keeps its z2 = 0.4 m tracking on the bottom vehicle",
        None if not verdicts or None in verdicts else all(verdicts),
        "; ".join(parts) or "needs z2 = 0.3 and 0.4 m scenarios of one formation",
    )


def _bottom_beats_centre(centre: Table, bottom: Table) -> Finding:
    """Same scenario (z2 = 0.4 m) and variant: the bottom vehicle tracks better than the centre
    vehicle (the neighbours' controllers differ between the two studies, as in the paper)."""
    parts, verdicts = [], []
    for s in centre.scenarios:
        if s not in bottom.scenarios:
            continue
        for v in centre.variants:
            c, b = centre.mean(s, v, "rmse_m"), bottom.mean(s, v, "rmse_m")
            if _finite(c, b):
                verdicts.append(b < c)
                parts.append(f"{v} in {s}: bottom {b:.3f} vs centre {c:.3f} m")
    return Finding(
        "Every controller tracks better on the bottom vehicle than on the centre vehicle "
        "(same scenario and controller)",
        all(verdicts) if verdicts else None,
        "; ".join(parts) or "no scenario in both studies",
    )


def _tight(t: Table | None, roles: dict[str, Aggregate]) -> list[Finding]:
    out = [_tight_centre_worst(roles)]
    a = roles.get("centre")
    if a is not None:
        out.append(
            Finding(
                "The tight I-stack (z1 = z2 = 0.2 m) is flown without collision with L1 "
                "KNODE-DW MPC on every vehicle",
                a.collided == 0 and all(r.collided == 0 for r in roles.values()),
                ", ".join(
                    f"{r}: {x.collided}/{x.ok} collided, closest {x.min_separation_m:.3f} m"
                    for r, x in roles.items()
                ),
            )
        )
    if t is None or a is None:
        return out
    scen = a.scenario
    hit = {v: t.get(scen, v) for v in t.variants if v != TIGHT_VARIANT and t.get(scen, v)}
    if hit:
        out.append(
            Finding(
                "In the tight I-stack other centre controllers typically collide with the bottom "
                "vehicle (only L1 KNODE-DW MPC makes it)",
                all(x.collided > x.ok / 2 for x in hit.values()) and a.collided == 0,
                ", ".join(
                    f"{v}: {x.collided}/{x.ok} collided, closest {x.min_separation_m:.3f} m"
                    for v, x in hit.items()
                ),
            )
        )
    return out


def tight_roles(aggs: list[Aggregate], study: str, variant: str) -> dict[str, Aggregate]:
    """role -> Aggregate of one case of the tight study (by default: all L1 KNODE-DW)."""
    return {a.role: a for a in aggs if a.study == study and a.variant == variant}


def _tight_centre_worst(roles: dict[str, Aggregate]) -> Finding:
    claim = "The centre vehicle has the largest RMSE and z_max of the three in the tight I-stack"
    if set(PAPER_TIGHT) - set(roles):
        return Finding(claim, None, "no tight I-stack case with all three on L1 KNODE-DW MPC")
    verdict = all(
        roles["centre"].mean[k] > max(roles[r].mean[k] for r in ("top", "bottom")) for k in _KEYS
    )
    parts = [
        f"{r}: RMSE {roles[r].mean['rmse_m']:.3f}, z_max {roles[r].mean['z_max_m']:.3f} m"
        for r in PAPER_TIGHT
    ]
    return Finding(claim, verdict, "; ".join(parts))


def _transient(t: Table) -> Finding:
    """Paper discussion: L1 alone is slower than L1 KNODE-DW entering and leaving a downwash;
    compared over the traverse, where the vehicle passes under the other."""
    parts, verdicts = [], []
    for s in t.scenarios:
        for k in ("traverse.rmse_m", "traverse.z_max_m"):
            a, b = t.mean(s, TIGHT_VARIANT, k), t.mean(s, "l1_mpc", k)
            if _finite(a, b):
                verdicts.append(a < b)
                parts.append(f"{s} {k}: L1 KNODE-DW {a:.3f} vs L1 {b:.3f} m")
    return Finding(
        "Entering and leaving a downwash, L1 KNODE-DW MPC tracks better than L1 MPC "
        "(paper section 4; the vary role passing under a hovering vehicle)",
        all(verdicts) if verdicts else None,
        "; ".join(parts) or "no data",
    )


def _l1_ladder(t: Table, role: str) -> Finding:
    """Paper discussion: L1 KNODE-DW < L1 DW < L1 MPC on average."""
    ladder = ("l1_knode_dw_mpc", "l1_dw_mpc", "l1_mpc")
    parts, verdicts = [], []
    for k in _KEYS:
        avg = [t.average(v, k) for v in ladder]
        if _finite(*avg):
            verdicts.append(avg[0] < avg[1] < avg[2])
            parts.append(f"{k}: " + " / ".join(f"{x:.3f}" for x in avg))
    return Finding(
        f"On average over scenarios, L1 KNODE-DW < L1 DW < L1 MPC on the {role} vehicle",
        all(verdicts) if verdicts else None,
        "; ".join(parts) + " m (L1 KNODE-DW / L1 DW / L1 MPC)" if parts else "no data",
    )


def _best(t: Table, role: str, claim: str) -> Finding:
    parts, verdicts = [], []
    for s in t.scenarios:
        for k in _KEYS:
            ranked = sorted(
                (v for v in t.variants if math.isfinite(t.mean(s, v, k))),
                key=lambda v, s=s, k=k: t.mean(s, v, k),
            )
            if ranked:
                verdicts.append(ranked[0] == "l1_knode_dw_mpc")
                parts.append(f"{s} {k}: best {ranked[0]} ({t.mean(s, ranked[0], k):.3f} m)")
    return Finding(claim, all(verdicts) if verdicts else None, "; ".join(parts) or "no data")


def _l1_improves(t: Table, role: str) -> Finding:
    fails, checked = [], 0
    for s in t.scenarios:
        for base in BASES:
            for k in _KEYS:
                a, b = t.mean(s, f"l1_{base}", k), t.mean(s, base, k)
                if _finite(a, b):
                    checked += 1
                    if not a < b:
                        fails.append(f"l1_{base} vs {base} in {s} ({k}: {a:.3f} vs {b:.3f} m)")
    return Finding(
        f"Adding L1 improves every MPC variant on the {role} vehicle (RMSE and z_max, "
        "every scenario)",
        (not fails) if checked else None,
        f"{checked - len(fails)} of {checked} comparisons improve"
        + (": exceptions " + "; ".join(fails) if fails else ""),
    )


def _finite(*xs: float) -> bool:
    return all(x is not None and math.isfinite(x) for x in xs)


def _yes(value: bool | None) -> str:
    return {True: "match", False: "no match", None: "n/a (< 2 trials)"}[value]


def _kept(value: bool | None) -> str:
    return {True: "kept", False: "not kept", None: "n/a (< 2 trials)"}[value]

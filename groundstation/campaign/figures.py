"""PNG figures of a campaign in the style of the paper's Figs. 2-4 (matplotlib, no display).

- ``<study>.png``: for a study that varies one role's controller, the mean (marker) and std
  (error bar) of that vehicle's RMSE (top) and z_max (bottom) per controller, one series per
  scenario (paper Figs. 2 and 3).
- ``<study>_time_history.png``: for a study with ``time_history = <variant>``, the z position
  (with its reference, dashed) and the commanded thrust of every vehicle over the first
  trial of that case that kept its flight log (paper Fig. 4; top, centre, bottom in blue,
  orange, green as in the paper).

Every figure's title names the plant it was flown on (:func:`plant_name`): the same study on
several plants gives figures that look alike (docs/results*.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from groundstation.campaign.records import Aggregate

LABEL = {
    "mpc": "MPC",
    "dw_mpc": "DW",
    "knode_dw_mpc": "KNODE-DW",
    "l1_mpc": "L1",
    "l1_dw_mpc": "L1 DW",
    "l1_knode_dw_mpc": "L1 KNODE-DW",
}
ROLE_COLOUR = {"top": "C0", "centre": "C1", "bottom": "C2"}


def plant_name(campaign) -> str:
    """The plant a campaign flies: its ``plant_profile``, or ``truth`` (the default plant)."""
    return campaign.plant_profile or "truth"


def campaign_figures(result, aggs: list[Aggregate], out_dir: Path, prefix: str = "") -> dict:
    """Write every figure the campaign's studies call for; returns key -> path."""
    out_dir = Path(out_dir)
    paths = {}
    on_plant = f"plant: {plant_name(result.campaign)}"
    for st in result.campaign.studies:
        if st.vary != "all" and len(st.variants) > 1:
            rows = [a for a in aggs if a.study == st.name and a.role == st.vary]
            if rows:
                path = out_dir / f"{prefix}{st.name}.png"
                title = f"{st.title or st.name}; {on_plant}"
                study_figure(rows, st.variants, title, st.vary, path)
                paths[st.name] = path
        if st.time_history:
            record = next(
                (
                    r
                    for r in result.records
                    if r.study == st.name
                    and r.variant == st.time_history
                    and r.ok
                    and r.log_dir
                    and (result.out_dir / r.log_dir).is_dir()
                ),
                None,
            )
            if record is not None:
                path = out_dir / f"{prefix}{st.name}_time_history.png"
                roles = {v.vehicle: v.role for v in record.vehicles.values()}
                variant = LABEL.get(st.time_history, st.time_history)
                title = f"{record.formation}, {variant}; {on_plant}"
                time_history_figure(result.out_dir / record.log_dir, roles, title, path)
                paths[f"{st.name}_time_history"] = path
    return paths


def study_figure(rows: list[Aggregate], variants, title: str, role: str, path: Path) -> Path:
    """Mean +- std of RMSE and z_max per controller, one series per scenario."""
    scenarios = list(dict.fromkeys(a.scenario for a in rows))
    by_case = {(a.scenario, a.variant): a for a in rows}
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(variants))
    width = 0.6 / max(len(scenarios), 1)
    for k, scenario in enumerate(scenarios):
        offset = (k - (len(scenarios) - 1) / 2) * width
        for ax, key in zip(axes, ("rmse_m", "z_max_m"), strict=True):
            cases = [by_case.get((scenario, v)) for v in variants]
            mean = [c.mean[key] if c else np.nan for c in cases]
            std = [c.std[key] if c else np.nan for c in cases]
            ax.errorbar(
                x + offset,
                mean,
                yerr=std,
                fmt="o",
                capsize=3,
                ms=5,
                label=scenario,
            )
            hits = [i for i, c in enumerate(cases) if c and c.collided]
            ax.plot(x[hits] + offset, np.asarray(mean)[hits], "kx", ms=9)
    axes[0].set_ylabel("RMSE [m]")
    axes[1].set_ylabel("$z_{max}$ [m]")
    axes[1].set_xticks(x, [LABEL.get(v, v) for v in variants], rotation=20)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0.0)
    axes[0].legend(fontsize=8, ncols=2)
    axes[0].set_title(f"{title}\n{role} vehicle: mean ± std (x: a trial collided)", fontsize=9)
    return _save(fig, path)


def time_history_figure(log_dir: Path, roles: dict[str, str], title: str, path: Path) -> Path:
    """z and commanded thrust of every vehicle of one flight log."""
    from models.flightlog import read_flight_log

    log = read_flight_log(log_dir)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax_z, ax_t = fig.subplots(2, 1, sharex=True)
    order = sorted(
        roles, key=lambda v: list(ROLE_COLOUR).index(roles[v]) if roles[v] in ROLE_COLOUR else 9
    )
    for vehicle in order:
        colour = ROLE_COLOUR.get(roles[vehicle])
        t, x = log.states(vehicle, source="plant")
        ax_z.plot(t, x[:, 2], color=colour, label=f"{vehicle} ({roles[vehicle]})")
        tr, ref = log.references(vehicle)
        ax_z.plot(tr, ref[:, 2], color=colour, ls="--", lw=0.8)
        tc, u = log.commands(vehicle)
        ax_t.plot(tc, u[:, 0], color=colour, lw=0.7)
    ax_z.set_ylabel("z [m]")
    ax_t.set_ylabel("thrust command [N]")
    ax_t.set_xlabel("t [s]")
    for ax in (ax_z, ax_t):
        ax.grid(alpha=0.3)
    ax_z.legend(fontsize=8)
    ax_z.set_title(f"{title}: z (reference dashed) and thrust", fontsize=9)
    return _save(fig, path)


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path

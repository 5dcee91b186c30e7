"""Plot the DW downwash force (truth and controller constant sets) on a vehicle below a hoverer.

Left: vertical force as a fraction of the lower vehicle's weight versus the vertical offset
below the source (on the axis, r = 0). Right: versus the radial offset at 0.2, 0.3 and 0.4 m
below. The source hovers level; the lower vehicle is at rest. Writes docs/figures/downwash.png
(or ``--out``) and prints the figures quoted in docs/models.md; ``--json`` ends with one JSON
line of them.
Usage: ``python -m tools.plot_downwash [--out PATH] [--json]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models import params  # noqa: E402
from models.downwash import pair_force_np  # noqa: E402

SETS = {"truth": "tab:red", "controller": "tab:blue"}
DEPTHS_M = (0.2, 0.3, 0.4)
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "downwash.png"


def force_fraction(which: str, below_m: np.ndarray, radial_m: np.ndarray) -> np.ndarray:
    """F_z / (m g) on a vehicle ``below_m`` under and ``radial_m`` beside a level hoverer."""
    below, radial = np.broadcast_arrays(np.asarray(below_m, float), np.asarray(radial_m, float))
    p_low = np.stack([radial, np.zeros_like(radial), -below], axis=-1)
    force = pair_force_np(p_low, np.zeros(3), np.zeros(3), np.eye(3), params.downwash(which))
    weight = params.crazyflie().mass_kg * params.environment().gravity_m_s2
    return force[..., 2] / weight


def figures() -> dict[str, float]:
    out = {}
    for which in SETS:
        for dz in DEPTHS_M:
            out[f"{which}_axis_{dz:.1f}m"] = float(force_fraction(which, dz, 0.0))
            for r in (0.05, 0.1):
                out[f"{which}_{dz:.1f}m_r{r:.2f}m"] = float(force_fraction(which, dz, r))
    return out


def plot(path: Path) -> None:
    fig, (ax_z, ax_r) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    below = np.linspace(0.0, 1.1, 300)
    radial = np.linspace(-0.3, 0.3, 301)
    for which, colour in SETS.items():
        ax_z.plot(below, -force_fraction(which, below, 0.0), color=colour, label=which)
        for dz, style in zip(DEPTHS_M, ("-", "--", ":"), strict=True):
            ax_r.plot(
                radial,
                -force_fraction(which, dz, radial),
                color=colour,
                linestyle=style,
                label=f"{which}, {dz:.1f} m below",
            )
    ax_z.set_xlabel("vertical offset below the source [m] (r = 0)")
    ax_z.set_ylabel("downward DW force / weight")
    ax_z.set_title("on the jet axis")
    ax_r.set_xlabel("radial offset from the jet axis [m]")
    ax_r.set_title("across the jet")
    for ax in (ax_z, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args()
    plot(args.out)
    values = figures()
    print(f"wrote {args.out}")
    print(f"{'figure (downward force / weight)':36s} {'value':>8s}")
    for key, value in values.items():
        print(f"{key:36s} {-value:8.3f}")
    if args.json:
        print(json.dumps(values))


if __name__ == "__main__":
    main()

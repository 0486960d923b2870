"""Draw the contact-direction convention of a grasp: azimuth and elevation on the object (docs/howto/contact_angles.png).

The direction of a contact from the object's centre is (cos az · cos el, sin az · cos el,
sin el) in the world frame, z up (:func:`cybhand_drake.grasp.directions`). The figure is
drawn from that function, so it shows what the code does.

    python docs/scripts/contact_angles.py [--out docs/howto/contact_angles.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cybhand_drake.grasp import directions

ROOT = Path(__file__).resolve().parents[2]
#: The contact drawn: azimuth 40°, elevation −20° (the default hand's contacts sit 20° below the equator).
AZIMUTH, ELEVATION = np.radians(40.0), np.radians(-20.0)


def draw(path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (d,) = directions(np.array([AZIMUTH]), np.array([ELEVATION]))
    fig, (top, side) = plt.subplots(1, 2, figsize=(9, 4.4), constrained_layout=True)
    ring = np.linspace(0, 2 * np.pi, 200)
    for ax in (top, side):
        ax.plot(np.cos(ring), np.sin(ring), color="0.6", linewidth=1)
        ax.set_aspect("equal")
        ax.set_xlim(-1.5, 1.5)
        ax.set_ylim(-1.35, 1.35)
        ax.axis("off")
    # Top view: the world's x and y, the contact's direction projected on the equator's plane.
    for (dx, dy), name, colour in (((1.35, 0), "x", "tab:red"), ((0, 1.25), "y", "tab:green")):
        top.annotate("", (dx, dy), (0, 0), arrowprops={"arrowstyle": "->", "color": colour})
        top.text(dx + 0.04, dy + 0.04, name, color=colour, fontsize=11)
    h = np.hypot(d[0], d[1])
    top.plot([0, d[0] / h], [0, d[1] / h], color="k", linewidth=2)
    top.plot(d[0] / h, d[1] / h, "ko")
    arc = np.linspace(0, AZIMUTH, 40)
    top.plot(0.45 * np.cos(arc), 0.45 * np.sin(arc), color="tab:orange", linewidth=2)
    top.text(0.5 * np.cos(AZIMUTH / 2) + 0.03, 0.5 * np.sin(AZIMUTH / 2), f"azimuth {np.degrees(AZIMUTH):.0f}°", color="tab:orange")
    top.set_title("from above (z towards you): azimuth, from x towards y", fontsize=10)
    # Side view: the vertical plane through z and the contact, the equator edge-on.
    side.annotate("", (0, 1.25), (0, 0), arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    side.text(0.05, 1.2, "z (up)", color="tab:blue", fontsize=11)
    side.plot([-1.3, 1.3], [0, 0], color="0.4", linestyle="--", linewidth=1)
    side.text(-1.45, 0.05, "equator", color="0.3", fontsize=9)
    side.plot([0, h], [0, d[2]], color="k", linewidth=2)
    side.plot(h, d[2], "ko")
    side.text(h + 0.06, d[2] - 0.1, "contact", fontsize=9)
    arc = np.linspace(0, ELEVATION, 40)
    side.plot(0.6 * np.cos(arc), 0.6 * np.sin(arc), color="tab:purple", linewidth=2)
    side.text(0.66, -0.2, f"elevation {np.degrees(ELEVATION):.0f}°\n(negative: below)", color="tab:purple", fontsize=9)
    side.set_title("side view, in the contact's vertical plane", fontsize=10)
    fig.supxlabel("a contact's direction from the object's centre, in the world frame: (cos az cos el, sin az cos el, sin el)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "howto" / "contact_angles.png")
    print(draw(parser.parse_args().out))


if __name__ == "__main__":
    main()

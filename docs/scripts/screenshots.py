"""Screenshots of the built site opened from the disk (file://) in headless Chromium, to look at.

    python docs/scripts/screenshots.py [--site site] [--out bench-results/screenshots]

Takes, as a reader opening ``site/index.html`` would see them: the home page; a search
typed from it (``?q=linearise``); the Drake systems page at the controller's ports; a
notebook page at its first outputs; the concepts page at the closed loop's diagram. Needs
Debian's ``chromium`` (``apt-get install chromium``) and a built site (``make docs``).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

#: Headless Chromium on a machine with no network (the docs test runs it with these too).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")  # fmt: skip
#: name → (page and query, window height [px], the rows kept (top, bottom) [px]).
SHOTS = {
    "home": ("index.html", 1000, (0, 1000)),
    "search": ("index.html?q=linearise", 1000, (0, 1000)),
    "systems": ("reference/systems.html", 4000, (1800, 3300)),
    "notebook": ("notebooks/03_linearise_and_analyse.html", 3000, (900, 2400)),
    "diagram": ("concepts.html", 3000, (1950, 2550)),
}
WIDTH = 1400


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--site", type=Path, default=Path("site"))
    parser.add_argument("--out", type=Path, default=Path("bench-results/screenshots"))
    args = parser.parse_args()
    if shutil.which("chromium") is None:
        sys.exit("screenshots: no chromium on this machine (apt-get install chromium)")
    if not (args.site / "index.html").is_file():
        sys.exit(f"screenshots: no built site at {args.site} (make docs)")
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (page, height, (top, bottom)) in SHOTS.items():
        shot = args.out / f"{name}.png"
        with tempfile.TemporaryDirectory() as profile:
            url = (args.site / page.split("?")[0]).resolve().as_uri() + ("?" + page.split("?")[1] if "?" in page else "")
            subprocess.run(["chromium", *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=8000",
                            f"--window-size={WIDTH},{height}", f"--screenshot={shot}", url],
                           check=True, capture_output=True, timeout=120)  # fmt: skip
        Image.open(shot).crop((0, top, WIDTH, bottom)).save(shot)
        print(shot)


if __name__ == "__main__":
    main()

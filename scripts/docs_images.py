"""The README's picture, drawn by the package's own command: the Campbell diagram of the
default wheelset, as ``wheelset campbell`` writes it.

    python3 scripts/docs_images.py [--output DIR]

writes ``docs/images/campbell.png`` (or ``DIR/campbell.png``), replacing the old one
atomically.  The image is checked in so that the README shows it; a test runs this
script into a folder of its own and checks the picture it gets (a PNG byte for byte
would change with every matplotlib release, so not its bytes).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "ru1sh_wheelset.toml"
IMAGES = ROOT / "docs" / "images"


class ImageError(RuntimeError):
    """The command that draws a picture failed or drew none."""


def campbell(output: Path, model: Path = MODEL) -> Path:
    """``output/campbell.png``: ``wheelset campbell MODEL`` drawn in a scratch folder
    beside it, then renamed onto it.

    Raises
    ------
    ImageError
        When the ``wheelset`` command is not installed, fails, or writes no PNG.
    """
    command = shutil.which("wheelset")
    if command is None:
        raise ImageError("the wheelset command is not on PATH: python3 -m pip install .")
    output.mkdir(parents=True, exist_ok=True)
    target = output / "campbell.png"
    with tempfile.TemporaryDirectory(dir=output, prefix=".campbell-") as scratch:
        done = subprocess.run([command, "campbell", str(model), "-o",
                               str(Path(scratch) / "campbell"), "--quiet"],
                              capture_output=True, text=True, stdin=subprocess.DEVNULL)
        drawn = Path(scratch) / "campbell.png"
        if done.returncode != 0 or not drawn.is_file():
            raise ImageError(f"wheelset campbell {model} failed (exit {done.returncode}):\n"
                             f"{done.stderr.strip()}")
        os.replace(drawn, target)
    return target


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=IMAGES,
                        help=f"folder of the pictures (default {IMAGES.relative_to(ROOT)})")
    args = parser.parse_args(argv)
    try:
        path = campbell(args.output)
    except ImageError as exc:
        print(f"docs_images: {exc}", file=sys.stderr)
        return 1
    print(f"docs_images: wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

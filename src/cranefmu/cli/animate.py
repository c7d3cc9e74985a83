"""``cranefmu animate``: an animation of a finished run from its results folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..exitcodes import EXIT_CONFIG, EXIT_OK
from .options import add_results_dir, results_file


def _cmd_animate(args: argparse.Namespace) -> int:
    from ..analysis.animate import AnimationError, default_output, write_animation
    from ..analysis.report import refresh_run_report
    from ..cosim.results import Results

    d = Path(args.dir)
    npz = results_file("animate", d)
    if npz is None:
        return EXIT_CONFIG
    out = Path(args.out) if args.out else default_output(d)
    try:
        path = write_animation(Results.load(npz), out, fps=args.fps, speed=args.speed,
                               skew_factor=args.skew_factor, dpi=args.dpi)
    except AnimationError as exc:
        print(f"cranefmu animate: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2g} MB)")
    if path.parent.resolve() == d.resolve() and (report := refresh_run_report(d)):
        print(f"linked from {report}")
    return EXIT_OK


def add_animation_options(p: argparse.ArgumentParser) -> None:
    """``--fps``, ``--speed``, ``--skew-factor`` and ``--dpi`` of the animation."""
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated seconds per second of animation (default 1)")
    p.add_argument("--skew-factor", type=float, default=None,
                   help="factor on the drawn bridge skew (default: a round number drawing "
                        "the largest skew as at most 0.5 m; stated in the animation)")
    p.add_argument("--dpi", type=float, default=72.0,
                   help="pixels per inch of the 10 x 5 in frame (default 72: 720 x 360)")


def add_animate_commands(sub: Any) -> None:
    """Add ``animate`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("animate", help="animate a run: crane from above and from the side",
                       description="Draw the run in DIR/results.npz as a GIF (Pillow) or an "
                       "MP4 (needs ffmpeg on PATH): runway, bridge (skew exaggerated), "
                       "trolley, rope and load, the reference and the load's trace, time and "
                       "tracking error.")
    add_results_dir(p)
    p.add_argument("--out", default=None,
                   help="output file, .gif or .mp4 (default: DIR/animation.mp4 when ffmpeg "
                        "is on PATH, else DIR/animation.gif)")
    add_animation_options(p)
    p.set_defaults(func=_cmd_animate)

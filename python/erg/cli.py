"""The ``erg`` command."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    import erg

    robot = erg.panda()
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    g = robot.gravity(q)
    print(f"{robot!r}: {robot.nq} joints, {robot.mass:.3f} kg moving mass")
    print("gravity torques at the start pose (N·m):", np.array2string(g, precision=3))
    n = args.repeats
    t0 = time.perf_counter()
    for _ in range(n):
        robot.forward_dynamics(q, np.zeros(7), g)
    dt = (time.perf_counter() - t0) / n
    print(f"forward dynamics through Python: {dt * 1e6:.2f} µs per call (mean of {n})")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="erg", description="Explicit Reference Governor for robot arms")
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="print the Panda's gravity torques and a timing line")
    demo.add_argument("--repeats", type=int, default=10000)
    demo.set_defaults(run=_demo)
    args = ap.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())

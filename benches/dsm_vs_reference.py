"""Times `erg.DynamicSafetyMargin.evaluate` against the pure-Python reference DSM.

    python benches/dsm_vs_reference.py [--repeats N] [--reference-runs N]

On the benchmark scene and state (docs/method.md §12; T = 0.5 s, dt = 1 ms), prints the
median and p99 of `evaluate` in exact and fast mode, those of the reference
(`tests/reference_dsm.py`: Pinocchio dynamics, coal distances, ~0.3 s a call, so only
a few runs) and the speed-up over it, all measured in the same run. Goals (see
docs/benchmarks.md, Goals and anchors): exact ≤ ~1 ms (0.5× Pinocchio C++'s dynamics-only
rollout), fast ≤ 250 µs (so that the governor step fits its 300 µs), ≥ 50× the reference.
The Rust core alone is measured by `cargo bench -p erg-core --bench dsm`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import erg
import erg.scenes
from erg import benchmark

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from _timing import machine, stats_us, time_call  # noqa: E402
from reference_dsm import ReferenceDSM  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--reference-runs", type=int, default=5)
    args = ap.parse_args()

    robot = erg.panda()
    scene, _ = erg.scenes.benchmark_scene()
    q, dq, q_v = benchmark.benchmark_state(robot.q_min, robot.q_max)
    # The reference needs a numeric energy threshold; erg gets the same one.
    base = erg.Config().updated({"terminal": {"energy_max": 2.0}, "prediction": {"mode": "exact"}})
    modes = {
        "exact": base,
        "fast": base.updated({"prediction": {"mode": "fast", "distance_stride": 10}}),
    }

    print(f"machine: {machine()}")
    reference = ReferenceDSM(exact_capsules=True)
    ref_call = lambda: reference.evaluate(q, dq, q_v, benchmark.OBSTACLES, base)  # noqa: E731
    ref_med, ref_p99 = stats_us(time_call(ref_call, args.reference_runs, warmup=1))
    deltas = {"reference": ref_call()["delta"]}
    print(f"{'evaluate':<12}{'median':>12}{'p99':>12}{'vs reference':>16}   (µs)")
    for mode, cfg in modes.items():
        dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
        med, p99 = stats_us(time_call(lambda: dsm.evaluate(q, dq, q_v), args.repeats))
        deltas[mode] = dsm.evaluate(q, dq, q_v)
        print(f"{mode:<12}{med:>12.1f}{p99:>12.1f}{ref_med / med:>15.0f}×")
    print(f"{'reference':<12}{ref_med:>12.0f}{ref_p99:>12.0f}{'1×':>16}   ({args.reference_runs} runs)")
    # Same state, same definition: exact equals the reference, fast is at most exact.
    print("Δ: " + ", ".join(f"{k} {v:.6g}" for k, v in deltas.items()))


if __name__ == "__main__":
    main()

"""The ``erg`` command.

``erg simulate SCENARIO|FILE`` runs a scenario (``erg.sim``), prints a summary and
writes ``metrics.json``, ``log.npz`` and the plots (``--view``: and ``replay.html``);
``erg run SCENARIO|FILE --robot-ip IP`` does the same on a Franka Panda (``erg.franka``;
``--fake``: on ``erg.fake_franka``);
``erg view DIR|LOG`` writes the 3-D replay of a saved run (``erg.replay``);
``erg campaign [SPEC.toml] --episodes N`` runs a randomized campaign (``erg.campaign``);
``erg scenarios`` lists the built-in scenarios; ``erg demo`` prints the Panda's gravity
torques and a timing line.

Exit codes: 0 success, 1 a hard limit was violated during the run, 2 bad input
(unknown scenario, malformed scenario file, bad option, pylibfranka missing), 3 a run on
the arm stopped early (an error, Ctrl-C, not confirmed) or could not start.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from .progress import ProgressBar

EXIT_VIOLATION = 1
EXIT_BAD_INPUT = 2
EXIT_STOPPED = 3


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


def _scenarios(args: argparse.Namespace) -> int:
    from .scenarios import builtin

    table = builtin()
    width = max(map(len, table))
    for name, description in table.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _format_margin(value: float | None, unit: str) -> str:
    return "—" if value is None else f"{value:.4g} {unit}"


def _summary(metrics: dict, wall: float, verb: str = "simulated") -> str:
    """The summary table of a run's metrics (see ``erg.sim.SimResult.metrics``)."""
    lines = [
        f"scenario {metrics['scenario']}: {metrics['duration']:g} s {verb} "
        f"({metrics['ticks']} ticks at 1 kHz) in {wall:.1f} s",
        "",
        f"{'constraint':<18}{'worst margin':>16}{'at (s)':>9}{'violations':>12}  first (s)",
    ]
    for name, c in metrics["classes"].items():
        when = "—" if c["worst_time"] is None else f"{c['worst_time']:.3f}"
        first = "—" if c["first_violation"] is None else f"{c['first_violation']:.3f}"
        lines.append(
            f"{name:<18}{_format_margin(c['worst_margin'], c['unit']):>16}{when:>9}"
            f"{c['violations']:>12}  {first}"
        )
    lines.append(f"{'total':<18}{'':>16}{'':>9}{metrics['violations']:>12}")
    lines.append("")
    tg = metrics["target"]
    err = tg["error"]
    if isinstance(err, dict):
        err_text = f"error {err['position']:.3g} m / {err['orientation']:.3g} rad"
    else:
        err_text = "not set before the end" if err is None else f"error {err:.3g} rad"
    head = f"target {tg['target']} ({tg['kind']}, set at {tg['time_set']:g} s): "
    reached = f"reached at {tg['reached_time']:.3f} s" if tg["reached"] else "not reached"
    if tg["outcome"] == "approximation":
        settled = f"settled at {tg['settled_time']:.3f} s" if tg["settled"] else "not settled"
        head += f"{settled} (admissible approximation expected), {reached}, {err_text}"
    else:
        head += f"{reached}, {err_text}"
    lines.append(head + ("" if tg["met"] else "  [expectation NOT met]"))
    st = metrics["step_time"]
    lines.append(
        f"step time (gov.step + gov.torque): median {st['median'] * 1e6:.0f} µs, "
        f"p99 {st['p99'] * 1e6:.0f} µs, max {st['max'] * 1e6:.0f} µs"
    )
    return "\n".join(lines)


def _simulate(args: argparse.Namespace) -> int:
    from .scenarios import load
    from .sim import simulate

    try:
        scenario = load(args.scenario)
        if args.duration is not None:
            scenario = scenario.with_duration(args.duration)
        if args.engine is not None:
            scenario = dataclasses.replace(scenario, plant={**scenario.plant, "engine": args.engine})
            scenario.build_plant()  # an unknown engine, or mujoco not installed, is bad input
    except (ValueError, ImportError) as exc:
        print(f"erg simulate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out is not None else Path("erg-out") / scenario.name

    t0 = time.perf_counter()
    result = simulate(scenario, progress=ProgressBar(scenario.duration), franka=args.franka)
    wall = time.perf_counter() - t0
    written = result.save(out)
    if not args.no_plots:
        from .plots import save_plots

        written += save_plots(result, out)
    if args.view:
        from .replay import write_replay

        written.append(write_replay(result, out / "replay.html"))
    print(_summary(result.metrics, wall))
    print(f"wrote {', '.join(p.name for p in written)} to {out}")
    return EXIT_VIOLATION if result.violations else 0


def _campaign(args: argparse.Namespace) -> int:
    from .campaign import load_spec, run_campaign

    try:
        spec = load_spec(args.spec)
        if args.engine is not None:
            spec["plant"]["engine"] = [args.engine]
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        out = Path(args.out)
        bar = ProgressBar(args.episodes, "episodes done", unit="", digits=0)
        t0 = time.perf_counter()
        summary = run_campaign(spec, args.episodes, out, seed=args.seed, workers=args.workers, ray=args.ray,
                               worst_count=args.worst, progress=bar)
    except (ValueError, ImportError) as exc:
        print(f"erg campaign: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\nerg campaign: interrupted; the same command continues it from {args.out}/rows.jsonl",
              file=sys.stderr)
        return EXIT_STOPPED
    wall = time.perf_counter() - t0
    v = summary["violations"]
    per_class = ", ".join(f"{name} {c['episodes']}" for name, c in v["by_class"].items() if c["episodes"])
    ttt = summary["time_to_target"]
    print(f"{summary['episodes']} episodes ({', '.join(f'{k} {n}' for k, n in summary['engines'].items())}) "
          f"in {wall:.1f} s")
    print(f"episodes with a violation: {v['episodes']}" + (f" ({per_class})" if per_class else ""))
    c = v["contacts"]
    if c["episodes"]:
        print(f"contacts: {c['episodes']}: Δ = 0 from the start {c['halted_from_start']}, after a halt of at least "
              f"the {c['horizon']:g} s horizon {c['halted_beyond_horizon']}, others (the guarantee's) "
              f"{len(c['unexplained'])}" + (f": episodes {c['unexplained'][:10]}" if c["unexplained"] else ""))
    print(f"expectation met (reach rate): {summary['reach_rate']:.1%}; time to target p50 "
          + ("—" if ttt["p50"] is None else f"{ttt['p50']:.2f} s, p90 {ttt['p90']:.2f} s"))
    for name, d in summary["min_distance"].items():
        if d["min"] is not None:
            print(f"min {name} distance {d['min']:.4f} m (episode {d['episode']})")
    print(f"wrote rows, summary.json, histograms and {len(summary['worst'])} scenario files (worst/) to {out}")
    return EXIT_VIOLATION if v["episodes"] else 0


def _view(args: argparse.Namespace) -> int:
    from .replay import write_replay

    source = Path(args.source)
    try:
        out = Path(args.out) if args.out is not None else (source if source.is_dir() else source.parent) / "replay.html"
        path = write_replay(source, out)
    except (ValueError, OSError) as exc:
        print(f"erg view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {path}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .scenarios import load

    try:
        if args.robot_ip is None and not args.fake:
            raise ValueError("--robot-ip IP is required (or --fake)")
        scenario = load(args.scenario)
        if args.duration is not None:
            scenario = scenario.with_duration(args.duration)
        from .franka import checked_load

        # A point mass: libfranka takes the inertia about the centre of mass.
        try:
            payload = checked_load((args.load, args.load_com, np.zeros((3, 3))))
        except ValueError as exc:
            raise ValueError(f"--load KG --load-com X Y Z: {exc}") from None
        payload = payload if payload[0] > 0.0 else None
        if args.fake:
            args.robot_ip = args.robot_ip or "fake"
            from . import fake_franka as franka

            # The simulated arm stands in for the real one: the scenario's plant and start.
            sim = franka.Simulator(scenario.build_plant(), scenario.initial_q, realtime=True).serve(args.robot_ip)
        else:
            from .franka import import_pylibfranka

            franka = import_pylibfranka()
    except (ValueError, ImportError) as exc:
        print(f"erg run: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out is not None else Path("erg-out") / f"{scenario.name}-run"
    if not (args.yes or args.fake):
        print(f"erg run: the arm at {args.robot_ip} will move, under torque control, through the "
              f"references of scenario {scenario.name!r} for {scenario.duration:g} s, from where it "
              "stands now. Keep the user stop at hand and the workspace clear.", file=sys.stderr)
        try:
            answer = input("Type 'yes' to start: ")
        except EOFError:
            answer = ""
        if answer.strip().lower() != "yes":
            print("erg run: not confirmed, nothing moved", file=sys.stderr)
            return EXIT_STOPPED

    from .franka import franka_errors, run

    try:
        robot = franka.Robot(args.robot_ip, franka.RealtimeConfig.kIgnore if args.ignore_realtime
                             else franka.RealtimeConfig.kEnforce)
        t0 = time.perf_counter()
        result = run(scenario, robot, franka=franka, progress=ProgressBar(scenario.duration, "run"), load=payload,
                     budget=args.budget * 1e-3, **({"clock": sim.clock} if args.fake else {}))
    except franka_errors(franka) as exc:
        hint = " (no real-time kernel? try --ignore-realtime)" if type(exc).__name__ == "RealtimeException" else ""
        print(f"erg run: the motion could not start: {type(exc).__name__}: {exc}{hint}", file=sys.stderr)
        return EXIT_STOPPED
    wall = time.perf_counter() - t0
    written = result.save(out)
    m = result.metrics
    if m["ticks"] and not args.no_plots:
        from .plots import save_plots

        written += save_plots(result, out)
    if m["ticks"] and args.view:
        from .replay import write_replay

        written.append(write_replay(result, out / "replay.html"))
    if m["ticks"]:
        print(_summary(m, wall, "run on the arm"))
    rate = m["control_command_success_rate"]
    print(f"deadline misses: {m['deadline_misses']} of {m['ticks']} ticks (budget {args.budget:g} ms); "
          f"control_command_success_rate: min {rate['min']}, mean {rate['mean']}")
    stop = m["stop"]
    rest = stop["rest"]
    print(f"stopped: {stop['reason'] or 'end of the scenario'}; "
          + (f"at rest after {rest['time']:.3f} s" if rest["at_rest"] else
             f"NOT at rest (max |dq| {rest['max_speed']:.3g} rad/s after {rest['time']:.3f} s)")
          + (f"; while coming to rest: {rest['error']}" if rest["error"] else ""))
    print(f"wrote {', '.join(p.name for p in written)} to {out}")
    if stop["reason"] is not None:
        return EXIT_STOPPED
    return EXIT_VIOLATION if m["violations"] else 0


def main(argv: list[str] | None = None) -> int:
    from . import __version__

    ap = argparse.ArgumentParser(prog="erg", description="Explicit Reference Governor for robot arms")
    ap.add_argument("--version", action="version", version=f"erg {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="print the Panda's gravity torques and a timing line")
    demo.add_argument("--repeats", type=int, default=10000)
    demo.set_defaults(run=_demo)

    simulate = sub.add_parser(
        "simulate",
        help="run a scenario: summary, metrics.json, log.npz and plots",
        description="Simulate the arm under the governor at 1 kHz. Exit code 1 if any hard "
        "limit is violated, 2 on bad input.",
    )
    simulate.add_argument("scenario", metavar="SCENARIO|FILE", help="a built-in scenario (erg scenarios) or a .toml file")
    simulate.add_argument("--out", metavar="DIR", help="output folder (default: erg-out/<scenario name>)")
    simulate.add_argument("--duration", metavar="S", type=float, help="simulated time, s (default: the scenario's)")
    simulate.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    simulate.add_argument("--engine", metavar="NAME",
                          help="the plant's physics engine, pinocchio or mujoco (default: the scenario's)")
    simulate.add_argument("--franka", action="store_true",
                          help="command the plant as erg run commands a Franka: a zero first command, "
                          "the torque rate limited to 1000 N·m/s")
    simulate.add_argument("--view", action="store_true", help="also write replay.html, an interactive 3-D replay")
    simulate.set_defaults(run=_simulate)

    campaign = sub.add_parser(
        "campaign",
        help="run many randomized episodes: rows, summary.json, histograms, worst episodes as scenarios",
        description="Draw episodes (scene, targets, people, plant mismatch) from a spec and one seed, "
        "simulate each as erg simulate would, and write one row per episode (rows.jsonl, and rows.parquet "
        "with pyarrow), summary.json, histograms and the worst episodes as scenario files. Run again with "
        "the same arguments to continue an interrupted campaign. Exit code 1 if any episode violated a "
        "hard limit, 2 on bad input, 3 if interrupted.",
    )
    campaign.add_argument("spec", metavar="SPEC.toml", nargs="?",
                          help="a campaign spec (default: the built-in one, erg/campaign/default.toml)")
    campaign.add_argument("--episodes", metavar="N", type=int, default=100, help="episodes (default 100)")
    campaign.add_argument("--workers", metavar="K", type=int,
                          help="local worker processes (default: one per core)")
    campaign.add_argument("--ray", metavar="ADDRESS|local",
                          help="run the episodes as Ray tasks: a cluster address, or local (pip install erg[cluster])")
    campaign.add_argument("--out", metavar="DIR", default="erg-out/campaign", help="output folder (default erg-out/campaign)")
    campaign.add_argument("--seed", metavar="S", type=int, default=0, help="the campaign's seed (default 0)")
    campaign.add_argument("--worst", metavar="W", type=int, default=10,
                          help="the W worst episodes are written as scenario files, besides every violating one")
    campaign.add_argument("--engine", metavar="NAME", help="every episode on this engine (pinocchio or mujoco)")
    campaign.set_defaults(run=_campaign)

    view = sub.add_parser("view", help="write replay.html, an interactive 3-D replay of a saved run",
                          description="Make a self-contained HTML replay (offline, one file) of a run "
                          "saved by erg simulate: its output folder or its log.npz.")
    view.add_argument("source", metavar="DIR|LOG", help="an output folder of erg simulate, or its log.npz")
    view.add_argument("--out", metavar="FILE", help="the HTML file (default: replay.html beside the log)")
    view.set_defaults(run=_view)

    run = sub.add_parser(
        "run",
        help="run a scenario on a Franka Panda (pylibfranka): summary, metrics.json, log.npz and plots",
        description="Drive a Franka Panda with the governor at 1 kHz through a scenario's references, "
        "obstacles and people (its [plant] and [initial] tables are not used: the arm starts where it "
        "stands). Asks for confirmation unless --yes. Exit code 1 if a hard limit is violated, 2 on bad "
        "input, 3 if the run stopped early.",
    )
    run.add_argument("scenario", metavar="SCENARIO|FILE", help="a built-in scenario (erg scenarios) or a .toml file")
    run.add_argument("--robot-ip", metavar="IP", help="the robot's address (required unless --fake)")
    run.add_argument("--duration", metavar="S", type=float, help="run time, s (default: the scenario's)")
    run.add_argument("--out", metavar="DIR", help="output folder (default: erg-out/<scenario name>-run)")
    run.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    run.add_argument("--load", metavar="KG", type=float, default=0.0,
                     help="the payload's mass, declared to the robot (set_load) and to the governor's model "
                          "(default 0: none)")
    run.add_argument("--load-com", metavar=("X", "Y", "Z"), type=float, nargs=3, default=[0.0, 0.0, 0.0],
                     help="its centre of mass in the flange frame, m (default 0 0 0)")
    run.add_argument("--fake", action="store_true",
                     help="drive erg.fake_franka's simulated Panda (the scenario's plant) in real time instead")
    run.add_argument("--budget", metavar="MS", type=float, default=0.5,
                     help="drop a command not ready this long after its state arrived, ms (default 0.5)")
    run.add_argument("--ignore-realtime", action="store_true",
                     help="RealtimeConfig.kIgnore: run without a real-time kernel (a first try only)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument("--view", action="store_true", help="also write replay.html, an interactive 3-D replay")
    run.set_defaults(run=_run)

    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios")
    scenarios.set_defaults(run=_scenarios)

    args = ap.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())

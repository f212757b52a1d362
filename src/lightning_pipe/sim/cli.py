"""``lightning-pipe simulate-sequence | simulate-static | simulate-mit | simulate-scenarios``:
the virtual robot's recordings, in the layouts of ``docs/formats.md``."""

from __future__ import annotations

import argparse

PARAMS_HELP = "the simulator's parameters as a JSON object (see the stage's README/report)"


def register(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    from lightning_pipe.params import defaults

    st, mt = defaults("static"), defaults("mit")  # the config schema holds the defaults
    seq = subparsers.add_parser(
        "simulate-sequence", parents=[common],
        help="render a scenario's path at a fixed light level into a ROS 2 MCAP bag")
    seq.add_argument("--scenario", required=True, help="scenario name (simulate-scenarios lists them)")
    seq.add_argument("--out", required=True, help="output bag, e.g. data/sequences/{seq}.mcap")
    seq.add_argument("--level", type=float, default=0.5,
                     help="light level in [0, 1] for the whole run (default 0.5, the capture "
                          "level; 0.0 / 1.0 for reference recordings)")
    seq.add_argument("--seed", type=int, default=0, help="scenario variant (scene and path)")
    seq.add_argument("--schedule", help="replay a schedule (Parquet) on the real camera: frame t "
                                        "recorded at the schedule's level k_t (OIS captured)")
    seq.add_argument("--params", default="{}", help=PARAMS_HELP)
    seq.set_defaults(func=_run_sequence)

    static = subparsers.add_parser(
        "simulate-static", parents=[common],
        help="static scenes: DNG stills per level + EXR ground truth + manifest.json")
    static.add_argument("--out", required=True, help="output folder, e.g. data/static")
    static.add_argument("--count", type=int, default=st["scenes"],
                        help=f"number of scenes (default {st['scenes']})")
    static.add_argument("--width", type=int, default=st["width"],
                        help=f"image width (even; default {st['width']})")
    static.add_argument("--height", type=int, default=st["height"],
                        help=f"image height (even; default {st['height']})")
    static.add_argument("--seed", type=int, default=0)
    static.add_argument("--params", default="{}", help=PARAMS_HELP)
    static.set_defaults(func=_run_static)

    mit = subparsers.add_parser(
        "simulate-mit", parents=[common],
        help="MIT Multi-Illumination layout pairs (dir_0 ambient, dir_2 ambient + light)")
    mit.add_argument("--out", required=True, help="output folder, e.g. data/mit")
    mit.add_argument("--count", type=int, default=mt["scenes"],
                     help=f"number of scenes (default {mt['scenes']})")
    mit.add_argument("--mip", type=int, default=mt["mip"],
                     help="mip level in the file names; sets the size to the dataset's "
                          "(4000 // 2^mip) x (6000 // 2^mip) unless --width/--height are given")
    mit.add_argument("--width", type=int, help="image width (default: the mip level's)")
    mit.add_argument("--height", type=int, help="image height (default: the mip level's)")
    mit.add_argument("--seed", type=int, default=0)
    mit.add_argument("--params", default="{}", help=PARAMS_HELP)
    mit.set_defaults(func=_run_mit)

    listing = subparsers.add_parser(
        "simulate-scenarios", parents=[common],
        help="list the scenarios (name, frames, path length, description) as JSON")
    listing.add_argument("--seed", type=int, default=0)
    listing.add_argument("--out", help="write the JSON here instead of stdout")
    listing.set_defaults(func=_run_list)


def _count_and_seed(args: argparse.Namespace) -> None:
    from lightning_pipe.errors import ConfigError

    if args.count < 1:
        raise ConfigError("count", f"must be >= 1, got {args.count}")
    if args.seed < 0:
        raise ConfigError("seed", f"must be >= 0, got {args.seed}")


def _run_sequence(args: argparse.Namespace) -> int:
    from lightning_pipe.errors import ConfigError, InputError
    from lightning_pipe.params import parse_params
    from lightning_pipe.sim import params as p
    from lightning_pipe.sim.writers import LevelCountError, write_sequence

    settings = p.sequence_settings(parse_params(args.params, p.SEQUENCE_PARAMS))
    scenario = p.check_scenario(args.scenario)
    level: float | list[float] = p.check_level(args.level)
    if args.seed < 0:
        raise ConfigError("seed", f"must be >= 0, got {args.seed}")
    if args.schedule:
        from lightning_pipe.schedules import read_schedule

        schedule = read_schedule(args.schedule)
        if not (schedule.frame_index == range(len(schedule))).all():
            raise InputError(args.schedule, "frame_index must be 0..T-1 (a simulated sequence)")
        level = [float(v) for v in schedule.level]
    # `frames` caps the path and a seed's path may be shorter, so the schedule is checked
    # against the run's own length, which the writer knows (before it opens the bag).
    try:
        write_sequence(args.out, scenario, args.seed, level, settings)
    except LevelCountError as exc:
        raise InputError(args.schedule, str(exc)) from None
    return 0


def _run_static(args: argparse.Namespace) -> int:
    from lightning_pipe.params import parse_params
    from lightning_pipe.sim import params as p
    from lightning_pipe.sim.writers import StillSettings, write_static

    params = parse_params(args.params, p.STATIC_PARAMS)
    width, height = p.check_size(args.width, args.height, minimum=p.DNG_MIN_SIDE)
    _count_and_seed(args)
    settings = StillSettings(width, height, p.still_source(params))
    write_static(args.out, args.count, args.seed, p.check_levels(params), settings,
                 p.build_sensor(params))
    return 0


def _run_mit(args: argparse.Namespace) -> int:
    from lightning_pipe.errors import ConfigError
    from lightning_pipe.params import parse_params
    from lightning_pipe.sim import params as p
    from lightning_pipe.sim.writers import StillSettings, mit_size, write_mit

    params = parse_params(args.params, p.MIT_PARAMS)
    if not 0 <= args.mip <= 10:
        raise ConfigError("mip", f"must be in 0..10, got {args.mip}")
    default_h, default_w = mit_size(args.mip)
    width, height = p.check_size(args.width or default_w, args.height or default_h, even=False)
    _count_and_seed(args)
    settings = StillSettings(width, height, p.still_source(params, "mit"))
    write_mit(args.out, args.count, args.seed, args.mip, settings)
    return 0


def _run_list(args: argparse.Namespace) -> int:
    import json

    from lightning_pipe.atomic import write_text_atomic
    from lightning_pipe.sim.scenarios import build_scenario, scenario_names

    rows = []
    for name in scenario_names():
        scenario = build_scenario(name, args.seed)
        trajectory = scenario.trajectory()
        rows.append({"name": name, "seed": args.seed, "frames": len(trajectory),
                     "length_m": round(trajectory.length_m, 2),
                     "stops_s": [round(stop.duration_s, 2) for stop in scenario.path.stops],
                     "description": scenario.description})
    text = json.dumps(rows, indent=1) + "\n"
    if args.out:
        write_text_atomic(args.out, text)
    else:
        print(text, end="")
    return 0

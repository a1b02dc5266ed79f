"""``slidercrank-conformance``: the command line; the suite itself is :mod:`.suite`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import rclpy
from rclpy.signals import SignalHandlerOptions

from slidercrank_bringup.conformance.contract import (
    CLOCK_MODES,
    DEFAULT_CONTRACT,
    ContractError,
    exit_code,
    format_report,
    load_contract,
    report_json,
)
from slidercrank_bringup.conformance.session import NoPlantError
from slidercrank_bringup.conformance.suite import Suite
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    check_domain_env,
    existing_path,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.ros_env import apply_isolation_defaults


def _parse_set(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ContractError(f"--set {item!r}: expected CLAUSE.key=value")
        out[key] = float(value)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``slidercrank-conformance``."""
    p = ArgumentParser(
        prog="slidercrank-conformance",
        description="Check a running plant (emulator, replay, rig driver) against the contract.",
    )
    p.add_argument("--namespace", default=itf.DEFAULT_NAMESPACE, help="driver namespace")
    p.add_argument("--node-name", default=None, help=f"driver node name ({itf.PLANT_NODE_NAME})")
    p.add_argument(
        "--read-only",
        action="store_true",
        help="a source that takes no commands (bag replay): sensor clauses only",
    )
    p.add_argument(
        "--window",
        type=number(0.0, 3600.0, min_inclusive=False, unit="s"),
        default=3.0,
        help="observation window [s]",
    )
    p.add_argument(
        "--closed-loop",
        type=number(0.0, 3600.0, unit="s"),
        default=None,
        metavar="S",
        help="run the project's controller and recorder against the driver for S s of "
        "mechanism time (LOOP-CLOSED; default 10 in realtime, 0 = off in lockstep)",
    )
    p.add_argument("--json", type=Path, default=None, help="write the report as JSON here")
    p.add_argument("--contract", type=Path, default=DEFAULT_CONTRACT, help="contract YAML")
    p.add_argument("--clock-mode", choices=("auto", *CLOCK_MODES), default="auto")
    p.add_argument(
        "--geometry",
        type=number(0.0, 10.0, min_inclusive=False, unit="m"),
        nargs=2,
        metavar=("R", "L"),
        help="crank radius and rod length [m] (default: the driver's r, l or Table 1)",
    )
    p.add_argument(
        "--discovery-timeout",
        type=number(0.0, 3600.0, min_inclusive=False, unit="s"),
        default=20.0,
        help="[s]",
    )
    p.add_argument(
        "--dump",
        type=Path,
        default=None,
        help="write every observation (samples, commands sent, statuses) to this JSON file",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="CLAUSE.key=value",
        help="override a tolerance of the contract (repeatable)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-conformance``."""
    args = build_parser().parse_args(argv)
    args.node_name_given = args.node_name is not None
    if args.node_name is None:
        args.node_name = itf.PLANT_NODE_NAME
    prog = "slidercrank-conformance"
    try:
        if args.geometry and not args.geometry[0] < args.geometry[1]:
            raise UsageError(
                f"--geometry {args.geometry[0]:g} {args.geometry[1]:g}: the crank radius R "
                "must be shorter than the rod L"
            )
        for arg, path in (("--json", args.json), ("--dump", args.dump)):
            if path is not None:
                output_dir(path.parent, arg)
                if path.is_dir():
                    raise UsageError(f"{arg} '{path}': is a directory, a file name is expected")
        existing_path(args.contract, "--contract", kind="file")
        contract = load_contract(args.contract, _parse_set(args.set))
        check_domain_env()
    except (ContractError, ValueError) as exc:  # UsageError is a ValueError
        return fail(prog, exc)
    apply_isolation_defaults()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    suite = None
    try:
        suite = Suite(args, contract)
        results = suite.run()
    except NoPlantError as exc:
        return fail(prog, exc)
    else:
        header = suite.header()
        if args.dump is not None:
            suite.dump(args.dump)
    finally:
        if suite is not None:
            suite.close()
        rclpy.try_shutdown()
    print(format_report(results, header), flush=True)
    if args.json is not None:
        args.json.write_text(report_json(results, header), encoding="utf-8")
    return exit_code(results)


if __name__ == "__main__":
    sys.exit(main())

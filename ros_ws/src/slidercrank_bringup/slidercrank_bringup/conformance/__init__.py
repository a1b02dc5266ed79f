"""``slidercrank-conformance``: check a *running* plant against the contract, over the real graph.

The plant may be the emulator (realtime or lockstep), a bag replay (``--read-only``) or the rig's
driver. The suite is one rclpy node in the driver's namespace that behaves like a controller: it
answers every sample with an ``ActuatorCommand`` (so a lockstep plant advances and a realtime
plant's watchdog stays fed) and scripts the answers phase by phase to probe the command
semantics, calls the services and the lifecycle transitions, and reads the offered QoS from the
graph. Each clause of ``config/contract.yaml`` gets pass / fail / n/a / blocked with the figures
behind it; the judgements themselves are plain functions (:mod:`.checks`).

Layout: :mod:`.contract` loads ``config/contract.yaml`` and formats the report; :mod:`.registry`
holds one check per clause (``@clause("ID")``) and gates each on the clause's ``read_only``,
``modes`` and ``needs`` from the YAML; the checks live in one module per clause family
(:mod:`.interface`, :mod:`.data`, :mod:`.stamps`, :mod:`.timing`, :mod:`.status`,
:mod:`.commands`, :mod:`.faults`, :mod:`.lifecycle`); :mod:`.probe` is the suite's node,
:mod:`.suite` the procedure, :mod:`.cli` the command line.

Usage::

    slidercrank-conformance                                  # /slidercrank/plant, report on stdout
    slidercrank-conformance --namespace /rig --node-name rig_driver --json report.json
    slidercrank-conformance --read-only --window 3           # a bag replay: sensor clauses only
    slidercrank-conformance --set DATA-KINEMATICS-POSITION.abs_m=5e-4   # a noisier encoder

Exit status 0 only when no clause failed, was blocked or could not run. What the suite leaves
behind: the driver active, at the state it found (reset), and - since the suite stops commanding
when it exits - a command-timeout fault latched a command timeout later, as the contract demands.
"""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-conformance`` (rclpy is imported only here, so that the
    contract and the registry load without it)."""
    from slidercrank_bringup.conformance.cli import main as cli_main

    return cli_main(argv)

"""The ``puma-ismc`` command (also ``python -m puma_ismc``).

Each subcommand hands the rest of the command line to the ``main(argv)`` of the module that does
the work, so ``puma-ismc task-space --help`` prints the experiment's own options, and its exit
status is the command's. Modules are imported only when their subcommand runs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand -> (module whose ``main(argv)`` runs it, arguments put first, one line of help)
COMMANDS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "task-space": (
        "experiments.task_space",
        (),
        "the paper's task-space circle (§3.2): PD+G vs ISMC (sat, sign, tanh)",
    ),
    "joint-space": (
        "experiments.joint_space",
        (),
        "constant and sinusoidal joint references (§3.1), plus computed torque",
    ),
    "replay": ("puma_ismc.replay", (), "replay an episode log (FILE.mcap) in 3D in the browser"),
    "controllers": ("puma_ismc.controllers.__main__", (), "the controllers and their parameters"),
    "check": ("puma_ismc.model", ("check",), "fidelity of the MJCF against the closed form"),
}


def parser() -> argparse.ArgumentParser:
    width = max(map(len, COMMANDS)) + 2
    listing = "\n".join(
        f"  {name:{width}s}{help_line}" for name, (_, _, help_line) in COMMANDS.items()
    )
    return argparse.ArgumentParser(
        prog="puma-ismc",
        usage="%(prog)s [-h] COMMAND [ARGS...]",
        description="Robust control of the PUMA 560 in MuJoCo: experiments, replay, model check.",
        epilog=f"commands:\n{listing}\n\n`puma-ismc COMMAND --help` shows a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def main(argv: list[str] | None = None) -> int:
    """Run ``puma-ismc COMMAND ARGS...``; returns the command's exit status (argparse's exit 2
    for a missing or unknown command)."""
    args = list(sys.argv[1:] if argv is None else argv)
    ap = parser()
    if not args or args[0].startswith("-"):
        ap.parse_args(args)  # --help prints and exits 0; an unknown option exits 2
        ap.error(f"a command is required: one of {', '.join(COMMANDS)}")
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        ap.error(f"unknown command {name!r}; choose one of {', '.join(COMMANDS)}")
    module, first, _ = COMMANDS[name]
    status = importlib.import_module(module).main([*first, *rest])
    return status if isinstance(status, int) else 0  # the experiments return their results


if __name__ == "__main__":
    sys.exit(main())

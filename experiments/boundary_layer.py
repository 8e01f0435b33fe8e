"""Does a narrower boundary layer reproduce the paper? The ISMC with sat(s/φ) for φ from 5 (the
paper's) down to 0.005, against the exact sign: a preset of :mod:`experiments.sensitivity`.

    python -m experiments.boundary_layer [--space joint|task] [--seeds N] [--out DIR]

The same as ``python -m experiments.sensitivity --preset phi``: the steady error after the load,
the torque chattering and the settling time against φ, over the noise seeds.
"""

from __future__ import annotations

import sys

from experiments import sensitivity


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    return sensitivity.main(["--preset", "phi", *argv])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The driver shared by the paper's experiments, one concept per module:

* :mod:`~experiments.common.cli`: the command line and the run folder;
* :mod:`~experiments.common.runner`: validate, run every episode, write everything, serve;
* :mod:`~experiments.common.outputs`: run.json, metrics.json, report.md, the terminal summary;
* :mod:`~experiments.common.figure_sets`: the paper-style figures of one reference;
* :mod:`~experiments.common.notes`: why a claim fails, with the run's numbers.
"""

from experiments.common.cli import CONFIG_DIR, default_out, json_safe, parser
from experiments.common.figure_sets import standard_figures
from experiments.common.notes import RunResult, failure_notes
from experiments.common.runner import headline, run_experiment

__all__ = [
    "CONFIG_DIR",
    "RunResult",
    "default_out",
    "failure_notes",
    "headline",
    "json_safe",
    "parser",
    "run_experiment",
    "standard_figures",
]

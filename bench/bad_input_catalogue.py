"""The catalogue of bad input (issue 16) as a Markdown table: case, the stage that stops it,
its message. Runs each case of tests/test_bad_input.py (REFUSED, HANDLED) on a fresh copy of
the tiny ball dataset through the same doors the tests use (stop_stage: the DAG's checks, the
dataset reader, the check stage), so the table shows what the code says today, not a list kept
by hand. Stages: dag (while Snakemake plans: nothing runs), reader (meshtrack.data.dataset.Dataset;
in a run the check rule is the first job to open the dataset, so these stop there too), check
(the check rule's decoding and scan topology); every other rule waits for the check. About 15 s.

    python bench/bad_input_catalogue.py [> catalogue.md]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from helpers import make_ball_dataset
from test_bad_input import HANDLED, REFUSED, broken_copy, stop_stage

from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.errors import MeshtrackError


def cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ball = tmp / "ball"
        make_ball_dataset(ball)
        print("| case | stage that stops it | message |")
        print("|---|---|---|")
        for k, (case, breaker, _expected, _parts) in enumerate(REFUSED):
            (tmp / f"r{k}").mkdir()
            root = broken_copy(ball, tmp / f"r{k}", breaker)
            try:
                stop_stage(root)
                stage, msg = "none (not refused)", ""
            except MeshtrackError as exc:
                stage, msg = exc.stage, str(exc).replace(str(root) + "/", "").replace(str(root), "<dataset>")
            print(f"| {cell(case)} | {stage} | {cell(msg)} |")
        for k, (case, breaker, _warning) in enumerate(HANDLED):
            (tmp / f"h{k}").mkdir()
            root = broken_copy(ball, tmp / f"h{k}", breaker)
            warnings = summarize(Dataset(root))["warnings"]
            msg = "; ".join(w.replace(str(root) + "/", "") for w in warnings)
            print(f"| {cell(case)} | handled (check warns) | {cell(msg)} |")


if __name__ == "__main__":
    main()

"""The results page, docs/results/README.md, written from the campaign summaries beside it.

    .venv/bin/python benchmarks/results.py [--check] [--folder DIR]

Without ``--check`` it writes the page; with it, it writes nothing and exits 1 with a
one-line message if the page is not what it would write. The page's contents are
described in ``assemblylearn.evaluation.results_page``.
"""

from __future__ import annotations

from pathlib import Path

from assemblylearn.evaluation.results_page import main

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"

if __name__ == "__main__":
    raise SystemExit(main(default_folder=RESULTS))

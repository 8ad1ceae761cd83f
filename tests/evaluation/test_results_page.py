"""The results page: rows from summaries, byte-identical regeneration, --check, and the
committed docs/results/README.md being exactly what its summaries give."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from assemblylearn.evaluation.results_page import main, render

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "docs" / "results"

PROVENANCE = {
    "commit": "0123456789abcdef0123456789abcdef01234567", "dirty": True,
    "versions": {"python": "3.11.9", "assemblylearn": "0.1.0", "mujoco": "4.0.1",
                 "numpy": "2.2.6", "scipy": "1.15.3", "torch": "2.7.1", "botorch": "0.14.0",
                 "gpytorch": "1.14", "hmmlearn": "0.3.3"},
    "command": ["assemblylearn", "campaign", "--scenario", "paper-search"],
    "scenario": {"name": "paper-search", "control": {"stiffness_n_per_m": 2500}},
    "scenario_digest": "sha256:abcdef0123456789" + "0" * 48,
}


def summary(folder: Path, *, scenario: str, seed: int,
            subjects: list[tuple[int, int | None, int]], cis: dict[str, list[float]],
            search_time: dict[str, dict[str, float]] | None = None) -> dict[str, Any]:
    """A campaign summary in the shape of docs/results/pin-*-summary.json, trimmed:
    ``subjects`` holds (HMM, HMM+search or None, HMM+BO) successes of 10 repetitions."""
    reps, n = 10, 10 * len(subjects)
    searched = subjects[0][1] is not None
    return {
        "budgets": [4, 3, 3], "cost_audit": {}, "hmm_bo_failure_reasons": {},
        "hmm_bo_success_ci": cis["hmm_bo"],
        "hmm_bo_success_rate": sum(s[2] for s in subjects) / n,
        "hmm_failure_reasons": {"insert: blocked: gear rests on the shaft top": 3},
        "hmm_search_failure_reasons": {},
        "hmm_search_success_ci": cis["hmm_search"] if searched else None,
        "hmm_search_success_rate": sum(s[1] or 0 for s in subjects) / n if searched else None,
        "hmm_success_ci": cis["hmm"],
        "hmm_success_rate": sum(s[0] for s in subjects) / n,
        "optimizer": "bo", "paper_hmm_bo_success_rate": 0.93, "paper_hmm_success_rate": 0.19,
        "paper_uncertainty": "gearbox displaced up to ±3 cm / ±3° after teaching (§V-D)",
        "per_subject": [{"hmm_bo_successes": bo, "hmm_search_successes": hs,
                         "hmm_successes": hmm, "skipped": {}, "subject": f"{i:02d}",
                         "trials": 10} for i, (hmm, hs, bo) in enumerate(subjects)],
        "recomputed_subjects": [f"{i:02d}" for i in range(len(subjects))],
        "repetitions": n, "report": str(folder / "run" / "report" / "README.md"),
        "reps": reps, "scenario": scenario, "search_time_s": search_time or {},
        "seed": seed, "sim_time_s": 321.0,
        "step_wall_s": {"optimization": 100.0}, "subjects": len(subjects),
        "success_vs_trials": {}, "trials_per_subject": [10] * len(subjects),
        "uncertainty": "taught at a layout drawn ±30 mm / ±3°", "wall_time_s": 525.4,
    }


def make_folder(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    plain = summary(folder, scenario="paper", seed=0, subjects=[(2, None, 10), (5, None, 9),
                                                                (0, None, 10)],
                    cis={"hmm": [0.1179, 0.4093], "hmm_bo": [0.8333, 0.9941]})
    searched = summary(folder, scenario="paper-search", seed=1,
                       subjects=[(6, 8, 7), (4, 3, 3), (1, 2, 10)],
                       cis={"hmm": [0.2193, 0.5487], "hmm_search": [0.2739, 0.6143],
                            "hmm_bo": [0.4878, 0.8077]},
                       search_time={"hmm_bo": {"executions": 30.0, "median": 2.2445,
                                               "p90": 5.578},
                                    "hmm_search": {"executions": 30.0, "median": 2.29,
                                                   "p90": 4.33}})
    searched["provenance"] = PROVENANCE
    (folder / "demo-seed0-summary.json").write_text(json.dumps(plain, indent=2, sort_keys=True))
    (folder / "demo-search-seed1-summary.json").write_text(json.dumps(searched, indent=2,
                                                                      sort_keys=True))
    for png in ("demo-seed0-success_rates.png", "demo-search-seed1-search_paths.png",
                "unrelated.png"):
        (folder / png).write_bytes(b"\x89PNG\r\n")
    return folder


def rows(page: str) -> dict[str, dict[str, str]]:
    """Each table row of the page as {column: cell}, keyed by its summary's prefix."""
    out: dict[str, dict[str, str]] = {}
    head: list[str] = []
    for line in page.splitlines():
        if not line.startswith("| "):
            continue
        cells = [c.strip() for c in line.strip()[2:-2].split(" | ")]
        if cells[0] == "summary":
            head = cells
        elif cells[0] != "---":
            row = dict(zip(head, cells, strict=True))
            out[row["summary"].split("]")[0].lstrip("[")] = row
    return out


def test_rows_hold_rates_intervals_worst_and_made_worse(tmp_path: Path) -> None:
    folder = make_folder(tmp_path / "results")
    page = render(folder)
    table = rows(page)
    assert sorted(table) == ["demo-search-seed1", "demo-seed0"]
    assert page.index("## Scenario `paper`") < page.index("## Scenario `paper-search`")

    plain = table["demo-seed0"]
    assert plain["summary"] == "[demo-seed0](demo-seed0-summary.json)"
    assert plain["seed"] == "0" and plain["subjects × reps"] == "3 × 10"
    assert plain["budgets (trials per subject)"] == "4+3+3 (10)"
    assert plain["HMM [95 % CI]"] == "23.3 % [11.8, 40.9]"
    assert plain["HMM+BO [95 % CI]"] == "96.7 % [83.3, 99.4]"
    assert "HMM+search [95 % CI]" not in plain and "search time after BO" not in plain
    assert plain["paper HMM / HMM+BO"] == "19 % / 93 %"
    assert plain["worst subject (HMM+BO)"] == "01 (9/10)"
    assert plain["made worse"] == "none"
    assert plain["wall time"] == "8.8 min"
    assert plain["provenance"] == "not recorded"
    assert plain["figures"] == "[success_rates](demo-seed0-success_rates.png)"

    searched = table["demo-search-seed1"]
    assert searched["HMM [95 % CI]"] == "36.7 % [21.9, 54.9]"
    assert searched["HMM+search [95 % CI]"] == "43.3 % [27.4, 61.4]"
    assert searched["HMM+BO [95 % CI]"] == "66.7 % [48.8, 80.8]"
    assert searched["worst subject (HMM+BO)"] == "01 (3/10)"
    # below the skill the optimization started from: the better of HMM and HMM+search
    assert searched["made worse"] == "00 (8/10 → 7/10), 01 (4/10 → 3/10)"
    assert searched["search time after BO"] == "median 2.2 s, p90 5.6 s"
    assert searched["provenance"] == ("`0123456+dirty`, mujoco 4.0.1, numpy 2.2.6, torch 2.7.1, "
                                      "botorch 0.14.0, scenario `abcdef012345`")
    assert searched["figures"] == "[search_paths](demo-search-seed1-search_paths.png)"

    assert "unrelated.png" not in page
    assert str(tmp_path) not in page  # the summaries' own report paths stay out
    assert page.endswith("\n") and not page.endswith("\n\n")


def test_regeneration_is_byte_identical_and_check_catches_an_edit(
        tmp_path: Path, capsys: Any) -> None:
    folder = make_folder(tmp_path / "results")
    page = folder / "README.md"
    assert main(["--folder", str(folder), "--check"]) == 1  # not written yet
    assert not page.exists()
    assert main(["--folder", str(folder)]) == 0
    first = page.read_bytes()
    assert main(["--folder", str(folder)]) == 0
    assert page.read_bytes() == first == render(folder).encode()
    make_folder(tmp_path / "elsewhere")  # the same data in another folder: the same page
    assert render(tmp_path / "elsewhere") == render(folder)
    capsys.readouterr()
    assert main(["--folder", str(folder), "--check"]) == 0
    assert capsys.readouterr().err == ""

    page.write_text(page.read_text().replace("23.3 %", "25.0 %"))
    edited = page.read_bytes()
    assert main(["--folder", str(folder), "--check"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "README.md" in err and "out of date" in err
    assert page.read_bytes() == edited  # --check writes nothing


def test_committed_page_is_what_the_committed_summaries_give() -> None:
    assert sorted(RESULTS.glob("*-summary.json")), "no summaries in docs/results"
    assert (RESULTS / "README.md").read_text(encoding="utf-8") == render(RESULTS), (
        "docs/results/README.md is out of date: run python benchmarks/results.py")


def test_the_script_checks_the_committed_page_from_any_directory(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, str(REPO / "benchmarks" / "results.py"), "--check"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr


def test_a_campaign_report_is_brought_in_without_the_places_that_made_it(tmp_path: Path) -> None:
    report = tmp_path / "elsewhere" / "seed-1" / "report"
    report.mkdir(parents=True)
    made = {**PROVENANCE, "command": ["campaign.py", "--out", str(tmp_path / "elsewhere"),
                                      f"--log={tmp_path / 'x.log'}", "--seeds", "1"]}
    data = {**summary(tmp_path, scenario="relocated", seed=1, subjects=[(0, 5, 10)],
                      cis={"hmm": [0.0, 0.3], "hmm_search": [0.2, 0.8], "hmm_bo": [0.7, 1.0]}),
            "provenance": made}
    (report / "summary.json").write_text(json.dumps(data))
    (report / "success_rates.png").write_bytes(b"\x89PNG\r\n")
    folder = tmp_path / "results"
    folder.mkdir()
    assert main(["--folder", str(folder), "--add", str(report), "--as", "relocated-seed1"]) == 0
    got = json.loads((folder / "relocated-seed1-summary.json").read_text())
    assert got["provenance"]["command"] == ["campaign.py", "--out", "elsewhere", "--log=x.log",
                                            "--seeds", "1"]
    assert got["report"] == "report/README.md" and str(tmp_path) not in json.dumps(got)
    assert {k: v for k, v in got.items() if k not in ("provenance", "report")} == \
        {k: v for k, v in data.items() if k not in ("provenance", "report")}
    assert (folder / "relocated-seed1-success_rates.png").is_file()
    assert "relocated-seed1" in (folder / "README.md").read_text()
    # what is there stays unless asked to be replaced
    assert main(["--folder", str(folder), "--add", str(report), "--as", "relocated-seed1"]) == 2
    assert main(["--folder", str(folder), "--add", str(report), "--as", "relocated-seed1",
                 "--replace"]) == 0
    assert main(["--folder", str(folder), "--add", str(report)]) == 2  # no --as


def test_a_campaign_whose_subjects_lent_says_so_in_its_budgets() -> None:
    """Lending changes what each subject starts from: the row says it, from the summary's
    field or, in a summary written before the field, from the command that made it."""
    from assemblylearn.evaluation.results import CampaignSummary
    from assemblylearn.evaluation.results_page import _budgets

    base = summary(Path("/x"), scenario="paper", seed=3, subjects=[(5, None, 10)],
                   cis={"hmm": [0.2, 0.8], "hmm_bo": [0.7, 1.0], "hmm_search": [0, 0]})
    plain = CampaignSummary.from_json(base)
    assert _budgets(plain) == "4+3+3 (10)"
    field = CampaignSummary.from_json({**base, "lend_wave": 3})
    assert _budgets(field) == "4+3+3 (10), lent in waves of 3"
    older = CampaignSummary.from_json({**base, "provenance": {
        **PROVENANCE, "command": ["campaign.py", "--lend-wave", "2", "--seeds", "8"]}})
    assert _budgets(older) == "4+3+3 (10), lent in waves of 2"


def test_the_provenance_cell_names_the_machine_where_it_was_recorded() -> None:
    from assemblylearn.evaluation.results_page import provenance_cell

    prov = {"commit": "0123456789abcdef", "dirty": False, "versions": {"mujoco": "4.0.1"},
            "scenario_digest": "sha256:" + "ab" * 32}
    assert provenance_cell(prov) == "`0123456`, mujoco 4.0.1, scenario `abababababab`"
    made_here = {**prov, "machine": {"system": "Linux x86_64", "cpu": "Some CPU", "simd": []}}
    assert provenance_cell(made_here).endswith(", on Some CPU")
    assert provenance_cell(None) == "not recorded"

"""The results page shows the tables that its committed grid summaries give: regenerated here, they
must appear on the page as they are (a number edited by hand, or a summary changed without the page,
fails)."""

import copy
from pathlib import Path

import pytest

from lap_warp.reproduce import claims, summary

ROOT = Path(__file__).resolve().parent.parent
SUMMARIES = [ROOT / "docs/results/paper_grid.json", ROOT / "docs/results/humanoid_4096x1000.json"]


@pytest.fixture(scope="module")
def tables():
    return summary.load_summaries(SUMMARIES)


def generated(tables) -> dict[str, str]:
    return {"task return": summary.overview(tables), "falls": summary.overview(tables, "fall_share", 100.0),
            "rod success": summary.overview(tables, *summary.ROD_SUCCESS)} | claims.tables_of(tables)


def test_the_results_page_shows_the_summarys_tables(tables):
    page = (ROOT / "docs/results.md").read_text()
    assert sum(len(t["runs"]) for t in tables.values()) == 251 + 5
    for name, table in generated(tables).items():
        assert table in page, f"docs/results.md: its {name} table is not the one docs/results/*.json give"


def test_a_changed_run_changes_the_tables(tables):
    # The comparison above is not vacuous: one evaluation changed shows in the overview and the claims.
    changed = copy.deepcopy(tables)
    run = next(r for r in changed[("main", "2M")]["runs"] if r["task"] == "a1_flat_latent")
    run["evals"][-1]["task_return"] += 50.0
    page = (ROOT / "docs/results.md").read_text()
    for name in ("task return", "claims", "learning speed"):
        assert generated(changed)[name] not in page, name


def test_the_full_report_is_the_summarys(tmp_path):
    summary.main(["report", *map(str, SUMMARIES), "--out", str(tmp_path), "--no_figures"])
    assert (tmp_path / "report.md").read_text() == (ROOT / "docs/results/report.md").read_text()
    figures = {p.name for p in (ROOT / "docs/results/img").glob("*.png")}
    linked = {line.split("(img/")[1].rstrip(")") for line in (tmp_path / "report.md").read_text().splitlines()
              if line.startswith("![")}
    assert linked == figures  # every figure the report shows is committed, and no other


VELOCITY = {("velocity", "4096x1000"): ROOT / "docs/results/velocity.json",
            ("velocity", "4096x500"): ROOT / "docs/results/velocity_tuning.json"}


def test_the_results_page_shows_the_velocity_summaries_tables():
    from lap_warp.reproduce import deploy_tables

    page = (ROOT / "docs/results.md").read_text()
    for key, path in VELOCITY.items():
        data = summary.load_summaries([path])[key]
        for table in (deploy_tables.velocity_table(data), summary.final_table(data)):
            assert table in page, f"docs/results.md: a table of {path.name} is not the one it gives"
        changed = copy.deepcopy(data)
        changed["runs"][0]["evals"][-1]["velocity"]["push"]["survival"] -= 0.1
        assert deploy_tables.velocity_table(changed) not in page

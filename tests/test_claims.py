"""The claims' statistics on samples with known answers, and each verdict rule on constructed grids."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from lap_warp.errors import LapWarpError
from lap_warp.reproduce import claims, groups, stats, summary


def test_the_exact_permutation_test_gives_the_counted_p_values():
    # [1, 2] against [3, 4]: the 6 splits give mean differences -2, -1, 0, 0, 1, 2; -2 is one of the
    # two extremes, so p = 2/6; -1 (for [1, 3] against [2, 4]) has 4 splits at least as far.
    assert stats.permutation_p([1, 2], [3, 4]) == pytest.approx(2 / 6)
    assert stats.permutation_p([1, 3], [2, 4]) == pytest.approx(4 / 6)
    # Three seeds against three, wholly apart: 2 of the 20 splits, the least p possible.
    assert stats.permutation_p([1, 2, 3], [4, 5, 6]) == pytest.approx(0.1) == stats.smallest_p(3, 3)
    assert stats.permutation_p(range(5), range(10, 15)) == pytest.approx(2 / 252) == stats.smallest_p(5, 5)
    assert stats.smallest_p(5, 3) == pytest.approx(2 / 56)
    assert stats.permutation_p([1, 2, 3], [1, 2, 3]) == pytest.approx(1.0)
    assert np.isnan(stats.permutation_p([1], [2, 3]))  # one seed: no test


def test_summaries_give_the_sample_std_and_bootstrap_intervals():
    s = stats.summarise([1.0, 2.0, 3.0, None])
    assert (s.n, s.mean, s.std) == (3, 2.0, 1.0)  # ddof 1: the population std would be 0.816
    assert 1.0 <= s.ci[0] < 2.0 < s.ci[1] <= 3.0
    assert stats.summarise([5.0, 5.0, 5.0]).ci == (5.0, 5.0)
    one = stats.summarise([7.0])
    assert one.mean == 7.0 and np.isnan(one.std) and np.isnan(one.ci[0])
    assert stats.summarise([None]) is None
    # The IQM is the mean of the middle half: 3, 4, 5, 6 of these eight.
    assert stats.summarise([1, 2, 3, 4, 100, 5, 6, 7]).iqm == pytest.approx(4.5)
    # Many samples: the percentile interval of the mean approaches mean ± 1.96 sd / sqrt(n).
    x = np.random.default_rng(1).normal(10.0, 2.0, 400)
    lo, hi = stats.summarise(x).ci
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert lo == pytest.approx(x.mean() - half, abs=0.03) and hi == pytest.approx(x.mean() + half, abs=0.03)
    c = stats.compare(x[:40] + 1.0, x[:40])  # C(80, 40) splits: sampled
    assert c.diff == pytest.approx(1.0) and c.ci[0] < 1.0 < c.ci[1]


def test_holm_multiplies_the_kth_smallest_by_the_tests_left_and_stays_monotone():
    # sorted 0.005, 0.01, 0.03, 0.04 -> 0.02, 0.03, 0.06, 0.04 -> monotone 0.02, 0.03, 0.06, 0.06
    assert stats.holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # 0.5 x 2 caps at 1; 0.9 may not fall below it
    assert stats.verdict(+3.0, 0.049) == "confirmed" and stats.verdict(-3.0, 0.049) == "contradicted"
    assert stats.verdict(+3.0, 0.05) == "inconclusive" and stats.verdict(-3.0, 0.04, claimed_sign=-1) == "confirmed"


def _run(task, seed, final, group="main", budget="2M", success=None, walks_at=None):
    """A run with evaluations at 10, 25, 50 and 100 % of 20 iterations: the return rises linearly to
    ``final``; it walks from evaluation ``walks_at`` (an index) on, if given."""
    evals = []
    for i, (it, f) in enumerate(zip((1, 4, 9, 19), (0.1, 0.25, 0.5, 1.0))):
        evals.append({"iteration": it, "env_steps": 100 * (it + 1), "train_time_s": 2.0 * (it + 1),
                      "task_return": f * final, "walks": walks_at is not None and i >= walks_at,
                      "success_share": success})
    return {"task": task, "seed": seed, "group": group, "budget": budget, "iterations": 20,
            "steps_per_iteration": 100, "evals": evals}


def _tables(runs):
    out = {}
    for r in runs:
        out.setdefault((r["group"], r["budget"]), {"meta": {}, "runs": []})["runs"].append(r)
    return out


def _rows(tables):
    decided = claims.decide(tables)
    return {(r.claim, r.budget): r for r in decided.final + decided.speed}, decided


def test_a_comparison_is_decided_only_where_its_holm_p_is_below_005():
    five = [_run(f"a1_flat{s}", seed, 500 + 100 * i + seed) for i, s in enumerate(groups.METHOD_SUFFIXES)
            for seed in range(5)]  # PPO < PPO+style < latent < latent+style, every seed apart
    rows, decided = _rows(_tables(five))
    c2 = rows[("C2 latent beats PPO (A1)", "2M")]
    assert c2.test.p == pytest.approx(2 / 252) and c2.verdict == "confirmed"
    assert rows[("C3 style improves latent (A1)", "2M")].verdict == "confirmed"
    assert rows[("C2 latent beats PPO (A1)", "4096x300")].verdict == "not run"
    # Learning speed is in the family: the mean return over the budget (also apart), and the time to
    # walk (no run walks: each counts its whole budget, so the two are level).
    auc = rows[("C2 faster: mean return over the budget (A1)", "2M")]
    assert auc.verdict == "confirmed"
    walk = [r for (claim, _), r in rows.items() if "env steps to walk (A1)" in claim][0]
    assert walk.test.diff == 0.0 and walk.verdict == "inconclusive" and "(0 of 5 and 0 of 5 walk)" in walk.claim
    tested = [r for r in decided.family if not np.isnan(r.p_holm)]
    assert c2.p_holm == pytest.approx(min(1.0, len(tested) * 2 / 252))  # Holm's first step
    # The same gap with three seeds each cannot reach 0.05 (at best 0.10): inconclusive, not refuted.
    three = [copy.deepcopy(r) for r in five if r["seed"] < 3]
    for r in three:
        r["evals"][-1]["task_return"] = 1000 - r["evals"][-1]["task_return"]  # latent now below PPO
    rows, _ = _rows(_tables(three))
    c2 = rows[("C2 latent beats PPO (A1)", "2M")]
    assert c2.test.diff < 0 and c2.test.p == pytest.approx(0.1) and c2.verdict == "inconclusive"
    # Below by the test with five seeds: contradicted.
    for r in five:
        r["evals"][-1]["task_return"] = 1000 - r["evals"][-1]["task_return"]
    rows, _ = _rows(_tables(five))
    assert rows[("C2 latent beats PPO (A1)", "2M")].verdict == "contradicted"


def test_holm_over_more_tests_turns_the_same_p_inconclusive():
    # The A1's three comparisons and the four transfer targets, every one apart 5 against 5: at
    # Holm's first step 7 x 2/252 = 0.056, so no comparison is decided.
    runs = [_run(f"a1_flat{s}", seed, 500 + 100 * i + seed) for i, s in enumerate(groups.METHOD_SUFFIXES)
            for seed in range(5)]
    for r in runs:
        for e in r["evals"][:-1]:
            e["task_return"] = None  # no learning-speed rows: they need every point
    rows, _ = _rows(_tables(runs))
    assert rows[("C2 latent beats PPO (A1)", "2M")].verdict == "confirmed"
    runs += [_run(base + s, seed, 300 + 100 * (s == "_latent") + seed, group="transfer")
             for base in groups.TRANSFER for s in ("", "_latent") for seed in range(5)]
    rows, _ = _rows(_tables(runs))
    c2 = rows[("C2 latent beats PPO (A1)", "2M")]
    assert c2.p_holm == pytest.approx(7 * 2 / 252) and c2.verdict == "inconclusive"
    assert rows[("C4 transfer (a1_flat_x2)", "2M")].verdict == "inconclusive"


def test_the_rod_compares_success_shares():
    runs = [_run("a1x2_rod" + s, seed, 100, group="rod", budget="3M", success=0.0) for s in groups.METHOD_SUFFIXES
            for seed in range(3)]
    for r in runs:
        if r["task"] == "a1x2_rod":
            r["evals"][-1]["success_share"] = 0.003  # 2 of 768 episodes, as the grid's PPO at 3M
    rows, _ = _rows(_tables(runs))
    c5 = rows[("C5 only latent+style succeeds (rod, success %, vs PPO)", "3M")]
    assert c5.test.diff == pytest.approx(-0.3) and c5.verdict == "inconclusive"  # not "refuted"


def test_c6_contradicts_only_a_tested_gap_beyond_the_band_and_confirms_only_inside_it():
    default = [_run("a1_flat_latent", seed, 500 + seed) for seed in range(5)]
    near = [_run("w=0.3", seed, 501 + seed, group="sensitivity") for seed in range(3)]
    far = [_run("latent=1", seed, 100 + seed, group="sensitivity") for seed in range(3)]
    wide = [_run("w=0.5", seed, [100, 500, 900][seed], group="sensitivity") for seed in range(3)]
    for r in default + near + far + wide:
        for e in r["evals"][:-1]:
            e["task_return"] = None  # no learning-speed rows
    rows = {r.a: r for r in claims.decide(_tables(default + near + far + wide)).final if r.claim.startswith("C6")}
    assert rows["w=0.3"].verdict == "confirmed"  # the difference's CI inside ±10 % of 502
    assert rows["latent=1"].test.p == pytest.approx(2 / 56)
    # Three tests in the family: latent=1's Holm p is 3 x 2/56 = 0.107: not decided.
    assert rows["latent=1"].verdict == "inconclusive" and rows["w=0.5"].verdict == "inconclusive"
    rows = {r.a: r for r in claims.decide(_tables(default + far)).final if r.claim.startswith("C6")}
    assert rows["latent=1"].verdict == "contradicted"


def test_c7_is_contradicted_only_where_ppo_passes_the_expert_and_the_prior_stays_below():
    expert = claims.expert_return("halfcheetah")
    assert expert == pytest.approx(1335.5, abs=0.05)  # stored with the committed demo

    def c7(runs, method="latent", budget="4096x300"):
        decided = claims.decide(_tables(runs))
        return [c for c in decided.caps if c.system == "halfcheetah" and c.method == method and c.budget == budget][0]

    def gym(task, values):
        return [_run(task, seed, v, group="gym", budget="4096x300") for seed, v in enumerate(values)]

    above = gym("halfcheetah_latent", [4000, 4100, 4200])
    assert c7(above).verdict == "not capped"
    assert c7(above, "latent+style").verdict == "not run"
    # Below the expert, and PPO below too: no cap shown, nothing contradicted.
    assert c7(gym("halfcheetah_latent", [1000, 1100, 1200]) + gym("halfcheetah", [900, 950, 1000])).verdict \
        == "inconclusive"
    # Below the expert while PPO passes it: with three seeds the test cannot decide ...
    stuck = gym("halfcheetah_latent", [1300, 1310, 1320]) + gym("halfcheetah", [4000, 4100, 4200])
    assert c7(stuck).verdict == "inconclusive"
    # ... with five it can.
    stuck = gym("halfcheetah_latent", [1300, 1310, 1320, 1325, 1330]) + gym("halfcheetah", [4000, 4100, 4200, 4300,
                                                                                             4400])
    assert c7(stuck).verdict == "contradicted"
    assert c7(stuck).versus_ppo.claim == "C2 latent beats PPO (halfcheetah)"  # one test, counted once


def test_c1_judges_the_share_at_the_priors_latent_size(tmp_path, monkeypatch):
    rows = {line.split(" | ")[0].strip("| "): line for line in claims.pca_rows()[2:]}
    assert rows["A1 torques"].endswith("| confirmed |")
    assert "| 17 | 8 | 94.7% | 10 (target 97%) | contradicted (below 97%) |" in rows["humanoid"]  # the committed prior
    for latent in (2, 3):
        report = tmp_path / f"prior_{latent}.json"
        report.write_text(json.dumps({"latent_dim": latent, "pca": {"cumulative": [0.5, 0.96, 0.99, 1.0],
                                                                    "target": 0.97, "components_for_target": 3}}))
    monkeypatch.setattr(claims, "PCA_REPORTS", (("two", str(tmp_path / "prior_2.json")),
                                                ("three", str(tmp_path / "prior_3.json"))))
    lines = claims.pca_rows()[2:]
    assert lines[0] == "| two | 4 | 2 | 96.0% | 3 (target 97%) | contradicted (below 97%) |"
    assert lines[1] == "| three | 4 | 3 | 99.0% | 3 (target 97%) | confirmed |"


def test_learning_speed_measures():
    run = _run("a1_flat", 0, 1000, walks_at=2)
    # Returns 100, 250, 500, 1000 at 0.1, 0.25, 0.5, 1.0: trapezoids 26.25 + 93.75 + 375 = 495, over 0.9.
    assert claims.auc(run) == pytest.approx(495 / 0.9)
    assert claims.to_walk(run, "env_steps") == 1000 and claims.to_walk(run, "train_time_s") == 20.0
    never = _run("a1_flat", 0, 1000)
    assert claims.to_walk(never, "env_steps") == 2000  # the whole budget: a lower bound
    del run["evals"][1]
    assert np.isnan(claims.auc(run))


def test_without_scipy_the_grid_report_says_so_and_summary_report_refuses(tmp_path, monkeypatch):
    monkeypatch.setattr(stats, "available", lambda: False)
    tables = _tables([_run("a1_flat", seed, 500) for seed in range(2)])
    lines = summary.render(tables, "header", None)
    assert lines[-1].startswith("## Claims\n\nNot decided here: the claims' statistics need scipy")
    with pytest.raises(LapWarpError, match="need scipy"):
        summary.main(["report", "docs/results/paper_grid.json", "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()  # nothing written


def _c2_runs(source, gap, seeds=range(5), commit="abc1234"):
    """PPO's and latent's runs at one C2 setting of the untangling groups, latent ``gap`` above PPO."""
    group, budget, latent, ppo = source
    runs = [_run(ppo, s, 500 + s, group, budget) for s in seeds] + \
        [_run(latent, s, 500 + gap + s, group, budget) for s in seeds]
    for r in runs:
        r["commit"] = commit
    return runs


def test_the_untangling_groups_say_which_factor_changes_c2():
    """Latent beats PPO by 200 at every number of worlds for 2M steps, loses by 200 with the paper's
    optimiser, and ties at 29.5M steps: the optimiser changes C2, the worlds do not, the budget is
    undecided (a level inconclusive)."""
    src = claims.C2_SOURCES
    runs = _c2_runs(src["512 worlds"], 200, seeds=range(10))
    for level in ("16 worlds", "64 worlds", "4096 worlds"):
        runs += _c2_runs(src[level], 200)
    runs += _c2_runs(src["paper preset"], -200)
    tie = _c2_runs(src["29.5M steps (4096x300)"], 0)
    for r in tie:
        r["evals"][-1]["task_return"] += 300 * (r["seed"] % 2) * (1 if r["task"].startswith("a1_flat_latent") else -1)
    decided = claims.decide(_tables(runs + tie))
    levels = decided.levels
    assert levels["512 worlds"] is next(r for r in decided.seeds if r.claim == "C2 latent beats PPO (A1), seeds"
                                        and r.budget == "2M")  # one row, one test
    assert (levels["512 worlds"].test.a.n, levels["512 worlds"].test.b.n) == (10, 10)
    assert levels["16 worlds"].verdict == "confirmed" and levels["paper preset"].verdict == "contradicted"
    assert levels["29.5M steps (4096x300)"].verdict == "inconclusive"
    factors = {f.factor: f for f in decided.factors}
    assert factors["optimiser"].verdict.startswith("changes C2")
    assert factors["worlds"].verdict == "does not change C2 (confirmed at every level)"
    assert factors["budget"].verdict.startswith("undecided")
    change = factors["optimiser"].cells()[3]
    assert change.startswith("paper preset: -400.0 [")  # (-200) - (+200), with its CI
    # Every distinct setting is one test of the family: the six C2 settings (512 and 29.5M are the seeds rows).
    tested = [r for r in decided.family if not np.isnan(r.p_holm)]
    assert len(tested) == 6
    assert "not run" in [r.verdict for r in decided.seeds]  # the H1's, the rod's, the style rows: no runs
    page = claims.tables_of(_tables(runs + tie))
    assert "| optimiser | 2M env steps, 16 worlds | rsl-rl's settings: +200.0" in page["what changes C2"]


def test_an_untangling_row_does_not_pool_two_code_versions():
    src = claims.C2_SOURCES
    runs = _c2_runs(src["16 worlds"], 200) + _c2_runs(src["paper preset"], -200)
    runs[0]["commit"] = "def5678"  # one PPO seed at 16 worlds from another version
    runs[-1]["commit"] = "abc1234 + abc1234+changes"  # a continued run: each piece's version counts
    decided = claims.decide(_tables(runs))
    sixteen, paper = decided.levels["16 worlds"], decided.levels["paper preset"]
    assert sixteen.verdict == "not decided: runs of 2 code versions (abc1234, def5678)"
    assert paper.verdict.startswith("not decided: runs of 2 code versions")
    assert np.isnan(sixteen.p_holm) and all(r is not sixteen for r in decided.family if not np.isnan(r.p_holm))
    assert sixteen.cells()[6] == "-"
    assert {f.factor: f for f in decided.factors}["optimiser"].verdict.startswith("not decided")
    # A run that records no version cannot be checked either.
    for r in runs:
        r.pop("commit")
    assert claims.decide(_tables(runs)).levels["16 worlds"].mixed


def test_without_runs_the_untangling_rows_say_not_run():
    decided = claims.decide({})
    assert {r.verdict for r in decided.seeds} == {"not run"}
    assert {r.verdict for r in decided.levels.values()} == {"not run"}
    assert all(f.verdict.startswith("not run (") for f in decided.factors)

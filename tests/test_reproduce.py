"""The one-command reproduction: its groups, scheduler (resume, time limit) and report."""

from __future__ import annotations

import argparse
import json
import math
import sys
import tarfile
import time
from pathlib import Path

import pytest

from lap_warp.errors import LapWarpError
from lap_warp.paths import resolve_path
from lap_warp.registry import task_names
from lap_warp.reproduce import groups, main, scheduler, summary


def test_groups_do_not_overlap_and_name_real_tasks(tmp_path):
    jobs = [j for name in groups.GROUPS for j in groups.group_jobs(name, tmp_path)]
    keys = [j.key for j in jobs]
    assert len(keys) == len(set(keys))
    # The same setting is never run by two of the paper's groups, nor by two of the untangling groups
    # (which rerun the paper's in one code version): (task, overrides, budget, seed, learner) is unique.
    for family in ([n for n in groups.GROUPS if n not in groups.UNTANGLING], groups.UNTANGLING):
        settings = [(j.task, j.overrides, j.num_envs, j.env_steps, j.max_iterations, j.seed, j.learner)
                    for j in jobs if j.group in family]
        assert len(settings) == len(set(settings))
    assert {j.task for j in jobs} <= set(task_names())
    count = {name: len(groups.group_jobs(name, tmp_path)) for name in groups.GROUPS}
    # main: 7 methods x 5 seeds at 2M, the first 4 x 3 seeds at 4096 x 300.
    assert count["main"] == 7 * 5 + 4 * 3
    assert count["transfer"] == 4 * 4 * 3
    assert count["sensitivity"] == (5 + 5) * 3  # w = 0.1 and latent 6 are main's a1_flat_latent
    assert count["style"] == 2 * 3 * 3  # ws = 0.33 is main's
    assert count["position"] == 2 * 3
    assert count["h1"] == count["rod"] == 4 * 3 * 2
    assert count["gym"] == 3 * 3 * 3 * 2  # the three systems' three methods, 3 seeds, two budgets
    # seeds: the A1's four methods at 2M x 10 seeds and at 4096 x 300 x 5; the H1's and rod's four x 5.
    assert count["seeds"] == 4 * 10 + 4 * 5 + 4 * 5 + 4 * 5
    assert count["optimiser"] == 2 * 5 and count["worlds"] == 2 * 3 * 5
    # Beyond the paper, at 4096 x 1000: the velocity tasks' 3 + 2 + 1 + 1 seeds, the rough ones' 2 + 2 + 1.
    assert count["velocity"] == 7 and count["rough"] == 5
    assert {j.budget for name in groups.DEPLOY_GROUPS for j in groups.group_jobs(name, tmp_path)} == {"4096x1000"}
    assert not set(groups.DEPLOY_GROUPS) & set(groups.PAPER_GROUPS)  # run only when named
    sizes = {j.latent_dim for j in groups.group_jobs("sensitivity", tmp_path) if j.latent_dim}
    assert sizes == {1, 2, 4, 8, 12}
    assert all(str(tmp_path) in o for j in groups.group_jobs("sensitivity", tmp_path) if j.latent_dim
               for o in j.overrides)


def test_missing_group_files_are_named():
    assert groups.missing("main") is None and groups.missing("gym") is None
    if not resolve_path("robots/h1/walk_demo.npz").exists():
        assert "missing robots/h1/walk_demo.npz" in groups.missing("h1")


def _fake_job(label, seconds, group="main", budget="2M"):
    return groups.Job(group, budget, label, "a1_flat", 0, 512, max_iterations=int(seconds))


def test_time_limit_stops_a_long_job_and_starts_none_that_cannot_end(tmp_path, monkeypatch):
    """A job is a process; one that runs past the limit is stopped and leaves no result;
    one not expected to end before the limit is not started; a short one finishes."""
    def command(job, out, device):
        return [sys.executable, "-c", f"import time; time.sleep({job.max_iterations})"]

    def collect(job, out, wall_s, ran_on=None):
        scheduler.result_path(out, job).parent.mkdir(parents=True, exist_ok=True)
        scheduler.result_path(out, job).write_text("{}")
        return True  # made in one piece: its wall time is a rate to learn from

    monkeypatch.setattr(scheduler, "command", command)
    monkeypatch.setattr(scheduler, "collect", collect)
    monkeypatch.setattr(scheduler, "STOP_MARGIN_S", 0.0)
    expected = {"short": 1.0, "long": 2.0, "too_long": 100.0}
    monkeypatch.setattr(scheduler, "expected_s", lambda job, finished, under_mps: expected[job.label])
    short, long_, too_long = _fake_job("short", 1), _fake_job("long", 60), _fake_job("too_long", 1)
    lines = []
    run = scheduler.Scheduler(tmp_path, [short, long_, too_long], capacity=4, device=None, time_limit_s=4.0,
                              log=lines.append)
    t0 = time.monotonic()
    run.run(poll_s=0.1)
    assert time.monotonic() - t0 < 20  # the 60 s job was stopped at the limit
    assert run.done == [short] and run.stopped == [long_] and not run.failed
    assert [len(walls) for walls in run.finished.values()] == [1]  # the short job's wall time, learnt
    assert scheduler.result_path(tmp_path, short).exists()
    assert not scheduler.result_path(tmp_path, long_).exists()
    assert not scheduler.result_path(tmp_path, too_long).exists()
    assert any("start main/2M/long_s0" in s for s in lines) and not any("too_long_s0" in s and "start" in s
                                                                       for s in lines)


def test_expected_time_learns_from_finished_jobs():
    """Its own kind's mean wall time first; else the slowest per-step rate of finished jobs with as
    many worlds (another task's), scaled to its steps; else the table's rate."""
    latent = groups.Job("main", "4096x300", "a1_flat_latent", "a1_flat_latent", 0, 4096, max_iterations=300)
    half = groups.Job("main", "4096x150", "a1_flat_style", "a1_flat_style", 0, 4096, max_iterations=150)
    table = latent.steps() / 1e6 * scheduler.SECONDS_PER_MILLION[4096]
    assert scheduler.expected_s(latent, {}) == pytest.approx(table)
    small = {("ppo", "a1_flat", 512, 2e6): [999.0]}  # other worlds count: not used
    assert scheduler.expected_s(latent, small) == pytest.approx(table)
    others = {("ppo", "a1_flat", 4096, latent.steps()): [400.0, 410.0],
              ("ppo", "a1_flat_style", 4096, latent.steps()): [350.0]}
    assert scheduler.expected_s(latent, others) == pytest.approx(410.0)
    assert scheduler.expected_s(half, others) == pytest.approx(205.0)
    own = others | {("ppo", "a1_flat_latent", 4096, latent.steps()): [420.0, 430.0]}
    assert scheduler.expected_s(latent, own) == pytest.approx(425.0)


def test_capacity_counts_large_runs_as_several():
    assert scheduler.weight(groups.Job("main", "4096x300", "x", "a1_flat", 0, 4096, max_iterations=300)) == 4
    assert scheduler.weight(groups.Job("main", "2M", "x", "a1_flat", 0, 512, env_steps=2e6)) == 1


def _run(label, seed, task_return, walks=True, group="main", budget="2M", success=None):
    evals = [{"iteration": 9, "task_return": task_return / 2, "walks": False},
             {"iteration": 19, "task_return": task_return, "walks": walks, "fall_share": 0.0 if walks else 0.5,
              "success_share": success, "env_steps": 20, "train_time_s": 1.0}]
    return {"task": label, "seed": seed, "group": group, "budget": budget, "iterations": 20,
            "steps_per_iteration": 1, "evals": evals, "curves": {}}


def _tables(runs):
    out = {}
    for r in runs:
        out.setdefault((r["group"], r["budget"]), {"meta": {}, "runs": []})["runs"].append(r)
    return out


def test_a_gym_systems_table_has_no_walk_column():
    """The legged tasks count the seeds that walk; a Gymnasium system is measured by its return."""
    main_table = _tables([_run("a1_flat", s, 500 + s) for s in range(2)])[("main", "2M")]
    gym_table = _tables([_run("halfcheetah", s, 900 + s, group="gym", budget="4096x30") for s in range(2)])
    assert summary.final_table(main_table).splitlines()[0].endswith("| walk |")
    assert "2 of 2" in summary.final_table(main_table)
    text = summary.final_table(gym_table[("gym", "4096x30")], walk=False)
    assert "walk" not in text and "of 2" not in text and "| halfcheetah | 2 |" in text
    header, rule = text.splitlines()[:2]
    assert header.count("|") == rule.count("|")


def test_a_smoke_report_says_nothing_walks():
    """A smoke grid's 10-step episodes all reach their time-out: "walks" would mean nothing there."""
    tables = _tables([_run("a1_flat", 0, 3.0)])
    assert "| walk |" in "\n".join(summary.render(tables, "header", None))
    text = "\n".join(summary.render(tables, "header", None, walks=False))
    assert "| walk |" not in text and "Walking:" not in text and "1 of 1" not in text
    assert f"env.episode_length={groups.SMOKE_EPISODE}" in groups.smoke([groups.Job("main", "2M", "x", "a1_flat", 0, 512,
                                                                                     env_steps=2e6)])[0].overrides


def test_falls_are_tabled_by_the_limit_crossed_where_runs_record_it():
    runs = [_run("a1x2_rod", s, 100, group="rod", budget="3M") for s in range(3)]  # s2: from before causes
    runs[0]["evals"][-1] |= {"fall_share": 0.5, "fall_causes": {"a_low": 0.1, "heights_apart": 0.4}}
    runs[1]["evals"][-1] |= {"fall_share": 0.3, "fall_causes": {"a_low": 0.3, "heights_apart": 0.0}}
    table = summary.fall_cause_table(_tables(runs)[("rod", "3M")])
    assert table.splitlines()[0] == "| row | seeds | falls % | a_low % | heights_apart % |"
    assert table.splitlines()[2] == "| a1x2_rod | 2 of 3 | 40.0 | 20.0 | 20.0 |"
    assert summary.fall_cause_table(_tables([_run("a1_flat", 0, 100)])[("main", "2M")]) is None  # not recorded


def test_final_table_uses_each_runs_last_evaluation():
    data = {"meta": {}, "runs": [_run("a", 0, 600), _run("a", 1, 800, walks=False)]}
    line = [r for r in summary.final_table(data).splitlines() if r.startswith("| a |")][0]
    assert "700.0 ± 141.4" in line and "1 of 2" in line  # the sample std (ddof 1) of 600 and 800


@pytest.fixture(scope="module")
def smoke_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    main(["--out", str(out), "--smoke", "--capacity", "2"])
    return out


def test_smoke_runs_main_end_to_end(smoke_out):
    results = sorted(p.relative_to(smoke_out / "runs").as_posix() for p in (smoke_out / "runs").rglob("*.json"))
    assert len(results) == 7 + 4 and "main/2M/bc_s0.json" in results
    bc = json.loads((smoke_out / "runs/main/2M/bc_s0.json").read_text())["runs"][0]
    assert bc["evals"] and bc["task_name"] == "a1_flat_style"
    text = (smoke_out / "report.md").read_text()
    assert "## main, 2M" in text and "## main, 4096x300" in text and "## Claims" in text
    assert "Smoke run" in text and "0 of 11 jobs left." in text
    assert (smoke_out / "img/main_2M.png").stat().st_size > 0
    with tarfile.open(smoke_out / "bundle.tar.gz") as tar:
        names = tar.getnames()
    assert "report.md" in names and "runs/main/2M/bc_s0.json" in names and "img/main_2M.png" in names


def test_smoke_rerun_needs_resume_and_resume_runs_nothing(smoke_out, capsys):
    with pytest.raises(LapWarpError, match="--resume"):
        main(["--out", str(smoke_out), "--smoke"])
    before = {p: p.stat().st_mtime for p in (smoke_out / "runs").rglob("*.json")}
    main(["--out", str(smoke_out), "--smoke", "--resume"])
    assert "0 of 11 jobs to run" in capsys.readouterr().out
    assert before == {p: p.stat().st_mtime for p in (smoke_out / "runs").rglob("*.json")}


def test_bad_arguments_fail_before_anything_is_written(tmp_path):
    out = tmp_path / "grid"
    with pytest.raises(LapWarpError, match="--time_limit"):
        main(["--out", str(out), "--time_limit", "0"])
    with pytest.raises(LapWarpError, match="main only"):
        main(["--out", str(out), "--smoke", "--only", "transfer"])
    assert not out.exists()


def test_a_usage_error_names_the_command_to_run(capsys):
    with pytest.raises(SystemExit):
        main(["--only", "nope"])
    assert capsys.readouterr().err.splitlines()[-1].startswith("python -m lap_warp.reproduce: error: argument --only")


def test_a_job_that_fails_is_reported_and_leaves_no_result(tmp_path, monkeypatch):
    monkeypatch.setattr(scheduler, "command", lambda job, out, device: [sys.executable, "-c", "raise SystemExit(3)"])
    job = _fake_job("bad", 1)
    lines = []
    run = scheduler.Scheduler(tmp_path, [job], capacity=1, device=None, time_limit_s=None, log=lines.append)
    run.run(poll_s=0.05)
    assert run.failed == [job] and not scheduler.result_path(tmp_path, job).exists()
    assert any("FAILED main/2M/bad_s0 (exit 3)" in s for s in lines)
    assert Path(tmp_path / "logs" / "main/2M/bad_s0.log").exists()


def test_adopt_takes_matching_runs_of_earlier_sweeps(tmp_path):
    """A run of the same task, seed, worlds, iterations and training overrides becomes the job's
    result (an evaluation-only override does not matter); any other is left alone."""
    jobs = groups.group_jobs("main", tmp_path)
    run = {"task": "a1_flat", "seed": 1, "num_envs": 512, "iterations": 163, "steps_per_iteration": 512 * 24,
           "curves": {}, "evals": [{"iteration": 162, "task_return": 640.0, "walks": True}]}
    sweeps = []
    for i, (meta_set, change) in enumerate(((["eval.at=[0.5, 1.0]"], {}), ([], {"iterations": 300}),
                                            (["rewards.task=1.0"], {"seed": 2}))):
        path = tmp_path / f"sweep_{i}.json"
        path.write_text(json.dumps({"meta": {"set": meta_set}, "runs": [run | change]}))
        sweeps.append(path)
    adopted = scheduler.adopt(tmp_path / "grid", jobs, sweeps)
    assert [j.key for j in adopted] == ["main/2M/a1_flat_s1"]
    (result,) = json.loads(scheduler.result_path(tmp_path / "grid", adopted[0]).read_text())["runs"]
    assert result["task"] == "a1_flat" and result["group"] == "main" and result["adopted_from"] == str(sweeps[0])
    assert scheduler.adopt(tmp_path / "grid", jobs, sweeps) == []  # a job with a result takes no other


def test_budgets_choose_jobs_and_an_unknown_one_is_refused(tmp_path):
    with pytest.raises(LapWarpError, match="budgets are 2M, 4096x300"):
        main(["--out", str(tmp_path / "g"), "--only", "main", "--budgets", "5M", "--report_only"])
    main(["--out", str(tmp_path / "g"), "--only", "main", "--budgets", "4096x300", "--report_only"])
    assert "12 of 12 jobs left" in (tmp_path / "g" / "report.md").read_text()


def test_a_cut_run_is_expected_to_need_only_its_rest(tmp_path):
    """A job with a checkpoint halfway is expected to take half its time; a running job counts with
    what is left of it, so the estimate does not drop to nothing while the last jobs run."""
    job = groups.Job("h1", "5M", "h1_walk", "h1_walk", 0, 512, env_steps=5e6)  # 407 iterations
    fresh = groups.Job("h1", "5M", "h1_walk", "h1_walk", 1, 512, env_steps=5e6)
    cut = tmp_path / "logs" / "h1" / "5M" / "h1_walk" / "h1_walk" / "2026-12-21_19-52-59_sweep_s0_n512"
    cut.mkdir(parents=True)
    for it in (100, 203):
        (cut / f"model_{it}.pt").write_bytes(b"")
    assert scheduler.done_share(job, tmp_path) == pytest.approx(204 / 407)
    assert scheduler.done_share(fresh, tmp_path) == 0.0
    run = scheduler.Scheduler(tmp_path, [job, fresh], capacity=2, device=None, time_limit_s=None, log=lambda s: None)
    whole = scheduler.expected_s(fresh, {})
    assert run.expected_job_s(fresh) == pytest.approx(whole)
    assert run.expected_job_s(job) == pytest.approx(whole * 203 / 407)
    now = time.monotonic()
    run.pending.remove(fresh)
    run.running[fresh] = (None, now - 100.0, None)  # started 100 s ago
    assert run.expected_left_s(now) == pytest.approx((whole * 203 / 407 + whole - 100.0) / 2)


def test_running_jobs_own_etas_replace_the_tables_guess(tmp_path):
    """On a device the table does not know (the CPU), the estimate follows the runs' own ETAs: a
    running job's time left is its newest run folder's last progress record, and a waiting job like it
    takes what it projects."""
    from lap_warp.learn.progress import PROGRESS_FILE, append_record, progress_record

    running, waiting = (groups.Job("gym", "4096x30", "ant", "ant", s, 4096, max_iterations=30) for s in (0, 1))
    assert scheduler.record_eta_s(tmp_path, running) is None  # no run folder yet
    runs = tmp_path / "logs/gym/4096x30/ant/ant"
    older, newer = runs / "2026-12-23_10-00-00_sweep_s0_n4096", runs / "2026-12-24_10-00-00_sweep_s0_n4096"
    for folder in (older, newer, runs / "2026-12-25_10-00-00_sweep_s1_n4096"):  # the last: another seed's
        folder.mkdir(parents=True)
    append_record(older, progress_record(29, 30, 1000.0, 1.0, 60.0))  # a cut piece's
    append_record(runs / "2026-12-25_10-00-00_sweep_s1_n4096", progress_record(0, 30, 1000.0, 5.0, 1.0))
    for it, eta in ((3, 37 * 60 + 25.0), (4, 86400 + 36 * 60 + 8.0)):
        append_record(newer, progress_record(it, 30, 1114.0, eta, 10.0))
    assert scheduler.record_eta_s(tmp_path, running) == 86400 + 36 * 60 + 8
    run = scheduler.Scheduler(tmp_path, [running, waiting], capacity=8, device=None, time_limit_s=None,
                              log=lambda s: None)
    guess = run.expected_job_s(waiting)
    now = time.monotonic()
    run.pending.remove(running)
    run.running[running] = (None, now - 600.0, None)  # started 10 min ago
    run.read_estimates(now)
    eta = 86400 + 36 * 60 + 8
    assert run.expected_job_s(waiting) == pytest.approx(600.0 + eta) and guess < 600.0 + eta
    assert run.expected_left_s(now) == pytest.approx((eta + 600.0 + eta) * 4 / 8)
    (newer / PROGRESS_FILE).unlink()  # the newest run has no record yet (the older one's is not its): the guess
    run.read_estimates(now)
    assert run.expected_job_s(waiting) == pytest.approx(guess)


def test_a_resumed_grid_expects_what_its_earlier_pieces_took_where_it_runs_now(tmp_path):
    """Wall times of jobs finished in earlier pieces seed the estimate, but only those made in one piece
    on the same kind of device, MPS and capacity: a GPU's minutes say nothing of a CPU's hour."""
    cpu = {"device": "cpu", "mps": False, "capacity": 8}
    ant = [groups.Job("gym", "4096x30", "ant", "ant", s, 4096, max_iterations=30) for s in range(4)]
    latent = groups.Job("gym", "4096x30", "ant_latent", "ant_latent", 0, 4096, max_iterations=30)
    for job, wall, extra in ((ant[0], 1800.0, {"ran_on": cpu}), (ant[1], 1700.0, {"ran_on": cpu}),
                             (ant[2], 60.0, {"ran_on": cpu | {"device": "cuda"}}),
                             (ant[3], 5.0, {"ran_on": cpu, "continued_at": 20})):
        scheduler.result_path(tmp_path, job).parent.mkdir(parents=True, exist_ok=True)
        scheduler.result_path(tmp_path, job).write_text(json.dumps({"runs": [{"wall_s": wall} | extra]}))
    fresh = scheduler.Scheduler(tmp_path, [latent], capacity=8, device="cpu", time_limit_s=None, log=lambda s: None)
    assert fresh.expected_job_s(latent) == pytest.approx(scheduler.expected_s(latent, {}))  # nothing said: the table
    run = scheduler.Scheduler(tmp_path, [latent], capacity=8, device="cpu", time_limit_s=None, log=lambda s: None,
                              ran_on=cpu, finished_jobs=ant)
    assert run.finished == {scheduler.job_kind(ant[0]): [1800.0, 1700.0]}
    assert run.expected_job_s(latent) == pytest.approx(1800.0)  # the slowest rate of another task, as many worlds
    elsewhere = scheduler.Scheduler(tmp_path, [latent], capacity=12, device="cpu", time_limit_s=None,
                                    log=lambda s: None, ran_on=cpu | {"capacity": 12}, finished_jobs=ant)
    assert elsewhere.finished == {}


def test_a_jobs_log_keeps_every_piece(tmp_path, monkeypatch):
    """A job run again (a cut run continued by --resume) appends to its log, under a dated line."""
    monkeypatch.setattr(scheduler, "command", lambda job, out, device: [sys.executable, "-c", "print('piece')"])
    monkeypatch.setattr(scheduler, "collect", lambda job, out, wall_s, ran_on=None: True)
    job = _fake_job("twice", 1)
    for _ in range(2):
        scheduler.Scheduler(tmp_path, [job], capacity=1, device=None, time_limit_s=None, log=lambda s: None).run(0.05)
    lines = (tmp_path / "logs" / "main/2M/twice_s0.log").read_text().splitlines()
    assert [line for line in lines if line == "piece"] == ["piece", "piece"]
    assert sum(line.startswith("[reproduce] start main/2M/twice_s0 at 20") for line in lines) == 2


def test_a_sensitivity_prior_is_used_only_if_fitted_on_the_demo_as_it_is(tmp_path):
    """A prior carried in from elsewhere is kept only if it was fitted on this A1 demo, at its latent size."""
    import torch

    from lap_warp.reproduce import _stale_prior

    path = tmp_path / "a1_latent2.pt"
    assert _stale_prior(path, 2) == "none yet"
    path.write_text("not a prior")
    assert _stale_prior(path, 2) == "the file there is not a prior"
    meta = torch.load(resolve_path("robots/a1/prior_decoder.pt"), map_location="cpu", weights_only=True)
    torch.save(meta | {"latent_dim": 2}, path)
    assert _stale_prior(path, 2) == ""  # the committed prior's demo is the A1 demo
    assert "another demo or latent size" in _stale_prior(path, 4)
    torch.save(meta | {"latent_dim": 2, "demo_sha256": "0" * 64}, path)
    assert "another demo or latent size" in _stale_prior(path, 2)


def test_crowded_groups_get_a_figure_per_system_target_or_setting():
    """16 transfer rows on one panel repeat colours: each target gets its four methods' figure."""
    labels = {"transfer": ["a1_flat_x2", "a1_flat_x2_style", "a1_flat_x2_latent", "a1_flat_x2_latent_style",
                           "a1_anydir_latent"],
              "sensitivity": ["w=0", "w=0.3", "latent=1"],
              "gym": ["halfcheetah", "halfcheetah_latent_style", "ant_latent"],
              "main": ["a1_flat", "a1_flat_latent"]}
    sets = {group: {name: [r["task"] for r in runs]
                    for name, runs in summary._figure_sets(group, [{"task": t} for t in names]).items()}
            for group, names in labels.items()}
    assert sets["transfer"] == {"a1_flat_x2": labels["transfer"][:4], "a1_anydir": ["a1_anydir_latent"]}
    assert sets["sensitivity"] == {"w": ["w=0", "w=0.3"], "latent": ["latent=1"]}
    assert sets["gym"] == {"halfcheetah": ["halfcheetah", "halfcheetah_latent_style"], "ant": ["ant_latent"]}
    assert sets["main"] == {"": ["a1_flat", "a1_flat_latent"]}


def test_a_job_asks_ray_for_its_share_of_a_card_at_any_world_count(tmp_path):
    """Through Ray, a job asks for its world units over the card's capacity of one GPU (12 small runs a card,
    the packing measured), whatever its worlds: 16, 64 and 512 alike, 4096 as 4, more than a card as one."""
    def share(num_envs, capacity=12, learner="ppo"):
        job = groups.Job("g", "b", "x", "a1_flat", 0, num_envs, max_iterations=10, learner=learner)
        return scheduler.grid_job(job, tmp_path, None, capacity, on_gpu=True)

    assert [share(n).gpu_share for n in (16, 64, 512, 1024)] == [pytest.approx(1 / 12)] * 4
    assert share(4096).gpu_share == pytest.approx(4 / 12) and share(4096, capacity=8).gpu_share == 0.5
    assert share(65536).gpu_share == 1.0 and share(512, learner="bc").gpu_share == pytest.approx(1 / 12)
    assert share(4096).num_cpus == 1.0
    cpu = scheduler.grid_job(groups.Job("g", "b", "x", "a1_flat", 0, 4096, max_iterations=10), tmp_path, "cpu", 2,
                             on_gpu=False)
    assert cpu.gpu_share == 0.0 and cpu.num_cpus == 2.0


def test_a_ray_jobs_globs_find_the_run_folder_its_sweep_makes(tmp_path):
    """The progress file and the files that travel with a job are found where its sweep's run writes them."""
    job = groups.Job("sensitivity", "2M", "w=0.5", "a1_flat_latent", 2, 512, env_steps=2e6,
                     overrides=("actions.full_action_weight=0.5",))
    spec = scheduler.grid_job(job, tmp_path, None, 12, on_gpu=True)
    argv = spec.argv
    log_root = Path(argv[argv.index("--log_root") + 1])
    run_dir = log_root / job.task / "2026-12-24_01-02-03_sweep_s2_n512"
    run_dir.mkdir(parents=True)
    (run_dir / "progress.jsonl").write_text("{}\n")
    (log_root / job.task / "2026-12-24_01-02-03_sweep_s1_n512").mkdir()  # another seed's
    assert [p.parent for p in tmp_path.glob(spec.progress)] == [run_dir]
    assert [p for pattern in spec.files for p in tmp_path.glob(pattern)] == [run_dir]  # work/ has no file yet
    assert spec.log == f"logs/{job.key}.log" and argv[:2] == ("-m", "lap_warp.tools.sweep")


def test_a_ray_job_is_expected_to_take_what_the_local_scheduler_expects(tmp_path):
    """Near a time limit Ray starts a job only if it is expected to end in time: its expected time is the
    local scheduler's (the table's here, with nothing finished), and only the rest of a cut run's."""
    from lap_warp.reproduce import _ray_grid

    job = groups.Job("main", "2M", "a1_flat", "a1_flat", 0, 512, env_steps=2e6)
    args = argparse.Namespace(time_limit=None)
    ran_on = {"device": "cuda", "mps": False, "capacity": 12}
    whole = scheduler.expected_s(job, {})
    spec, = _ray_grid(args, tmp_path, [job], [job], 12, None, True, False, False, ran_on).jobs
    assert spec.expected_s == pytest.approx(whole) and spec.expected_s > 0
    cut = tmp_path / "logs" / "main" / "2M" / "a1_flat" / "a1_flat" / "2026-12-24_01-02-03_sweep_s0_n512"
    cut.mkdir(parents=True)
    half = scheduler.job_iterations(job) // 2
    (cut / f"model_{half - 1}.pt").write_bytes(b"")
    spec, = _ray_grid(args, tmp_path, [job], [job], 12, None, True, False, False, ran_on).jobs
    assert spec.expected_s == pytest.approx(whole * (1 - half / scheduler.job_iterations(job)))


def test_an_address_needs_the_ray_backend_and_a_cluster_no_private_daemon(tmp_path):
    out = tmp_path / "grid"
    with pytest.raises(LapWarpError, match="pass --backend ray"):
        main(["--out", str(out), "--address", "auto"])
    with pytest.raises(LapWarpError, match="on each node"):
        main(["--out", str(out), "--backend", "ray", "--address", "auto", "--mps", "on"])
    assert not out.exists()


def test_the_untangling_groups_hold_all_but_one_factor():
    """seeds: the paper grid's settings with more seeds; worlds: PPO and latent at 2M on 16, 64 and
    4096 worlds, today's settings; optimiser: the same at the paper preset's 16 worlds. Each job's
    iterations follow its own rollout (the preset's 256 steps), and the claims find every row they read."""
    from lap_warp.reproduce import claims

    by = {name: groups.group_jobs(name, Path("/tmp")) for name in groups.UNTANGLING}
    seeds = {(j.budget, j.task): [] for j in by["seeds"]}
    for j in by["seeds"]:
        seeds[(j.budget, j.task)].append(j)
    for (budget, task), jobs in seeds.items():
        want = {"2M": (512, 2e6, 10), "4096x300": (4096, None, 5), "5M": (512, 5e6, 5), "3M": (512, 3e6, 5)}[budget]
        assert {(j.num_envs, j.env_steps) for j in jobs} == {want[:2]} and sorted(j.seed for j in jobs) == \
            list(range(want[2])), (budget, task)
        assert all(j.overrides in ((), (groups.EVAL_AT_50,)) for j in jobs)  # training as the paper grid's
    assert {t for b, t in seeds if b == "5M"} == {"h1_walk" + s for s in groups.METHOD_SUFFIXES}
    assert {t for b, t in seeds if b == "3M"} == {"a1x2_rod" + s for s in groups.METHOD_SUFFIXES}
    assert all((j.task in groups.C2_TASKS, j.num_envs, j.env_steps, j.overrides) == (True, 16, 2e6, (groups.PAPER_PRESET,))
               for j in by["optimiser"]) and len({j.task for j in by["optimiser"]}) == 2
    for j in {j.task: j for j in by["optimiser"]}.values():
        assert scheduler.job_iterations(j) == math.ceil(2e6 / (16 * 256))  # the preset's rollout, 4,096
        cmd = scheduler.command(j, Path("/tmp/out"), None)
        assert cmd[cmd.index("--num_envs") + 1] == "16" and cmd[cmd.index("--set") + 1] == "runner.preset=paper"
    assert {(j.task, j.num_envs) for j in by["worlds"]} == {(t, n) for t in groups.C2_TASKS for n in (16, 64, 4096)}
    assert all(j.overrides == () and j.env_steps == 2e6 for j in by["worlds"])
    for j in {(j.task, j.num_envs): j for j in by["worlds"]}.values():  # one job of each kind: make_cfg is slow
        assert scheduler.job_iterations(j) == math.ceil(2e6 / (j.num_envs * 24))
        assert scheduler.expected_s(j, {}) == pytest.approx(2 * scheduler.SECONDS_PER_MILLION[j.num_envs])
    labels = {(j.group, j.budget, j.label) for name in groups.UNTANGLING for j in by[name]}
    for group, budget, latent, ppo in claims.C2_SOURCES.values():
        assert {(group, budget, latent), (group, budget, ppo)} <= labels


def test_a_finished_jobs_summary_records_the_commit_that_trained_it(tmp_path):
    """Each run of a group keeps its code version in the compact summary (a continued run, each
    piece's): what lets the claims refuse to pool two versions."""
    jobs = groups.group_jobs("optimiser", tmp_path)[:2]
    for job, commit in zip(jobs, ("abc1234", "abc1234 + def5678")):
        work = tmp_path / "work" / f"{job.key}.json"
        work.parent.mkdir(parents=True, exist_ok=True)
        run = {"task": job.task, "seed": job.seed, "num_envs": 16, "iterations": 489, "steps_per_iteration": 4096,
               "commit": commit, "evals": [{"iteration": 488, "task_return": 100.0}]}
        work.write_text(json.dumps({"meta": {"num_envs": 16, "set": list(job.overrides)}, "runs": [run]}))
        scheduler.collect(job, tmp_path, 1.0)
    records = summary.compact(tmp_path, jobs)["runs"]
    assert [r["commit"] for r in records] == ["abc1234", "abc1234 + def5678"]
    assert [r["group"] for r in records] == ["optimiser", "optimiser"]

"""The tools refuse an output path they could not write before any work, in one line."""

import pytest

from lap_warp.cli_args import run_main


def _front_ends(out):
    from lap_warp.tools import bench, gait_diagram, report, standing_torques, sweep

    return {
        "bench": lambda: bench.main(["--task", "a1_flat", "--device", "cpu", "--num_envs", "2", "--json", str(out)]),
        "sweep": lambda: sweep.main(["--tasks", "a1_flat", "--num_envs", "2", "--max_iterations", "1",
                                     "--device", "cpu", "--out", str(out)]),
        "standing_torques": lambda: standing_torques.main(["--task", "a1_flat", "--kp", "1", "--kd", "1",
                                                           "--out", str(out)]),
        "gait_diagram": lambda: gait_diagram.main(["missing.npz", "--out", str(out.with_suffix(".png"))]),
        "report": lambda: report.main(["missing.json", "--plot", str(out.with_suffix(".png"))]),
    }


@pytest.mark.parametrize("tool", ["bench", "sweep", "standing_torques", "gait_diagram", "report"])
@pytest.mark.parametrize("where", ["under_a_file", "a_folder"])
def test_an_output_path_that_cannot_be_written_is_refused_first(tmp_path, capsys, tool, where):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file where a folder would be")
    if where == "under_a_file":
        out, expected = blocker / "out.json", "is a file, not a folder"
    else:
        out, expected = tmp_path / "results.json", "a folder, not a file"
        out.mkdir()
        out.with_suffix(".png").mkdir()
    with pytest.raises(SystemExit) as e:
        run_main(_front_ends(out)[tool])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expected in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["notes.txt"] + ([] if where == "under_a_file" else ["results.json", "results.png"]))

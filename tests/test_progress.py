"""A run's progress records (lap_warp.learn.progress): what a grid's scheduler reads of a running job."""

from lap_warp.learn.progress import PROGRESS_FILE, append_record, last_record, progress_record


def test_the_last_whole_record_is_read_and_a_cut_line_skipped(tmp_path):
    assert last_record(tmp_path) is None  # no file yet
    for it in range(3):
        append_record(tmp_path, progress_record(it, 10, 100.0, 7.0 - it, 1.5 * it))
    assert last_record(tmp_path)["iteration"] == 2
    with open(tmp_path / PROGRESS_FILE, "a") as f:
        f.write('{"iteration": 3, "itera')  # killed mid-write
    record = last_record(tmp_path / PROGRESS_FILE)
    assert (record["iteration"], record["iterations"], record["eta_s"]) == (2, 10, 5.0)

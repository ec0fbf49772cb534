"""The tasks' MDP page is what the registered configs give (regenerate it with
``python -m lap_warp.tools.task_pages --out docs/task-mdps.md --overwrite``)."""

from pathlib import Path

from lap_warp.tools import task_pages

PAGE = Path(__file__).resolve().parent.parent / "docs" / "task-mdps.md"


def test_the_page_is_the_configs():
    assert PAGE.read_text() == task_pages.page()


def test_a_changed_parameter_shows_on_the_page(monkeypatch):
    import tasks.a1_flat as a1_flat

    original = a1_flat.a1_flat_cfg

    def sharper(**kwargs):
        cfg = original(**kwargs)
        cfg.rewards["task"].params["sharpness"] = 7.5
        return cfg

    monkeypatch.setattr(a1_flat, "a1_flat_cfg", sharper)
    section = "\n".join(task_pages.task_section("a1_flat"))
    assert "| task | `planar_velocity_tracking` | 1 | sharpness=7.5 | - |" in section

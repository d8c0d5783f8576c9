"""Which stages' items the parallel runner schedules one by one."""

from __future__ import annotations

from pathlib import Path

import yaml

from prefpipe.repro.plan import _item_stage_names

ROOT = Path(__file__).resolve().parents[2]


def test_matrix_and_foreach_stages_are_scheduled_plain_ones_are_not(tmp_path: Path) -> None:
    spec = {
        "stages": {
            "fit": {"matrix": {"task": ["a", "b"]}, "cmd": "fit ${item.task}"},
            "clips": {"foreach": ["a", "b"], "do": {"cmd": "clips ${item}"}},
            "report": {"cmd": "report"},
        }
    }
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump(spec))
    assert _item_stage_names(tmp_path) == {"fit", "clips"}


def test_only_the_report_is_left_to_the_closing_dvc_repro() -> None:
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    assert set(spec["stages"]) - _item_stage_names(ROOT) == {"report"}

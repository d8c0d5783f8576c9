"""Wall time of every stage item of the last `dvc repro`, from the stages' own metrics files.

python benchmarks/stage_times.py [--metrics reports/metrics]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--metrics", type=Path, default=Path("reports/metrics"))
    args = ap.parse_args()
    order = [
        "train_baseline",
        "sample_rollouts",
        "make_queries",
        "label",
        "fit_reward",
        "sweep",
        "evaluate",
        "report",
    ]
    per_stage: dict[str, float] = defaultdict(float)
    rows = []
    for path in sorted(args.metrics.rglob("*.json")):
        rel = path.relative_to(args.metrics)
        stage = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        seconds = json.loads(path.read_text()).get("wall_seconds")
        if seconds is None:
            continue
        item = str(rel.with_suffix("")).removeprefix(f"{stage}/") if len(rel.parts) > 1 else ""
        rows.append((order.index(stage) if stage in order else 99, stage, item, seconds))
        per_stage[stage] += seconds
    if not rows:
        raise SystemExit(f"no stage metrics under {args.metrics}; run dvc repro first")
    print(f"{'stage':<16} {'item':<22} {'seconds':>9}")
    for _, stage, item, seconds in sorted(rows):
        print(f"{stage:<16} {item:<22} {seconds:9.1f}")
    print("-" * 49)
    for stage in sorted(per_stage, key=lambda s: order.index(s) if s in order else 99):
        print(f"{stage:<16} {'(all items)':<22} {per_stage[stage]:9.1f}")
    print(f"{'total':<16} {'':<22} {sum(per_stage.values()):9.1f}")


if __name__ == "__main__":
    main()

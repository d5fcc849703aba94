"""New ``ite`` rows of benchmarks/adaptation.py merged with the ``bayes`` rows of saved results.

    python benchmarks/adaptation_merge.py SAVED.json NEW.json OUT.json "NOTE"
    python benchmarks/adaptation.py --report OUT.json --figure FIGURE.png

``NEW.json`` is a run with ``--only ite`` at the saved run's sizes (its results may come from
several runs, one list). ``bayes`` and ``bayes+prior`` do not depend on ``ite``, so their rows are
the saved ones. A world's ceiling is the best gait known there: the saved ceiling where it came
from the long runs or the map; where it was a saved benchmark run's pick (an ``ite`` pick among
them, which the new rows replace), the best of the new long runs and the kept ``bayes`` rows;
then raised by the new ``ite`` rows, and by the map's best gait there (``--report`` does that).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RUN_PICK = "a benchmark run (beat the long runs)"


def merged(saved: dict, new: dict) -> list[dict]:
    new_by_world = {r["world"]: r for r in new["results"]}
    results = []
    for old in saved["results"]:
        fresh = new_by_world.get(old["world"])
        if fresh is None:
            raise SystemExit(f"{old['world']}: no new result; run its ite rows first")
        kept = {m: v for m, v in old["judged"].items() if not m.startswith("ite")}
        ite = {m: v for m, v in fresh["judged"].items() if m.startswith("ite")}
        ceiling, origin = old["ceiling"], old["ceiling_from"]
        if origin == RUN_PICK:
            ceiling, origin = fresh["ceiling"], fresh["ceiling_from"]
            if _best(kept) > ceiling:
                ceiling, origin = _best(kept), RUN_PICK
        if _best(ite) > ceiling:
            ceiling, origin = _best(ite), RUN_PICK
        results.append({**old, "judged": {**ite, **kept}, "ceiling": ceiling, "ceiling_from": origin,
                        "map_holds": fresh["map_holds"]})
    return results


def _best(judged: dict) -> float:
    return max((v for per_k in judged.values() for values in per_k.values() for v in values), default=float("-inf"))


def main() -> None:
    if len(sys.argv) != 5:
        raise SystemExit(__doc__.splitlines()[2].strip())
    saved_path, new_path, out_path, note = sys.argv[1:]
    saved, new = json.loads(Path(saved_path).read_text()), json.loads(Path(new_path).read_text())
    out = {"sizes": saved["sizes"], "results": merged(saved, new), "seconds_ite": new.get("seconds"), "note": note}
    Path(out_path).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

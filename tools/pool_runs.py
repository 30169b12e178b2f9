#!/usr/bin/python3
"""Pools the rows of several r4d-reproduce runs (e.g. one table on several drive seeds).

    /usr/bin/python3 tools/pool_runs.py --table temporal OUT_SEED_A OUT_SEED_B ...

Each OUT is a directory with the results.json the run wrote (docs/data.md, "Metrics files"), or
such a file itself.
Rows are matched by name. A pooled row's metrics are those of the union of the runs' targets:
the means (shares, Abs Rel, Sq Rel) weighted by each run's target count, the RMSEs as the root
of the weighted mean square; so they are exact, not an average of averages (runs on the same
targets, e.g. one table with several training seeds, pool to the plain mean). Beside the pooled
Abs Rel and < 10 % (in %, as the shares) it prints each run's and their standard deviation, so the
spread from one set of drives, or one seed, to the next is visible.
Standard library only.
"""
import argparse
import json
import math
import pathlib
import statistics
import sys


def pool(rows):
    n = sum(r["count"] for r in rows)
    mean = lambda k: sum(r["count"] * r[k] for r in rows) / n
    root = lambda k: math.sqrt(sum(r["count"] * r[k] ** 2 for r in rows) / n)
    return {"count": n, "lt5": mean("lt5"), "lt10": mean("lt10"), "lt15": mean("lt15"),
            "abs_rel": mean("abs_rel"), "sq_rel": mean("sq_rel"), "rmse": root("rmse"), "rmse_log": root("rmse_log")}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--table", required=True, help="the results.json table key, e.g. temporal")
    p.add_argument("runs", nargs="+", type=pathlib.Path, help="directories holding results.json, or the files")
    a = p.parse_args()
    tables = []
    for run in a.runs:
        path = run if run.is_file() else run / "results.json"
        try:
            tables.append(json.loads(path.read_text())["tables"][a.table])
        except (OSError, ValueError, KeyError) as e:
            sys.exit(f"pool_runs: {path}: no table '{a.table}' ({e})")
    names = [r["name"] for r in tables[0]]
    for run, t in zip(a.runs, tables):
        if [r["name"] for r in t] != names:
            sys.exit(f"pool_runs: {run}: its '{a.table}' rows differ from {a.runs[0]}'s")
    runs = " / ".join(str(r) for r in a.runs)
    print(f"| method | targets | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log "
          f"| Abs Rel per run ({runs}); sd | < 10 % per run; sd |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for i, name in enumerate(names):
        rows = [t[i] for t in tables]
        m = pool(rows)
        def each(key):
            values = [100 * r[key] for r in rows]
            text = " / ".join(f"{v:.2f}" for v in values)
            return text + (f"; {statistics.stdev(values):.2f}" if len(values) > 1 else "")
        print(f"| {name} | {m['count']} | {100 * m['lt5']:.1f} | {100 * m['lt10']:.1f} | {100 * m['lt15']:.1f} "
              f"| {100 * m['abs_rel']:.2f} | {m['sq_rel']:.2f} | {m['rmse']:.2f} | {m['rmse_log']:.3f} "
              f"| {each('abs_rel')} | {each('lt10')} |")


if __name__ == "__main__":
    main()

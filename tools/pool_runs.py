#!/usr/bin/python3
"""Pools the rows of several r4d-reproduce runs (e.g. one table on several drive seeds).

    /usr/bin/python3 tools/pool_runs.py --table temporal OUT_SEED_A OUT_SEED_B ...

Each OUT is a directory with the results.json the run wrote (docs/data.md, "Metrics files").
Rows are matched by name. A pooled row's metrics are those of the union of the runs' targets:
the means (shares, Abs Rel, Sq Rel) weighted by each run's target count, the RMSEs as the root
of the weighted mean square; so they are exact, not an average of averages. Beside the pooled
Abs Rel (in %, as the shares) it prints each run's, so the spread from one set of drives to the next is visible.
Standard library only.
"""
import argparse
import json
import math
import pathlib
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
    p.add_argument("runs", nargs="+", type=pathlib.Path, help="directories holding results.json")
    a = p.parse_args()
    tables = []
    for run in a.runs:
        path = run / "results.json"
        try:
            tables.append(json.loads(path.read_text())["tables"][a.table])
        except (OSError, ValueError, KeyError) as e:
            sys.exit(f"pool_runs: {path}: no table '{a.table}' ({e})")
    names = [r["name"] for r in tables[0]]
    for run, t in zip(a.runs, tables):
        if [r["name"] for r in t] != names:
            sys.exit(f"pool_runs: {run}: its '{a.table}' rows differ from {a.runs[0]}'s")
    runs = " / ".join(r.name for r in a.runs)
    print(f"| method | targets | <5% | <10% | <15% | Abs Rel | Sq Rel | RMSE | RMSE log | Abs Rel per run: {runs} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, name in enumerate(names):
        rows = [t[i] for t in tables]
        m = pool(rows)
        each = " / ".join(f"{100 * r['abs_rel']:.1f}" for r in rows)
        print(f"| {name} | {m['count']} | {100 * m['lt5']:.1f} | {100 * m['lt10']:.1f} | {100 * m['lt15']:.1f} "
              f"| {100 * m['abs_rel']:.2f} | {m['sq_rel']:.2f} | {m['rmse']:.2f} | {m['rmse_log']:.3f} | {each} |")


if __name__ == "__main__":
    main()

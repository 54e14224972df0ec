"""A run folder that `--resume` can be pointed at: one `failed` row and the config's meaning in
meta.json, as a sweep leaves them."""

import json

from bench.store.schema import RESULTS
from bench.store.table import write_table


def one_row_run(out, cfg, *, solver, fixture, grid):
    out.mkdir()
    row = {c: "" for c in RESULTS.columns} | {
        "solver": solver, "fixture": fixture, "kappa": "1.0", "grid": str(grid), "status": "failed",
        "message": "a row, so the folder holds results"}
    row["key"] = RESULTS.key(row)
    write_table(out / "results.csv", RESULTS, [row])
    (out / "meta.json").write_text(json.dumps({"config_meaning": cfg.meaning()}))
    return out

"""The results store of a campaign: ``DIR/results.sqlite`` (stdlib sqlite3, WAL).

Why SQLite and not Parquet: rows arrive one at a time, and each must be
durable before it is counted. SQLite commits one row per transaction,
atomically (a killed process leaves every committed row and no half row),
enforces the unique ``run_id`` that makes a resume never duplicate a run
(``PRIMARY KEY``), and needs no dependency. Parquet files are immutable: a row
per file (thousands of files) or rewriting the file per row, with no
uniqueness constraint and no atomic append. ``results.csv`` is the flat
export for pandas / spreadsheets.

Tables: ``meta(key, value)`` holds the spec (canonical JSON) and its hash;
``runs`` one row per finished run: ``run_id`` (unique), ``idx`` (order in the
spec), ``controller``, ``params`` (JSON of the axis values), ``status`` ("ok" or
"error"), ``error`` (message), ``metrics`` (JSON of the compared columns),
``wall_time_s`` and ``worker`` (not compared).
"""

from __future__ import annotations

import csv
import io
import json
import os
import sqlite3
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from twistwalk.campaign.errors import CampaignError, SpecMismatchError
from twistwalk.campaign.robots import backend
from twistwalk.campaign.runner import METRIC_COLUMNS
from twistwalk.campaign.spec import CampaignSpec, canonical_json
from twistwalk.robots.registry import DEFAULT_ROBOT

__all__ = ["CSV_NAME", "STORE_NAME", "ResultStore", "csv_columns", "metric_columns", "peek_store"]

STORE_NAME = "results.sqlite"
CSV_NAME = "results.csv"
_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY NOT NULL,
    idx INTEGER NOT NULL,
    controller TEXT NOT NULL,
    params TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'error')),
    error TEXT,
    metrics TEXT NOT NULL,
    wall_time_s REAL,
    worker TEXT,
    finished_utc TEXT NOT NULL
);
"""


def metric_columns(robot: str = DEFAULT_ROBOT) -> tuple[str, ...]:
    """Return the compared columns of a row of ``robot`` (biped7: :data:`METRIC_COLUMNS`)."""
    return METRIC_COLUMNS if robot == DEFAULT_ROBOT else tuple(backend(robot).metric_columns())


def csv_columns(axis_names: tuple[str, ...], robot: str = DEFAULT_ROBOT) -> list[str]:
    """Columns of ``results.csv``: id, controller, axes, status, metrics, wall time."""
    return ["run_id", "index", "controller", *axis_names, "status", "error",
            *metric_columns(robot), "wall_time_s"]  # fmt: skip


def peek_store(out_dir: str | Path) -> tuple[str | None, set[str]]:
    """Return ``(spec hash, stored run ids)`` of DIR's store; creates nothing.

    ``(None, set())`` when DIR holds no store.
    """
    if not (Path(out_dir) / STORE_NAME).is_file():
        return None, set()
    store = ResultStore(out_dir)
    try:
        return store.stored_hash(), store.done_ids()
    finally:
        store.close()


class ResultStore:
    """The SQLite store of one campaign directory.

    Parameters
    ----------
    out_dir : str or Path
        The campaign directory (created if missing).
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise CampaignError(f"--out {str(self.dir)!r} exists and is not a directory")
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / STORE_NAME
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            msg = f"{str(self.path)!r} is not a usable campaign store: {exc}"
            raise CampaignError(msg) from None

    # ------------------------------------------------------------------ spec
    def stored_spec(self) -> dict[str, Any] | None:
        """Return the spec stored in the directory (TOML-shaped dict) or ``None``."""
        row = self.db.execute("SELECT value FROM meta WHERE key = 'spec'").fetchone()
        return None if row is None else json.loads(row[0])

    def stored_hash(self) -> str | None:
        """Return the stored spec's hash or ``None``."""
        row = self.db.execute("SELECT value FROM meta WHERE key = 'spec_hash'").fetchone()
        return None if row is None else row[0]

    def bind_spec(self, spec: CampaignSpec) -> None:
        """Store ``spec`` in a new store, or check it equals the stored one.

        Raises
        ------
        SpecMismatchError
            If the directory holds another spec.
        """
        old = self.stored_hash()
        if old is None:
            with self.db:
                self.db.execute(
                    "INSERT INTO meta VALUES ('spec', ?)", (canonical_json(spec.to_dict()),)
                )
                self.db.execute("INSERT INTO meta VALUES ('spec_hash', ?)", (spec.spec_hash,))
            return
        if old != spec.spec_hash:
            stored = self.stored_spec() or {}
            raise SpecMismatchError(
                f"{str(self.dir)!r} holds campaign {stored.get('name')!r} with spec hash {old}, "
                f"not the given spec {spec.name!r} (hash {spec.spec_hash}); use the same spec "
                "to resume, another --out, or --new to start over (the old store is kept as "
                f"{STORE_NAME}.{old})"
            )

    def archive(self) -> Path | None:
        """Move the store aside (``results.sqlite.<hash>``) and open a new empty one."""
        old = self.stored_hash()
        self.close()
        if old is None:
            target = None
        else:
            target = self.path.with_name(f"{STORE_NAME}.{old}")
            for suffix in ("-wal", "-shm"):
                side = Path(str(self.path) + suffix)
                if side.exists():
                    side.unlink()
            os.replace(self.path, target)
        self.__init__(self.dir)
        return target

    # ------------------------------------------------------------------ rows
    def done_ids(self) -> set[str]:
        """Run ids already stored (finished, ok or error)."""
        return {r[0] for r in self.db.execute("SELECT run_id FROM runs")}

    def add(self, row: dict[str, Any]) -> bool:
        """Commit one row (one transaction); return False if its run id was stored already."""
        return self.add_many([row])[0]

    def add_many(self, rows: list[dict[str, Any]]) -> list[bool]:
        """Commit rows in one transaction (all or none); per row, False if stored already."""
        finished = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
        added = []
        with self.db:
            for row in rows:
                values = (
                    row["run_id"], int(row["index"]), row["controller"],
                    canonical_json(row["params"]), row["status"], row.get("error"),
                    json.dumps(row.get("metrics", {}), sort_keys=True), row.get("wall_time_s"),
                    row.get("worker"), finished,
                )  # fmt: skip
                cur = self.db.execute(
                    "INSERT OR IGNORE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", values
                )
                added.append(cur.rowcount == 1)
        return added

    def count(self) -> int:
        """Return the number of stored rows."""
        return int(self.db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row, in spec order, with ``params`` and ``metrics`` decoded."""
        cur = self.db.execute(
            "SELECT run_id, idx, controller, params, status, error, metrics, wall_time_s, "
            "worker, finished_utc FROM runs ORDER BY idx"
        )
        out = []
        for rid, idx, ctl, params, status, err, metrics, wall, worker, fin in cur:
            out.append({"run_id": rid, "index": idx, "controller": ctl,
                        "params": json.loads(params), "status": status, "error": err,
                        "metrics": json.loads(metrics), "wall_time_s": wall, "worker": worker,
                        "finished_utc": fin})  # fmt: skip
        return out

    def write_csv(self, axis_names: tuple[str, ...]) -> Path:
        """Write ``DIR/results.csv`` (atomically) from the stored rows; return its path."""
        robot = (self.stored_spec() or {}).get("robot", DEFAULT_ROBOT)
        cols, metrics = csv_columns(axis_names, robot), metric_columns(robot)
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
        writer.writeheader()
        for r in self.rows():
            flat = {"run_id": r["run_id"], "index": r["index"], "controller": r["controller"],
                    "status": r["status"], "error": r["error"] or "",
                    "wall_time_s": r["wall_time_s"]}  # fmt: skip
            flat.update({a: r["params"].get(a) for a in axis_names})
            flat.update({m: r["metrics"].get(m) for m in metrics})
            writer.writerow({k: ("" if v is None else v) for k, v in flat.items()})
        target = self.dir / CSV_NAME
        fd, tmp = tempfile.mkstemp(prefix=".results.", suffix=".csv", dir=self.dir)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(buf.getvalue())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the table is an ordinary output
        os.replace(tmp, target)
        return target

    def close(self) -> None:
        """Close the database connection."""
        self.db.close()

"""Results of a run: OUT/results.h5, written in chunks while the run goes on.

Layout (h5py):

* ``/time``: float64 [s], one row per recorded output time;
* ``/channels/<component>.<variable>``: float64, same length, attribute ``unit`` (FMI unit
  string; "" for Boolean channels, stored as 0/1, attribute ``type`` = "Boolean");
* ``/system_file``: the text of the system file the run used;
* root attributes: ``format``, ``status`` ("running" while the run goes on, then "completed",
  "failed" or "interrupted"), ``message``, ``rows``, ``created``, ``finished``, ``channel_order``
  (JSON list), ``metadata`` (JSON: package versions, all parameters of every FMU, master
  settings, ...), and ``versions`` (JSON).

Rows are buffered ``chunk_rows`` at a time, appended to resizable chunked datasets and flushed,
so memory stays bounded whatever the run length; an interrupted or failed run keeps everything
appended before it stopped.
"""
from __future__ import annotations

import csv
import datetime as _dt
import json
from pathlib import Path
from typing import Sequence

import numpy as np

RESULTS_FILE = "results.h5"
FORMAT = "frb-cosim results 1"
STATUSES = ("completed", "failed", "interrupted")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def results_path(path_or_dir) -> Path:
    p = Path(path_or_dir)
    if p.is_dir():
        p = p / RESULTS_FILE
    if not p.is_file():
        raise FileNotFoundError(f"no results file at {p}")
    return p


class ResultWriter:
    """Stream rows (time + channel values) into OUT/results.h5."""

    def __init__(self, out_dir, channels: Sequence[tuple], metadata: dict, system_text: str = "",
                 chunk_rows: int = 4096):
        import h5py

        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.out_dir / RESULTS_FILE
        names = [c[0] for c in channels]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicate channel names: {', '.join(dup)}")
        for n in names:
            if "/" in n or n == "time" or not n:
                raise ValueError(f"channel name {n!r} is not allowed")
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")
        self.names = names
        self.n = len(names)
        self.chunk_rows = int(chunk_rows)
        self._buf = np.empty((self.chunk_rows, self.n + 1))
        self._k = 0
        self.rows = 0
        self.closed = False
        self.status = "running"
        # no HDF5 chunk cache: rows are written a whole chunk at a time, and with the default
        # cache the library kept every written chunk in memory (RSS grew with the run length)
        f = h5py.File(self.path, "w", rdcc_nbytes=0)
        self._f = f
        f.attrs["format"] = FORMAT
        f.attrs["status"] = "running"
        f.attrs["message"] = ""
        f.attrs["created"] = _now()
        f.attrs["channel_order"] = json.dumps(names)
        f.attrs["metadata"] = json.dumps(metadata, default=str)
        f.attrs["versions"] = json.dumps(metadata.get("versions", {}), default=str)
        f.attrs["rows"] = 0
        f.create_dataset("system_file", data=system_text, dtype=h5py.string_dtype())
        kw = dict(shape=(0,), maxshape=(None,), dtype="f8", chunks=(self.chunk_rows,))
        self._time = f.create_dataset("time", **kw)
        self._time.attrs["unit"] = "s"
        g = f.create_group("channels")
        self._ds = []
        for c in channels:
            name, unit = c[0], c[1]
            ds = g.create_dataset(name, **kw)
            ds.attrs["unit"] = unit or ""
            ds.attrs["type"] = c[2] if len(c) > 2 else "Real"
            self._ds.append(ds)
        f.flush()

    # --------------------------------------------------------------------------------------
    def append(self, time: float, values: np.ndarray) -> None:
        """One row; ``values`` in channel order."""
        row = self._buf[self._k]
        row[0] = time
        row[1:] = values
        self._k += 1
        if self._k == self.chunk_rows:
            self.flush()

    def flush(self) -> None:
        k = self._k
        if k and not self.closed:
            n0 = self.rows
            n1 = n0 + k
            self._time.resize((n1,))
            self._time[n0:n1] = self._buf[:k, 0]
            for j, ds in enumerate(self._ds):
                ds.resize((n1,))
                ds[n0:n1] = self._buf[:k, j + 1]
            self.rows = n1
            self._k = 0
            self._f.attrs["rows"] = n1
        if not self.closed:
            self._f.flush()

    def close(self, status: str = "completed", message: str = "") -> None:
        if self.closed:
            return
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        try:
            self.flush()
            self._f.attrs["status"] = status
            self._f.attrs["message"] = message
            self._f.attrs["finished"] = _now()
        finally:
            self.closed = True
            self.status = status
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if not self.closed:
            if exc_type is None:
                self.close("completed")
            elif issubclass(exc_type, KeyboardInterrupt):
                self.close("interrupted", "interrupted (KeyboardInterrupt)")
            else:
                self.close("failed", f"{exc_type.__name__}: {exc}")
        return False


# ------------------------------------------------------------------------------------- reading

def load_results(path_or_dir) -> np.ndarray:
    """The results as a numpy structured array: field 'time', then one field per channel
    (``<component>.<variable>``) in recorded order; fmpy.util.plot_result accepts it."""
    import h5py

    with h5py.File(results_path(path_or_dir), "r") as f:
        names = json.loads(f.attrs["channel_order"])
        t = f["time"][:]
        out = np.empty(t.shape[0], dtype=[("time", "f8")] + [(n, "f8") for n in names])
        out["time"] = t
        for n in names:
            out[n] = f["channels"][n][:]
    return out


def read_info(path_or_dir) -> dict:
    """Status, message, metadata, units and system file text of a results file."""
    import h5py

    with h5py.File(results_path(path_or_dir), "r") as f:
        names = json.loads(f.attrs["channel_order"])
        st = f["system_file"][()]
        return {
            "status": str(f.attrs["status"]),
            "message": str(f.attrs["message"]),
            "rows": int(f.attrs["rows"]),
            "metadata": json.loads(f.attrs["metadata"]),
            "versions": json.loads(f.attrs["versions"]),
            "channels": names,
            "units": {n: str(f["channels"][n].attrs["unit"]) for n in names},
            "system_file": st.decode() if isinstance(st, bytes) else str(st),
        }


def export_csv(path_or_dir, csv_path, block_rows: int = 65536) -> Path:
    """Write the results as CSV, one header row (time, <channel>, ...; units as in results.h5:
    time in s, each channel in its FMU unit), written block by block; fmpy.util.read_csv reads it."""
    import h5py

    csv_path = Path(csv_path)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(results_path(path_or_dir), "r") as f, csv_path.open("w", newline="") as out:
        names = json.loads(f.attrs["channel_order"])
        w = csv.writer(out)
        w.writerow(["time"] + names)
        n = f["time"].shape[0]
        for a in range(0, n, block_rows):
            b = min(n, a + block_rows)
            block = np.column_stack([f["time"][a:b]] + [f["channels"][m][a:b] for m in names])
            for row in block:
                w.writerow([repr(float(x)) for x in row])
    return csv_path

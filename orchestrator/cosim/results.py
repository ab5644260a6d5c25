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
appended before it stopped. The buffer is also flushed when ``flush_seconds`` (1 s) of wall time
have passed since the last flush, so a run killed outright (SIGKILL, power loss) loses at most
about a second of work.

One writer per directory: the writer holds ``OUT/.frb-cosim.lock`` (``fcntl.flock``, exclusive,
non-blocking) from before results.h5 is created or truncated until it is closed; readers in other
processes (:func:`load_results`, :func:`read_info`, :func:`export_csv`) take it shared. A second
run into a directory another process writes, or a reader of a file being written, gets a
one-line :class:`OutputBusyError` instead of an HDF5 locking traceback, and the other run's file
is never touched. :func:`lock_output` is reentrant within a process.
"""
from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import json
import os
import threading
import time as _time
from pathlib import Path
from typing import Sequence

import numpy as np

RESULTS_FILE = "results.h5"
FORMAT = "frb-cosim results 1"
STATUSES = ("completed", "failed", "interrupted")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


LOCK_FILE = ".frb-cosim.lock"
#: Files of a run directory that ``frb-cosim run --overwrite`` removes before the new run (plus
#: the plots, ``*.png`` and ``*.pdf`` directly in the directory).
RUN_PRODUCTS = (RESULTS_FILE, "results.csv", "analysis.json", "report.html", "stability.json")


class OutputBusyError(ValueError):
    """Another process writes (or reads) the results directory."""


_HELD: dict = {}  # resolved directory -> [fd, mode, count], locks of this process
_HELD_LOCK = threading.Lock()


def _holder(fd) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 400).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return f" ({text})" if text else ""


@contextlib.contextmanager
def lock_output(out_dir, shared: bool = False):
    """Hold the lock of results directory ``out_dir`` (created if missing) for the ``with`` body:
    exclusive for a writer, ``shared`` for a reader. Raises :class:`OutputBusyError` at once if
    another process holds it in a conflicting way. Nothing else in the directory is created or
    changed. Reentrant in one process. A reader whose directory cannot hold the lock file (read
    only) reads without it."""
    import fcntl

    d = Path(out_dir)
    if not shared:
        d.mkdir(parents=True, exist_ok=True)
    key = str(d.resolve())
    with _HELD_LOCK:
        held = _HELD.get(key)
        if held is not None:
            held[2] += 1
    if held is not None:
        try:
            yield
        finally:
            _release(key)
        return
    path = d / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        if shared:  # e.g. a read-only copy of a results directory: nobody writes there
            yield
            return
        raise OutputBusyError(f"{d}: cannot create the lock file {LOCK_FILE}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
    except OSError:
        who = _holder(fd)
        os.close(fd)
        if shared:
            raise OutputBusyError(f"{d}: another frb-cosim run is writing its results{who}; "
                                  f"wait until it has finished") from None
        raise OutputBusyError(f"{d}: another frb-cosim process is using this results directory{who}; "
                              f"wait until it has finished or choose another --out") from None
    if not shared:
        try:
            import sys

            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()}, since {_now()}: {' '.join(sys.argv)[:200]}\n".encode())
        except OSError:
            pass
    with _HELD_LOCK:
        _HELD[key] = [fd, shared, 1]
    try:
        yield
    finally:
        _release(key)


def _release(key: str) -> None:
    with _HELD_LOCK:
        held = _HELD[key]
        held[2] -= 1
        if held[2] == 0:
            del _HELD[key]
            os.close(held[0])  # closing the descriptor releases the flock


def acquire_output(out_dir):
    """Take the exclusive lock of ``out_dir`` until :func:`release_output` (or the exit of the
    process); returns the token to release."""
    cm = lock_output(out_dir)
    cm.__enter__()
    return cm


def release_output(token) -> None:
    if token is not None:
        token.__exit__(None, None, None)


def used_products(out_dir) -> list:
    """The results of an earlier run in ``out_dir``: names of :data:`RUN_PRODUCTS` and plots."""
    d = Path(out_dir)
    if not d.is_dir():
        return []
    found = [n for n in RUN_PRODUCTS if (d / n).exists()]
    found += sorted(p.name for p in d.iterdir() if p.suffix in (".png", ".pdf") and p.is_file())
    return found


def clear_products(out_dir) -> list:
    """Remove :func:`used_products` from ``out_dir`` (the caller holds its lock); returns them."""
    found = used_products(out_dir)
    for n in found:
        try:
            (Path(out_dir) / n).unlink()
        except FileNotFoundError:
            pass
    return found


def prepare_output(out_dir, overwrite: bool, what: str = "--out"):
    """For a command that writes a run into ``out_dir``: take the directory's lock (before
    anything is created or truncated), then refuse a directory that holds an earlier run's
    results unless ``overwrite``, which clears them. Returns the lock token (see
    :func:`release_output`)."""
    token = acquire_output(out_dir)
    try:
        found = used_products(out_dir)
        if found and not overwrite:
            shown = ", ".join(found[:4]) + (f" and {len(found) - 4} more" if len(found) > 4 else "")
            raise ValueError(f"{what} {out_dir} already holds the results of an earlier run ({shown}); "
                             f"pass --overwrite to replace them, or choose another {what}")
        if found:
            clear_products(out_dir)
    except BaseException:
        release_output(token)
        raise
    return token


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
                 chunk_rows: int = 4096, flush_seconds: float = 1.0):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / RESULTS_FILE
        self._lock = None
        self.closed = True
        self._check(channels, chunk_rows)
        # the directory's lock before results.h5 is created or truncated: a second run into it
        # stops here, and the first run's file is never opened for writing
        self._lock = acquire_output(self.out_dir)
        try:
            self._open(channels, metadata, system_text, chunk_rows, flush_seconds)
        except BaseException:
            f = getattr(self, "_f", None)
            if f is not None:
                try:
                    f.close()
                except Exception:  # noqa: BLE001 - the original error matters
                    pass
            self.closed = True
            release_output(self._lock)
            self._lock = None
            raise

    @staticmethod
    def _check(channels, chunk_rows):
        names = [c[0] for c in channels]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicate channel names: {', '.join(dup)}")
        for n in names:
            if "/" in n or n == "time" or not n:
                raise ValueError(f"channel name {n!r} is not allowed")
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")

    def _open(self, channels, metadata, system_text, chunk_rows, flush_seconds):
        import h5py

        names = [c[0] for c in channels]  # checked by _check before the lock was taken
        self.names = names
        self.n = len(names)
        self.chunk_rows = int(chunk_rows)
        self._buf = np.empty((self.chunk_rows, self.n + 1))
        self._k = 0
        self.rows = 0
        self.flush_seconds = float(flush_seconds)
        self._next_flush = _time.monotonic() + self.flush_seconds
        self.status = "running"
        # no HDF5 chunk cache: rows are written a whole chunk at a time, and with the default
        # cache the library kept every written chunk in memory (RSS grew with the run length)
        f = h5py.File(self.path, "w", rdcc_nbytes=0)
        self._f = f
        self.closed = False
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
        if self._k == self.chunk_rows or _time.monotonic() >= self._next_flush:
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
            self._next_flush = _time.monotonic() + self.flush_seconds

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
            try:
                self._f.close()
            finally:
                release_output(self._lock)
                self._lock = None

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

def _h5_open(path: Path):
    """``path`` opened for reading; a file another program holds is a one-line error naming it
    (other OSErrors stay as they are: the callers name the file)."""
    import h5py

    try:
        return h5py.File(path, "r")
    except BlockingIOError:
        raise OutputBusyError(f"{path} is open for writing in another process; wait until it has "
                              f"finished") from None

def load_results(path_or_dir) -> np.ndarray:
    """The results as a numpy structured array: field 'time', then one field per channel
    (``<component>.<variable>``) in recorded order; fmpy.util.plot_result accepts it."""
    p = results_path(path_or_dir)
    with lock_output(p.parent, shared=True), _h5_open(p) as f:
        names = json.loads(f.attrs["channel_order"])
        t = f["time"][:]
        out = np.empty(t.shape[0], dtype=[("time", "f8")] + [(n, "f8") for n in names])
        out["time"] = t
        for n in names:
            out[n] = f["channels"][n][:]
    return out


def read_info(path_or_dir) -> dict:
    """Status, message, metadata, units and system file text of a results file."""
    p = results_path(path_or_dir)
    with lock_output(p.parent, shared=True), _h5_open(p) as f:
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
    csv_path = Path(csv_path)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    p = results_path(path_or_dir)
    with lock_output(p.parent, shared=True), _h5_open(p) as f, csv_path.open("w", newline="") as out:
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

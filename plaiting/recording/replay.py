"""Recordings from run files, and opening them in the Rerun viewer.

:func:`record_from_runfile` replays a run file (schema 1, see :mod:`dem.io.runfile`) through
a :class:`plaiting.recording.recorder.Recorder`: every stored frame, the per-step series from
``/series`` (with ``step`` interpolated from the frames' time/step pairs) and the per-frame
solver stats from ``/frames``. A run still marked ``running`` (the ``.partial`` file of a
killed run) is read as far as it was flushed. Analysis results, stored beside the run file
(``jbox analyse --store``, used while it matches the file: :mod:`plaiting.analysis.stored`)
or passed in (the ``jbox analyse --json`` object), add their series:
every ``<field>_series`` with a ``<field>_series_t`` beside it under a top-level key becomes
the series ``<key>_<field>`` (e.g. ``bed_tilt.deg_series`` -> ``bed_tilt_deg``). An optional
``overlays`` key gives per-frame scene overlays: ``time_s`` (G,) and any of ``bed_points``,
``tilt_line``, ``gap_segments`` (G entries each, the shapes of
:meth:`Recorder.log_frame`'s extras); each frame takes the overlay nearest in time.

:func:`view` opens a recording (making it first from a run file) in the viewer, or says how.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

from dem.io.h5open import open_runfile
from dem.io.runfile import FRAME_STATS
from plaiting.recording.overlays import make_frame_overlays
from plaiting.recording.recorder import Recorder


def analysis_series(analysis: dict) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Series found in an analysis object: ``<key>_<name>`` -> (t (T,) s, values (T,)).

    Under each top-level key, a list field whose name holds ``series`` (and does not end in
    ``_t``) is a series; its times are ``<field>_t``, else ``series_t``, else the one other
    ``*series_t`` field of the same length. ``<name>`` is the field without ``_series``:
    ``bed_tilt.deg_series`` -> ``bed_tilt_deg``, ``bed_tilt.height_series_m`` ->
    ``bed_tilt_height_m``, ``inner_gap.max_m_series`` -> ``inner_gap_max_m``.
    """
    out = {}
    for key, obj in analysis.items():
        if not isinstance(obj, dict):
            continue
        times = {k: v for k, v in obj.items() if k.endswith("series_t")}
        for field, values in obj.items():
            if "series" not in field or field.endswith("_t") or isinstance(values, str | dict):
                continue
            try:
                v = np.asarray(values, dtype=np.float64).ravel()
            except (TypeError, ValueError):
                continue
            t = times.get(field + "_t", times.get("series_t"))
            if t is None:
                same = [tt for tt in times.values() if np.size(tt) == len(v)]
                t = same[0] if len(same) == 1 else None
            if t is None:
                continue
            t = np.asarray(t, dtype=np.float64).ravel()
            if len(t) != len(v) or len(t) == 0:
                continue
            stem = field.replace("_series", "").replace("series_", "").replace("series", "")
            out[f"{key}_{stem}" if stem else key] = (t, v)
    return out


def _overlay_at(overlays: dict, time_s: float) -> dict:
    t = np.asarray(overlays.get("time_s", []), dtype=np.float64)
    if len(t) == 0:
        return {}
    j = int(np.argmin(np.abs(t - time_s)))
    return {
        k: overlays[k][j]
        for k in ("bed_points", "tilt_line", "gap_segments")
        if k in overlays and j < len(overlays[k]) and overlays[k][j] is not None
    }


def record_from_runfile(
    h5_path: str,
    rrd_path: str,
    analysis: dict | None = None,
    *,
    layer_period_s: float | None = None,
    overlays: bool = False,
) -> dict:
    """Write the recording of run file ``h5_path`` to ``rrd_path``; returns an info dict:
    rrd_path, status, n_frames, n_series_rows, series (names), analysis_series (names),
    entity_paths, bytes.

    ``layer_period_s`` (one arm sweep) shades alternate layers. ``overlays=True`` runs the
    bed-tilt and inner-gap analysers on every frame to draw the bed surface, its tilt line and
    the gap (slower); ``analysis['overlays']``, when given, is used instead.
    """
    if analysis is None:
        from plaiting.analysis.stored import stored_metrics

        analysis = stored_metrics(h5_path, [])
    f, tmp = open_runfile(h5_path)
    try:
        return _record(f, rrd_path, analysis, layer_period_s, overlays)
    finally:
        f.close()
        if tmp:
            os.unlink(tmp)


def _record(f: h5py.File, rrd_path: str, analysis: dict | None, layer_period_s, compute) -> dict:
    geometry = dict(f["geometry"].attrs) if "geometry" in f else {}
    walls = {}
    if "geometry/walls" in f:
        walls = {k: ds[()] for k, ds in f["geometry/walls"].items()}
    tow = f["tow"]
    laid = tow["laid_time_s"][()] if "laid_time_s" in tow else np.zeros(0)
    fr = f["frames"]
    # a killed run may have grown some frame datasets further than others
    n_frames = min(len(fr[k]) for k in ("time_s", "step", "start", "count"))
    frame_t = fr["time_s"][:n_frames]
    frame_step = fr["step"][:n_frames]
    analysis = analysis or {}
    finite_laid = laid[np.isfinite(laid)]
    span = (
        max(
            float(frame_t.max()) if n_frames else 0.0,
            float(finite_laid.max()) if len(finite_laid) else 0.0,
        )
        or None
    )
    rec = Recorder(
        rrd_path,
        geometry,
        walls,
        float(tow.attrs["segment_length_m"]),
        float(tow.attrs.get("thickness_m", 0.0)),
        laid_time_span_s=span,
        layer_period_s=layer_period_s,
        recording_name=os.path.basename(rrd_path),
    )
    try:
        series = {k: v[()] for k, v in f["series"].items()} if "series" in f else {}
        n_rows = min((len(v) for v in series.values()), default=0)
        series = {k: np.asarray(v[:n_rows], dtype=np.float64) for k, v in series.items()}
        arm_x_at = None
        if n_rows and "arm_x_m" in series and "time_s" in series:
            arm_x_at = lambda t: float(np.interp(t, series["time_s"], series["arm_x_m"]))  # noqa: E731
        overlays = analysis.get("overlays") if isinstance(analysis.get("overlays"), dict) else {}
        analyse = None
        if compute and not overlays:
            analyse = make_frame_overlays(geometry, dict(tow.attrs))
        starts, counts = fr["start"][:n_frames], fr["count"][:n_frames]
        n_rows_frames = min(len(fr[k]) for k in ("seg_id", "position_m", "angle_rad"))
        for i in range(n_frames):
            s, n = int(starts[i]), int(counts[i])
            if s + n > n_rows_frames:
                n_frames = i
                break
            extras = _overlay_at(overlays, float(frame_t[i])) if overlays else {}
            if analyse is not None:
                pos = fr["position_m"][s : s + n].astype(np.float64)
                extras.update(analyse(pos, fr["angle_rad"][s : s + n].astype(np.float64)))
            if arm_x_at is not None:
                extras["arm_x_m"] = arm_x_at(float(frame_t[i]))
            rec.log_frame(
                float(frame_t[i]),
                int(frame_step[i]),
                fr["seg_id"][s : s + n],
                fr["position_m"][s : s + n],
                fr["angle_rad"][s : s + n],
                laid,
                extras,
            )
        stats = {k: fr[k][:n_frames] for k in FRAME_STATS if k in fr}
        if n_frames:
            rec.log_series(
                {
                    "time_s": frame_t[:n_frames],
                    "step": frame_step[:n_frames],
                    **{k: np.asarray(v, np.float64) for k, v in stats.items()},
                }
            )
        if n_rows and "time_s" in series:
            cols = dict(series)
            if n_frames >= 2 and "step" not in cols:
                cols["step"] = np.rint(
                    np.interp(cols["time_s"], frame_t[:n_frames], frame_step[:n_frames])
                ).astype(np.int64)
            rec.log_series(cols)
        extra = analysis_series(analysis)
        for name, (t, v) in extra.items():
            rec.log_series({"time_s": t, name: v})
    finally:
        rec.close()
    names = sorted(set(series) - {"time_s", "step"} | set(stats))
    return {
        "rrd_path": rrd_path,
        "status": str(f.attrs.get("status", "")),
        "n_frames": n_frames,
        "n_series_rows": n_rows,
        "series": names,
        "analysis_series": sorted(extra),
        "entity_paths": sorted(rec.entity_paths),
        "bytes": os.path.getsize(rrd_path),
    }


def rerun_executable() -> str | None:
    """The ``rerun`` program: beside this Python (a venv's bin) or on PATH."""
    here = os.path.join(os.path.dirname(sys.executable), "rerun")
    if os.path.isfile(here) and os.access(here, os.X_OK):
        return here
    return shutil.which("rerun")


def can_open_viewer() -> bool:
    """Whether a native viewer window can start here (a display on Linux)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(path: str, *, spawn: bool | None = None) -> str:
    """Open ``path`` (.rrd, or a run file: its recording is made next to it first, as
    ``<stem>.rrd``, unless one newer than the run file is there) in the Rerun viewer.

    Starts ``rerun <file>`` in the background where a viewer can start (``spawn=None``: when
    :func:`can_open_viewer`); otherwise prints how to open it. Returns the .rrd path.
    """
    rrd = path
    if not path.endswith(".rrd"):
        stem = path[: -len(".partial")] if path.endswith(".partial") else path
        rrd = os.path.splitext(stem)[0] + ".rrd"
        src = path if os.path.exists(path) else path + ".partial"
        if not os.path.exists(rrd) or os.path.getmtime(rrd) < os.path.getmtime(src):
            info = record_from_runfile(path, rrd)
            print(f"recorded {info['n_frames']} frames to {os.path.abspath(rrd)} "
                  f"({info['bytes'] / 1e6:.1f} MB)")
        else:
            print(f"using the recording {os.path.abspath(rrd)} (newer than the run file)")
    exe = rerun_executable()
    if spawn is None:
        spawn = exe is not None and can_open_viewer()
    if spawn and exe is not None:
        subprocess.Popen(
            [exe, rrd],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        print(f"opened {rrd} in the Rerun viewer")
    else:
        cmd = exe or "rerun"
        print(
            f"no viewer can start here; open the recording with:\n  {cmd} {rrd}\n"
            f"(on a machine with a display, or `{cmd} --web-viewer {rrd}` for a browser)"
        )
    return rrd

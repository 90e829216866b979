"""The load the grains put on each wall part: force, its normal and shear parts, contacts.

A wall is built of parts (polylines, each a ``part_index``); a contact with a wall names it as
``-1 - part_index`` in its pair (see :meth:`dem.world.World.contacts`). Summed over one
step's contacts, each part carries the force the grains press on it: its x and y components,
its normal part (the component into the wall, positive when the grains push on it, the
contacts' normals taken towards the wall), its shear part (along the wall, the normal turned
+90 degrees) and the number of contacts. The run file keeps normal and shear per part per
frame (``/frames/wall_load_N``), so a wall's load can be followed in time without the
contacts.
"""

from __future__ import annotations

import numpy as np

NORMAL, SHEAR = 2, 3  # columns of wall_forces' rows kept per frame


def wall_forces(a, b, normal, force, n_parts: int) -> np.ndarray:
    """Force on each wall part in one frame: (n_parts, 5) rows (fx, fy, normal, shear, count).

    a, b (C,) ids (wall = -1 - part); normal (C, 2) from a to b; force (C, 2) N on b by a.
    """
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    n = np.asarray(normal, np.float64).reshape(-1, 2)
    f = np.asarray(force, np.float64).reshape(-1, 2)
    out = np.zeros((n_parts, 5))
    for wall_is_b, ids in ((True, b), (False, a)):
        m = ids < 0
        part = -1 - ids[m]
        ok = part < n_parts
        part = part[ok]
        fm, nm = f[m][ok], n[m][ok]
        fw = fm if wall_is_b else -fm  # force on the wall
        n_in = nm if wall_is_b else -nm  # normal pointing into the wall
        fn = np.sum(fw * n_in, axis=1)
        t = np.stack([-n_in[:, 1], n_in[:, 0]], axis=1)
        ft = np.sum(fw * t, axis=1)
        for c, vals in enumerate((fw[:, 0], fw[:, 1], fn, ft, np.ones(len(part)))):
            np.add.at(out[:, c], part, vals)
    return out


def frame_wall_load(contacts: dict, n_parts: int) -> np.ndarray:
    """(n_parts, 2) normal and shear force (N) on each wall part from one step's contacts
    (``a``, ``b``, ``normal``, ``force_N`` as :meth:`dem.world.World.contacts` gives them)."""
    w = wall_forces(contacts["a"], contacts["b"], contacts["normal"], contacts["force_N"],
                    n_parts)
    return w[:, [NORMAL, SHEAR]]

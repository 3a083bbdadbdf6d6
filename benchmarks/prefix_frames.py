"""The plain step's frames: a fresh eigenbasis every step against the old one kept where cheaper.

    PYTHONPATH=src python benchmarks/prefix_frames.py

docs/theory.md section 16.8. For paper-case1 (point start) and bipyramid-3d it prints, per
choice of ``enclose_transient(frames=...)``: steps, rejected, where it stopped, the box width at
several times, the CPU seconds, and for paper-case1 on [0, 0.02] the wrapping of the error
carried into a fresh frame at every step (``frames="fresh"``) (the mean and the product of the growth of ``max E`` per transfer).
Not a test: it prints its figures.
"""

from __future__ import annotations

import time

import numpy as np

import bearingcert.proofs.prefix.enclosure as pe
from bearingcert.model import load_formation
from bearingcert.proofs.prefix import closed_loop_field

__all__ = ["run", "wrapping"]

TIMES = (0.01, 0.02, 0.023, 0.026, 0.03, 0.1, 0.2)


def run(name: str, T: float, frames: str) -> str:
    """One enclosure of ``name`` on ``[0, T]`` with the given frame choice, as a line.

    Parameters
    ----------
    name : str
        A shipped formation.
    T : float
        The horizon asked for.
    frames : str
        ``fresh`` or ``cheaper``.

    Returns
    -------
    str
    """
    f = load_formation(name)
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    cpu = time.process_time()
    enc = pe.enclose_transient(fld, x0, x0, T, max_step=1e-3, frames=frames)
    spent = time.process_time() - cpu
    w = np.max(enc.hi - enc.lo, axis=1)
    at = " ".join(f"{t:g}:{w[min(np.searchsorted(enc.times, t), len(w) - 1)]:.1e}"
                  for t in TIMES if t <= enc.reached)
    stop = "reached" if enc.complete else f"stopped {enc.stopped_at:.4g}"
    return (f"{name:13s} T={T:<6g} {frames:8s} {enc.steps:5d} steps {enc.rejected:3d} rej "
            f"{stop:16s} cpu {spent:5.1f} s  width {at}")


def wrapping(frames: str, T: float = 0.02) -> str:
    """The growth of ``max E`` per transfer into a new frame on paper-case1's ``[0, T]``.

    Parameters
    ----------
    frames : str
        ``fresh`` or ``cheaper``.
    T : float
        The horizon.

    Returns
    -------
    str
    """
    f = load_formation("paper-case1")
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    real = pe._Frame.transfer
    growth: list[float] = []

    def spy(self, other, E):
        out = real(self, other, E)
        if other is not self and np.max(E) > 0:
            growth.append(float(np.max(out) / np.max(E)))
        return out

    pe._Frame.transfer = spy
    try:
        pe.enclose_transient(fld, x0, x0, T, max_step=1e-3, frames=frames)
    finally:
        pe._Frame.transfer = real
    return (f"paper-case1 [0, {T:g}] {frames:8s} transfers {len(growth):4d} mean growth "
            f"{np.mean(growth):.4f} product {np.prod(growth):.3g}")


if __name__ == "__main__":
    print(wrapping("fresh"))  # with "cheaper" every step computes a candidate transfer
    for name, T in (("paper-case1", 0.03), ("paper-case1", 1.366), ("bipyramid-3d", 0.062)):
        for fr in ("fresh", "cheaper"):
            print(run(name, T, fr), flush=True)

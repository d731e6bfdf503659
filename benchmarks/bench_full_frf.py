"""CPU time per frequency of the full-model FRF reference of ``activemirror reduce``, side by side.

The report's FRF reference on a large model is a direct sparse solve of ``(K(1 + 2jξ) − Ω²M) u = Uᵀ`` per
frequency (:func:`activemirror.fem_import.reduction.report.direct_frf`). Routes measured in one run, at the same
frequencies, on the same K, M and load vectors:

* **old**: ``splu(csc(K(1 + 2jξ) − Ω²M))``, SuperLU's defaults (COLAMD, partial pivoting), the BLAS threads as
  they are (the plain route);
* **old, 1 thread**: the same with one BLAS thread (threadpoolctl), to separate the two effects;
* **new**: ``direct_frf`` (Jacobi scaling, one minimum-degree symmetric ordering reused, diagonal pivots,
  one refinement step, one BLAS thread).

Printed per frequency: CPU seconds (``time.process_time``, all threads of the process), factor fill
(nnz(L) + nnz(U)) for the old route, and the largest relative difference of the new FRF from the old one.

Model: the standard reference model's A-set K, M (``results/demo/model-standard/matrices.npz``, read only) and
its actuator load vectors at three actuators (first, middle, last).

Usage: python benchmarks/bench_full_frf.py [--model results/demo/model-standard] [--hz 1 10 100 300 1000]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import actuator_output_map, load_matrices
from activemirror.fem_import.reduction.report import direct_frf

XI = 0.005


def old_route(K, M, ut, f):
    lu = spla.splu(sp.csc_matrix(K * (1 + 2j * XI) - (2 * np.pi * f) ** 2 * M))
    x = lu.solve(ut.astype(complex))
    return np.einsum("na,na->a", ut, x), lu.L.nnz + lu.U.nnz


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=Path("results/demo/model-standard"))
    parser.add_argument("--hz", type=float, nargs="+", default=[1.0, 10.0, 100.0, 300.0, 1000.0])
    args = parser.parse_args()
    fe = load_femodel(args.model / "femodel.h5")
    mats = load_matrices(args.model / "matrices.npz").without_null_dofs()
    n_a = fe.actuators.count
    acts = np.array(sorted({0, n_a // 2, n_a - 1}))
    ut = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                             rigid_links=mats.rigid_links)[acts].T.toarray()
    K, M = mats.stiffness.tocsc(), mats.mass.tocsc()
    print(f"{args.model}: {mats.size} DOFs, nnz(K) {K.nnz}, actuators {acts.tolist()}; load {os.getloadavg()[0]:.1f}")
    print(f"{'Hz':>8} {'old CPU s':>10} {'old 1-thr':>10} {'new CPU s':>10} {'old fill':>10} {'max |new/old - 1|':>18}")
    # the new route's first frequency also computes the ordering: time it alone, then the others one by one
    totals = np.zeros(3)
    for f in args.hz:
        c = time.process_time()
        h_old, fill = old_route(K, M, ut, f)
        t_old = time.process_time() - c
        c = time.process_time()
        with threadpool_limits(limits=1, user_api="blas"):
            old_route(K, M, ut, f)
        t_old1 = time.process_time() - c
        c = time.process_time()
        h_new = direct_frf(K, M, ut, [f], XI)[0]
        t_new = time.process_time() - c
        totals += (t_old, t_old1, t_new)
        print(f"{f:8.2f} {t_old:10.2f} {t_old1:10.2f} {t_new:10.2f} {fill:10d} {np.abs(h_new / h_old - 1).max():18.2e}")
    c = time.process_time()
    direct_frf(K, M, ut, args.hz, XI)
    t_seq = time.process_time() - c
    n = len(args.hz)
    print(f"mean CPU s per frequency: old {totals[0] / n:.2f}, old 1-thread {totals[1] / n:.2f}, new (each alone, "
          f"ordering every time) {totals[2] / n:.2f}, new (one call, ordering once) {t_seq / n:.2f}; "
          f"old / new = {totals[0] / t_seq:.1f}; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

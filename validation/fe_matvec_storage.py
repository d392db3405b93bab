"""The fine tangent's product y = A x: full BSR storage (the library's kernel) against two kernels on
symmetric (upper-triangle) storage, on the pattern of the Fig. 4-like box of bench_fe_fig4.py.

    NUMBA_NUM_THREADS=2 python validation/fe_matvec_storage.py [L]      (default L = 60 h, --epw 6)

Prints the block counts, the storage of each and the median / minimum of 15 products per kernel, and
the largest relative difference of the symmetric products from the full one.  Upper storage keeps the
blocks (i, j >= i); "scatter" applies each block to row i and its transpose to row j, with one partial
output per chunk of rows (summed after); "gather" reads the transposed blocks of row j through an
index.  Results: validation/report/fe/fe_at_scale.md, section 18.
"""
import sys
import time

import numba
import numpy as np
from numba import njit, prange
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import bench_fe_fig4 as bench
from wrinkletk.fe.bsr import _bsr_matvec, _bsr_matvec_par

@njit(cache=True, parallel=True)
def sym_scatter(uptr, ucol, U, x, ybuf, nchunk):
    nb = uptr.shape[0] - 1
    for c in prange(nchunk):
        y = ybuf[c]
        y[:] = 0.0
        lo = c * nb // nchunk; hi = (c + 1) * nb // nchunk
        for i in range(lo, hi):
            s0 = 0.0; s1 = 0.0; s2 = 0.0
            xi0, xi1, xi2 = x[3*i], x[3*i+1], x[3*i+2]
            p0 = uptr[i]
            b = U[p0]  # diagonal block
            s0 += b[0,0]*xi0 + b[0,1]*xi1 + b[0,2]*xi2
            s1 += b[1,0]*xi0 + b[1,1]*xi1 + b[1,2]*xi2
            s2 += b[2,0]*xi0 + b[2,1]*xi1 + b[2,2]*xi2
            for p in range(p0 + 1, uptr[i+1]):
                j = 3 * ucol[p]
                b = U[p]
                x0, x1, x2 = x[j], x[j+1], x[j+2]
                s0 += b[0,0]*x0 + b[0,1]*x1 + b[0,2]*x2
                s1 += b[1,0]*x0 + b[1,1]*x1 + b[1,2]*x2
                s2 += b[2,0]*x0 + b[2,1]*x1 + b[2,2]*x2
                y[j] += b[0,0]*xi0 + b[1,0]*xi1 + b[2,0]*xi2
                y[j+1] += b[0,1]*xi0 + b[1,1]*xi1 + b[2,1]*xi2
                y[j+2] += b[0,2]*xi0 + b[1,2]*xi1 + b[2,2]*xi2
            y[3*i] += s0; y[3*i+1] += s1; y[3*i+2] += s2

@njit(cache=True, parallel=True)
def sum_rows(ybuf, out):
    n = out.shape[0]
    for k in prange(n):
        s = 0.0
        for c in range(ybuf.shape[0]):
            s += ybuf[c, k]
        out[k] = s

@njit(cache=True, parallel=True)
def sym_gather(uptr, ucol, U, tptr, tp, trow, x, y):
    nb = uptr.shape[0] - 1
    for i in prange(nb):
        s0 = 0.0; s1 = 0.0; s2 = 0.0
        for p in range(uptr[i], uptr[i+1]):
            j = 3 * ucol[p]; b = U[p]
            x0, x1, x2 = x[j], x[j+1], x[j+2]
            s0 += b[0,0]*x0 + b[0,1]*x1 + b[0,2]*x2
            s1 += b[1,0]*x0 + b[1,1]*x1 + b[1,2]*x2
            s2 += b[2,0]*x0 + b[2,1]*x1 + b[2,2]*x2
        for q in range(tptr[i], tptr[i+1]):
            b = U[tp[q]]; j = 3 * trow[q]
            x0, x1, x2 = x[j], x[j+1], x[j+2]
            s0 += b[0,0]*x0 + b[1,0]*x1 + b[2,0]*x2
            s1 += b[0,1]*x0 + b[1,1]*x1 + b[2,1]*x2
            s2 += b[0,2]*x0 + b[1,2]*x1 + b[2,2]*x2
        y[3*i] = s0; y[3*i+1] = s1; y[3*i+2] = s2

def upper_storage(indptr, indices, data):
    """The blocks (i, j >= i) of a BSR(3) matrix: (uptr, ucol, U) and the transposed index of the
    off-diagonal ones, (tptr, tp, trow): row j's transposed blocks are U[tp[q]] from rows trow[q]."""
    nb = indptr.shape[0] - 1
    rows = np.repeat(np.arange(nb), np.diff(indptr))
    up = indices >= rows
    uptr = np.zeros(nb + 1, np.int64)
    uptr[1:] = np.cumsum(np.bincount(rows[up], minlength=nb))
    ucol, urow = indices[up].astype(np.int32), rows[up]
    U = np.ascontiguousarray(data[up])
    off = ucol != urow
    order = np.argsort(ucol[off], kind="stable")
    tp, trow = np.flatnonzero(off)[order].astype(np.int32), urow[off][order].astype(np.int32)
    tptr = np.zeros(nb + 1, np.int64)
    tptr[1:] = np.cumsum(np.bincount(ucol[off], minlength=nb))
    return (uptr, ucol, U), (tptr, tp, trow)


def _median_ms(fn, repeats: int = 15) -> tuple[float, float]:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts)), 1e3 * min(ts)


def main():
    from wrinkletk import theory
    from wrinkletk.fe.build import build_geometry, make_assembler

    L = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    ns = bench.parser().parse_args(["--L", str(L), "--epw", "6", "--max-increment", "0.2", "--eps", "0.13"])
    sc = bench.scene_for(ns)
    asm = make_assembler(build_geometry(sc, theory.onset_for_scene(sc).wavelength), jump=False)  # rollers
    asm.set_layers(mu_f=5.0)
    rng = np.random.default_rng(0)
    asm.assemble(1e-3 * rng.standard_normal((asm.n_nodes, 3)))
    ip, ind, A = asm.indptr, asm.indices, asm.data
    (uptr, ucol, U), (tptr, tp, trow) = upper_storage(ip, ind, A)
    n = asm.n_dof
    print(f"n {n}, nnzb {ind.size}, upper {U.shape[0]}, full {A.nbytes/2**20:.0f} MiB, upper {U.nbytes/2**20:.0f} MiB, "
          f"threads {numba.get_num_threads()}", flush=True)
    x = rng.standard_normal(n)
    y0, y1, y2 = np.empty(n), np.empty(n), np.empty(n)
    nch = 2
    ybuf = np.zeros((nch, n))
    kernels = [("full", lambda: _bsr_matvec_par(ip, ind, A, x, y0)),
               ("full serial", lambda: _bsr_matvec(ip, ind, A, x, y0)),
               ("sym scatter", lambda: (sym_scatter(uptr, ucol, U, x, ybuf, nch), sum_rows(ybuf, y1))),
               ("sym gather", lambda: sym_gather(uptr, ucol, U, tptr, tp, trow, x, y2))]
    for _, fn in (kernels[0], kernels[2], kernels[3]):  # compile, and the products to compare
        fn()
    print("rel diff scatter", np.abs(y1 - y0).max() / np.abs(y0).max(), "gather", np.abs(y2 - y0).max() / np.abs(y0).max())
    for name, fn in kernels:
        med, low = _median_ms(fn)
        print(f"{name:12s} median {med:.1f} ms min {low:.1f} ms", flush=True)


if __name__ == "__main__":
    main()

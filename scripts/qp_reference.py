#!/usr/bin/python3
"""Regenerates the QP reference set (tests/data/qp_reference/*.json) that qp_test checks
modules/qp against: answers from a solver we did not write (cvxopt), polished in numpy.

This script is for regenerating the committed data only; the test reads the JSON and needs
no python. It needs Debian's python3-cvxopt and python3-numpy (apt-get install
python3-cvxopt python3-numpy), which scripts/setup.sh deliberately does not install.

    scripts/qp_reference.py random tests/data/qp_reference/random.json
    build/bin/qp_bench --horizons 10 --reps 1 --vp-max 0 --record /tmp/n10.rec
    scripts/qp_reference.py flight /tmp/n10.rec tests/data/qp_reference/flight_n10.json

`random`: 40 seeded QPs (numpy's Generator, seed 20261222) of n = 2..48 variables: plain
inequalities, equalities, degenerate active sets (duplicated rows, a row that is the sum of
two active ones, rows tight with a zero multiplier), near-degenerate ones (nearly parallel
rows, tiny multipliers, tiny slacks) and ill-conditioned H (cond 1e6). Each is planted
around a KKT point, then its data rounded to short decimals (H to 5-10 significant digits
by its condition, G integers in -5..5, A to 3 digits, f, w and b to 12): the rounded QP
is the one solved and stored.
`flight`: the QPs of a `qp_bench --record` file at the record indices of --indices (by
default the softened first frames, 48 variables and 336 rows, and hard frames with and
without active rows), exact: their doubles are stored bit for bit (base64).

Each QP: cvxopt.solvers.qp at tight tolerances, then the polish: the rows with a scaled
slack below 1e-7 and a multiplier above 1e-9 (relative) form the active set, the KKT system
on it is solved in float64 with one step of iterative refinement (a row whose multiplier
comes out negative is dropped, a violated row added, until neither happens), and the
result is accepted only if primal feasibility, multipliers >= 0, stationarity and
complementarity hold to 1e-10, scaled as in `kkt_residuals`. A QP that fails is an error.

JSON layout (read by modules/qp/test/qp_reference_test.cpp):
  {"format": "tcmpc-qp-reference-1", "structures": [...], "qps": [...]}
  vector: an array of numbers, or a string: base64 of little-endian float64 values.
  matrix: {"rows": m, "cols": n, "symmetric": s, "data": vector (row-major; only the lower
          triangle if s)}, or
          {"structure": k, "values": vector}: structures[k] = {"rows", "cols",
          "symmetric", "step": [...], "slot": [...]}: the p-th stored entry is at row-major
          position step[0] + ... + step[p] (the lower triangle if symmetric, mirrored), its
          value values[slot[p]]; every other entry is zero
          (the flight's rows repeat a few values many times: this stores each once).
  qp: name, source, H, f, G, w, A, b (A, b empty without equalities), x, lambda (inequality
      multipliers: {"rows": [...], "values": [...]}, zero elsewhere), mu, active (rows),
      objective, degenerate (true: the active set is not unique or not well determined:
      a tight row with a tiny or zero multiplier, or dependent active normals), warm_from
      (flight: index in "qps" of the previous frame, -1 if not in the set), warm_shift
      (the previous frame was a hard QP: the controller shifts its set by one stage),
      residuals (the polished point's scaled KKT residuals), cvxopt_dx (|x_cvxopt -
      x_polished|_inf, scaled by max(1, |x|_inf)).
"""
import argparse
import base64
import json
import os
import struct
import sys

import numpy as np
from cvxopt import matrix, solvers

SEED = 20261222
ACCEPT_TOL = 1e-10
TIGHT_SLACK = 1e-7
TINY_MULTIPLIER = 1e-9
# A row is "clearly" inactive or a multiplier clearly positive (non-degenerate QP) beyond:
CLEAR_MARGIN = 1e-9
# Chains of consecutive frames, so that the test can warm-start each QP from the one before
# as the controller does: the softened first frames (every row of a vertex active), their
# last ones and the switch to hard QPs, hard ones with a few active rows, and none.
DEFAULT_FLIGHT = [0, 1, 2, 9, 10, 11, 21, 22, 23, 24, 25, 26, 39, 40, 41, 43, 44, 45, 50, 51,
                  577]


# ---------------------------------------------------------------- reading and encoding

def read_record(path):
    """The QPs of a qp_bench --record file (bench/qp_record.h): (H, f, G, w, x) tuples."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise SystemExit(f"{path}: cannot read ({e.strerror})")
    if data[:8] != b"TCQPREC1":
        raise SystemExit(f"{path}: not a qp_bench --record file")
    offset, out = 8, []
    while offset < len(data):
        if len(data) - offset < 8:
            raise SystemExit(f"{path}: truncated after {len(out)} QPs")
        n, m = struct.unpack_from("<ii", data, offset)
        offset += 8
        if not (0 < n <= 10000 and 0 <= m <= 100000) or \
                len(data) - offset < 8 * (n * n + 2 * n + m * n + m):
            raise SystemExit(f"{path}: QP {len(out)}: size {n} x {m} does not fit the file "
                             "(truncated or not a record)")

        def take(count):
            nonlocal offset
            a = np.frombuffer(data, dtype="<f8", count=count, offset=offset).copy()
            offset += 8 * count
            return a
        H = take(n * n).reshape((n, n), order="F")
        f = take(n)
        G = take(m * n).reshape((m, n), order="F")
        w = take(m)
        x = take(n)
        out.append((H, f, G, w, x))
    return out


def b64(values):
    return base64.b64encode(np.asarray(values, dtype="<f8").tobytes()).decode("ascii")


def plain(values):
    """Numbers for JSON: integral values as integers (zeros as 0), others as repr (exact)."""
    return [int(v) if v == int(v) and abs(v) < 2**53 else float(v)
            for v in np.asarray(values, dtype=float).ravel()]


def dense(M, symmetric=False):
    """A dense matrix: its row-major entries, only the lower triangle if symmetric."""
    data = M[np.tril_indices(M.shape[0])] if symmetric else M
    return {"rows": M.shape[0], "cols": M.shape[1], "symmetric": symmetric, "data": plain(data)}


class StructureTable:
    """Shared sparsity patterns with value classes: a matrix is stored as the distinct
    values of a pattern's slots when every slot's entries are equal in it."""

    def __init__(self):
        self.items = []  # (rows, cols, symmetric, row, col, slot)

    def encode(self, M, symmetric):
        A = np.tril(M) if symmetric else M
        for k, (rows, cols, sym, row, col, slot) in enumerate(self.items):
            if (rows, cols, sym) != (*M.shape, symmetric):
                continue
            values = self._values(A, row, col, slot)
            if values is not None:
                return {"structure": k, "values": b64(values)}
        row, col = np.nonzero(A)
        _, first, slot = np.unique(A[row, col], return_index=True, return_inverse=True)
        # Slots numbered by first occurrence, so that the pattern does not depend on values.
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        self.items.append((M.shape[0], M.shape[1], symmetric, row, col, rank[slot]))
        return self.encode(M, symmetric)

    @staticmethod
    def _values(A, row, col, slot):
        mask = np.ones(A.shape, dtype=bool)
        mask[row, col] = False
        if np.any(A[mask] != 0.0):
            return None
        values = np.zeros(slot.max() + 1 if slot.size else 0)
        values[slot] = A[row, col]
        if np.any(values[slot] != A[row, col]):  # a slot whose entries differ here
            return None
        return values

    def to_json(self):
        out = []
        for rows, cols, symmetric, row, col, slot in self.items:
            position = row * cols + col  # row-major, increasing (np.nonzero's order)
            out.append({"rows": int(rows), "cols": int(cols), "symmetric": bool(symmetric),
                        "step": np.diff(position, prepend=-1).tolist(), "slot": slot.tolist()})
        return out


# ---------------------------------------------------------------- solving and polishing

def cvxopt_solve(H, f, G, w, A, b):
    """cvxopt.solvers.qp at tight tolerances: x, lambda, mu (its status is not trusted:
    the polish and its checks decide)."""
    solvers.options.update({"show_progress": False, "abstol": 1e-13, "reltol": 1e-13,
                            "feastol": 1e-13, "maxiters": 400, "refinement": 2})
    args = [matrix(H), matrix(f), matrix(G), matrix(w)]
    if A.shape[0] > 0:
        args += [matrix(A), matrix(b)]
    sol = solvers.qp(*args)
    if sol["x"] is None:
        raise RuntimeError(f"cvxopt: {sol['status']}")
    x = np.array(sol["x"]).ravel()
    lam = np.array(sol["z"]).ravel()
    mu = np.array(sol["y"]).ravel() if A.shape[0] > 0 else np.zeros(0)
    return x, lam, mu, sol["status"]


def scaled_slack(G, w, x):
    norms = np.maximum(np.linalg.norm(G, axis=1), 1e-300)
    return (w - G @ x) / (norms * max(1.0, np.abs(x).max()))


def kkt_solve(H, f, N, c):
    """[H N'; N 0] [x; y] = [-f; c] in float64 with one step of iterative refinement."""
    n, k = H.shape[0], N.shape[0]
    K = np.zeros((n + k, n + k))
    K[:n, :n] = H
    K[:n, n:] = N.T
    K[n:, :n] = N
    rhs = np.concatenate([-f, c])
    sol = np.linalg.solve(K, rhs)
    sol += np.linalg.solve(K, rhs - K @ sol)
    return sol[:n], sol[n:]


def independent_rows(N, order, tol=1e-9):
    """Rows of N (taken in `order`) that are linearly independent (Gram-Schmidt)."""
    basis, keep = [], []
    for i in order:
        v = N[i] / max(np.linalg.norm(N[i]), 1e-300)
        for q in basis:
            v = v - (q @ v) * q
        if np.linalg.norm(v) > tol:
            basis.append(v / np.linalg.norm(v))
            keep.append(i)
    return keep


def kkt_residuals(H, f, G, w, A, b, x, lam, mu):
    """Scaled KKT residuals: primal (row-norm and |x| scaled), dual (relative to the largest
    term), multiplier sign (relative to max(1, |lambda|)), complementarity (both)."""
    xs = max(1.0, np.abs(x).max())
    lam_s = max(1.0, np.abs(lam).max() if lam.size else 0.0)
    slack = scaled_slack(G, w, x) if G.shape[0] else np.zeros(0)
    grad = H @ x + f + G.T @ lam + A.T @ mu
    terms = [1.0, np.abs(H @ x).max(), np.abs(f).max(), np.abs(G.T @ lam).max(initial=0.0),
             np.abs(A.T @ mu).max(initial=0.0)]
    eq = np.abs(A @ x - b) / (np.maximum(np.linalg.norm(A, axis=1), 1e-300) * xs)
    return {
        "primal": float(max(np.max(-slack, initial=0.0), np.max(eq, initial=0.0), 0.0)),
        "dual": float(np.abs(grad).max() / max(terms)),
        "sign": float(max(0.0, -lam.min(initial=0.0)) / lam_s),
        "complementarity": float(np.max(np.abs(lam * slack), initial=0.0) / lam_s),
    }


def polish(H, f, G, w, A, b, x0, lam0):
    """The KKT point on the active set cvxopt found, cleaned up until it is exact."""
    lam_scale = max(1.0, np.abs(lam0).max(initial=0.0))
    slack0 = scaled_slack(G, w, x0)
    candidates = [i for i in range(G.shape[0])
                  if slack0[i] < TIGHT_SLACK and lam0[i] > TINY_MULTIPLIER * lam_scale]
    active = sorted(candidates, key=lambda i: -lam0[i])
    for _ in range(4 * G.shape[0] + 10):
        N_all = np.vstack([A, G[active]]) if active else A
        keep = independent_rows(N_all, range(N_all.shape[0]))
        active = [active[i - A.shape[0]] for i in keep if i >= A.shape[0]]
        N = np.vstack([A, G[active]])
        x, y = kkt_solve(H, f, N, np.concatenate([b, w[active]]))
        mu, lam_act = y[:A.shape[0]], y[A.shape[0]:]
        if lam_act.size and lam_act.min() < -ACCEPT_TOL * lam_scale:
            del active[int(np.argmin(lam_act))]
            continue
        slack = scaled_slack(G, w, x)
        if slack.size and slack.min() < -ACCEPT_TOL:
            active.append(int(np.argmin(slack)))
            continue
        lam = np.zeros(G.shape[0])
        lam[active] = np.maximum(lam_act, 0.0)
        return x, lam, mu, sorted(active)
    raise RuntimeError("polish did not settle")


def classify(G, w, A, x, lam, active):
    """True unless strict complementarity and independent active normals hold clearly
    (then the active set is unique and any solver must end on it)."""
    lam_s = max(1.0, np.abs(lam).max(initial=0.0))
    slack = scaled_slack(G, w, x)
    inactive = np.setdiff1d(np.arange(G.shape[0]), active)
    if inactive.size and slack[inactive].min() < CLEAR_MARGIN:
        return True  # a row tight (or nearly) with a zero multiplier
    if active and lam[active].min() < CLEAR_MARGIN * lam_s:
        return True  # an active row whose multiplier is (nearly) zero
    N = np.vstack([A, G[active]])
    if N.shape[0] == 0:
        return False
    Nn = N / np.linalg.norm(N, axis=1, keepdims=True)
    return bool(np.linalg.svd(Nn, compute_uv=False).min() < CLEAR_MARGIN)


def reference(name, source, H, f, G, w, A, b):
    """cvxopt, polish, checks: the reference fields of one QP (raises if not accepted)."""
    x0, lam0, _, status = cvxopt_solve(H, f, G, w, A, b)
    x, lam, mu, active = polish(H, f, G, w, A, b, x0, lam0)
    res = kkt_residuals(H, f, G, w, A, b, x, lam, mu)
    if max(res.values()) > ACCEPT_TOL:
        raise RuntimeError(f"{name}: polished point rejected: {res}")
    dx = np.abs(x - x0).max() / max(1.0, np.abs(x).max())
    print(f"{name}: n={H.shape[0]} m={G.shape[0]} me={A.shape[0]} active={len(active)} "
          f"cvxopt={status} cvxopt_dx={dx:.1e} " +
          " ".join(f"{k}={v:.1e}" for k, v in res.items()), file=sys.stderr)
    return {"name": name, "source": source, "x": plain(x),
            "lambda": {"rows": active, "values": b64(lam[active])}, "mu": plain(mu),
            "active": active, "objective": float(0.5 * x @ H @ x + f @ x),
            "degenerate": classify(G, w, A, x, lam, active), "residuals": res,
            "cvxopt_dx": float(dx)}


# ---------------------------------------------------------------- the random set

def round_sig(a, digits):
    return np.array([float(f"{v:.{digits - 1}e}") for v in np.ravel(a)]).reshape(np.shape(a))


def spd(rng, n, cond, scale):
    """Symmetric positive definite, eigenvalues log-spaced in [scale, scale cond], rounded to
    enough significant digits that rounding keeps them (cond 1e6: 10 digits)."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    ev = scale * cond ** (np.arange(n) / max(n - 1, 1))
    H = Q @ np.diag(ev) @ Q.T
    H = round_sig(0.5 * (H + H.T), min(17, 4 + int(np.ceil(np.log10(cond)))))
    return 0.5 * (H + H.T)


# (name, n, m, equalities, active rows, cond H, kind). kind adds structure to the planted
# QP: dup (an active row twice), dep (a row that is the sum of two active ones, tight),
# weak (tight rows with zero multipliers), parallel (an active row and a copy turned by
# 1e-6, loose by 1e-7: loose by 1e-8 only, either row would satisfy the other within the
# solver's primal tolerance and both answers would be right), tinylam (active multipliers
# 1e-7), tinyslack (inactive rows loose by 1e-8), vertex (n active rows), sparse (a few
# non-zeros per row, as the MPC's).
RANDOM_SPECS = [
    ("plain-2", 2, 3, 0, 1, 10, ""), ("plain-3", 3, 5, 0, 2, 10, ""),
    ("inside-4", 4, 6, 0, 0, 10, ""), ("plain-5", 5, 8, 0, 3, 100, ""),
    ("plain-8", 8, 12, 0, 4, 100, ""), ("plain-12", 12, 20, 0, 6, 1e3, ""),
    ("plain-20", 20, 30, 0, 8, 1e2, ""), ("plain-32", 32, 48, 0, 12, 1e2, ""),
    ("plain-48", 48, 64, 0, 16, 1e2, ""), ("vertex-6", 6, 10, 0, 6, 10, "vertex"),
    ("vertex-16", 16, 24, 0, 16, 100, "vertex"), ("eq-3", 3, 4, 1, 1, 10, ""),
    ("eq-6", 6, 8, 2, 2, 10, ""), ("eq-10", 10, 14, 3, 4, 100, ""),
    ("eq-16", 16, 20, 5, 5, 100, ""), ("eq-24", 24, 30, 6, 8, 1e3, ""),
    ("eq-40", 40, 40, 8, 10, 100, ""), ("eq-only-8", 8, 0, 4, 0, 10, ""),
    ("dup-4", 4, 6, 0, 2, 10, "dup"), ("dup-12", 12, 18, 0, 5, 100, "dup"),
    ("dup-24", 24, 32, 2, 8, 100, "dup"), ("dep-5", 5, 7, 0, 2, 10, "dep"),
    ("dep-14", 14, 20, 0, 6, 100, "dep"), ("dep-30", 30, 36, 3, 10, 100, "dep"),
    ("weak-6", 6, 9, 0, 3, 10, "weak"), ("weak-18", 18, 26, 0, 6, 100, "weak"),
    ("weak-eq-28", 28, 34, 4, 8, 100, "weak"), ("parallel-8", 8, 12, 0, 3, 10, "parallel"),
    ("parallel-20", 20, 28, 0, 7, 100, "parallel"),
    ("tinylam-10", 10, 14, 0, 4, 10, "tinylam"), ("tinylam-24", 24, 30, 2, 8, 100, "tinylam"),
    ("tinyslack-9", 9, 14, 0, 3, 10, "tinyslack"),
    ("tinyslack-26", 26, 34, 0, 8, 100, "tinyslack"),
    ("illcond-6", 6, 9, 0, 3, 1e6, ""), ("illcond-12", 12, 18, 0, 5, 1e6, ""),
    ("illcond-eq-20", 20, 26, 4, 6, 1e6, ""), ("illcond-dup-16", 16, 22, 0, 6, 1e6, "dup"),
    ("illcond-vertex-10", 10, 14, 0, 10, 1e6, "vertex"),
    ("sparse-44", 44, 60, 0, 14, 100, "sparse"), ("sparse-eq-48", 48, 56, 6, 12, 100, "sparse"),
]


def planted(rng, n, m, me, k, cond, kind):
    """A QP planted around a KKT point (x*, lambda* > 0 on k rows), data rounded short."""
    H = spd(rng, n, cond, rng.uniform(0.5, 2.0))
    G = rng.integers(-5, 6, (m, n)).astype(float)
    if kind == "sparse":  # MPC-like rows: a few non-zeros each
        G = np.where(rng.random((m, n)) < 0.15, G, 0.0)
        G[np.arange(m), rng.integers(0, n, m)] = rng.choice([-3.0, -1.0, 1.0, 2.0], m)
    A = round_sig(rng.standard_normal((me, n)), 3)
    x = rng.standard_normal(n)
    rows = rng.permutation(m)
    active = np.sort(rows[:k])
    lam = np.zeros(m)
    lam[active] = 1e-7 if kind == "tinylam" else rng.uniform(0.1, 1.0, k)
    slack = rng.uniform(0.1, 1.0, m)
    slack[active] = 0.0
    if kind == "weak":
        slack[rows[k:k + 2]] = 0.0
    if kind == "tinyslack":
        slack[rows[k:k + 2]] = 1e-8
    mu = rng.standard_normal(me)
    f = round_sig(-(H @ x + G.T @ lam + A.T @ mu), 12)
    w = round_sig(G @ x + slack, 12)
    b = round_sig(A @ x, 12)
    if kind in ("dup", "dep", "parallel") and k >= 2:
        i, j = active[0], active[1]
        extra = {"dup": (G[i], w[i]), "dep": (G[i] + G[j], w[i] + w[j]),
                 "parallel": (G[i] + 1e-6 * G[j], w[i] + 1e-6 * w[j] + 1e-7)}[kind]
        G = np.vstack([G, extra[0]])
        w = np.append(w, extra[1])
    return H, f, G, w, A, b


def random_set():
    rng = np.random.default_rng(SEED)
    out = []
    for name, n, m, me, k, cond, kind in RANDOM_SPECS:
        H, f, G, w, A, b = planted(rng, n, m, me, k, cond, kind)
        if G.shape[0] == 0:  # cvxopt needs a row: a far one, never active
            G, w = np.zeros((1, n)), np.zeros(1)
            G[0, 0], w[0] = 1.0, 1e6
        ref = reference(name, f"planted {kind or 'plain'}, cond(H) {np.linalg.cond(H):.1e}",
                        H, f, G, w, A, b)
        out.append({**ref, "H": dense(H, True), "f": plain(f), "G": dense(G), "w": plain(w),
                    "A": dense(A.reshape(me, n)), "b": plain(b), "warm_from": -1,
                    "warm_shift": False})
    return {"format": "tcmpc-qp-reference-1", "structures": [], "qps": out}


# ---------------------------------------------------------------- the flight set

def flight_set(record, indices, horizon):
    qps = read_record(record)
    table = StructureTable()
    out = []
    position = {}
    for k in indices:
        H, f, G, w, x_rec = qps[k]
        n = H.shape[0]
        A, b = np.zeros((0, n)), np.zeros(0)
        kind = "hard" if n == 4 * horizon else "softened"
        source = f"{os.path.basename(record)} QP {k} ({kind}, N = {horizon})"
        ref = reference(f"flight-{k:03d}", source, H, f, G, w, A, b)
        ref["recorded_dx"] = float(np.abs(np.array(ref["x"]) - x_rec).max())
        prev = position.get(k - 1, -1)
        position[k] = len(out)
        w_matrix = table.encode(w.reshape(-1, 1), False)
        out.append({**ref, "H": table.encode(H, True), "f": b64(f), "G": table.encode(G, False),
                    "w": w_matrix, "A": dense(A), "b": [],
                    "x": b64(ref["x"]), "warm_from": prev,
                    "warm_shift": bool(prev >= 0 and qps[k - 1][0].shape[0] == 4 * horizon)})
    return {"format": "tcmpc-qp-reference-1", "structures": table.to_json(), "qps": out}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("random", help="the seeded random set")
    r.add_argument("out")
    fl = sub.add_parser("flight", help="QPs of a qp_bench --record file")
    fl.add_argument("record")
    fl.add_argument("out")
    fl.add_argument("--indices", default=",".join(map(str, DEFAULT_FLIGHT)))
    fl.add_argument("--horizon", type=int, default=10)
    args = parser.parse_args()
    if args.command == "random":
        data = random_set()
    else:
        data = flight_set(args.record, [int(i) for i in args.indices.split(",")], args.horizon)
    with open(args.out, "w") as f:
        json.dump(data, f, separators=(",", ":"))
        f.write("\n")


if __name__ == "__main__":
    main()

"""A linear MPC as one fixed-structure OSQP problem (sparse or condensed), values updated each tick.

The first-order MPCs of the smoother -- the force limits (paper eq. 13-14) and the smoothed radius
of the sphere formulation -- as one problem::

    min_U  Σ_{j=1..N} Σ_o w_{j,o} (c_o·x_j - ref_{j,o})²  +  Σ_{j=0..N-1} u_jᵀ diag(r) u_j
    s.t.   x_{j+1} = A x_j + B u_j                                (model, eq. 13)
           lo_j ≤ H x_j + G u_j ≤ hi_j        j = 0..N-1          (one block of rows per interval)

The constraint rows of interval j are written in terms of the state at its start and its input,
so they can describe the model's trajectory over all of [t_j, t_{j+1}] (for a first-order model:
both ends of the segment), not only the samples.

Two forms of the same QP (chosen by ``form``; the benchmark ``benchmarks/smoother_tick.py``
measures both):

- ``sparse``: variables z = [x_1..x_N, u_0..u_{N-1}], dynamics as equality rows; P is block
  diagonal and its values are a fixed sparse linear map of the weights.
- ``condensed``: variables U only, x_j = Φ_j x_0 + Γ_j U substituted; P is dense.

Rows of interval 0 that do not depend on u_0 are constants of the current state: they are checked
here (a violation = the state already violates the bound → status ``start_violated``) and left
out of the QP. Every solve returns a :class:`MpcSolution` with the OSQP status; a failed solve is
never returned as a plan (``ok`` False, ``U`` None).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from smooth_constraint_control.qp_support.osqp_interrupt import raise_if_interrupted

FORMS = ("sparse", "condensed")
_OK = {int(osqp.SolverStatus.OSQP_SOLVED)}


@dataclass
class MpcSolution:
    ok: bool
    status: str
    U: np.ndarray | None          # (N, nu)
    X: np.ndarray | None          # (N+1, nx), X[0] = x0, X[1] = A x0 + B u_0 exactly
    iterations: int = 0


def _triu_csc(M) -> sp.csc_matrix:
    M = sp.triu(sp.csc_matrix(M), format="csc")
    M.sort_indices()
    return M


class LinearMpc:
    """Fixed-structure OSQP problem for the MPC above; ``solve`` updates values and warm-starts."""

    def __init__(self, A, B, C, r, H, G, N: int, form: str = "sparse", *,
                 eps: float = 1e-6, max_iter: int = 4000):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.A, self.B = np.asarray(A, float), np.asarray(B, float)
        self.C, self.r = np.atleast_2d(np.asarray(C, float)), np.asarray(r, float)
        self.H, self.G = np.atleast_2d(np.asarray(H, float)), np.atleast_2d(np.asarray(G, float))
        self.N, self.form = int(N), form
        self.nx, self.nu = self.B.shape
        # input scaling: the QP variable is sqrt(r)·u, so its weight is 1 (OSQP converges far
        # faster on this than on the raw weights, which span 1 .. 1e7 here)
        self._su = 1.0 / np.sqrt(self.r)
        self._B_user, self._G_user = self.B, self.G
        self.B, self.G, self.r = self.B * self._su, self.G * self._su, np.ones_like(self.r)
        self.no, self.m = self.C.shape[0], self.H.shape[0]
        if self.N < 1:
            raise ValueError("horizon N must be >= 1")
        # rows of interval 0 that involve u_0 (the others are constants of x_0)
        self._row0 = np.flatnonzero(np.any(self.G != 0, axis=1))
        self._const0 = np.setdiff1d(np.arange(self.m), self._row0)
        self.const_rows0 = self._const0
        self._settings = dict(verbose=False, eps_abs=eps, eps_rel=eps, polishing=True,
                              warm_starting=True, max_iter=max_iter, adaptive_rho=True,
                              check_termination=10)
        self._solver = None
        self._w_prev = None
        self._last = None
        if form == "sparse":
            self._build_sparse()
        else:
            self._build_condensed()

    # -- structure ---------------------------------------------------------------------------
    def _build_sparse(self):
        N, nx, nu, no = self.N, self.nx, self.nu, self.no
        self.nz = N * nx + N * nu
        # P = blkdiag_j(Cᵀ diag(w_j) C) ⊕ blkdiag(diag(r)); values = Mw @ w + p_const
        pattern = (np.abs(self.C).T @ np.abs(self.C)) != 0
        blocks = [sp.csc_matrix(pattern.astype(float)) for _ in range(N)]
        Ppat = _triu_csc(sp.block_diag(blocks + [sp.identity(N * nu)], format="csc"))
        rows, cols = [], []
        for c in range(Ppat.shape[1]):
            for k in range(Ppat.indptr[c], Ppat.indptr[c + 1]):
                rows.append(Ppat.indices[k]); cols.append(c)
        rows, cols = np.array(rows), np.array(cols)
        nnz = len(rows)
        Mw = sp.lil_matrix((nnz, N * no))
        p_const = np.zeros(nnz)
        for k in range(nnz):
            i, c = rows[k], cols[k]
            if c >= N * nx:
                p_const[k] = self.r[(c - N * nx) % nu] if i == c else 0.0
                continue
            j, a, b = c // nx, i % nx, c % nx
            for o in range(no):
                v = self.C[o, a] * self.C[o, b]
                if v:
                    Mw[k, j * no + o] = v
        self._Ppat, self._Mw, self._p_const = Ppat, sp.csr_matrix(Mw), p_const
        # constraints: dynamics (N nx rows) + interval rows (len(row0) + (N-1) m)
        I = sp.identity(nx, format="csc")
        Ax_dyn = sp.kron(sp.identity(N), I) - sp.kron(sp.eye(N, k=-1), self.A)
        Au_dyn = -sp.kron(sp.identity(N), self.B)
        R0 = len(self._row0)
        Gx = [sp.csc_matrix((R0, N * nx))]
        Gu = [sp.hstack([sp.csc_matrix(self.G[self._row0]), sp.csc_matrix((R0, (N - 1) * nu))])]
        if N > 1:   # interval j = 1..N-1 uses x_j (variable j-1) and u_j
            Gx.append(sp.hstack([sp.kron(sp.identity(N - 1), self.H), sp.csc_matrix(((N - 1) * self.m, nx))]))
            Gu.append(sp.hstack([sp.csc_matrix(((N - 1) * self.m, nu)), sp.kron(sp.identity(N - 1), self.G)]))
        Gx, Gu = sp.vstack(Gx), sp.vstack(Gu)
        self._Acons = sp.vstack([sp.hstack([Ax_dyn, Au_dyn]), sp.hstack([Gx, Gu])], format="csc")
        self._Acons.sort_indices()

    def _build_condensed(self):
        N, nx, nu = self.N, self.nx, self.nu
        self.nz = N * nu
        Phi = np.zeros(((N + 1) * nx, nx))
        Gam = np.zeros(((N + 1) * nx, N * nu))
        Phi[:nx] = np.eye(nx)
        for j in range(N):
            Phi[(j + 1) * nx:(j + 2) * nx] = self.A @ Phi[j * nx:(j + 1) * nx]
            Gam[(j + 1) * nx:(j + 2) * nx] = self.A @ Gam[j * nx:(j + 1) * nx]
            Gam[(j + 1) * nx:(j + 2) * nx, j * nu:(j + 1) * nu] = self.B
        self._Phi, self._Gam = Phi, Gam
        Cb = np.kron(np.eye(N), self.C)
        self._Phi_y = Cb @ Phi[nx:]
        self._Gam_y = Cb @ Gam[nx:]
        # interval rows: H x_j + G u_j, j = 0..N-1
        Hb = np.kron(np.eye(N), self.H)
        Gb = np.kron(np.eye(N), self.G)
        Arows = Hb @ Gam[:N * nx] + Gb
        keep = np.concatenate([self._row0, self.m + np.arange((N - 1) * self.m)])
        self._keep = keep
        self._Acons_dense = Arows[keep]
        self._Hoff = (Hb @ Phi[:N * nx])[keep]
        self._Acons = sp.csc_matrix(self._Acons_dense)
        self._Acons.sort_indices()
        self._Ppat = _triu_csc(np.ones((N * nu, N * nu)))
        self._tril = np.tril_indices(N * nu)

    # -- values ------------------------------------------------------------------------------
    def _P_values(self, w: np.ndarray) -> np.ndarray:
        if self.form == "sparse":
            return self._Mw @ w.ravel() + self._p_const
        Gw = self._Gam_y * w.ravel()[:, None]
        Pd = self._Gam_y.T @ Gw + np.diag(np.tile(self.r, self.N))
        # CSC of the upper triangle = column c, rows 0..c = (symmetric P) row c, columns 0..c
        return Pd[self._tril]

    def unsolvable(self, x0, ref, w, lo, hi) -> str | None:
        """Why the step cannot be planned (``non_finite_input``, ``start_violated``: the rows of
        interval 0 fixed by x0 violate their bounds), or None."""
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(ref)) and np.all(np.isfinite(w))
                and not np.any(np.isnan(lo)) and not np.any(np.isnan(hi)) and np.all(w > 0)):
            return "non_finite_input"
        c0 = self.H[self._const0] @ x0
        tol = 1e-9 * (1.0 + np.abs(c0))
        if np.any(c0 < lo[0, self._const0] - tol) or np.any(c0 > hi[0, self._const0] + tol):
            return "start_violated"
        return None

    def solve(self, x0, ref, w, lo, hi) -> MpcSolution:
        """One MPC step from state x0 with references ref (N, no), weights w (N, no) > 0 and
        interval-row bounds lo, hi (N, m) (±inf allowed). Returns the plan or a failed status."""
        N, nx, nu, m = self.N, self.nx, self.nu, self.m
        x0 = np.asarray(x0, float)
        ref, w = np.asarray(ref, float).reshape(N, self.no), np.asarray(w, float).reshape(N, self.no)
        lo, hi = np.asarray(lo, float).reshape(N, m), np.asarray(hi, float).reshape(N, m)
        why = self.unsolvable(x0, ref, w, lo, hi)
        if why:
            return MpcSolution(False, why, None, None)
        off0 = self.H[self._row0] @ x0
        if self.form == "sparse":
            q = np.concatenate([-(self.C.T @ (w * ref).T).T.ravel(), np.zeros(N * nu)])
            beq = np.zeros(N * nx)
            beq[:nx] = self.A @ x0
            l = np.concatenate([beq, lo[0, self._row0] - off0, lo[1:].ravel()])
            u = np.concatenate([beq, hi[0, self._row0] - off0, hi[1:].ravel()])
        else:
            e = self._Phi_y @ x0 - ref.ravel()
            q = self._Gam_y.T @ (w.ravel() * e)
            off = self._Hoff @ x0
            l = np.concatenate([lo[0, self._row0], lo[1:].ravel()]) - off
            u = np.concatenate([hi[0, self._row0], hi[1:].ravel()]) - off
        l = np.where(np.isfinite(l), l, -osqp.constant("OSQP_INFTY"))
        u = np.where(np.isfinite(u), u, osqp.constant("OSQP_INFTY"))
        Px = self._P_values(w)
        if self._solver is None:
            P = self._Ppat.copy()
            P.data = Px
            self._solver = osqp.OSQP()
            self._solver.setup(P, q, self._Acons, l, u, **self._settings)
        elif self._w_prev is not None and np.array_equal(self._w_prev, w):
            self._solver.update(q=q, l=l, u=u)
        else:
            self._solver.update(q=q, l=l, u=u, Px=Px)
        self._w_prev = w.copy()
        if self._last is not None:
            self._solver.warm_start(x=self._last[0], y=self._last[1])
        res = self._solver.solve(raise_error=False)
        raise_if_interrupted(res.info.status_val)
        status = int(res.info.status_val)
        if status not in _OK or res.x is None or not np.all(np.isfinite(res.x)):
            self._last = None
            self._solver.warm_start(x=np.zeros(self.nz), y=np.zeros(self._Acons.shape[0]))
            return MpcSolution(False, str(res.info.status), None, None, int(res.info.iter))
        if self.form == "sparse":
            U = res.x[N * nx:].reshape(N, nu)
            X = np.vstack([x0, res.x[:N * nx].reshape(N, nx)])
        else:
            U = res.x.reshape(N, nu)
            X = (self._Phi @ x0 + self._Gam @ res.x).reshape(N + 1, nx)
        self._last = self._shifted(res.x, res.y)
        U = U * self._su
        # the committed step is recomputed exactly; later plan points are OSQP's (residual <= eps)
        X[1] = self.A @ x0 + self._B_user @ U[0]
        return MpcSolution(True, "solved", U, X, int(res.info.iter))

    def _shifted(self, x, y):
        """The solution moved one step ahead (last step repeated): the MPC warm start."""
        N, nx, nu, m = self.N, self.nx, self.nu, self.m
        def sh(v, k):
            v = v.reshape(N, k)
            return np.vstack([v[1:], v[-1:]]).ravel()
        if self.form == "sparse":
            xs = np.concatenate([sh(x[:N * nx], nx), sh(x[N * nx:], nu)])
            yd, y0, yr = y[:N * nx], y[N * nx:N * nx + len(self._row0)], y[N * nx + len(self._row0):]
        else:
            xs = sh(x, nu)
            yd, y0, yr = None, y[:len(self._row0)], y[len(self._row0):]
        if N > 1:
            yr_full = yr.reshape(N - 1, m)
            y0n = yr_full[0, self._row0]
            yrn = np.vstack([yr_full[1:], yr_full[-1:]]).ravel()
        else:
            y0n, yrn = y0, yr
        ys = np.concatenate(([sh(yd, nx)] if yd is not None else []) + [y0n, yrn])
        return xs, ys

    def reset(self) -> None:
        self._last = None

    def check_step(self, x0, u0, x1, lo, hi, tol: float = 1e-9) -> bool:
        """Exact check of the committed step against *unmargined* bounds lo, hi (2, m): every row
        of interval 0, and the rows of interval 1 that the next tick cannot change any more."""
        r0 = self.H @ x0 + self._G_user @ u0
        r1 = (self.H @ x1)[self._const0]
        t0, t1 = tol * (1 + np.abs(r0)), tol * (1 + np.abs(r1))
        return bool(np.all(r0 >= lo[0] - t0) and np.all(r0 <= hi[0] + t0)
                    and np.all(r1 >= lo[1, self._const0] - t1) and np.all(r1 <= hi[1, self._const0] + t1))

    def rows(self, X, U) -> np.ndarray:
        """Interval rows H x_j + G u_j, (len(U), m), for an exact check of a plan."""
        return X[:len(U)] @ self.H.T + U @ self._G_user.T

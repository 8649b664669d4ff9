"""Monte Carlo campaigns: seeded runs in parallel (local processes or a Dask cluster).

Run ``i`` of a campaign with base seed ``s`` uses ``SeedSequence(s).spawn(N)[i]``, which
depends only on ``(s, i)``: any run can be replayed alone (``replay_run``). Each run
returns a small :class:`RunSummary` (claim metrics, 1 Hz error/sigma series, NEES, NIS),
so that thousands of runs fit in memory and travel cheaply between processes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .claims import CLAIMS, claim_metrics
from .consistency import chi2_bounds, error_state, nees, nis_per_window

__all__ = ["RunSummary", "MonteCarloResult", "run_one", "run_montecarlo", "replay_run", "run_seed"]


@dataclass(frozen=True)
class RunSummary:
    index: int
    spawn_key: tuple
    entropy: int
    claims: dict              # key -> (value, 3-sigma)
    t: np.ndarray             # (T,) s, 1 Hz
    err: np.ndarray           # (T, n) error state
    sig: np.ndarray           # (T, n) filter 1-sigma
    nees_nav: np.ndarray      # (T,) dof 9
    nees_instr: np.ndarray    # (T,) dof = number of instrument states
    nis_t: np.ndarray
    nis_sum: np.ndarray
    nis_dof: np.ndarray
    labels: tuple
    wall_s: float


def run_seed(base_seed: int, runs: int, i: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(base_seed)).spawn(int(runs))[int(i)]


def run_one(sc, seed: np.random.SeedSequence, index: int = 0, mode: str | None = None) -> RunSummary:
    import time
    from .. import pipeline as P
    t0 = time.perf_counter()
    sim = P.simulate(sc, seed)
    res, _ = P.estimate(sim, seed, mode)
    err = P.compute_errors(sim, res)
    cm = claim_metrics(err, res) if sc.trajectory_kind == "ballistic" and res.t[-1] >= 600 else {}
    at = res.P_idx
    e = error_state(err, res, at)
    L = res.layout
    nav_idx = np.r_[L.pos, L.vel, L.att]
    instr = np.array([s for s in L.param_index if s >= 0], dtype=np.int64)
    Pj = res.P_hist
    nn = nees(e, Pj, nav_idx)
    ni = nees(e, Pj, instr) if instr.size else np.zeros(len(at))
    sig = np.sqrt(np.einsum("jii->ji", Pj))
    nt, ns, nd = nis_per_window(res, sim.truth.dt, 1.0)
    return RunSummary(index, tuple(seed.spawn_key), int(seed.entropy), cm, at * sim.truth.dt, e, sig, nn, ni,
                      nt, ns, nd, tuple(L.labels), time.perf_counter() - t0)


def _task(args):
    sc, seed, i, mode = args
    return run_one(sc, seed, i, mode)


@dataclass(frozen=True)
class MonteCarloResult:
    runs: list
    scenario_name: str
    base_seed: int

    @property
    def n(self) -> int:
        return len(self.runs)

    def claim_table(self):
        """[(claim, p95, median, mean 3-sigma, values (N,))] in SI."""
        rows = []
        for c in CLAIMS:
            vals = np.array([r.claims[c.key][0] for r in self.runs if c.key in r.claims])
            sigs = np.array([r.claims[c.key][1] for r in self.runs if c.key in r.claims])
            if vals.size == 0:
                continue
            rows.append((c, float(np.nanpercentile(vals, 95)), float(np.nanmedian(vals)),
                         float(np.nanmean(sigs)), vals))
        return rows

    def rms_vs_sigma(self):
        """(t (T,), rms error (T,n), mean sigma (T,n)) over the runs."""
        T = min(len(r.t) for r in self.runs)
        E = np.stack([r.err[:T] for r in self.runs])
        S = np.stack([r.sig[:T] for r in self.runs])
        return self.runs[0].t[:T], np.sqrt(np.mean(E ** 2, axis=0)), np.mean(S, axis=0)

    def nees_stats(self):
        """t, mean NEES (nav, instr), 95 % bounds (nav, instr)."""
        T = min(len(r.t) for r in self.runs)
        nav = np.mean([r.nees_nav[:T] for r in self.runs], axis=0)
        ins = np.mean([r.nees_instr[:T] for r in self.runs], axis=0)
        n_instr = sum(1 for lab in self.runs[0].labels if lab not in
                      ("dr_x", "dr_y", "dr_z", "dv_x", "dv_y", "dv_z", "phi_x", "phi_y", "phi_z", "cdt", "cddt"))
        return (self.runs[0].t[:T], nav, ins, chi2_bounds(9, self.n), chi2_bounds(max(n_instr, 1), self.n),
                n_instr)

    def nis_stats(self):
        W = min(len(r.nis_t) for r in self.runs)
        s = np.sum([r.nis_sum[:W] for r in self.runs], axis=0)
        d = np.sum([r.nis_dof[:W] for r in self.runs], axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            lo = np.where(d > 0, chi2_bounds(d, 1)[0] / np.maximum(d, 1), np.nan)
            hi = np.where(d > 0, chi2_bounds(d, 1)[1] / np.maximum(d, 1), np.nan)
            return self.runs[0].nis_t[:W], s / np.where(d > 0, d, np.nan), lo, hi


def run_montecarlo(sc, runs: int, workers: int = 2, scheduler: str | None = None, progress=None,
                   mode: str | None = None, indices=None) -> MonteCarloResult:
    """Run ``runs`` seeded runs (or only ``indices``) of scenario ``sc``.

    ``workers`` local processes (1 = in this process); ``scheduler`` a Dask scheduler
    address ("tcp://host:port") to run on a cluster instead. ``progress(i_done, n)`` is
    called as runs finish."""
    seeds = np.random.SeedSequence(int(sc.seed)).spawn(int(runs))
    idx = list(range(runs)) if indices is None else list(indices)
    tasks = [(sc, seeds[i], i, mode) for i in idx]
    out = []
    if scheduler:
        from dask.distributed import Client, as_completed
        with Client(scheduler, timeout="30s") as client:
            futs = client.map(_task, tasks, pure=False)
            for k, f in enumerate(as_completed(futs)):
                out.append(f.result())
                if progress:
                    progress(k + 1, len(tasks))
    elif workers <= 1:
        for k, tk in enumerate(tasks):
            out.append(_task(tk))
            if progress:
                progress(k + 1, len(tasks))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed as fut_done
        # fork (Linux) starts workers instantly with the compiled kernels already loaded;
        # elsewhere spawn (workers load numba's on-disk cache)
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
            futs = [ex.submit(_task, tk) for tk in tasks]
            for k, f in enumerate(fut_done(futs)):
                out.append(f.result())
                if progress:
                    progress(k + 1, len(tasks))
    out.sort(key=lambda r: r.index)
    return MonteCarloResult(out, sc.name, int(sc.seed))


def replay_run(sc, runs: int, i: int, mode: str | None = None):
    """The full :class:`deepnav.pipeline.RunResult` of run ``i`` of a campaign."""
    from .. import pipeline as P
    return P.run(sc, run_seed(sc.seed, runs, i), mode)

"""Monte Carlo campaigns: seeded runs in parallel (local processes or a Dask cluster).

Run ``k`` of a campaign with base seed ``s`` (the scenario's ``seed``, or ``deepnav
montecarlo --seed s``) is the run of the int seed ``s + k`` (:func:`run_seed`): exactly
``deepnav run SCENARIO --seed <s + k>`` (same :func:`deepnav.pipeline.simulate` and
``estimate`` calls, same streams, bit for bit: tested), so any run can be replayed alone
(``replay_run``, ``montecarlo --replay k``) and its seed is written in the outputs
(``runs.parquet`` and ``errors_runs.parquet``, column ``seed``). Campaigns of
neighbouring base seeds share runs (``s = 1`` run 1 is ``s = 2`` run 0).

Each run returns a small :class:`RunSummary` (claim metrics when they apply, the error
state and filter sigmas at the covariance epochs, NEES, NIS), so that thousands of runs
fit in memory and travel cheaply between processes.

Statistics fit the scenario: :func:`scenario_windows` derives the windows from its
duration and events (whole run, steady state = second half, every outage and
few-satellite window), and :meth:`MonteCarloResult.window_stats` reports position,
velocity and attitude errors and NEES in each. The paper's claims (windows from 100 s
on) are computed only where :func:`deepnav.analysis.claims.claims_apply` says they apply.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..imu.model import PARAM_NAMES
from .claims import CLAIMS, claim_metrics, claims_apply
from .consistency import chi2_bounds, error_state, nees, nis_per_window, prior_adjusted_mean

__all__ = ["RunSummary", "MonteCarloResult", "Window", "run_one", "run_montecarlo", "replay_run", "run_seed",
           "scenario_windows", "prior_is_filter_prior", "NAV_LABELS"]

#: labels of the navigation error states (the rest are instrument errors and clock)
NAV_LABELS = ("dr_x", "dr_y", "dr_z", "dv_x", "dv_y", "dv_z", "phi_x", "phi_y", "phi_z")


@dataclass(frozen=True)
class RunSummary:
    index: int
    seed: int                 # the int seed of the run: `deepnav run --seed <seed>` replays it
    claims: dict              # key -> (value, 3-sigma); empty when the claims do not apply
    t: np.ndarray             # (T,) s, covariance epochs
    err: np.ndarray           # (T, n) error state (filter convention, consistency.error_state)
    sig: np.ndarray           # (T, n) filter 1-sigma
    nees_nav: np.ndarray      # (T,) dof 9
    nees_instr: np.ndarray    # (T,) dof = number of instrument states
    nis_t: np.ndarray
    nis_sum: np.ndarray
    nis_dof: np.ndarray
    labels: tuple
    filled: tuple             # (n,) bool: the state's error is known (error_state fills it)
    wall_s: float
    nees_accel: np.ndarray | None = None   # (T,) accelerometer states of the layout (15 in paper38)
    nees_gyro: np.ndarray | None = None    # (T,) gyro states (12 in paper38)


def run_seed(base_seed: int, i: int) -> int:
    """The int seed of run ``i`` of a campaign of base seed ``base_seed``: ``base + i``."""
    if int(base_seed) < 0 or int(i) < 0:
        raise ValueError(f"seeds: base seed and run index must be >= 0, got {base_seed}, {i}")
    return int(base_seed) + int(i)


@dataclass(frozen=True)
class Window:
    """A time window of a scenario [start, end] (s) in which statistics are reported."""
    name: str
    kind: str          # "run", "steady", "outage", "few_satellites"
    start: float
    end: float


def scenario_windows(sc, t_end: float | None = None) -> list[Window]:
    """Windows derived from the scenario: the whole run [0, T], the steady state (the
    second half, [T/2, T]), and every ``[[events.outage]]`` / ``[[events.few_satellites]]``
    window (clipped to the run; dropped when it starts after the end). ``T`` is
    ``t_end`` (the last covariance epoch) or the scenario's duration."""
    T = float(sc.duration if t_end is None else t_end)
    out = [Window("whole run", "run", 0.0, T), Window("steady state (second half)", "steady", T / 2, T)]
    for i, w in enumerate(sc.outages):
        if w.start < T:
            out.append(Window(f"outage {i + 1}", "outage", float(w.start), float(min(w.start + w.duration, T))))
    for i, w in enumerate(sc.few_satellites):
        if w.start < T:
            out.append(Window(f"{w.count} satellites {i + 1}", "few_satellites", float(w.start),
                              float(min(w.start + w.duration, T))))
    return out


def run_one(sc, seed: int, index: int = 0, mode: str | None = None, with_claims: bool | None = None) -> RunSummary:
    """One run of the int seed ``seed`` (what ``deepnav run --seed`` does), summarized.
    ``with_claims`` None: :func:`claims_apply` decides."""
    import time

    from .. import pipeline as P
    t0 = time.perf_counter()
    seed = int(seed)
    sim = P.simulate(sc, seed)
    res, _ = P.estimate(sim, seed, mode)
    err = P.compute_errors(sim, res)
    if with_claims is None:
        with_claims = claims_apply(sc)[0]
    cm = claim_metrics(err, res) if with_claims else {}
    at = res.P_idx
    e = error_state(err, res, at)
    L = res.layout
    nav_idx = np.r_[L.pos, L.vel, L.att]
    instr = np.array([s for s in L.param_index if s >= 0], dtype=np.int64)
    acc = np.array([s for s in L.param_index[:15] if s >= 0], dtype=np.int64)
    gyr = np.array([s for s in L.param_index[15:27] if s >= 0], dtype=np.int64)
    filled = np.zeros(L.n, bool)
    filled[nav_idx] = True
    filled[instr] = True
    if "clock" in L and "clock" in err:
        filled[L.clock] = True
    Pj = res.P_hist
    nn = nees(e, Pj, nav_idx)
    ni = nees(e, Pj, instr) if instr.size else np.zeros(len(at))
    na = nees(e, Pj, acc) if acc.size else np.zeros(len(at))
    ng = nees(e, Pj, gyr) if gyr.size else np.zeros(len(at))
    sig = np.sqrt(np.einsum("jii->ji", Pj))
    nt, ns, nd = nis_per_window(res, sim.truth.dt, 1.0)
    return RunSummary(index, seed, cm, at * sim.truth.dt, e, sig, nn, ni, nt, ns, nd, tuple(L.labels),
                      tuple(bool(x) for x in filled), time.perf_counter() - t0, na, ng)


def _task(args):
    sc, seed, i, mode, with_claims = args
    return run_one(sc, seed, i, mode, with_claims)


@dataclass(frozen=True)
class MonteCarloResult:
    runs: list
    scenario_name: str
    base_seed: int
    windows: tuple = ()           # Window, from scenario_windows
    claims_apply: bool = False
    claims_note: str = ""         # why the claims do not apply
    prior_matches: bool = False   # the truth's initial errors are drawn from the filter's P0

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

    def error_series(self) -> dict:
        """Per-run series, one row per (run, covariance epoch): ``run``, ``seed`` (the int
        seed of the run), ``t_s``, then for every state whose error is known
        ``err_<label>`` = estimate minus truth (SI: dr m, dv m/s, phi rad of the filter's
        nav frame, instrument errors in their model units, cdt m, cddt m/s; the sign
        of the attitude is that of ``C_hat = (I - [phi x]) C``) and ``sigma_<label>``, the
        filter's 1-sigma. The columns of ``deepnav run``'s ``errors.parquet`` at these
        epochs (``err_r_x_m`` = ``err_dr_x``, ``err_b_x`` = ``err_b_x``, ...)."""
        r0 = self.runs[0]
        keep = [j for j, f in enumerate(r0.filled) if f]
        sign = np.array([1.0 if r0.labels[j] in NAV_LABELS else -1.0 for j in keep])   # error_state: true - est
        cols = {"run": np.concatenate([np.full(len(r.t), r.index, np.int32) for r in self.runs]),
                "seed": np.concatenate([np.full(len(r.t), r.seed, np.int64) for r in self.runs]),
                "t_s": np.concatenate([r.t for r in self.runs])}
        E = np.concatenate([r.err[:, keep] for r in self.runs]) * sign
        S = np.concatenate([r.sig[:, keep] for r in self.runs])
        for c, j in enumerate(keep):
            cols[f"err_{r0.labels[j]}"] = E[:, c]
        for c, j in enumerate(keep):
            cols[f"sigma_{r0.labels[j]}"] = S[:, c]
        return cols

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
        r0 = self.runs[0]
        n_instr = sum(1 for lab, f in zip(r0.labels, r0.filled) if f and lab not in NAV_LABELS + ("cdt", "cddt"))
        return (self.runs[0].t[:T], nav, ins, chi2_bounds(9, self.n), chi2_bounds(max(n_instr, 1), self.n),
                n_instr)

    def block_nees(self) -> list[dict]:
        """Per-block NEES over the runs (navigation 9, accelerometer, gyro, all instrument
        states), one dict per block: ``dof``; ``t0`` the N-run mean NEES at the first
        covariance epoch (t = 0: the truth's draw, before any filtering); ``mean`` the
        time-mean of the N-run mean NEES (the campaign statistic of ``nees_stats``);
        ``lo``, ``hi`` its chi-square 95 % band (``chi2_bounds(dof, N)``) and ``inside``;
        ``change`` / ``change_se`` the mean over runs of (time-mean - t0), what the filter
        adds to the draw (0 for a consistent filter); ``adjusted`` / ``adjusted_se`` the
        control-variate estimate of the mean NEES (``consistency.prior_adjusted_mean``),
        ``dof`` for a consistent filter, and ``beta``. ``adjusted`` and ``change`` are
        only meaningful when the truth is drawn from the filter's P0 (``prior_matches``,
        then ``adjusted_applies`` is True)."""
        T = min(len(r.t) for r in self.runs)
        r0 = self.runs[0]
        lab = [lb for lb, f in zip(r0.labels, r0.filled) if f]
        n_acc = sum(1 for lb in lab if lb in PARAM_NAMES[:15])
        n_gyr = sum(1 for lb in lab if lb in PARAM_NAMES[15:27])
        blocks = [("navigation", 9, "nees_nav"), ("accelerometer", n_acc, "nees_accel"),
                  ("gyro", n_gyr, "nees_gyro"), ("instruments", n_acc + n_gyr, "nees_instr")]
        out = []
        for name, dof, attr in blocks:
            if dof == 0 or getattr(r0, attr) is None:
                continue
            X = np.stack([getattr(r, attr)[:T] for r in self.runs])        # (N, T)
            y, x0 = X.mean(axis=1), X[:, 0]
            lo, hi = chi2_bounds(dof, self.n)
            m = float(X.mean())
            d = y - x0
            adj, se, beta = prior_adjusted_mean(x0, y, dof)
            out.append({"block": name, "dof": int(dof), "runs": self.n, "t0": float(x0.mean()), "mean": m,
                        "lo": float(lo), "hi": float(hi), "inside": bool(lo <= m <= hi),
                        "change": float(d.mean()),
                        "change_se": float(d.std(ddof=1) / np.sqrt(self.n)) if self.n > 1 else float("nan"),
                        "adjusted": adj, "adjusted_se": se, "beta": beta, "adjusted_applies": bool(self.prior_matches)})
        return out

    def window_stats(self) -> list[dict]:
        """Per scenario window, over the runs (SI: m, m/s, rad): 3-D position, velocity and
        attitude (misalignment vector) errors as rms over runs and epochs, the 95th
        percentile over runs of the largest error in the window (``p95_max``), the mean over
        runs of the filter's largest 3-D 3-sigma there (``sigma3``); the mean navigation and
        instrument NEES over runs and epochs, and the fraction of epochs whose N-run mean
        NEES is inside its chi-square 95 % band. Windows without a covariance epoch are
        left out."""
        T = min(len(r.t) for r in self.runs)
        t = self.runs[0].t[:T]
        lab = list(self.runs[0].labels)
        E = np.stack([r.err[:T] for r in self.runs])
        S = np.stack([r.sig[:T] for r in self.runs])
        Nn = np.stack([r.nees_nav[:T] for r in self.runs])
        Ni = np.stack([r.nees_instr[:T] for r in self.runs])
        n_instr = sum(1 for lb, f in zip(lab, self.runs[0].filled) if f and lb not in NAV_LABELS
                      and lb not in ("cdt", "cddt"))
        bn = chi2_bounds(9, self.n)
        bi = chi2_bounds(max(n_instr, 1), self.n)
        blocks = {"pos": [lab.index(f"dr_{a}") for a in "xyz"], "vel": [lab.index(f"dv_{a}") for a in "xyz"],
                  "att": [lab.index(f"phi_{a}") for a in "xyz"]}
        out = []
        for w in self.windows:
            m = (t >= w.start - 1e-9) & (t <= w.end + 1e-9)
            if not m.any():
                continue
            row = {"window": w.name, "kind": w.kind, "start_s": w.start, "end_s": w.end, "epochs": int(m.sum())}
            for key, idx in blocks.items():
                n_err = np.linalg.norm(E[:, m][:, :, idx], axis=2)            # (N, Tm)
                n_sig = 3 * np.linalg.norm(S[:, m][:, :, idx], axis=2)
                row[f"{key}_rms"] = float(np.sqrt(np.mean(n_err ** 2)))
                row[f"{key}_p95_max"] = float(np.percentile(n_err.max(axis=1), 95))
                row[f"{key}_sigma3"] = float(np.mean(n_sig.max(axis=1)))
            mn, mi = Nn[:, m].mean(axis=0), Ni[:, m].mean(axis=0)
            row.update(nees_nav_mean=float(mn.mean()), nees_nav_fraction_inside=float(np.mean((mn >= bn[0]) & (mn <= bn[1]))),
                       nees_instr_mean=float(mi.mean()),
                       nees_instr_fraction_inside=float(np.mean((mi >= bi[0]) & (mi <= bi[1]))))
            out.append(row)
        return out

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
    ok, note = claims_apply(sc)
    idx = list(range(runs)) if indices is None else list(indices)
    tasks = [(sc, run_seed(sc.seed, i), i, mode, ok) for i in idx]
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
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures import as_completed as fut_done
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
    t_end = min(float(r.t[-1]) for r in out) if out else None
    return MonteCarloResult(out, sc.name, int(sc.seed), tuple(scenario_windows(sc, t_end)), ok, note,
                            prior_is_filter_prior(sc))


def prior_is_filter_prior(sc) -> bool:
    """True when the truth's initial errors are drawn from the filter's own P0: the filter
    reads the truth's IMU spec (no ``[filter.tuning]`` noise or bias key, which would set
    ``tuning.spec``), no fixed truth instrument values, no fixed or receiver-derived initial
    navigation errors (``[filter.initial_errors]``). Then the NEES at t = 0 is an
    exact chi-square sample (``MonteCarloResult.block_nees``)."""
    tu = getattr(sc, "tuning", None)
    if tu is not None and (tu.spec is not None or tu.init_att_ned is not None or tu.init_pos_ned is not None
                           or tu.init_vel_ned is not None):
        return False
    spec = sc.imu
    return all(getattr(spec, k, None) is None for k in ("fixed_accel_bias", "fixed_accel_matrix",
                                                         "fixed_gyro_bias", "fixed_gyro_matrix"))


def replay_run(sc, i: int, mode: str | None = None):
    """The full :class:`deepnav.pipeline.RunResult` of run ``i`` of a campaign (the run
    of the int seed ``sc.seed + i``)."""
    from .. import pipeline as P
    return P.run(sc, run_seed(sc.seed, i), mode)

"""Sky plot and DOP plot as SVG, written without matplotlib (the default figures of
``deepnav spp``).

Importing matplotlib and drawing the two PNG figures of a 2880-epoch day took ~0.6 s, as
long as the whole rest of the command (reading, SPP, writing); these SVG files are text
built with numpy (~20 ms) and open in any browser. The PNG versions stay available as
:func:`deepnav.plots.gnss.skyplot` / :func:`~deepnav.plots.gnss.dop_plot`. Tracks and
series are thinned to at most ``max_points`` points each (every k-th epoch; a gap of more
than one kept step breaks the line). Files are written atomically (temporary file in the
same directory, ``os.replace``).
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

__all__ = ["skyplot_svg", "dop_svg"]

def escape(s: str) -> str:
    """``html.escape(s)`` (quotes too), without importing :mod:`html` and its entity
    tables (~3 ms of a short command's start)."""
    return (s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;").replace("'", "&#x27;"))


_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def _write(path, parts, w, h) -> None:
    text = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" '
            f'font-family="sans-serif" font-size="11">\n<rect width="{w}" height="{h}" fill="white"/>\n'
            + "\n".join(parts) + "\n</svg>\n")
    d = os.path.dirname(os.path.abspath(str(path)))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".svg", dir=d)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        m = os.umask(0o022)
        os.umask(m)
        os.chmod(tmp, 0o666 & ~m)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _paths(x, y, ok, color, width=1.0, dash=None) -> str:
    """One <path> of the runs of ``ok`` (consecutive kept points joined)."""
    segs, cur = [], []
    for xi, yi, o in zip(x.tolist(), y.tolist(), ok.tolist()):
        if o:
            cur.append(f"{xi:.1f},{yi:.1f}")
        elif cur:
            segs.append(cur)
            cur = []
    if cur:
        segs.append(cur)
    if not segs:
        return ""
    d = " ".join("M" + " L".join(s) for s in segs)
    da = f' stroke-dasharray="{dash}"' if dash else ""
    return f'<path d="{d}" fill="none" stroke="{color}" stroke-width="{width}"{da}/>'


def _thin(n: int, max_points: int) -> np.ndarray:
    return np.arange(0, n, max(1, -(-n // max_points)))


def skyplot_svg(path, az, el, sats, title: str = "Sky plot", el_mask_rad: float | None = None,
                max_points: int = 400) -> None:
    """Sky plot of satellite tracks: az, el (E,S) rad (NaN = not seen), sats (S,) ids;
    north up, azimuth clockwise, radius ``90 deg - el``."""
    az = np.asarray(az, float)
    el = np.asarray(el, float)
    W = H = 480
    cx, cy, R = W / 2, H / 2 + 10, 200.0
    p = [f'<text x="{cx}" y="18" text-anchor="middle" font-size="13">{escape(title)}</text>']
    for e in (0, 30, 60):
        p.append(f'<circle cx="{cx}" cy="{cy}" r="{R * (90 - e) / 90:.1f}" fill="none" stroke="#ccc"/>'
                 f'<text x="{cx + 3}" y="{cy - R * (90 - e) / 90 + 12:.1f}" fill="#888">{e}</text>')
    for a, lab in ((0, "N"), (90, "E"), (180, "S"), (270, "W")):
        s, c = np.sin(np.deg2rad(a)), np.cos(np.deg2rad(a))
        p.append(f'<line x1="{cx}" y1="{cy}" x2="{cx + R * s:.1f}" y2="{cy - R * c:.1f}" stroke="#ccc"/>'
                 f'<text x="{cx + (R + 12) * s:.1f}" y="{cy - (R + 12) * c + 4:.1f}" text-anchor="middle">{lab}</text>')
    if el_mask_rad is not None:
        p.append(f'<circle cx="{cx}" cy="{cy}" r="{R * (90 - np.rad2deg(el_mask_rad)) / 90:.1f}" fill="none" '
                 f'stroke="black" stroke-dasharray="4 3"/>')
    k = _thin(az.shape[0], max_points)
    for j, s in enumerate(sats):
        a, e = az[k, j], el[k, j]
        ok = np.isfinite(a) & np.isfinite(e) & (e >= 0)
        if not ok.any():
            continue
        r = R * (1.0 - np.where(ok, e, 0.0) / (np.pi / 2))
        x, y = cx + r * np.sin(np.where(ok, a, 0.0)), cy - r * np.cos(np.where(ok, a, 0.0))
        col = _COLORS[j % len(_COLORS)]
        p.append(_paths(x, y, ok, col, 1.5))
        i = np.flatnonzero(ok)[-1]
        p.append(f'<text x="{x[i] + 3:.1f}" y="{y[i]:.1f}" fill="{col}" font-size="9">{escape(str(s))}</text>')
    _write(path, p, W, H)


def _percentile(a, q: float) -> float:
    """``numpy.percentile(a, q)`` of a non-empty 1-D array (its default 'linear' method,
    the same arithmetic: index ``(n - 1) q / 100``, ``a + (b - a) g``, from ``b`` when
    ``g >= 0.5``), without the ``numpy.ma`` import of its first call."""
    a = np.sort(np.asarray(a, float))
    n = a.size
    vi = (n - 1) * (q / 100)
    if vi >= n - 1:
        return float(a[-1])
    i = int(np.floor(vi))
    g = vi - i
    lo, hi = a[i], a[i + 1]
    d = hi - lo
    return float(hi - d * (1 - g)) if g >= 0.5 else float(lo + d * g)


def _ticks(lo: float, hi: float, n: int = 6):
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        hi = lo + 1.0 if np.isfinite(lo) else 1.0
        lo = lo if np.isfinite(lo) else 0.0
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = mag * min((1, 2, 2.5, 5, 10), key=lambda m: abs(m * mag - raw))
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9 * step, step)


def dop_svg(path, t, dops: dict, n_sats=None, t_label: str = "time [s]",
            title: str = "Dilution of precision", max_points: int = 1500) -> None:
    """DOP time series: t (E,), dops {'GDOP': (E,), ...}; optional number of satellites
    used (E,) on a second axis (dotted, right-hand scale)."""
    t = np.asarray(t, float)
    W, H, L, Rm, T, B = 800, 400, 60, 60, 30, 50
    pw, ph = W - L - Rm, H - T - B
    k = _thin(t.size, max_points)
    vals = [np.asarray(v, float)[k] for v in dops.values()]
    fin = np.concatenate([v[np.isfinite(v)] for v in vals]) if vals else np.array([])
    ymax = _percentile(fin, 99.5) * 1.1 if fin.size else 1.0
    ymax = max(ymax, 1.0)
    t0, t1 = (float(t[0]), float(t[-1])) if t.size else (0.0, 1.0)
    t1 = t1 if t1 > t0 else t0 + 1.0
    X = lambda v: L + (v - t0) / (t1 - t0) * pw        # noqa: E731
    Y = lambda v, top=ymax: T + ph - np.clip(v, 0, top) / top * ph      # noqa: E731
    p = [f'<text x="{W / 2}" y="18" text-anchor="middle" font-size="13">{escape(title)}</text>',
         f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="none" stroke="black"/>']
    for v in _ticks(t0, t1):
        p.append(f'<line x1="{X(v):.1f}" y1="{T}" x2="{X(v):.1f}" y2="{T + ph}" stroke="#eee"/>'
                 f'<text x="{X(v):.1f}" y="{T + ph + 15}" text-anchor="middle">{v:g}</text>')
    for v in _ticks(0.0, ymax):
        p.append(f'<line x1="{L}" y1="{Y(v):.1f}" x2="{L + pw}" y2="{Y(v):.1f}" stroke="#eee"/>'
                 f'<text x="{L - 5}" y="{Y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    p.append(f'<text x="{L + pw / 2}" y="{H - 12}" text-anchor="middle">{escape(t_label)}</text>'
             f'<text x="15" y="{T + ph / 2}" text-anchor="middle" transform="rotate(-90 15 {T + ph / 2})">DOP</text>')
    tk = t[k]
    for i, (name, v) in enumerate(zip(dops, vals)):
        col = _COLORS[i % len(_COLORS)]
        p.append(_paths(X(tk), Y(v), np.isfinite(v), col))
        p.append(f'<line x1="{L + 10}" y1="{T + 14 + 14 * i}" x2="{L + 30}" y2="{T + 14 + 14 * i}" stroke="{col}"/>'
                 f'<text x="{L + 35}" y="{T + 18 + 14 * i}">{escape(str(name))}</text>')
    if n_sats is not None and len(n_sats):
        n = np.asarray(n_sats, float)[k]
        top = max(12.0, float(np.nanmax(n)) + 1 if np.isfinite(n).any() else 12.0)
        p.append(_paths(X(tk), Y(n, top), np.isfinite(n), "black", 0.8, "2 2"))
        for v in _ticks(0.0, top):
            p.append(f'<text x="{L + pw + 5}" y="{Y(v, top) + 4:.1f}">{v:g}</text>')
        p.append(f'<text x="{W - 12}" y="{T + ph / 2}" text-anchor="middle" '
                 f'transform="rotate(90 {W - 12} {T + ph / 2})">satellites used (dotted)</text>')
    _write(path, p, W, H)

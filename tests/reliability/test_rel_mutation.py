"""Mutation campaign over the time-tag, UBX and compressed readers (issue 21): truncate at
record boundaries and at random bytes, flip bytes, reorder and repeat records of the real
drive-0708 tag, the real gnss_1730.ubx and a gzip/bzip2 of the GEONET 0759 observations.
Contract: no traceback (only the reader's InputError / FormatError, naming the file), and
an accepted input gives what the clean one gives within the stated tolerance: the tag's
tick -> GPST line within 1 ms over the stream; every UBX epoch kept is a clean epoch with
the clean pseudoranges (or blanks); decompressed text identical. Small by default (about
20 s); ``DEEPNAV_REL_LARGE=1`` multiplies the cases by 5."""
from __future__ import annotations

import bz2
import gzip
import os
import warnings

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.io.errors import InputError

N = 5 if os.environ.get("DEEPNAV_REL_LARGE") else 1
PREFIX = 76


def _mutants(data: bytes, bounds: list[int], rec: int, rng, n: int):
    """(name, bytes): truncations at record boundaries and at random bytes, byte flips,
    two records swapped, a record repeated (records of ``rec`` bytes starting at bounds)."""
    out = []
    if len(bounds) > 4:
        for b in rng.choice(bounds[1:-1], min(n, len(bounds) - 2), replace=False):
            out.append((f"cut@{b}", data[:b]))
    for b in rng.integers(1, len(data), n):
        out.append((f"cutbyte@{b}", data[:b]))
    for b in rng.integers(0, len(data), n):
        d = bytearray(data)
        d[b] ^= 1 << int(rng.integers(0, 8))
        out.append((f"flip@{b}", bytes(d)))
    for _ in range(max(1, n // 2) if len(bounds) > 4 else 0):
        i = int(rng.integers(1, len(bounds) - 3))
        a, b, c = bounds[i], bounds[i + 1], bounds[i + 2]
        if rec and (b - a != rec or c - b != rec):
            continue
        out.append((f"swap@{a}", data[:a] + data[b:c] + data[a:b] + data[c:]))
        out.append((f"repeat@{a}", data[:b] + data[a:b] + data[b:]))
    return out


def test_tag_mutations(tmp_path, rel):
    from deepnav.io.timetag import stamp_stream_lines
    d = (rel.DATA / "drive-0708").resolve()
    csv, tag = rel.need(d / "imu_1934.csv"), rel.need(d / "imu_1934.csv.tag")
    data = tag.read_bytes()
    clean, _ = stamp_stream_lines(csv, tag, 6)
    ticks = np.linspace(clean.tick_ref - 270, clean.tick_ref + 270, 7)
    bounds = list(range(PREFIX, len(data) + 1, 8))
    rng = np.random.default_rng(21)
    res = {"refused": 0, "same": 0}
    for name, b in _mutants(data, bounds, 8, rng, 6 * N):
        p = tmp_path / "m.tag"
        p.write_bytes(b)
        try:
            fit, _ = stamp_stream_lines(csv, p, 6)
        except InputError as e:
            assert e.file == "m.tag", (name, str(e))
            res["refused"] += 1
            continue
        dt = np.max(np.abs(fit(ticks) - clean(ticks)))
        assert dt < 1e-3, (name, dt)
        res["same"] += 1
    print("tag mutants", res)
    assert res["refused"] and res["same"], res


def test_ubx_mutations(tmp_path, rel):
    from deepnav.gnss.ubx import read_ubx

    from .test_rel_ubx import frames
    src = rel.need((rel.DATA / "ubx-2025-08-28" / "gnss_1730.ubx").resolve())
    data = src.read_bytes()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = read_ubx(src)
    t_ref = {round(float(s), 4): k for k, s in enumerate(ref.obs.sow)}
    pr_ref = ref.obs.obs["C1C"]
    bounds = [s for s, _ in frames(data)] + [len(data)]
    rng = np.random.default_rng(21)
    n_ok = n_ref = 0
    for name, b in _mutants(data, bounds, 0, rng, 5 * N):
        p = tmp_path / "m.ubx"
        p.write_bytes(b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                log = read_ubx(p)
            except FormatError as e:
                assert e.file == "m.ubx", (name, str(e))
                n_ref += 1
                continue
        o = log.obs
        assert np.all(np.diff(o.sow) > 0), name
        col = [ref.obs.sats.index(s) for s in o.sats]
        for k, s in enumerate(o.sow):
            j = t_ref.get(round(float(s), 4))
            assert j is not None, (name, s)
            a, r = o.obs["C1C"][k], pr_ref[j, col]
            m = np.isfinite(a)
            assert np.array_equal(a[m], r[m]), (name, s)
        n_ok += 1
    print("ubx mutants accepted", n_ok, "refused", n_ref)
    assert n_ok, (n_ok, n_ref)


@pytest.mark.parametrize("kind", ["gzip", "bz2"])
def test_compressed_mutations(tmp_path, rel, kind):
    from deepnav.io.compressed import read_bytes
    raw = rel.need(rel.STATION / "07590920.05o").read_bytes()
    data = gzip.compress(raw) if kind == "gzip" else bz2.compress(raw)
    rng = np.random.default_rng(21)
    n_ref = 0
    for name, b in _mutants(data, [0, len(data)], 0, rng, 8 * N)[: 16 * N]:
        p = tmp_path / "m.05o.z"
        p.write_bytes(b)
        try:
            got = read_bytes(p)
        except InputError as e:
            assert e.file == "m.05o.z", (name, str(e))
            n_ref += 1
            continue
        assert got == raw or got == b, name     # identical content, or not recognised as compressed
    print(kind, "mutants refused", n_ref)
    assert n_ref, n_ref

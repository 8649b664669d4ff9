"""Benchmark: reading and decoding the 134 s u-blox log, against RTKLIB in the same script.

Run: .venv/bin/python benchmarks/bench_ubx.py [--repeat 5]

File: ../shared/data/ubx-2025-08-28/gnss_1730.ubx (1.55 MB; 536 RXM-RAWX, 2328
RXM-SFRBX, 536 NAV-PVT, 2010 NMEA). Timed, best of ``--repeat``:

1. ``deepnav.gnss.ubx.read_ubx`` -- framing + checksums (pyubx2), observations of all
   signals, GPS LNAV / Galileo I/NAV / BeiDou D1 decoding, neighbour screening,
   NAV-PVT -> ECEF;
2. RTKLIB 2.4.3 b34's raw UBX decoder through pyrtklib (``init_raw`` + ``input_rawf``
   loop: decode only, the C structures are not copied to Python);
3. the same RTKLIB loop also copying every observation out to Python (what a user of
   pyrtklib pays to get the numbers), as in tests/gnss/_rtklib_ubx.py;
4. pyubx2 full per-field parse of the file (what "parse everything with pyubx2" costs).

The target of issue 10 is item 1 < 2 s.
"""
from __future__ import annotations

import argparse
import io
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
UBX = HERE.parent.parent / "shared" / "data" / "ubx-2025-08-28" / "gnss_1730.ubx"
sys.path.insert(0, str(HERE.parent / "tests" / "gnss"))


def best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main(repeat: int = 5) -> None:
    if not UBX.exists():
        print(f"data absent: {UBX}")
        return
    import pyrtklib as p
    from _rtklib_ubx import rtklib_decode
    from pyubx2 import NMEA_PROTOCOL, UBX_PROTOCOL, UBXReader

    from deepnav.gnss.ubx import read_ubx

    def ours():
        read_ubx(UBX)

    def rtk_decode_only():
        raw = p.raw_t()
        p.init_raw(raw, p.STRFMT_UBX)
        fw = p.FileWrapper(str(UBX), "rb")
        while p.input_rawf(raw, p.STRFMT_UBX, fw) >= -1:
            pass

    def rtk_copy():
        rtklib_decode(str(UBX))

    data = UBX.read_bytes()

    def pyubx2_full():
        for _ in UBXReader(io.BytesIO(data), protfilter=UBX_PROTOCOL | NMEA_PROTOCOL,
                           quitonerror=0):
            pass

    t_ours = best(ours, repeat)
    t_rtk = best(rtk_decode_only, repeat)
    t_rtk_copy = best(rtk_copy, max(1, repeat // 2))
    t_py = best(pyubx2_full, 1)
    log = read_ubx(UBX)
    n_obs = sum(int((log.obs.obs[c] == log.obs.obs[c]).sum()) for c in log.obs.obs
                if c[0] == "C")
    print(f"file {UBX.name}: {UBX.stat().st_size / 1e6:.2f} MB, {log.obs.n_epochs} epochs, "
          f"{n_obs} pseudoranges, {len(log.nav)} ephemerides {log.stats['ephemerides']}")
    print(f"{'step':58s} {'time s':>8s} {'ratio':>7s}")
    for name, t in (("deepnav read_ubx (all signals, G/E/C ephemerides, PVT)", t_ours),
                    ("RTKLIB input_rawf loop, decode only (C)", t_rtk),
                    ("RTKLIB input_rawf loop + copy obs/eph to Python", t_rtk_copy),
                    ("pyubx2 full per-field parse (UBX + NMEA)", t_py)):
        print(f"{name:58s} {t:8.3f} {t / t_ours:7.2f}")
    print(f"target < 2 s: {'met' if t_ours < 2.0 else 'NOT met'} ({t_ours:.2f} s); "
          f"ours / RTKLIB decode-only = {t_ours / t_rtk:.1f}x")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    main(ap.parse_args().repeat)

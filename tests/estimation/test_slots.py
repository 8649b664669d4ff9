"""The nominal-state slots are named once (estimation/_slots.py): no bare numeric slice
or index of the engine's state vectors (``nav_s``, a local ``nav``/``nav_g``/``nv``,
``cnt_s``) anywhere else in src/."""
import os
import re

import numpy as np

import deepnav
from deepnav.estimation import _slots as S

SRC = os.path.dirname(deepnav.__file__)
# nav_s[12:39], nav_s[55, nav[12 + k], m.nav_s[0:4], navs[0][10:12], nv[10], cnt_s[1]
BARE = re.compile(r"\b(?:nav_s|nav|nav_g|nav_ref|nv|cnt_s)\s*\[\s*\d|\bnavs\[[^\]]*\]\s*\[\s*\d")


def _findings(root):
    out = []
    for d, _, files in os.walk(root):
        for f in files:
            if not f.endswith(".py") or f == "_slots.py":
                continue
            path = os.path.join(d, f)
            with open(path, encoding="utf-8") as fh:
                for i, line in enumerate(fh, 1):
                    if BARE.search(line):
                        out.append(f"{os.path.relpath(path, root)}:{i}: {line.strip()}")
    return out


def test_no_bare_numeric_slot_outside_the_slot_module():
    found = _findings(SRC)
    assert not found, "bare numeric slots of the engine state (use estimation._slots):\n" + "\n".join(found)


def test_the_grep_catches_a_bare_slot(tmp_path):
    (tmp_path / "m.py").write_text("a = ses.nav_s[12:39]\nb = nav_s[55]\nc = nav[12 + k]\nd = nv[10]\n"
                                   "e = navs[0][10:12]\nf = nav_s[S.P_LO:S.P_HI]\n")
    assert [s.split(":")[1] for s in _findings(str(tmp_path))] == ["1", "2", "3", "4", "5"]


def test_slots_tile_the_vector():
    blocks = [(S.Q_LO, S.Q_HI), (S.V_LO, S.V_HI), (S.R_LO, S.R_HI), (S.CLK_LO, S.CLK_HI), (S.P_LO, S.P_HI),
              (S.DTHP_LO, S.DTHP_HI), (S.DVP_LO, S.DVP_HI), (S.WACC_LO, S.WACC_HI), (S.FACC_LO, S.FACC_HI),
              (S.WLAST_LO, S.WLAST_HI), (S.TACC, S.TACC + 1), (S.ISB_LO, S.ISB_HI), (S.GG_LO, S.GG_HI),
              (S.CLR_LO, S.CLR_HI), (S.CLC, S.CLC + 1), (S.CLOK, S.CLOK + 1)]
    cover = np.concatenate([np.arange(a, b) for a, b in blocks])
    assert np.array_equal(cover, np.arange(S.NAV_SIZE))
    assert [b - a for a, b in blocks] == [4, 3, 3, 2, 27, 3, 3, 3, 3, 3, 1, 5, 9, 3, 1, 1]
    assert sorted((S.C_SACC, S.C_OUT, S.C_POUT, S.C_STARTED)) == list(range(S.CNT_SIZE))


def test_kernel_signatures_are_named_bundles():
    """run_filter / run_ukf take a handful of named tuples, not dozens of positional arrays."""
    import inspect

    from deepnav.estimation import _kernels as K
    from deepnav.estimation import _ukf_kernels as UK
    for f in (K.run_filter, UK.run_ukf):
        assert len(inspect.signature(f.py_func).parameters) <= 30, f
    assert list(inspect.signature(K.run_filter.py_func).parameters) == [
        "geo", "imu", "st", "ix", "tun", "meas", "cons", "ep", "out", "rec", "k_start", "k_end"]

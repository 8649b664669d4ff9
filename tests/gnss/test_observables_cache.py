"""The memoized measurement geometry gives exactly what a fresh computation gives."""
import numpy as np

from deepnav import pipeline as P
from deepnav.gnss import observables as O
from deepnav.scenarios.config import load_scenario


def test_cached_geometry_is_identical(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('extends = "paper"\n[scenario]\nduration = "30 s"\n[trajectory.ballistic]\nduration = "30 s"\n'
                 '[gnss]\nrate = "10 Hz"\n')
    sc = load_scenario(p)
    O._GEOMETRY_CACHE.clear()
    a = P.simulate(sc, 5).obs
    assert len(O._GEOMETRY_CACHE) > 0
    b = P.simulate(sc, 5).obs                  # geometry from the cache, same seed
    O._GEOMETRY_CACHE.clear()
    c = P.simulate(sc, 6).obs                  # another seed: different noise, same geometry
    assert set(a.columns) == set(O.OBS_COLUMNS) - set(O.PHASE_COLUMNS)
    for k in a.columns:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k
    assert np.array_equal(a["range_m"], c["range_m"])
    assert not np.array_equal(a["pr_m"], c["pr_m"])

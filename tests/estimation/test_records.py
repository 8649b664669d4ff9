"""Result records are built by keyword (issue 23): a swap of two same-shaped arrays in
a positional call would be silent, so positional construction is refused, and
dataclasses.replace keeps working."""
import dataclasses

import numpy as np
import pytest

from deepnav.deep.loop import DeepResult
from deepnav.estimation.engine import FilterResult
from deepnav.estimation.smoother import RecordedPass, SmoothedResult
from deepnav.gnss.spp import SppSolution
from deepnav.process.result import ProcessResult
from deepnav.scenarios.model import Scenario

RECORDS = (RecordedPass, SppSolution, FilterResult, Scenario, DeepResult, ProcessResult, SmoothedResult)


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_positional_construction_is_refused(cls):
    fields = [f for f in dataclasses.fields(cls) if f.init]
    assert len(fields) >= 13 and all(f.kw_only for f in fields)
    with pytest.raises(TypeError, match="positional"):
        cls(*range(len(fields)))


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_keyword_construction_and_replace(cls):
    kw = {f.name: np.full(2, i) for i, f in enumerate(dataclasses.fields(cls)) if f.init}
    obj = cls(**kw)
    names = list(kw)
    a, b = names[0], names[1]
    new = dataclasses.replace(obj, **{a: kw[b]})
    assert np.array_equal(getattr(new, a), kw[b]) and np.array_equal(getattr(new, b), kw[b])

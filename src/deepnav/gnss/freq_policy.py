"""One frequency policy for every command (``deepnav spp --freq``, ``[gnss] freq`` of
``deepnav process``): ``auto`` (the default), ``single`` or ``dual``.

``single``: one signal per system, the broadcast ionosphere model. ``dual``: the
ionosphere-free code combination where a system's two frequencies are observed (single
frequency for the other cells). ``auto`` chooses, per file, in this order:

1. no two-frequency measurement observed -> single ("one frequency observed");
2. a P1-C1 DCB table given (``--dcb`` / ``[gnss] dcb``) or precise products -> dual: the
   C/A-code biases the combination would amplify are corrected;
3. carrier smoothing asked for (``--smooth``) -> dual (it smooths the ionosphere-free code);
4. a system observed on two frequencies has no broadcast ionosphere model in the
   navigation data (``NO MODEL``: the whole delay, metres, would be left in the
   single-frequency code) -> dual: the data show the combination is better;
5. otherwise single with the broadcast ionosphere: without a DCB table the combination
   multiplies the code noise and the satellites' C/A-code biases by ~3 (2.55 for C1/P2):
   on geodetic stations it was 2.3-3.6x worse (0759: 3.38 m against 0.93 m; SLAC 4.39
   against 1.96; GSI 3040 3.15 against 1.16) and worse on the u-blox walk (docs/spp.md).

The choice and its reason are printed on the command's summary line
(:meth:`FreqChoice.text`) and stored in its summary.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FREQ_CHOICES", "FreqChoice", "choose_freq", "resolve_freq"]

FREQ_CHOICES = ("auto", "single", "dual")


@dataclass(frozen=True)
class FreqChoice:
    """The frequency treatment chosen: ``dual`` (ionosphere-free where observed) or not;
    ``requested`` the user's value; ``reason`` why (for ``auto``)."""

    dual: bool
    requested: str
    reason: str

    @property
    def name(self) -> str:
        return "dual" if self.dual else "single"

    def text(self) -> str:
        what = ("dual (ionosphere-free where two frequencies are observed)" if self.dual
                else "single (broadcast ionosphere)")
        return f"{what}; {self.requested}: {self.reason}"


def choose_freq(requested: str, *, dual_observed: bool, dcb: bool = False, precise: bool = False,
                smoothing: bool = False, no_model_systems: str = "") -> FreqChoice:
    """The decision of the module doc from what is known about the data: ``dual_observed``
    (some cell has both frequencies of its system), ``dcb`` / ``precise`` (products
    given), ``smoothing`` (carrier smoothing asked for), ``no_model_systems`` (systems
    observed on two frequencies without a broadcast ionosphere model)."""
    if requested not in FREQ_CHOICES:
        raise ValueError(f"frequency: expected one of {', '.join(FREQ_CHOICES)}, got {requested!r}")
    if requested == "single":
        return FreqChoice(False, requested, "as asked")
    if requested == "dual":
        return FreqChoice(True, requested, "as asked" if dual_observed
                          else "as asked, but only one frequency is observed: single everywhere")
    if not dual_observed:
        return FreqChoice(False, requested, "one frequency observed")
    if dcb:
        return FreqChoice(True, requested, "a P1-C1 DCB table is given (C/A-code biases corrected)")
    if precise:
        return FreqChoice(True, requested, "precise products are given")
    if smoothing:
        return FreqChoice(True, requested, "carrier smoothing smooths the ionosphere-free code")
    if no_model_systems:
        return FreqChoice(True, requested, f"no broadcast ionosphere model for {no_model_systems} "
                                           f"in the navigation data")
    return FreqChoice(False, requested, "two frequencies observed, but without a DCB table the "
                                        "ionosphere-free combination triples code noise and C/A-code biases")


def resolve_freq(requested: str, obs, nav, systems: str, *, dcb: bool = False, precise: bool = False,
                 smoothing: bool = False, std: dict | None = None) -> FreqChoice:
    """:func:`choose_freq` for an :class:`~deepnav.gnss.rinex_obs.ObsData` and its
    navigation data: which systems have two-frequency cells
    (:func:`~deepnav.gnss.spp_signals.select_code_obs` with ``dual=True``) and which of
    those lack a broadcast ionosphere model (:func:`deepnav.gnss.spp._iono_models`)."""
    if requested == "single":
        return choose_freq(requested, dual_observed=False)
    import numpy as np

    from .spp import SppConfig, _iono_models
    from .spp_batch import IONO_INFLATE
    from .spp_signals import pair_codes_present, select_code_obs
    if not pair_codes_present(obs, systems):       # no second frequency in the file at all
        return choose_freq(requested, dual_observed=False, dcb=dcb, precise=precise,
                           smoothing=smoothing)
    sats, code = select_code_obs(obs, systems, dual=True, doppler_if=False, std=std)
    has2 = np.asarray(code.sig2) >= 0
    both = "".join(s for s in "GEC" if any(has2[:, j].any() for j, x in enumerate(sats) if x[0] == s))
    models, _, _ = _iono_models(nav, both, SppConfig(systems=both or "G")) if both else ({}, None, None)
    none = "".join(s for s in both if models.get(s, (None,))[0] == IONO_INFLATE)
    return choose_freq(requested, dual_observed=bool(both), dcb=dcb, precise=precise, smoothing=smoothing,
                       no_model_systems=none)

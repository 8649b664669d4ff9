"""``deepnav spp OBS [NAV] -o OUTDIR``: single-point positioning of a RINEX observation
file (plain or compressed: .gz, .Z, Hatanaka .crx/.YYd) or a u-blox ``.ubx`` log.

GPS, Galileo and BeiDou (``--systems``, default ``GEC``) with one receiver clock per
system; ``--freq auto`` (default) chooses by :mod:`deepnav.gnss.freq_policy` (single
frequency with the broadcast ionosphere unless a DCB table, carrier smoothing or a missing
ionosphere model make the ionosphere-free combination better; the choice and why are on
the summary), ``--freq single`` uses one frequency everywhere, ``--freq dual`` the
ionosphere-free code where a system's two frequencies are observed. A ``.ubx`` log supplies
its own ephemerides when NAV is omitted, and the summary compares the solution with
the receiver's NAV-PVT fix.

Writes into OUTDIR (created if needed):

* ``spp.parquet`` -- one row per epoch: ``week``, ``sow_s`` (receiver time tag, GPST),
  ``x_m, y_m, z_m`` (ECEF), ``lat_deg, lon_deg, h_m``, ``clk_m`` (c dt_r),
  ``vx_m_s, vy_m_s, vz_m_s, clk_drift_m_s`` (NaN without Doppler), ``n_used``,
  ``gdop, pdop, hdop, vdop, tdop``, ``sse`` and ``threshold`` of the RAIM test,
  ``raim`` (0 ok, 1 excluded, 2 fail, 3 untested, 4 no solution), ``excluded`` (ids
  removed by RAIM, space separated), and, if the header has an approximate position,
  ``de_m, dn_m, du_m`` (solution minus header position in local ENU);
  ``clk_<sys>_m`` per system clock, and for a ``.ubx`` input ``pvt_de_m, pvt_dn_m,
  pvt_du_m`` (solution minus NAV-PVT, local ENU);
* ``spp.pos`` -- the same solutions as an RTKLIB ``.pos`` file (llh, Q = 5 single,
  ENU sigmas from the WLS covariance, demo5 velocity columns when Doppler exists);
* ``residuals.csv`` -- per satellite: epochs used, mean, std, rms and max |.| of the
  post-fit pseudorange residual (m), times excluded by RAIM;
* ``skyplot.svg``, ``dop.svg`` (unless ``--no-plots``; SVG written directly, no
  matplotlib: :mod:`deepnav.plots.svg`).

Everything is written into a temporary directory beside OUTDIR and moved into place
at the end, so a failure leaves nothing behind; an existing OUTDIR is replaced only if
it is empty or was written by deepnav (``--force`` overrides). Bad input prints one line naming
file, line and field and exits with code 2 (also a navigation file covering none of the
epochs, or no epoch solved); a solved epoch with NaN/inf numbers is written but gives a
``WARNING:`` line and exit code 3.
"""
from __future__ import annotations

from pathlib import Path

import typer

from .common import OneLineErrors
from .spp_run import load_inputs, run_spp, spp_main  # noqa: F401 (re-exported: tests, other commands)

__all__ = ["app", "spp_command", "run_spp"]

app = typer.Typer(cls=OneLineErrors, add_completion=False, rich_markup_mode=None, help="Single-point positioning (WLS + RAIM) from RINEX files.")


@app.callback(invoke_without_command=True, no_args_is_help=True,
              context_settings={"allow_interspersed_args": True})
def spp_command(
    obs: Path = typer.Argument(..., help="RINEX 2.1x / 3.0x observation file (.gz, .Z, .crx "
                                         "accepted) or a u-blox .ubx log"),
    nav: Path = typer.Argument(None, help="RINEX navigation file (optional for .ubx: its "
                                          "own decoded ephemerides)"),
    out: Path = typer.Option(..., "-o", "--out", help="output directory"),
    el_mask_deg: float = typer.Option(10.0, "--el-mask", help="elevation mask [deg]"),
    raim: bool = typer.Option(True, "--raim/--no-raim", help="RAIM fault detection and exclusion"),
    p_fa: float = typer.Option(1e-3, "--pfa", help="RAIM false-alarm probability"),
    systems: str = typer.Option("GEC", "--systems", help="constellations: letters of G, E, C"),
    freq: str = typer.Option("auto", "--freq", help="auto: single frequency + broadcast ionosphere unless "
                                                    "a DCB table, --smooth or no ionosphere model make the "
                                                    "ionosphere-free code better (stated); single; dual: "
                                                    "ionosphere-free where two frequencies exist"),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="write skyplot.svg and dop.svg"),
    force: bool = typer.Option(False, "--force", help="replace OUT even if it holds files not written by deepnav"),
    dcb: Path = typer.Option(None, "--dcb", help="CODE P1-C1 DCB file (P1C1yymm.DCB): GPS C1 "
                                                 "made P1-equivalent, C1 + c DCB"),
    smooth: int = typer.Option(0, "--smooth", help="carrier-smooth the ionosphere-free code "
                                                   "over N epochs (Hatch filter; 0 = off)"),
) -> None:
    """Single-point positioning: spp.parquet, spp.pos, residuals.csv, skyplot.svg, dop.svg in OUT."""
    rc = spp_main(obs, nav, out, el_mask_deg, raim, p_fa, systems, freq, plots, force, dcb, smooth)
    if rc:
        raise typer.Exit(code=rc)


if __name__ == "__main__":  # pragma: no cover
    app()

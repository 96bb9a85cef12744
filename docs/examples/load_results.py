"""Load a rotorid run in Python and look at its results as labelled data.

Usage::

    rotorid run --config configs/smoke.yaml --workdir runs/smoke     # or rotorid.api.run
    python docs/examples/load_results.py runs/smoke

Needs the optional extra ``pip install 'rotorid[xarray]'`` (xarray + h5netcdf). Every
artefact opens as an ``xarray.DataTree``: named dimensions (time, blade, station, channel,
...), coordinates and a UDUNITS ``units`` attribute per variable (``docs/artefacts.md``).
"""

from __future__ import annotations

import sys

import numpy as np

import rotorid


def main(workdir: str) -> None:
    res = rotorid.load(workdir)
    print(f"work directory {res.workdir}: layouts {', '.join(res.layouts)}")
    for layout in res.layouts:
        est = res.estimates[layout]
        # NIS: row 0 (t = 0) is NaN, the filter's first update is at t = dt.
        nis = est["nis"]
        n_y = est.sizes["channel"]
        print(f"[{layout}] {n_y} channels, mean NIS {float(nis[1:].mean()):.2f} "
              f"(expected about {n_y})")
        # Unknown inputs: labelled by blade and body; units from the attribute.
        p = est["p"].isel(time=-1)
        for body in p["input"].values:
            vals = ", ".join(f"{v:.1f}" for v in p.sel(input=body).values)
            print(f"  input {body} at t = {float(est['time'][-1]):.3f} s: {vals} "
                  f"{est['p'].attrs['units']} (blades 0..)")
        # A mixed-unit array: each state component has its own unit.
        x = est["x"] if "x" in est else None  # absent in a summary store
        if x is not None:
            flap = x.sel(state="flap_angle").isel(time=-1)
            print(f"  flap angle at the end: {np.degrees(flap.values).round(3)} deg "
                  f"(unit of the state component: {str(flap['x_units'].values)})")
        if layout in res.lifts:
            lift = res.lifts[layout]["steady/lift"]
            for r in (3.0, 5.0, 7.0):
                at = lift.sel(station=r, method="nearest")
                print(f"  steady lift near r = {r} m (station {float(at['station']):.2f} m): "
                      f"{', '.join(f'{v:.1f}' for v in at.values)} {lift.attrs['units']}")
    if res.reference is not None:
        thrust = res.reference["aero/thrust"]
        print(f"reference thrust at the end: {float(thrust[-1]):.1f} {thrust.attrs['units']}")
        print("config the reference was made with (first line):",
              res.reference.attrs["config_yaml"].splitlines()[0])


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python docs/examples/load_results.py WORKDIR")
    main(sys.argv[1])

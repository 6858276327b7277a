#!/usr/bin/env python3
"""Sanity check of the OpenFOAM jet case (numpy only).

usage: check.py internal.vtu [run_dir]

- reads the XML .vtu written by foamToVTK v1912 (inline base64, UInt64
  headers, uncompressed) and reports its arrays, the cell types and the
  stagnation pressure at the plate centre (0 0 0) against 1/2 rho V^2;
- with run_dir, reads postProcessing/plateLoad/0/surfaceFieldValue.dat (the
  integral of p over the 5-degree plate patch) and compares 72 x it with the
  momentum flux rho Q V.
"""
import base64
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

RHO, V, R0 = 998.0, 10.0, 1.5e-3
Q = np.pi * R0**2 * V
F_REF = RHO * Q * V            # 0.7055 N
P_REF = 0.5 * RHO * V**2       # 49.9 kPa

DT = {"Float32": "<f4", "Float64": "<f8", "Int32": "<i4", "Int64": "<i8",
      "UInt8": "u1", "UInt64": "<u8"}


def arr(da):
    raw = base64.b64decode("".join(da.text.split()))
    n = int(np.frombuffer(raw[:8], "<u8")[0])   # header_type UInt64
    a = np.frombuffer(raw[8:8 + n], DT[da.get("type")])
    nc = int(da.get("NumberOfComponents", "1"))
    return a.reshape(-1, nc) if nc > 1 else a


def main():
    root = ET.parse(sys.argv[1]).getroot()
    print("VTKFile", root.attrib)
    piece = root.find("UnstructuredGrid/Piece")
    print("Piece", piece.attrib)
    pts = arr(piece.find("Points/DataArray"))
    cells = {d.get("Name"): arr(d) for d in piece.find("Cells")}
    types, counts = np.unique(cells["types"], return_counts=True)
    print("cell types", dict(zip(types.tolist(), counts.tolist())))
    pd = {d.get("Name"): arr(d) for d in piece.find("PointData")}
    cd = {d.get("Name"): arr(d) for d in piece.find("CellData")}
    print("PointData", [(k, v.dtype.str, v.shape) for k, v in pd.items()])
    print("CellData", [(k, v.dtype.str, v.shape) for k, v in cd.items()])
    print("bounds", pts.min(0), pts.max(0))

    # stagnation point: the mesh point at the plate centre on the axis
    i0 = int(np.argmin(np.linalg.norm(pts, axis=1)))
    print("point nearest origin", pts[i0])
    p0, prgh0 = float(pd["p"][i0]), float(pd["p_rgh"][i0])
    print(f"p0 = {p0:.1f} Pa, p_rgh0 = {prgh0:.1f} Pa, 1/2 rho V^2 = "
          f"{P_REF:.1f} Pa, ratio p0/(1/2 rho V^2) = {p0 / P_REF:.4f}")
    # first cell on the axis at the plate (cell centroid from its points)
    off = cells["offsets"]
    con = cells["connectivity"]
    start = np.concatenate(([0], off[:-1]))
    cc = np.array([pts[con[s:e]].mean(0) for s, e in zip(start, off)])
    c0 = int(np.argmin(np.linalg.norm(cc, axis=1)))
    print(f"cell nearest origin at {cc[c0]}: p = {cd['p'][c0]:.1f} Pa "
          f"(ratio {cd['p'][c0] / P_REF:.4f}), U = {cd['U'][c0]}")
    # peak plate pressure along the plate (points with y = 0)
    on = np.abs(pts[:, 1]) < 1e-9
    print(f"max p on plate points {pd['p'][on].max():.1f} Pa")
    # film: water over the plate at r = 7.5 mm (cells with alpha > 0.5)
    r = np.hypot(cc[:, 0], cc[:, 2])
    for rr in (3e-3, 5e-3, 7.5e-3, 9.5e-3):
        col = np.abs(r - rr) < 0.09e-3
        wet = col & (cd["alpha.water"] > 0.5)
        h = cc[wet, 1].max() if wet.any() else float("nan")
        um = np.abs(cd["U"][wet, 0]).max() if wet.any() else float("nan")
        print(f"r = {rr * 1e3:.1f} mm: film top cell centre y = {h * 1e3:.3f}"
              f" mm, max |Ur| in film = {um:.2f} m/s "
              f"(inviscid h = r0^2/(2r) = {R0**2 / (2 * rr) * 1e3:.3f} mm)")

    if len(sys.argv) > 2:
        dat = Path(sys.argv[2]) / "postProcessing/plateLoad/0/surfaceFieldValue.dat"
        d = np.loadtxt(dat, comments="#")
        t, fp = d[:, 0], d[:, 1] * 360.0 / 5.0
        last = t > t[-1] - 1e-3
        print(f"plate force (72 x wedge integral of p) at t = {t[-1]:.4g} s:"
              f" {fp[-1]:.4f} N; mean over last 1 ms {fp[last].mean():.4f} N"
              f" (min {fp[last].min():.4f}, max {fp[last].max():.4f})")
        print(f"rho Q V = {F_REF:.4f} N, ratio F/(rho Q V) = {fp[-1] / F_REF:.4f}")


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Reads slipfork's viewer exports with the real readers and checks them.

    /usr/bin/python3 tests/readers/check_viewers.py [--atoms N] FILE...

FILE is an extended XYZ (.xyz, read with ASE), a VTK PolyData (.vtp, read
with vtk.vtkXMLPolyDataReader) or a ParaView collection (.pvd, parsed with
vtk.vtkXMLDataParser; each listed .vtp is read as above). Each file is checked
against what the file's own text declares and against the documented layout
(names, components, types); --atoms N also demands N spheres everywhere.
Exits 0 when every file passes, 1 on any mismatch (one line per problem),
2 when ASE or VTK is missing.

Debian: apt-get install python3-ase python3-vtk9 (use /usr/bin/python3, the
interpreter those packages install into).
"""
import argparse
import math
import os
import re
import sys

try:
    import ase.io
    import numpy as np
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError as e:  # pragma: no cover
    print(f"check_viewers: {e} (apt-get install python3-ase python3-vtk9; run with /usr/bin/python3)", file=sys.stderr)
    sys.exit(2)

XYZ_PROPERTIES = "body:S:1:type:I:1:radius:R:1:mass:R:1:pos:R:3:velo:R:3:omega:R:3"
POINT_ARRAYS = {"type": (1, "int"), "radius": (1, "double"), "mass": (1, "double"),
                "velocity": (3, "double"), "omega": (3, "double")}
CELL_ARRAYS = {"normal_force": (1, "double"), "tangential_force": (1, "double"),
               "overlap": (1, "double"), "sliding": (1, "int")}
BODY_TYPE = {"G": 2, "B": 1, "T": 3}

problems = []


def fail(path, message):
    problems.append(f"{path}: {message}")


def check_xyz(path, atoms_expected):
    with open(path) as f:
        count = int(f.readline())
        comment = f.readline()
        rows = [line.split() for line in f if line.strip()]
    lattice = re.search(r'Lattice="([^"]+)"', comment)
    if not lattice:
        return fail(path, "no Lattice on line 2")
    cell = np.array([float(v) for v in lattice.group(1).split()]).reshape(3, 3)
    if f"Properties={XYZ_PROPERTIES}" not in comment:
        fail(path, "Properties differ from " + XYZ_PROPERTIES)
    if 'pbc="T T F"' not in comment:
        fail(path, 'pbc is not "T T F"')

    a = ase.io.read(path, format="extxyz")
    if len(a) != count or len(rows) != count:
        fail(path, f"ASE reads {len(a)} atoms, line 1 says {count}, {len(rows)} rows")
    if atoms_expected is not None and len(a) != atoms_expected:
        fail(path, f"{len(a)} atoms, expected {atoms_expected}")
    if not np.array_equal(a.cell.array, cell):
        fail(path, f"ASE cell {a.cell.array.tolist()} is not the Lattice {cell.tolist()}")
    if list(a.pbc) != [True, True, False]:
        fail(path, f"ASE pbc {list(a.pbc)}")
    if "Time" not in a.info:
        fail(path, "no Time in ASE's info")
    for name in ("body", "type", "radius", "mass", "velo", "omega"):
        if name not in a.arrays:
            fail(path, f"ASE finds no array {name}")
    if problems:
        return
    radius_text = np.array([float(r[2]) for r in rows])
    if not np.array_equal(a.arrays["radius"], radius_text):
        fail(path, "ASE's radius array differs from the file's column")
    if not (a.arrays["radius"] > 0).all():
        fail(path, "non-positive radius")
    if a.arrays["velo"].shape != (count, 3) or a.arrays["omega"].shape != (count, 3):
        fail(path, "velo or omega is not 3 columns")
    positions_text = np.array([[float(v) for v in r[4:7]] for r in rows])
    if not np.array_equal(a.get_positions(), positions_text):
        fail(path, "ASE's positions differ from the file's columns")
    lx, ly = cell[0, 0], cell[1, 1]
    x, y = a.get_positions()[:, 0], a.get_positions()[:, 1]
    if not ((x >= 0) & (x < lx) & (y >= 0) & (y < ly)).all():
        fail(path, "a position outside the periodic box")
    for body, t in zip(a.arrays["body"], a.arrays["type"]):
        if BODY_TYPE.get(str(body)) != int(t):
            fail(path, f"body {body} with type {t}")
            break
    bodies = ", ".join(f"{b} {int((a.arrays['body'] == b).sum())}" for b in BODY_TYPE)
    print(f"{path}: ASE {ase.__version__}: {len(a)} spheres ({bodies}), "
          f"cell {lx:g} x {ly:g} x {cell[2, 2]:.6g}, t = {a.info['Time']}")


def xml_counts(path):
    with open(path) as f:
        text = f.read()
    piece = re.search(r'<Piece NumberOfPoints="(\d+)"[^>]*NumberOfLines="(\d+)"', text)
    return (int(piece.group(1)), int(piece.group(2))) if piece else (None, None)


def check_vtp(path, atoms_expected, time_expected=None):
    if not os.path.exists(path):
        return fail(path, "missing")
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        return fail(path, "vtkXMLPolyDataReader reports an error")
    poly = reader.GetOutput()
    n_points, n_lines = xml_counts(path)
    if poly.GetNumberOfPoints() != n_points or n_points is None:
        fail(path, f"VTK reads {poly.GetNumberOfPoints()} points, the file declares {n_points}")
    if atoms_expected is not None and poly.GetNumberOfPoints() != atoms_expected:
        fail(path, f"{poly.GetNumberOfPoints()} points, expected {atoms_expected}")
    if poly.GetNumberOfLines() != n_lines or poly.GetNumberOfCells() != n_lines:
        fail(path, f"VTK reads {poly.GetNumberOfLines()} lines ({poly.GetNumberOfCells()} cells), the file declares {n_lines}")
    for data, arrays, size, where in ((poly.GetPointData(), POINT_ARRAYS, poly.GetNumberOfPoints(), "point"),
                                      (poly.GetCellData(), CELL_ARRAYS, poly.GetNumberOfCells(), "cell")):
        for name, (components, kind) in arrays.items():
            array = data.GetArray(name)
            if array is None:
                fail(path, f"no {where} array {name}")
                continue
            if array.GetNumberOfComponents() != components or array.GetNumberOfTuples() != size:
                fail(path, f"{where} array {name}: {array.GetNumberOfTuples()} x {array.GetNumberOfComponents()}, "
                           f"expected {size} x {components}")
            if array.GetDataTypeAsString() != kind:
                fail(path, f"{where} array {name} is {array.GetDataTypeAsString()}, expected {kind}")
    if problems:
        return
    points = vtk_to_numpy(poly.GetPoints().GetData())
    types = vtk_to_numpy(poly.GetPointData().GetArray("type"))
    if not np.isin(types, [1, 2, 3]).all():
        fail(path, "a type outside 1, 2, 3")
    lines = poly.GetLines()
    ids = vtk.vtkIdList()
    lines.InitTraversal()
    while lines.GetNextCell(ids):
        if ids.GetNumberOfIds() != 2 or not all(0 <= ids.GetId(k) < len(points) for k in range(2)):
            fail(path, "a line that is not two existing points")
            break
    cell = {name: vtk_to_numpy(poly.GetCellData().GetArray(name)) for name in CELL_ARRAYS}
    if n_lines:
        if (cell["normal_force"] < 0).any() or (cell["tangential_force"] < 0).any():
            fail(path, "a negative force magnitude")
        if not np.isin(cell["sliding"], [0, 1]).all():
            fail(path, "sliding is not 0 or 1")
    field = poly.GetFieldData()
    extra = {}
    for name in ("TimeValue", "contacts", "periodic_contacts_skipped"):
        array = field.GetArray(name)
        if array is None:
            fail(path, f"no field data {name}")
        else:
            extra[name] = array.GetTuple1(0)
    if "contacts" in extra and "periodic_contacts_skipped" in extra:
        if extra["contacts"] != n_lines + extra["periodic_contacts_skipped"]:
            fail(path, "contacts != lines + periodic_contacts_skipped")
    if time_expected is not None and "TimeValue" in extra and not math.isclose(extra["TimeValue"], time_expected,
                                                                                rel_tol=1e-12, abs_tol=1e-12):
        fail(path, f"TimeValue {extra['TimeValue']} but the collection says {time_expected}")
    print(f"{path}: VTK {vtk.vtkVersion.GetVTKVersion()}: {poly.GetNumberOfPoints()} points, "
          f"{poly.GetNumberOfLines()} contact lines ({int(cell['sliding'].sum()) if n_lines else 0} sliding, "
          f"{int(extra.get('periodic_contacts_skipped', 0))} periodic contacts not drawn), t = {extra.get('TimeValue')}")


def check_pvd(path, atoms_expected):
    parser = vtk.vtkXMLDataParser()
    parser.SetFileName(path)
    if not parser.Parse():
        return fail(path, "vtkXMLDataParser cannot parse it")
    root = parser.GetRootElement()
    if root.GetName() != "VTKFile" or root.GetAttribute("type") != "Collection":
        return fail(path, "not a VTKFile of type Collection")
    collection = root.FindNestedElementWithName("Collection")
    if collection is None or collection.GetNumberOfNestedElements() == 0:
        return fail(path, "no DataSet in the Collection")
    times = []
    base = os.path.dirname(path)
    for k in range(collection.GetNumberOfNestedElements()):
        e = collection.GetNestedElement(k)
        if e.GetName() != "DataSet" or e.GetAttribute("timestep") is None or e.GetAttribute("file") is None:
            fail(path, f"element {k} is not a DataSet with timestep and file")
            continue
        t = float(e.GetAttribute("timestep"))
        times.append(t)
        check_vtp(os.path.join(base, e.GetAttribute("file")), atoms_expected, t)
    if times != sorted(times) or len(set(times)) != len(times):
        fail(path, f"timesteps not strictly increasing: {times}")
    print(f"{path}: collection of {len(times)} frames, t = {times[0] if times else ''} ... {times[-1] if times else ''}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--atoms", type=int, help="expected number of spheres in every file")
    ap.add_argument("files", nargs="+")
    args = ap.parse_args()
    for path in args.files:
        ext = os.path.splitext(path)[1]
        try:
            if ext == ".xyz":
                check_xyz(path, args.atoms)
            elif ext == ".vtp":
                check_vtp(path, args.atoms)
            elif ext == ".pvd":
                check_pvd(path, args.atoms)
            else:
                fail(path, "unknown extension (expected .xyz, .vtp or .pvd)")
        except Exception as e:  # a reader that throws is a mismatch too
            fail(path, f"{type(e).__name__}: {e}")
    for p in problems:
        print("check_viewers: " + p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

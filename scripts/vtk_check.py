# Validates voxframe --vtk output with the vtk Python package (ParaView's XML readers).
# Usage: pip install vtk; python3 scripts/vtk_check.py DIR   (prints OK or FAILED). Not run in CI.
import sys, glob, os, vtk
from vtk.util.numpy_support import vtk_to_numpy
d = sys.argv[1]
readers = {'.vti': vtk.vtkXMLImageDataReader, '.vtp': vtk.vtkXMLPolyDataReader, '.vtu': vtk.vtkXMLUnstructuredGridReader}
ok = True
for f in sorted(glob.glob(os.path.join(d, '*.vt?'))):
    r = readers[os.path.splitext(f)[1]]()
    r.SetFileName(f)
    r.Update()
    o = r.GetOutput()
    names = [o.GetCellData().GetArrayName(i) for i in range(o.GetCellData().GetNumberOfArrays())] + [o.GetPointData().GetArrayName(i) for i in range(o.GetPointData().GetNumberOfArrays())]
    print(os.path.basename(f), o.GetClassName(), 'points', o.GetNumberOfPoints(), 'cells', o.GetNumberOfCells(), names)
    if o.GetNumberOfCells() == 0: ok = False
    for i in range(o.GetCellData().GetNumberOfArrays()):
        a = vtk_to_numpy(o.GetCellData().GetArray(i))
        if len(a) != o.GetNumberOfCells(): ok = False; print('  bad length', o.GetCellData().GetArrayName(i))
    for i in range(o.GetPointData().GetNumberOfArrays()):
        a = vtk_to_numpy(o.GetPointData().GetArray(i))
        if a.shape[0] != o.GetNumberOfPoints(): ok = False; print('  bad length', o.GetPointData().GetArrayName(i))
    if f.endswith('.vti'):
        a = vtk_to_numpy(o.GetCellData().GetArray('distance')) if o.GetCellData().GetArray('distance') else None
        if a is not None: print('  distance: finite', (abs(a) < 1e30).sum(), 'inf', (a == float('inf')).sum())
    if f.endswith('.vtu'):
        print('  cell type', o.GetCellType(0), 'von_mises max', vtk_to_numpy(o.GetCellData().GetArray('von_mises')).max())
import xml.dom.minidom as m
ds = m.parse(os.path.join(d, 'series.pvd')).getElementsByTagName('DataSet')
print('pvd (xml):', [(x.getAttribute('timestep'), x.getAttribute('file')) for x in ds])
for x in ds:
    if not os.path.isfile(os.path.join(d, x.getAttribute('file'))): ok = False
print('OK' if ok else 'FAILED')

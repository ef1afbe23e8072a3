# scikit-image marching cubes on the fields of `cargo bench --bench mc` (bench::fixtures::mc_field):
# `python3 scripts/skimage_mc.py 128 256`, the reference of issue 19's "2x scikit-image" target.
import numpy as np, time, sys
from skimage import measure
def field(n, gyroid):
    h=1.0/n; c=(np.arange(n)+0.5)*h
    z,y,x=np.meshgrid(c,c,c,indexing='ij')
    if gyroid:
        q=lambda a: a*2*np.pi*4
        f=np.sin(q(x))*np.cos(q(y))+np.sin(q(y))*np.cos(q(z))+np.sin(q(z))*np.cos(q(x))
    else:
        f=0.4-np.sqrt((x-.5)**2+(y-.5)**2+(z-.5)**2)
    return f.astype(np.float32)
for n in [int(a) for a in sys.argv[1:]]:
    for g in [False, True]:
        f=field(n,g)
        occ=(f>0).astype(np.float32)   # occupancy, as the "sphere occupancy"
        best=1e9; bestf=1e9
        for _ in range(3):
            t=time.perf_counter(); v,fc,_,_=measure.marching_cubes(occ,0.5); best=min(best,time.perf_counter()-t)
            t=time.perf_counter(); v2,f2,_,_=measure.marching_cubes(f,0.0); bestf=min(bestf,time.perf_counter()-t)
        print(n, 'gyroid' if g else 'sphere', 'occupancy %.1f ms (%d tris)'%(best*1e3,len(fc)), 'field %.1f ms (%d tris)'%(bestf*1e3,len(f2)))

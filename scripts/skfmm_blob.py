# scikit-fmm on the occupancy of `cargo bench --bench shape` (bench::fixtures::blob):
# `python3 scripts/skfmm_blob.py 127,113,89 241,197,149`, the reference of issue 19's
# "second-order fast marching at least as fast as scikit-fmm per voxel" target.
# Speed = 1/compliance = E/E_min on the ellipsoid (masked outside), 20 seed voxels
# (zero level set around them), order 2 travel time; best of 3.
import numpy as np, time, sys, skfmm
def blob(nx, ny, nz):
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing='ij')
    c = [nx / 2, ny / 2, nz / 2]
    r = ((x + .5 - c[0]) / c[0])**2 + ((y + .5 - c[1]) / c[1])**2 + ((z + .5 - c[2]) / c[2])**2
    young = np.where(r < 0.05, 1e9, 1e5 * (1 + 9 * x / nx))
    return r < 1.0, young / young[r < 1.0].min()
for arg in sys.argv[1:]:
    nx, ny, nz = [int(a) for a in arg.split(',')]
    mat, speed = blob(nx, ny, nz)
    rng = np.random.default_rng(1)
    idx = np.argwhere(mat)[rng.choice(mat.sum(), 20, replace=False)]
    phi = np.ones(mat.shape)
    for i in idx:
        phi[tuple(i)] = -1.0
    phi = np.ma.MaskedArray(phi, ~mat)
    for order in [1, 2]:
        best = 1e9
        for _ in range(3):
            t = time.perf_counter()
            skfmm.travel_time(phi, speed, dx=1.0, order=order)
            best = min(best, time.perf_counter() - t)
        n = nx * ny * nz
        print(f'{arg} ({n} voxels, {mat.sum()} material) order {order}: {best:.3f} s, '
              f'{best / n * 1e6:.3f} us/voxel, {best / mat.sum() * 1e6:.3f} us/material voxel')

"""How the voting scale sigma trades accuracy against cost, on analytic shapes.

    python -m benchmarks.sigma_sweep

Prints, for sigma from 1.5 d to 3.5 d: the worst normal error on a sphere and a cylinder
(R = 10 d, noise 0.01 d along the normal), the smallest lambda2/lambda1 of points on a 90-degree
edge (1 is a perfect edge signature), lambda3/lambda1 at a cube corner, and the time of one vote.
"""

from __future__ import annotations

import time

import numpy as np

import tvfill_rs as tv
from tests.support import shapes


def main() -> None:
    rng = np.random.default_rng(1)
    h = 1.0
    sphere, sphere_normals = shapes.sphere(10 * h, h)
    sphere = sphere + sphere_normals * rng.uniform(-0.01, 0.01, (len(sphere), 1))
    cylinder, cylinder_normals = shapes.cylinder(10 * h, 40 * h, h, rng)
    cylinder = cylinder + cylinder_normals * rng.uniform(-0.01, 0.01, (len(cylinder), 1))
    wedge, _, on_edge = shapes.wedge(40 * h, h, rng)
    corner = shapes.cube_corner(30 * h, h, rng)
    big = shapes.plane(700 * h, h, rng)[0]
    print(
        f"{'sigma':>7} {'sphere':>8} {'cylinder':>9} {'edge l2/l1':>11} {'corner l3/l1':>13} "
        f"{'vote, ' + format(len(big), ',') + ' points':>24}"
    )
    for factor in (1.5, 2.0, 2.5, 2.8, 3.5):
        row = [f"{factor:5.1f} d"]
        for cloud, normals in ((sphere, sphere_normals), (cylinder, cylinder_normals)):
            field = tv.vote(cloud, sigma=factor * tv.spacing(cloud))
            error = shapes.angle_deg(field.normals, normals)
            if cloud is cylinder:
                error = error[np.abs(cloud[:, 2]) <= 20 * h - field.sigma]
            row.append(f"{error.max():7.2f}°")
        field = tv.vote(wedge, sigma=factor * tv.spacing(wedge))
        edge = on_edge & (np.abs(wedge[:, 0]) <= 20 * h - 3 * field.sigma)
        row.append(f"{(field.eigenvalues[edge, 1] / field.eigenvalues[edge, 0]).min():11.3f}")
        field = tv.vote(corner, sigma=factor * tv.spacing(corner))
        row.append(f"{field.eigenvalues[0, 2] / field.eigenvalues[0, 0]:13.3f}")
        start = time.perf_counter()
        tv.vote(big, sigma=factor * tv.spacing(big))
        row.append(f"{time.perf_counter() - start:22.2f} s")
        print(" ".join(row))


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Writes pour_particles.csv for examples/pour.json: 300 disks on a 15 x 20 lattice above the box,
radii uniform in [2, 3] mm, a small random initial velocity, from a fixed seed (so the file is
reproducible). Standard library only.

    /usr/bin/python3 examples/make_pour_particles.py > examples/pour_particles.csv
"""
import random
import sys

SEED = 20240601
COLUMNS, ROWS = 15, 20
PITCH = 0.0066  # lattice spacing [m]: larger than the largest diameter, so no initial overlap
R_MIN, R_MAX = 0.002, 0.003  # radii [m]
X0, Y0 = -0.5 * (COLUMNS - 1) * PITCH, 0.03  # centre of the lowest-left disk [m]
V_MAX = 0.05  # initial velocity components in [-V_MAX, V_MAX] [m/s]


def main(out):
    rng = random.Random(SEED)
    out.write("x,y,r,vx,vy,omega\n")
    for row in range(ROWS):
        for col in range(COLUMNS):
            x = X0 + col * PITCH
            y = Y0 + row * PITCH
            r = rng.uniform(R_MIN, R_MAX)
            vx = rng.uniform(-V_MAX, V_MAX)
            vy = rng.uniform(-V_MAX, V_MAX)
            out.write(f"{x:.6f},{y:.6f},{r:.6f},{vx:.6f},{vy:.6f},0\n")


if __name__ == "__main__":
    main(sys.stdout)

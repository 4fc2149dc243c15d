#!/usr/bin/python3
"""Writes a copy of a cloud moved by a rotation about z and a translation along x,
and the ground truth T_target_source (4x4); the sensor pose moves with it
(bench/moved_scan.py). Usage: make_moved.py IN OUT TRUTH DEG TX"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import moved_scan  # noqa: E402

src, out, truth, deg, tx = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
T = moved_scan.rotation_z_then_x(deg, tx)
moved_scan.moved_copy(src, out, T)
np.savetxt(truth, T)

#!/usr/bin/python3
"""Writes a copy of a cloud moved by a rotation about z and a translation along x,
and the ground truth T_target_source (4x4). Usage: make_moved.py IN OUT TRUTH DEG TX"""
import sys

import numpy as np
import open3d as o3d

src, out, truth, deg, tx = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
a = np.radians(deg)
T = np.eye(4)
T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
T[0, 3] = tx
pc = o3d.io.read_point_cloud(src)
pc.transform(T)
o3d.io.write_point_cloud(out, pc, write_ascii=False)
np.savetxt(truth, T)

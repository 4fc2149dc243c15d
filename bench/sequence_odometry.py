#!/usr/bin/python3
"""RGB-D odometry against Open3D's, by odometry alone (issue 19.4, sequences):
`reglab reconstruct` with pipelines/sequence/colour.yaml (coloured ICP after the
coarse stages) and --no-loop-closure, beside Open3D 0.16's
o3d.pipelines.odometry.compute_rgbd_odometry with the hybrid (photometric +
geometric) term, each frame onto the one before, on the same frames:

  frag115   coloured simulated Kinect V2 frames of the real scanned mesh
            frag_115 (`reglab simulate`, the orbit of
            pipelines/sequence/frag115-orbit36.yaml: 2 m radius, 1.6 m high,
            tilted -20 degrees, seed 1; VIEWS of its 36), written once as a TUM
            folder (depth PNG / 5000, colour registered to depth, ground truth):
            reglab replays the folder, Open3D reads its PNGs with the
            simulator's intrinsics (intrinsics.yaml);
  pcl       PCL's five consecutive Kinect captures (data/pcl-pairwise, XYZ only,
            organised 640 x 480): reglab reads the PCDs (the `files` source);
            Open3D gets their depth (z) as a depth image with intrinsics fitted
            to the organised points by least squares, and a constant grey
            image (there is no colour: its photometric term has no gradient).
            colour.yaml refuses colourless frames with an input error (it is
            run, and its error reported): reglab's row there is
            pipelines/sequence/paper-best.yaml (point-to-plane). The captures
            have no ground truth: the reference trajectory chains, pair by pair,
            the best-fitting of every method's answer (and of Open3D's
            tutorial global registration), each first refined by Open3D's
            point-to-plane ICP on the 1 cm clouds; best = highest fitness at
            1 cm. ATE there is against that reference, not a ground truth.

ATE: bench/beyond_metrics.ate_rmse (the estimate aligned on the first pose, as
core's trajectory_metrics; the bench checks it against reglab's own
metrics.json). Time per view: reglab's mean_seconds_per_view without the
source stage (reading / replaying frames), Open3D's RGBD image creation and
odometry call (file reading excluded). Open3D's odometry runs with its default
options (pyramid 20/10/5 iterations) and depth_max the sensor's, with
depth_diff_max 3 cm (its default) and 7 cm (its reconstruction system's): the
ratios are against the one with the lower ATE; a failed call (success False) keeps the identity for that step, as
Open3D's own reconstruction system does, and is counted.

Usage: sequence_odometry.py REGLAB   (from the repository root; WORK=DIR keeps
the frames and outputs; VIEWS=N (default 36); SEQUENCES="frag115 pcl")
As a module: run(reglab, work, views, sequences) returns the rows.
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import open3d as o3d

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import beyond_metrics as bm  # noqa: E402
import open3d_pair  # noqa: E402

reg = o3d.pipelines.registration
odo = o3d.pipelines.odometry
COLOUR = os.path.join(ROOT, "pipelines/sequence/colour.yaml")
POINT_TO_PLANE = os.path.join(ROOT, "pipelines/sequence/paper-best.yaml")
THREADS = int(os.environ.get("THREADS", "2"))


def simulate_frag115(reglab, work, views):
    out = os.path.join(work, "frag115")  # all 36 views; the runs read the first `views`
    if not os.path.exists(os.path.join(out, "groundtruth.txt")):
        subprocess.run([reglab, "-q", "simulate", "--scene", os.path.join(ROOT, "data/open3d/frag_115.ply"),
                        "--views", "36", "--seed", "1", "--set", "pan=orbit", "--set", "radius=2m", "--set",
                        "height=1.6m", "--set", "tilt=-20deg", "-o", out], check=True, capture_output=True)
    return out


def tum_list(path):
    return [l.split() for l in open(path) if l.strip() and not l.startswith("#")]


def read_intrinsics(path):
    k = {}
    for line in open(path):
        line = line.split("#")[0].strip()
        if ":" in line:
            key, value = line.split(":", 1)
            k[key.strip()] = float(value)
    return k


def frag_frames(folder, views):
    """[(colour path, depth path)], ground truth poses, intrinsics dict: the first `views`."""
    rgb = tum_list(os.path.join(folder, "rgb.txt"))[:views]
    depth = tum_list(os.path.join(folder, "depth.txt"))[:views]
    gt = [bm.pose_matrix(" ".join(l)) for l in tum_list(os.path.join(folder, "groundtruth.txt"))[:views]]
    files = [(os.path.join(folder, c[1]), os.path.join(folder, d[1])) for c, d in zip(rgb, depth)]
    return files, gt, read_intrinsics(os.path.join(folder, "intrinsics.yaml"))


def fit_intrinsics(points):
    """fx, fy, cx, cy of an organised cloud (H x W x 3, camera frame) by least
    squares on u = fx x/z + cx, v = fy y/z + cy over its valid pixels, and the
    largest reprojection residual in pixels."""
    H, W, _ = points.shape
    v, u = np.mgrid[0:H, 0:W]
    ok = np.isfinite(points).all(axis=2) & (points[:, :, 2] > 0)
    x, y, z = (points[:, :, i][ok] for i in range(3))
    A = np.stack([x / z, np.ones_like(z)], axis=1)
    (fx, cx), *_ = np.linalg.lstsq(A, u[ok].astype(float), rcond=None)
    (fy, cy), *_ = np.linalg.lstsq(np.stack([y / z, np.ones_like(z)], axis=1), v[ok].astype(float), rcond=None)
    res = max(np.abs(fx * x / z + cx - u[ok]).max(), np.abs(fy * y / z + cy - v[ok]).max())
    return float(fx), float(fy), float(cx), float(cy), float(res)


def pcl_frames(work):
    """The captures as depth PNG (mm) and grey colour images, with fitted intrinsics."""
    out = os.path.join(work, "pcl")
    os.makedirs(out, exist_ok=True)
    files, fits = [], []
    for k in range(1, 6):
        path = os.path.join(ROOT, f"data/pcl-pairwise/capture000{k}.pcd")
        pc = o3d.io.read_point_cloud(path, remove_nan_points=False, remove_infinite_points=False)
        pts = np.asarray(pc.points).reshape(480, 640, 3)
        fits.append(fit_intrinsics(pts))
        z = np.nan_to_num(pts[:, :, 2], nan=0.0)
        depth = np.clip(np.round(z * 1000), 0, 65535).astype(np.uint16)
        d, c = os.path.join(out, f"depth{k}.png"), os.path.join(out, f"grey{k}.png")
        o3d.io.write_image(d, o3d.geometry.Image(depth))
        o3d.io.write_image(c, o3d.geometry.Image(np.full((480, 640, 3), 128, dtype=np.uint8)))
        files.append((c, d))
    fx, fy, cx, cy = (float(np.mean([f[i] for f in fits])) for i in range(4))
    return files, {"fx": fx, "fy": fy, "cx": cx, "cy": cy, "width": 640, "height": 480, "depth_scale": 1000,
                   "max_depth": 10.0, "fit_residual_px": max(f[4] for f in fits)}


# Open3D's odometry configurations: its default depth_diff_max (3 cm) and its
# reconstruction system's (7 cm); the anchor is the one with the lower ATE
DEPTH_DIFF_MAX = (0.03, 0.07)


def open3d_name(ddm):
    return f"open3d rgbd odometry (hybrid, ddm {100 * ddm:g} cm)"


def open3d_anchor(rows, sequence):
    """The Open3D row of `sequence` with the lowest ATE."""
    theirs = [r for r in rows if r["sequence"] == sequence and r["method"].startswith("open3d")]
    return min(theirs, key=lambda r: r["ate_m"]) if theirs else None


def open3d_odometry(files, K, depth_diff_max=0.03):
    """T_world_frame per frame (the first at the identity), seconds per view
    (images from memory to odometry), failed steps."""
    intr = o3d.camera.PinholeCameraIntrinsic(int(K["width"]), int(K["height"]), K["fx"], K["fy"], K["cx"], K["cy"])
    option = odo.OdometryOption(depth_diff_max=depth_diff_max, depth_max=float(K.get("max_depth", 4.5)))
    images = [(o3d.io.read_image(c), o3d.io.read_image(d)) for c, d in files]
    seconds, failed, rel = 0.0, 0, []
    t0 = time.perf_counter()
    rgbd = [o3d.geometry.RGBDImage.create_from_color_and_depth(c, d, depth_scale=float(K["depth_scale"]),
                                                               depth_trunc=float(K.get("max_depth", 4.5)),
                                                               convert_rgb_to_intensity=True) for c, d in images]
    seconds += time.perf_counter() - t0
    for k in range(1, len(rgbd)):
        t0 = time.perf_counter()
        ok, T, _ = odo.compute_rgbd_odometry(rgbd[k], rgbd[k - 1], intr, np.eye(4),
                                             odo.RGBDOdometryJacobianFromHybridTerm(), option)
        seconds += time.perf_counter() - t0
        if not ok:
            failed += 1
            T = np.eye(4)
        rel.append(np.asarray(T))
    return bm.chain(rel), seconds / len(files), failed


def reconstruct(reglab, pipeline, data_yaml, out):
    """(odometry T_world_frame list, metrics.json dict, None) or (None, None, error)."""
    p = subprocess.run([reglab, "-q", "reconstruct", pipeline, "--data", data_yaml, "-o", out, "--no-loop-closure",
                        "--threads", str(THREADS)], capture_output=True, text=True)
    if p.returncode != 0 or not os.path.exists(os.path.join(out, "metrics.json")):
        lines = [l for l in p.stderr.strip().splitlines() if l.strip()]
        return None, None, f"exit {p.returncode}: " + (lines[0][:160] if lines else "")
    views = json.load(open(os.path.join(out, "poses.json")))["views"]
    return [np.array(v["T_world_frame_odometry"]) for v in views], json.load(open(os.path.join(out, "metrics.json"))), None


def seconds_per_view(m):
    return m["mean_seconds_per_view"] - m.get("mean_stage_seconds_per_view", {}).get("source", 0.0)


def capture_reference(frames_pcd, answers):
    """Per consecutive pair the best-fitting refined answer (Open3D point-to-plane
    ICP, 1 cm clouds, 2 cm, 100 iterations; fitness at 1 cm), chained; and
    [(pair, winner, fitness)]."""
    clouds = []
    for path in frames_pcd:
        c = open3d_pair.read(path).voxel_down_sample(0.01)
        c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.03, max_nn=30))
        clouds.append(c)
    rel, notes = [], []
    for k in range(1, len(clouds)):
        cands = {m: np.linalg.inv(P[k - 1]) @ P[k] for m, P in answers.items() if P is not None}
        T, _, _ = open3d_pair.register_clouds(open3d_pair.read(frames_pcd[k]), open3d_pair.read(frames_pcd[k - 1]), 0.02,
                                              False)
        cands["open3d global (2 cm)"] = T
        best = None
        for m, T0 in cands.items():
            r = reg.registration_icp(clouds[k], clouds[k - 1], 0.02, T0, reg.TransformationEstimationPointToPlane(),
                                     reg.ICPConvergenceCriteria(max_iteration=100))
            fit = reg.evaluate_registration(clouds[k], clouds[k - 1], 0.01, r.transformation).fitness
            if best is None or fit > best[2]:
                best = (m, np.asarray(r.transformation), fit)
        rel.append(best[1])
        notes.append((f"{k + 1}->{k}", best[0], best[2]))
    return bm.chain(rel), notes


def run(reglab, work, views=36, sequences=("frag115", "pcl")):
    """Rows: dict(sequence, method, views, failed, ate_m, s_per_view, note)."""
    rows, notes = [], []
    if "frag115" in sequences:
        folder = simulate_frag115(reglab, work, views)
        files, gt, K = frag_frames(folder, views)
        data = os.path.join(work, "frag115-data.yaml")
        open(data, "w").write("reglab: 1\ndata:\n  source: {kinect2: {mode: replay, path: '%s', max_frames: %d}}\n"
                              % (folder, views))
        for name, pipe in (("reglab colour.yaml", COLOUR), ("reglab paper-best (p2plane)", POINT_TO_PLANE)):
            P, m, err = reconstruct(reglab, pipe, data, os.path.join(work, "out-frag115-" + os.path.basename(pipe)))
            if P is None:
                rows.append(dict(sequence="frag115", method=name, views=views, failed=None, ate_m=None, s_per_view=None,
                                 note=err))
                continue
            ate = bm.ate_rmse(P, gt)
            core = m["odometry_metrics"]["ate_rmse_m"]
            if abs(ate - core) > 1e-9:  # the bench's ATE is core's, checked on every run
                raise RuntimeError(f"{name}: the bench's ATE {ate} differs from metrics.json's {core}")
            rows.append(dict(sequence="frag115", method=name, views=len(P), failed=m["failures"], ate_m=ate,
                             s_per_view=seconds_per_view(m), note=f"ATE = metrics.json's ({core:.6f} m)"))
        for ddm in DEPTH_DIFF_MAX:
            P, s, failed = open3d_odometry(files, K, ddm)
            rows.append(dict(sequence="frag115", method=open3d_name(ddm), views=len(P), failed=failed,
                             ate_m=bm.ate_rmse(P, gt), s_per_view=s, note=""))
    if "pcl" in sequences:
        files, K = pcl_frames(work)
        notes.append(f"pcl intrinsics fitted: fx {K['fx']:.2f} fy {K['fy']:.2f} cx {K['cx']:.2f} cy {K['cy']:.2f} "
                     f"(largest reprojection residual {K['fit_residual_px']:.3f} px)")
        pcds = [os.path.join(ROOT, f"data/pcl-pairwise/capture000{k}.pcd") for k in range(1, 6)]
        data = os.path.join(work, "pcl-data.yaml")
        open(data, "w").write("reglab: 1\ndata:\n  source: {files: {paths: [%s]}}\n" % ", ".join(f"'{p}'" for p in pcds))
        answers, found = {}, []
        for name, pipe in (("reglab colour.yaml", COLOUR), ("reglab paper-best (p2plane)", POINT_TO_PLANE)):
            P, m, err = reconstruct(reglab, pipe, data, os.path.join(work, "out-pcl-" + os.path.basename(pipe)))
            answers[name] = P
            found.append((name, P, m, err))
        theirs = {}
        for ddm in DEPTH_DIFF_MAX:
            theirs[ddm] = open3d_odometry(files, K, ddm)
            answers[open3d_name(ddm)] = theirs[ddm][0]
        ref, picks = capture_reference(pcds, answers)
        notes += [f"pcl reference pair {p}: {w} (fitness {f:.3f} at 1 cm)" for p, w, f in picks]
        for name, Pm, m, err in found:
            if Pm is None:
                rows.append(dict(sequence="pcl", method=name, views=5, failed=None, ate_m=None, s_per_view=None, note=err))
            else:
                rows.append(dict(sequence="pcl", method=name, views=len(Pm), failed=m["failures"],
                                 ate_m=bm.ate_rmse(Pm, ref), s_per_view=seconds_per_view(m), note="vs reference"))
        for ddm, (P, s, failed) in theirs.items():
            rows.append(dict(sequence="pcl", method=open3d_name(ddm), views=len(P), failed=failed,
                             ate_m=bm.ate_rmse(P, ref), s_per_view=s, note="vs reference; grey image"))
    return rows, notes


def report(rows, notes):
    print("sequences by odometry alone (no loop closure): ATE (RMS, aligned on the first pose), seconds per view")
    print(f"  {'sequence':9s} {'method':40s} {'views':>5s} {'failed':>6s} {'ATE mm':>8s} {'s/view':>7s}  note")
    for r in rows:
        ate = "-" if r["ate_m"] is None else f"{1000 * r['ate_m']:8.2f}"
        spv = "-" if r["s_per_view"] is None else f"{r['s_per_view']:7.3f}"
        failed = "-" if r["failed"] is None else str(r["failed"])
        print(f"  {r['sequence']:9s} {r['method']:40s} {r['views']:5d} {failed:>6s} {ate:>8s} {spv:>7s}  {r['note']}")
    for n in notes:
        print("  " + n)
    print("  ours / Open3D's RGB-D odometry (its configuration with the lower ATE):")
    for seq in sorted({r["sequence"] for r in rows}):
        theirs = open3d_anchor(rows, seq)
        for r in rows:
            if r["sequence"] != seq or r["method"].startswith("open3d") or theirs is None:
                continue
            print(f"    {seq:9s} {r['method']:32s} ATE {bm.ratio(r['ate_m'], theirs['ate_m']):.2f}x, "
                  f"time per view {bm.ratio(r['s_per_view'], theirs['s_per_view']):.2f}x")


def main():
    reglab = sys.argv[1]
    work = os.environ.get("WORK") or tempfile.mkdtemp(prefix="sequence_odometry_")
    os.makedirs(work, exist_ok=True)
    rows, notes = run(reglab, work, int(os.environ.get("VIEWS", "36")),
                      tuple(os.environ.get("SEQUENCES", "frag115 pcl").split()))
    report(rows, notes)


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Partial-overlap benchmark: reglab pipelines against Open3D's tutorial pipeline,
pair by pair, in the same run.

Pairs (issue 8):
  room-k+d   simulated Kinect V2 views of the built-in room, d x 15 degrees apart
             (d = 1, 2, 3: about 75 / 50 / 30 % overlap), ground truth from the simulator
  frag-k+d   the same inside the real scanned mesh open3d/frag_115.ply
  capture-k  real consecutive PCL Kinect captures k -> k+1 (no ground truth: the
             reference is the answer, of all the methods', that fits the pair best:
             Open3D's evaluate_registration fitness at 2 cm on the 1 cm voxel clouds,
             printed per method; the loop T_12 T_23 against T_13 is checked too)
  moved-X    a real scan moved by 40 degrees about z and 1.5 m along x (fragment.pcd, mOSD)

A pair is recovered when RRE < 2 deg and RTE < 5 cm (against the ground truth, or
against the best-fitting answer for the captures). Times exclude file I/O on both
sides: reglab's `timings_s.total` (wall time of Pipeline::run) and Open3D's compute
time; the whole-process line adds reglab's start-up, reading and writing (the wall
time of `reglab run`) against the same Open3D compute time. Each method and each
Open3D configuration runs RUNS times; the median time is reported.

The Open3D anchor (issue 20) is, per pair, the fastest of open3d_pair.CONFIGURATIONS
(the tutorial's voxel sizes 5/3/2 cm, with and without the mutual filter) that
recovers the pair; open3d_pair.FALLBACK (1 cm, mutual) only when none does. The
configuration of each pair is listed after the table.

Usage: partial_overlap.py REGLAB RUNS PIPELINE... (run from the repository root)
PAIRS=REGEX (environment) keeps only the pairs whose name matches.
WORK=DIR keeps the generated pairs in DIR and Open3D's answers in DIR/open3d.json
(saved pair by pair); OPEN3D=cached then reuses the answers found there and runs
Open3D for the rest (the printed Open3D times are then partly from an earlier run,
and the summary says so); OPEN3D=skip leaves
Open3D out (the captures, which have no ground truth, are then scored against the
best-fitting of the pipelines' own answers, which proves little: count them apart).

reglab's verdict (ok / weak / failed, DESIGN 9) is counted against the truth per
pipeline: right answers (recovered, as above) reported ok / weak / failed, and
wrong ones reported ok / weak / failed. The goals: no wrong answer ok, no right
answer failed.

Measured here (quoted by reglab/engine/sequence/options.hpp, degeneracy_probe): ICP's
degeneracy probe cannot tell a wrong alignment with a minimum of its own from a
right one: paper-best's frag 12+3, 129 degrees off, came back within 2 mm.
"""
import contextlib
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import open3d as o3d

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import open3d_pair  # noqa: E402  (the one copy of Open3D's tutorial pipeline)
from open3d_pair import rre_rte  # noqa: E402
import moved_scan  # noqa: E402  (the moved copies, their sensor pose moved with them)

REGLAB, RUNS, PIPELINES = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
MAX_RRE, MAX_RTE = 2.0, 0.05
VOXEL = 0.01  # Open3D's voxel: the pipelines' preprocess leaf
ERRORS = []  # reglab runs that failed outright (printed after the table)
FITS = {}  # capture pair -> {method: fitness of its answer}
VERDICT = {}  # (pipeline, source, target) -> reglab's own verdict: "ok", "weak" or "failed"
STATES = ("ok", "weak", "failed")
WALL = {}  # (pipeline, source, target) -> [wall seconds of `reglab run`, one per run]
ANCHOR = {}  # pair -> the Open3D configuration timed as the anchor
REFS = {}  # capture pair -> the reference open3d_anchor chose (over every configuration)


def open3d_configs(src_path, tgt_path, configs):
    """{config name: (T, median seconds)} of Open3D's pipeline under each configuration."""
    src, tgt = open3d_pair.read(src_path), open3d_pair.read(tgt_path)
    out = {}
    for config in configs:
        runs = [open3d_pair.register_clouds(src, tgt, *config) for _ in range(RUNS)]
        out[open3d_pair.config_name(config)] = (runs[-1][0], statistics.median(r[1] for r in runs))
    return out


def recovered(T, ref):
    if T is None or ref is None:
        return False
    rre, rte = rre_rte(T, ref)
    return rre < MAX_RRE and rte < MAX_RTE


def open3d_anchor(name, src, tgt, G, configs, reglab_answers):
    """(T, seconds, {}) of the fastest configuration that recovers the pair, running the
    fallback when none does; the reference for a capture is the best-fitting answer of
    every configuration and every pipeline."""
    def ref_of():
        if G is not None:
            return G
        answers = dict(reglab_answers)
        answers.update({"open3d " + c: T for c, (T, _) in configs.items()})
        fits = {m: fitness_of(src, tgt, T) for m, T in answers.items() if T is not None}
        FITS[name] = fits
        return answers[max(fits, key=fits.get)] if fits else None
    ref = ref_of()
    good = {c: v for c, v in configs.items() if recovered(v[0], ref)}
    if not good and open3d_pair.config_name(open3d_pair.FALLBACK) not in configs:
        configs.update(open3d_configs(src, tgt, [open3d_pair.FALLBACK]))
        ref = ref_of()
        good = {c: v for c, v in configs.items() if recovered(v[0], ref)}
    if G is None:
        REFS[name] = ref
    pick = min(good, key=lambda c: good[c][1]) if good else open3d_pair.config_name(open3d_pair.FALLBACK)
    ANCHOR[name] = pick + ("" if good else " (none recovers)")
    return configs[pick][0], configs[pick][1], {}


def fitness_of(src_path, tgt_path, T):
    """Fraction of the source (1 cm voxel) with a target point within 2 cm under T."""
    rd = lambda p: o3d.io.read_point_cloud(p, remove_nan_points=True, remove_infinite_points=True).voxel_down_sample(VOXEL)
    return o3d.pipelines.registration.evaluate_registration(rd(src_path), rd(tgt_path), 2 * VOXEL, T).fitness


def capture_reference(name, src, tgt, methods, results):
    """The best-fitting answer of all methods (the captures have no ground truth); with
    Open3D, the one open3d_anchor chose over all its configurations."""
    if name in REFS:
        return REFS[name]
    fits = {m: fitness_of(src, tgt, results[(name, m)][0]) for m in methods if results[(name, m)][0] is not None}
    FITS[name] = fits
    if not fits:
        return None
    return results[(name, max(fits, key=fits.get))][0]


def reglab_register(pipeline, src_path, tgt_path):
    t0 = time.perf_counter()
    p = subprocess.run([REGLAB, "-q", "run", pipeline, "--source", src_path, "--target", tgt_path, "--json"],
                       capture_output=True, text=True)
    WALL.setdefault((pipeline, src_path, tgt_path), []).append(time.perf_counter() - t0)
    if p.returncode not in (0, 1) or not p.stdout.strip():
        ERRORS.append(f"{pipeline} {src_path} -> {tgt_path}: exit {p.returncode}: {p.stderr.strip()[:300]}")
        return None, float("nan"), {}
    r = json.loads(p.stdout)
    # builds before the three-state verdict had only `converged`
    VERDICT[(pipeline, src_path, tgt_path)] = r.get("verdict", "ok" if r["converged"] else "failed")
    T = np.array(r["T_target_source"]).reshape(4, 4)
    stages = {k: v for k, v in r["timings_s"].items() if k != "total"}
    return T, r["timings_s"]["total"], stages


def pose_matrix(line):
    v = [float(x) for x in line.split()]
    t, q = np.array(v[1:4]), v[4:8]  # qx qy qz qw
    x, y, z, w = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def simulate(work, name, scene, views):
    out = os.path.join(work, name)
    if os.path.exists(os.path.join(out, "groundtruth.txt")):  # kept from an earlier run (WORK=DIR)
        return out, [pose_matrix(l) for l in open(os.path.join(out, "groundtruth.txt")) if l.strip() and l[0] != "#"]
    args = [REGLAB, "-q", "simulate", "--views", str(views), "-o", out]
    if scene != "room":
        args += ["--scene", scene]
    subprocess.run(args, check=True, capture_output=True)
    poses = [pose_matrix(l) for l in open(os.path.join(out, "groundtruth.txt")) if l.strip() and l[0] != "#"]
    return out, poses


def moved_copy(work, path, name):
    T = moved_scan.rotation_z_then_x(40, 1.5)
    out = os.path.join(work, name + "_moved.pcd")
    moved_scan.moved_copy(path, out, T)
    return out, T


def build_pairs(work):
    pairs = []  # (name, source, target, truth or None)
    for tag, scene, starts in (("room", "room", (0, 8)), ("frag", os.path.join(DATA, "open3d/frag_115.ply"), (8, 12))):
        folder, poses = simulate(work, tag, scene, 24)  # 15 degrees apart
        for k in starts:
            for d in (1, 2, 3):
                s, t = k + d, k  # register view k+d onto view k
                G = np.linalg.inv(poses[t]) @ poses[s]
                pairs.append((f"{tag}-{k}+{d} ({15 * d} deg)", f"{folder}/cloud/{s:06d}.pcd", f"{folder}/cloud/{t:06d}.pcd", G))
    cap = lambda k: os.path.join(DATA, f"pcl-pairwise/capture000{k}.pcd")
    for k in range(1, 5):
        pairs.append((f"capture-{k}->{k + 1}", cap(k + 1), cap(k), None))
    pairs.append(("capture-1->3 (loop)", cap(3), cap(1), None))
    for path, name in ((os.path.join(DATA, "open3d/fragment.pcd"), "fragment"),
                       (os.path.join(DATA, "mosd/learn0.pcd"), "mosd-learn0"),
                       (os.path.join(DATA, "mosd/learn17.pcd"), "mosd-learn17"),
                       (os.path.join(DATA, "mosd/learn33.pcd"), "mosd-learn33")):
        moved, T = moved_copy(work, path, name)
        pairs.append((f"moved-{name} (40 deg, 1.5 m)", path, moved, T))
    return pairs


def main():
    skip = os.environ.get("OPEN3D") == "skip"
    methods = ([] if skip else ["open3d"]) + PIPELINES
    cached = os.environ.get("OPEN3D") == "cached"
    keep = os.environ.get("WORK")
    with (contextlib.nullcontext(keep) if keep else tempfile.TemporaryDirectory()) as work:
        os.makedirs(work, exist_ok=True)
        pairs = [p for p in build_pairs(work) if re.search(os.environ.get("PAIRS", ""), p[0])]
        cache_path = os.path.join(work, "open3d.json")
        cache = json.load(open(cache_path)) if os.path.exists(cache_path) and keep else {}
        results = {}  # (pair, method) -> (T, median time, stages)
        for name, src, tgt, G in pairs:
            for m in PIPELINES:
                runs = [reglab_register(m, src, tgt) for _ in range(RUNS)]
                times = [r[1] for r in runs if r[0] is not None]
                results[(name, m)] = (runs[-1][0], statistics.median(times) if times else float("nan"), runs[-1][2])
            if not skip:
                if cached and name in cache:
                    configs = {c: (np.array(v["T"]), v["seconds"]) for c, v in cache[name].items()}
                else:
                    configs = open3d_configs(src, tgt, open3d_pair.CONFIGURATIONS)
                results[(name, "open3d")] = open3d_anchor(name, src, tgt, G, configs,
                                                          {m: results[(name, m)][0] for m in PIPELINES})
                if keep:  # saved pair by pair: an interrupted run keeps its answers
                    cache[name] = {c: {"T": T.tolist(), "seconds": t} for c, (T, t) in configs.items()}
                    json.dump(cache, open(cache_path, "w"))
            G = next(p[3] for p in pairs if p[0] == name)
            ref = G if G is not None else capture_reference(name, src, tgt, methods, results)
            progress = []
            for m in methods:
                T, secs = results[(name, m)][:2]
                err = "error" if T is None else "-" if ref is None else "%.2f deg %.2f cm" % tuple(
                    f * v for f, v in zip((1, 100), rre_rte(T, ref)))
                progress.append(f"{os.path.basename(m)} {err} {secs:.2f} s")
            print(f"  done {name}: " + "; ".join(progress), file=sys.stderr, flush=True)

    short = {m: os.path.splitext(os.path.basename(m))[0] for m in methods}
    print(f"partial-overlap benchmark: {len(pairs)} pairs, recovered = RRE < {MAX_RRE} deg and RTE < {100 * MAX_RTE:.0f} cm; "
          f"median of {RUNS} runs; seconds exclude file I/O"
          + ("; OPEN3D=cached: Open3D's answers and times come from an earlier run" if cached else ""))
    print(f"{'pair':34s}" + "".join(f" | {short[m][:22]:>22s} RRE/RTE/s" for m in methods))
    ok = {m: 0 for m in methods}
    # reglab's own verdict against the truth: (right?, verdict) -> pair names
    verdicts = {m: {(good, v): [] for good in (True, False) for v in STATES} for m in PIPELINES}
    total = {m: 0.0 for m in methods}
    stage_sum = {m: {} for m in PIPELINES}
    captures = {}
    for name, src, tgt, G in pairs:
        ref = G if G is not None else capture_reference(name, src, tgt, methods, results)
        row = f"{name:34s}"
        for m in methods:
            T, secs, stages = results[(name, m)]
            if ref is None:  # no answer at all for a capture
                if T is not None and name.startswith("capture"):
                    captures[(name, m)] = T
                row += f" | {'(no reference)':>22s} {secs:9.2f}"
                total[m] += secs if T is not None else 0
                continue
            total[m] += secs if T is not None else 0
            for k, v in stages.items():
                if m in stage_sum:
                    stage_sum[m][k] = stage_sum[m].get(k, 0) + v
            if T is None:
                row += f" | {'error':>32s}"
                continue
            rre, rte = rre_rte(T, ref)
            good = rre < MAX_RRE and rte < MAX_RTE
            ok[m] += good
            if name.startswith("capture"):
                captures[(name, m)] = T
            mark = " "
            if m in PIPELINES:
                v = VERDICT.get((m, src, tgt))
                if v in STATES:
                    verdicts[m][(good, v)].append(name)
                    mark = {(False, "ok"): "!", (True, "failed"): "?"}.get((good, v), "~" if v == "weak" else " ")
            row += f" | {'ok ' if good else 'MISS'}{mark}{rre:6.2f} {100 * rte:6.2f}cm {secs:6.2f}"
        print(row)
    print(f"{'recovered':34s}" + "".join(f" | {ok[m]:>2d}/{len(pairs):<29d}" for m in methods))
    print(f"{'total seconds':34s}" + "".join(f" | {total[m]:32.2f}" for m in methods))
    wall = {m: sum(statistics.median(WALL[(m, src, tgt)]) for _, src, tgt, _ in pairs if (m, src, tgt) in WALL)
            for m in PIPELINES}
    print(f"{'whole process seconds':34s}" + (f" | {'-':>32s}" if not skip else "")
          + "".join(f" | {wall[m]:32.2f}" for m in PIPELINES))
    if not skip:
        print(f"{'computation vs open3d':34s}" + "".join(f" | {total[m] / total['open3d']:32.2f}" for m in methods))
        print(f"{'whole process vs open3d':34s} | {'-':>32s}"
              + "".join(f" | {wall[m] / total['open3d']:32.2f}" for m in PIPELINES))
        print("Open3D anchor per pair (the fastest configuration that recovers it):")
        for name, _, _, _ in pairs:
            print(f"  {name:34s} {ANCHOR.get(name, '-')}")
    print("reglab's verdict against the truth: '!' = wrong but ok (silently wrong), '?' = right but failed "
          "(a false alarm), '~' = weak (the result stands, one named motion hardly constrained)")
    print(f"  {'pipeline':24s} {'right: ok':>9s} {'weak':>5s} {'failed':>6s} | {'wrong: ok':>9s} {'weak':>5s} {'failed':>6s}"
          "   (goals: wrong ok = 0, right failed = 0)")
    for m in PIPELINES:
        n = {k: len(v) for k, v in verdicts[m].items()}
        print(f"  {short[m]:24s} {n[(True, 'ok')]:9d} {n[(True, 'weak')]:5d} {n[(True, 'failed')]:6d} | "
              f"{n[(False, 'ok')]:9d} {n[(False, 'weak')]:5d} {n[(False, 'failed')]:6d}")
    for m in PIPELINES:
        for (good, v), names in verdicts[m].items():
            if names and (v != "ok" or not good):
                print(f"  {short[m]:24s} {'right' if good else 'wrong'} and {v}: {', '.join(names)}")
    print("captures without ground truth: the best-fitting answer is the reference; fitness at 2 cm per method:")
    for name, fits in FITS.items():
        print(f"  {name:24s} " + ", ".join(f"{short.get(m, m)} {f:.3f}" for m, f in fits.items()))
    print("loop consistency T_12 T_23 vs T_13 (capture k->k+1 maps k+1 into k):")
    for m in methods:
        try:
            T12, T23, T13 = (captures[(f"capture-{a}", m)] for a in ("1->2", "2->3", "1->3 (loop)"))
        except KeyError:
            continue
        rre, rte = rre_rte(T12 @ T23, T13)
        print(f"  {short[m]:24s} loop error {rre:.3f} deg, {100 * rte:.2f} cm")
    for e in ERRORS:
        print(f"error: {e}")
    for m in PIPELINES:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in stage_sum[m].items())
        print(f"where {short[m]}'s {total[m]:.2f} s go (sums over pairs; the two sides' stages overlap): {parts}")


if __name__ == "__main__":
    main()

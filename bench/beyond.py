#!/usr/bin/python3
"""Issue 19, section 4, in one command: the methods beyond the paper against
Open3D 0.16's own implementations of the same methods, on the same pairs and
from the same start, and reglab's coloured sequence pipeline against Open3D's
RGB-D odometry by odometry alone.

Parts (each also runs alone; their docstrings say what they do in detail):
  refiners   bench/beyond_refiners.py: icp_point_to_plane (with and without the
             robust kernels huber, tukey, cauchy, geman_mcclure), gicp,
             colored_icp (1 and 3 scales) against Open3D's registration_icp
             (with the same kernels), registration_generalized_icp and
             registration_colored_icp (1 scale and the tutorial's 3);
  aligners   bench/beyond_aligners.py: fgr, gnc_tls and ransac against
             registration_fgr_based_on_feature_matching and
             registration_ransac_based_on_feature_matching (mutual_filter False
             and True, both timed);
  sequences  bench/sequence_odometry.py: `reglab reconstruct` with
             pipelines/sequence/colour.yaml, --no-loop-closure, against
             compute_rgbd_odometry (hybrid term) on coloured simulated frag_115
             frames and PCL's consecutive captures.
The Open3D side of every comparison is, per pair, its fastest configuration
that recovers the pair (beyond_metrics.anchor); every printed error, ATE and
ratio comes from bench/beyond_metrics.py (tests/python/test_beyond_metrics.py).
The load average is printed at the start and the end: timed ratios on a
shared machine are only comparable within one run.

Usage: bench/beyond.py REGLAB [RUNS]   (from the repository root; RUNS: timed
runs per refiner, median; PARTS="refiners aligners sequences" narrows; WORK=DIR
keeps the generated data; VIEWS=N frames of the frag_115 sequence, default 36)
"""
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
REGLAB = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else sys.exit(__doc__)
RUNS = int(sys.argv[2]) if len(sys.argv) > 2 else 1
PARTS = os.environ.get("PARTS", "refiners aligners sequences").split()
sys.argv = [sys.argv[0], REGLAB, "1"]  # beyond_aligners (through partial_overlap) reads REGLAB from argv
import beyond_metrics as bm  # noqa: E402


def load():
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def row(name, theirs, c):
    a, b = c["ours"], c["theirs"]
    return (f"  {name:20s} {theirs:26s} {c['pairs']:5d} | {a['recovered']:>4d} {a['rre_deg']:7.3f} "
            f"{1000 * a['rte_m']:7.2f} {a['seconds']:8.2f} | {b['recovered']:>4d} {b['rre_deg']:7.3f} "
            f"{1000 * b['rte_m']:7.2f} {b['seconds']:8.2f} | {c['rre_ratio']:5.2f} {c['rte_ratio']:5.2f} "
            f"{c['time_ratio']:5.2f}")


def net_per_iteration():
    """gicp and point-to-plane seconds per iteration with the per-registration
    setup taken out (bench/icp_bench.cpp's net_* benchmarks, one thread, median of
    3), or None when reglab_bench_icp is not beside REGLAB."""
    bench = os.path.join(os.path.dirname(REGLAB), "reglab_bench_icp")
    if not os.path.exists(bench):
        return None
    import json
    import subprocess
    p = subprocess.run([bench, "--benchmark_filter=net_(point_to_plane|gicp)/1/", "--benchmark_repetitions=3",
                        "--benchmark_report_aggregates_only=true", "--benchmark_format=json"],
                       capture_output=True, text=True, check=True)
    med = {b["run_name"].split("/")[0]: b["net_per_iteration_ms"] / 1000 for b in json.loads(p.stdout)["benchmarks"]
           if b.get("aggregate_name") == "median"}
    return med.get("net_gicp"), med.get("net_point_to_plane")


def main():
    work = os.environ.get("WORK") or tempfile.mkdtemp(prefix="beyond_")
    os.makedirs(work, exist_ok=True)
    print(f"bench/beyond.py: load average at the start {load()} (1, 5, 15 min; {os.cpu_count()} cores)", flush=True)
    table, extra, seq = [], [], None
    if "refiners" in PARTS:
        import beyond_refiners as br
        comparisons, per_it = br.report(*br.run(REGLAB, RUNS, os.path.join(work, "refiners")))
        for m, configs in br.FAMILY.items():
            table.append(row(m, " / ".join(c.replace("o3d ", "") for c in configs), comparisons[m]))
        extra.append(f"gicp / point-to-plane refine time per iteration, setup included: "
                     f"{bm.ratio(per_it['gicp'], per_it['icp_point_to_plane']):.2f}x "
                     f"({1000 * per_it['gicp']:.2f} vs {1000 * per_it['icp_point_to_plane']:.2f} ms)")
        net = net_per_iteration()
        if net:
            extra.append(f"gicp / point-to-plane time per iteration, setup taken out (reglab_bench_icp net_*, PCL "
                         f"captures 1 -> 2 at 1 cm, 1 thread): {bm.ratio(*net):.2f}x ({1000 * net[0]:.2f} vs "
                         f"{1000 * net[1]:.2f} ms; goal <= 1.5x)")
        print(flush=True)
    if "aligners" in PARTS:
        import beyond_aligners as ba
        pairs, rows = ba.run(os.path.join(work, "aligners"))
        stats = ba.summary(rows, pairs, list(ba.OURS) + ba.O3D + ["o3d_ransac_anchor"])
        rec, names = ba.records(rows), [p[0] for p in pairs]
        table.append(row("fgr", "fgr", bm.compare(names, rec, "fgr", ["o3d_fgr"])))
        table.append(row("ransac", "ransac / ransac mutual", bm.compare(names, rec, "ransac", ["o3d_ransac", "o3d_ransac_mutual"])))
        g = stats["gnc_tls"]
        extra.append(f"gnc_tls (Open3D 0.16 has none): recovered {g['recovered']}/{g['pairs']}, median RRE "
                     f"{g['rre_deg']:.3f} deg, RTE {1000 * g['rte_m']:.2f} mm, {g['seconds']:.2f} s")
        f, r = stats["fgr"], stats["ransac"]
        extra.append(f"fgr vs our ransac: {bm.ratio(r['seconds'], f['seconds']):.1f}x faster, recovered "
                     f"{f['recovered']} vs {r['recovered']} (goal >= 5x at equal success)")
        print(flush=True)
    if "sequences" in PARTS:
        import sequence_odometry as so
        seq = so.run(REGLAB, os.path.join(work, "sequences"), int(os.environ.get("VIEWS", "36")))
        so.report(*seq)
        print(flush=True)
    print(f"=== issue 19.4: ours against Open3D 0.16's same method (load average now {load()}) ===")
    if table:
        print("pairs: where both ran; ok = recovered; RRE / RTE: medians over each side's recovered pairs; "
              "s: total seconds of the method alone; ratios ours / Open3D")
        print(f"  {'ours':20s} {'Open3D (anchor per pair)':26s} {'pairs':>5s} | {'ok':>4s} {'RRE deg':>7s} {'RTE mm':>7s} "
              f"{'s':>8s} | {'ok':>4s} {'RRE deg':>7s} {'RTE mm':>7s} {'s':>8s} | {'RRE':>5s} {'RTE':>5s} {'time':>5s}")
        for line in table:
            print(line)
    for line in extra:
        print("  " + line)
    if seq:
        rows, _ = seq
        print("sequences by odometry alone (no loop closure), ours / Open3D's RGB-D odometry (hybrid term):")
        for s in sorted({r["sequence"] for r in rows}):
            theirs = so.open3d_anchor(rows, s)
            print(f"  {s:8s} Open3D's anchor: {theirs['method']}")
            for r in rows:
                if r["sequence"] != s or r["method"].startswith("open3d"):
                    continue
                if r["ate_m"] is None:
                    print(f"  {s:8s} {r['method']:30s} did not run: {r['note']}")
                    continue
                print(f"  {s:8s} {r['method']:30s} ATE {1000 * r['ate_m']:7.2f} mm vs {1000 * theirs['ate_m']:7.2f} mm "
                      f"= {bm.ratio(r['ate_m'], theirs['ate_m']):5.2f}x; {r['s_per_view']:.3f} vs "
                      f"{theirs['s_per_view']:.3f} s per view = {bm.ratio(r['s_per_view'], theirs['s_per_view']):5.2f}x; "
                      f"failed views {r['failed']} vs {theirs['failed']}")


if __name__ == "__main__":
    main()

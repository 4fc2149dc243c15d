#!/usr/bin/python3
"""The cost of registering through Python against `reglab run` on the same pair.

    PYTHONPATH=build/python bench/python_overhead.py [RUNS] [PIPELINE] [SOURCE TARGET]

Alternates RUNS registrations each way (default 5; pipeline default.yaml;
capture0002 onto capture0001) and prints the medians of
  - the registration: `reglab run --json`'s timings_s.total (its own wall time,
    file I/O excluded) against the wall time of Pipeline.register() measured
    around the call in Python (argument conversion, GIL release, result included);
  - the whole command: `reglab run` as a process against a Python process that
    imports reglab, reads the two files, builds the pipeline and registers;
and the import time of the module. Results must be equal bit for bit (checked).
THREADS=N gives both the same thread budget (`--threads N`, threads=N): on a
machine shared with other work one thread keeps OpenMP's waits out of the numbers."""
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
CLI = os.environ.get("REGLAB_CLI", str(ROOT / "build" / "bin" / "reglab"))

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
pipeline = sys.argv[2] if len(sys.argv) > 2 else str(ROOT / "pipelines" / "default.yaml")
source, target = (sys.argv[3:5] if len(sys.argv) > 4 else
                  [str(ROOT / "data" / "pcl-pairwise" / f"capture000{i}.pcd") for i in (2, 1)])

threads = int(os.environ["THREADS"]) if os.environ.get("THREADS") else None
cli_threads = ["--threads", str(threads)] if threads else []
t0 = time.perf_counter()
import reglab  # noqa: E402
import_s = time.perf_counter() - t0
t0 = time.perf_counter()
p = reglab.Pipeline.from_yaml(pipeline)
first_pipeline_s = time.perf_counter() - t0  # scans and loads the plugins once
src, tgt = reglab.read_cloud(source), reglab.read_cloud(target)

ONE = ("import sys, reglab; p = reglab.Pipeline.from_yaml(sys.argv[1]); "
       "p.register(reglab.read_cloud(sys.argv[2]), reglab.read_cloud(sys.argv[3]), threads=int(sys.argv[4]) or None)")
cli_total, py_total, cli_process, py_process = [], [], [], []
for _ in range(runs):
    t0 = time.perf_counter()
    out = subprocess.run([CLI, *cli_threads, "run", pipeline, "--source", source, "--target", target, "--json"],
                         capture_output=True, text=True)
    cli_process.append(time.perf_counter() - t0)
    cli = json.loads(out.stdout)
    cli_total.append(cli["timings_s"]["total"])
    t0 = time.perf_counter()
    r = p.register(src, tgt, threads=threads)
    py_total.append(time.perf_counter() - t0)
    assert r.as_dict()["T_target_source"] == cli["T_target_source"] and r.fitness == cli["fitness"]
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", ONE, pipeline, source, target, str(threads or 0)], check=True,
                   env={**os.environ, "PYTHONPATH": str(pathlib.Path(reglab.__file__).parents[1])})
    py_process.append(time.perf_counter() - t0)

med = statistics.median
print(f"pair: {pathlib.Path(source).name} -> {pathlib.Path(target).name}, pipeline {pathlib.Path(pipeline).name}, "
      f"{runs} runs each, threads {threads or 'all'}, results identical")
print(f"import reglab: {import_s * 1000:.0f} ms; first pipeline (plugin scan): {first_pipeline_s * 1000:.0f} ms")
print(f"registration: reglab run {med(cli_total):.3f} s, Python register() {med(py_total):.3f} s "
      f"-> {100 * (med(py_total) / med(cli_total) - 1):+.1f} %")
print(f"whole process: reglab run {med(cli_process):.3f} s, python3 -c {med(py_process):.3f} s "
      f"-> {100 * (med(py_process) / med(cli_process) - 1):+.1f} %")
# the load of a shared machine drifts over minutes: each Python run against the CLI run just before it
paired = [py / cli - 1 for py, cli in zip(py_total, cli_total)]
print(f"registration, paired run by run: median {100 * med(paired):+.1f} % "
      f"(each: {', '.join(f'{100 * v:+.1f}' for v in paired)} %)")
print("all runs (s): cli", [round(v, 3) for v in cli_total], "python", [round(v, 3) for v in py_total])

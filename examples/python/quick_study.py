#!/usr/bin/python3
"""Runs pipelines/studies/paper-quick.yaml (68 cells, a few minutes on 2 cores)
and plots the repeatability of each detector against the distance threshold
from load_results(), the paper's Fig. 2 in miniature, with matplotlib.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/quick_study.py [OUT_DIR]

Ctrl-C stops the study and keeps the finished cells; run again to resume.
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")  # files, no display needed
import matplotlib.pyplot as plt

import reglab

ROOT = pathlib.Path(__file__).resolve().parents[2]


def progress(p):
    if p["last"] and (p["done"] % 10 == 0 or p["done"] == p["total"]):
        print(f"  {p['done']}/{p['total']} cells, {p['failed']} failed, ETA {p['eta_s']:.0f} s", flush=True)


def main():
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/quick-python")
    resume = (out / "results.sqlite").exists()
    summary = reglab.study(ROOT / "pipelines" / "studies" / "paper-quick.yaml", out, jobs=2, resume=resume,
                           progress=progress)
    print(f"study {summary['study']}: {summary['ok']} ok, {summary['failed']} failed, "
          f"{summary['skipped']} resumed, {summary['wall_s']:.1f} s")
    rows = reglab.load_results(out)  # a pandas DataFrame
    rep = rows[(rows["metric"] == "repeatability") & rows["x"].notna()]
    transforms = list(dict.fromkeys(rep["transform"]))  # in the study's order
    fig, axes = plt.subplots(1, len(transforms), figsize=(4 * len(transforms), 3.5), sharey=True, squeeze=False)
    for ax, transform in zip(axes[0], transforms):
        for detector, curve in rep[rep["transform"] == transform].groupby("detector"):
            mean = curve.groupby("x")["value"].mean()  # over the data pairs
            ax.plot(mean.index * 100, mean.values, label=detector)
        ax.set_title(transform)
        ax.set_xlabel("distance threshold (cm)")
    axes[0][0].set_ylabel("repeatability")
    axes[0][0].legend()
    fig.tight_layout()
    fig.savefig(out / "repeatability_python.png", dpi=120)
    at1 = rep[(rep["x"] - 0.01).abs() < 1e-9].pivot_table(index="detector", columns="transform", values="value",
                                                          sort=False)
    print("repeatability at 1 cm (mean over the data pairs):")
    print(at1[transforms].round(3).to_string())
    print(f"wrote {out / 'repeatability_python.png'}")


if __name__ == "__main__":
    main()

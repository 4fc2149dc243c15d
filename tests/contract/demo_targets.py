#!/usr/bin/env python3
"""scripts/demo builds only what it runs: the CLI, the kinect2 source and the
plugins its pipelines name. It reads those names off the pipeline files itself
(before anything is built); this check holds that list against reglab's own
parser (`reglab validate` lists every stage, coarse filters included) and
against the plugin targets that exist.

usage: demo_targets.py REGLAB PLUGIN_DIR   exit 0 when the lists agree, 1 naming what differs."""
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main(reglab, plugin_dir):
    demo = subprocess.run([str(ROOT / "scripts/demo"), "--targets"], capture_output=True, text=True, check=True)
    targets = demo.stdout.split()
    script = (ROOT / "scripts/demo").read_text()
    pipelines = ["pipelines/default.yaml", "pipelines/paper-best.yaml"]
    for p in pipelines:
        if p not in script:
            print(f"demo_targets: scripts/demo no longer runs {p}; update this check", file=sys.stderr)
            return 2
    needed = {"reglab_cli", "reglab_source_kinect2"}
    for p in pipelines:
        out = subprocess.run([reglab, "validate", str(ROOT / p)], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines()[1:]:
            kind, _, name = line.strip().rpartition(": ")
            needed.add(f"reglab_{kind.split()[-1]}_{name}")
    problems = [f"{t}: run by the demo (reglab validate), not built by scripts/demo" for t in sorted(needed - set(targets))]
    problems += [f"{t}: built by scripts/demo, not run by it" for t in sorted(set(targets) - needed)]
    libs = {f.name for f in pathlib.Path(plugin_dir).glob("libreglab_*.so")}
    problems += [f"{t}: no such plugin library in {plugin_dir}" for t in targets
                 if t != "reglab_cli" and f"lib{t}.so" not in libs]
    for p in problems:
        print("demo_targets: " + p)
    if not problems:
        print(f"demo_targets: scripts/demo builds {len(targets)} targets, each one it runs: " + " ".join(targets))
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))

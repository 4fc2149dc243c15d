#!/usr/bin/env python3
"""Generates reglab's bad-input catalogue (issue 10) into a folder.

Every case is one `reglab` command on inputs this script writes: broken clouds,
YAML, transforms, data blocks, plugin requests and output folders. Each case
records the expected exit code (2 = bad input, unless a case documents another
outcome), the text that must name the culprit (a file, an argument) and extra
text the message must contain. `run.py` executes them; nothing here is
hand-edited data: re-running the script recreates the same cases.

usage: generate.py OUT_DIR   (writes OUT_DIR/cases.json and the inputs)
"""
import json
import os
import shutil
import struct
import sys


class Catalogue:
    def __init__(self, root):
        self.root = os.path.abspath(root)
        self.cases = []

    def path(self, *parts):
        p = os.path.join(self.root, *parts)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def write(self, rel, data):
        p = self.path(rel)
        with open(p, "wb") as f:
            f.write(data if isinstance(data, bytes) else data.encode())
        return p

    def add(self, area, name, args, names, contains=(), exit_code=2, check=None, warnings=0):
        """names: text the one error message must contain (the culprit);
        contains: further text; check: an extra assertion run.py knows;
        warnings: `[warning]` lines the case documents besides the error."""
        self.cases.append({"area": area, "name": name, "args": args, "names": names,
                           "contains": list(contains), "exit": exit_code, "check": check, "warnings": warnings})


def pcd(fields="x y z", size="4 4 4", typ="F F F", count="1 1 1", width=None, points=None, data="ascii",
        rows=None, height=1, extra_header=""):
    rows = rows if rows is not None else []
    width = len(rows) if width is None else width
    points = width * height if points is None else points
    head = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {typ}\nCOUNT {count}\n"
            f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\n{extra_header}DATA {data}\n")
    return head.encode() + b"".join(r if isinstance(r, bytes) else (r + "\n").encode() for r in rows)


def corner_points():
    """Three orthogonal 2 cm-spaced faces of a 20 cm corner: full-rank geometry."""
    pts = []
    for i in range(11):
        for j in range(11):
            a, b = 0.02 * i, 0.02 * j
            pts += [(a, b, 0.0), (a, 0.0, b + 0.01), (0.0, a + 0.01, b + 0.01)]
    return pts


def ply(fmt, n, props, body=b"", extra=""):
    head = f"ply\nformat {fmt} 1.0\nelement vertex {n}\n" + "".join(f"property {t} {p}\n" for t, p in props)
    return (head + extra + "end_header\n").encode() + body


def generate(root):
    if os.path.exists(root):
        shutil.rmtree(root)
    c = Catalogue(root)
    pts = corner_points()
    good = c.write("good/corner.pcd", pcd(rows=[f"{x} {y} {z}" for x, y, z in pts]))
    pipeline = c.write("good/refine.yaml", "reglab: 1\nname: refine\nrefiner:\n"
                       "  icp_point_to_point: {max_correspondence_distance: 2cm, max_iterations: 20}\n")
    coarse = c.write("good/coarse.yaml", "reglab: 1\nname: coarse\npreprocess:\n  - normals: {radius: 5cm}\n"
                     "detector: {iss3d: {}}\ndescriptor: {fpfh: {}}\naligner: {ransac: {}}\n")
    identity = c.write("good/identity.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")

    # ---- clouds: `run --source BAD --target GOOD` ---------------------------------
    def cloud(name, filename, data, contains=(), names=None):
        p = c.write(f"clouds/{filename}", data) if data is not None else os.path.join(c.root, "clouds", filename)
        c.add("clouds", name, ["run", pipeline, "--source", p, "--target", good], names or p, contains)

    xyz = [f"{x} {y} {z}" for x, y, z in pts[:10]]
    cloud("missing file", "missing.pcd", None, ["no such file"])
    os.makedirs(c.path("clouds/folder.pcd", "x"), exist_ok=True)
    cloud("directory", "folder.pcd", None, ["is a directory"])
    cloud("unknown extension", "points.xyz", "1 2 3\n", ["unknown cloud format"])
    cloud("empty file", "empty.pcd", b"", ["empty"])
    cloud("binary garbage header", "garbage.pcd", bytes(range(256)) * 4, ["not a PCD file"])
    cloud("no DATA line", "nodata.pcd", pcd(rows=xyz).replace(b"DATA ascii\n", b""),
          ["not a PCD file (unexpected header line '0.0 0.0 0.0')"])
    cloud("header only, no DATA", "headeronly.pcd", pcd(rows=[]).replace(b"DATA ascii\n", b""), ["no DATA"])
    cloud("FIELDS and SIZE disagree", "sizes.pcd", pcd(size="4 4", rows=xyz), ["disagree"])
    cloud("POINTS is not WIDTH x HEIGHT", "points.pcd", pcd(points=99, rows=xyz), ["WIDTH x HEIGHT"])
    cloud("zero points", "zero.pcd", pcd(rows=[]), ["no points"])
    # PCL ends its header at a line of only white space and then crashed (fuzzing finding)
    cloud("white-space line in the header", "crline.pcd", pcd(rows=xyz).replace(b"VERSION", b"\r\nVERSION", 1),
          ["only white space"])
    cloud("unknown DATA type", "datatype.pcd", pcd(data="zip", rows=xyz), ["unknown PCD DATA type"])
    cloud("TYPE F SIZE 2", "half.pcd", pcd(size="2 2 2", rows=xyz), ["TYPE F SIZE 2"])
    cloud("unknown TYPE letter", "typex.pcd", pcd(typ="F F X", rows=xyz), ["TYPE X"])
    cloud("no z field", "noz.pcd", pcd(fields="x y", size="4 4", typ="F F", count="1 1",
                                       rows=[r.rsplit(" ", 1)[0] for r in xyz]), ["no 'z' field"])
    cloud("x with COUNT 3", "count.pcd", pcd(count="3 1 1", rows=[r + " 0 0" for r in xyz]), ["COUNT 3"])
    cloud("SIZE not a number", "sizeword.pcd", pcd(size="4 four 4", rows=xyz), ["bad SIZE"])
    cloud("binary truncated", "truncated.pcd",
          pcd(data="binary", width=100, rows=[struct.pack("<3f", *p) for p in pts[:10]]), ["truncated"])
    cloud("compressed size 0xFFFFFFF0", "compressed_huge.pcd",
          pcd(data="binary_compressed", width=10, rows=[struct.pack("<II", 16, 0xFFFFFFF0) + bytes(16)]),
          ["4,294,967,280 bytes uncompressed"])
    cloud("compressed ratio impossible", "compressed_ratio.pcd",
          pcd(data="binary_compressed", width=100000000, rows=[struct.pack("<II", 16, 1200000000) + bytes(16)]),
          ["cannot hold"])
    cloud("compressed data truncated", "compressed_short.pcd",
          pcd(data="binary_compressed", width=10, rows=[struct.pack("<II", 1000, 120) + bytes(16)]),
          ["truncated"])
    cloud("over the point limit", "billions.pcd", pcd(width=3000000000, rows=xyz), ["REGLAB_MAX_POINTS"])
    cloud("ASCII words", "words.pcd", pcd(rows=xyz[:2] + ["foo bar baz"]), ["'foo' is not a number"])
    cloud("ASCII two columns", "twocols.pcd", pcd(rows=["1 2", "3 4"]), ["row has 2 values"])
    cloud("ASCII more rows than POINTS", "extra_rows.pcd", pcd(width=3, rows=xyz), ["more rows than"])
    cloud("ASCII fewer rows than POINTS", "few_rows.pcd", pcd(width=20, rows=xyz), ["has 10 rows"])
    cloud("ASCII all NaN", "nan.pcd", pcd(rows=["nan nan nan"] * 4), ["no finite point"])
    cloud("PLY not a PLY", "text.ply", "hello\n", ["does not start with 'ply'"])
    cloud("PLY no end_header", "noend.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
          ["no end_header"])
    cloud("PLY zero vertices", "novertex.ply", ply("ascii", 0, [("float", a) for a in "xyz"]), ["no vertices"])
    cloud("PLY property type half", "halfprop.ply", ply("ascii", 1, [("half", a) for a in "xyz"], b"1 2 3\n"),
          ["unknown PLY property type 'half'"])
    cloud("PLY no z", "noz.ply", ply("ascii", 1, [("float", "x"), ("float", "y")], b"1 2\n"), ["no 'z'"])
    cloud("PLY binary truncated", "short.ply",
          ply("binary_little_endian", 100, [("float", a) for a in "xyz"], struct.pack("<3f", 1, 2, 3)), ["truncated"])
    cloud("PLY 4e9 vertices", "huge.ply", ply("binary_little_endian", 4000000000, [("float", a) for a in "xyz"]),
          ["REGLAB_MAX_POINTS"])
    cloud("PLY unknown format", "format.ply", ply("binary_middle_endian", 1, [("float", a) for a in "xyz"]),
          ["unknown PLY format"])
    cloud("PLY coordinate is a list", "listx.ply",
          ply("ascii", 1, [("list uchar float", "x"), ("float", "y"), ("float", "z")], b"1 5 2 3\n"), ["is a list"])
    bad_target = c.write("clouds/target_words.pcd", pcd(rows=["1 2 3", "x y z"]))
    c.add("clouds", "bad target cloud", ["run", pipeline, "--source", good, "--target", bad_target], bad_target,
          ["'x' is not a number"])

    # ---- YAML: `validate BAD` ------------------------------------------------------
    def yaml(name, filename, text, contains=(), names=None):
        p = c.write(f"yaml/{filename}", text) if text is not None else os.path.join(c.root, "yaml", filename)
        c.add("yaml", name, ["validate", p], names or p, contains)

    yaml("missing file", "missing.yaml", None, ["no such file"])
    os.makedirs(c.path("yaml/folder.yaml", "x"), exist_ok=True)
    yaml("directory", "folder.yaml", None, ["is a directory"])
    yaml("syntax error", "syntax.yaml", "reglab: 1\nrefiner: {icp_point_to_point: {max_iterations: 3}\n",
         ["YAML syntax error"])
    yaml("a list, not a map", "list.yaml", "- reglab\n- 1\n", ["must be a YAML map"])
    yaml("empty file", "empty.yaml", "", ["must be a YAML map"])
    yaml("unknown top-level key", "key.yaml", "reglab: 1\nrefiners: {icp_point_to_point: {}}\n",
         ["unknown pipeline key 'refiners'", "did you mean 'refiner'"])
    yaml("unsupported version", "version.yaml", "reglab: 7\nrefiner: {icp_point_to_point: {}}\n",
         ["unsupported pipeline format version '7'"])
    yaml("unknown plugin", "plugin.yaml", "reglab: 1\nrefiner: {icp_point_to_pint: {}}\n", ["icp_point_to_pint"])
    yaml("plugin of the wrong kind", "kind.yaml", "reglab: 1\nrefiner: {ransac: {}}\n", ["ransac"])
    yaml("unknown parameter", "param.yaml", "reglab: 1\nrefiner: {icp_point_to_point: {max_iteration: 3}}\n",
         ["unknown parameter 'max_iteration'"])
    yaml("integer is a word", "word.yaml", "reglab: 1\nrefiner: {icp_point_to_point: {max_iterations: ten}}\n",
         ["got 'ten'"])
    yaml("integer out of range", "range.yaml",
         "reglab: 1\nrefiner: {icp_point_to_point: {max_iterations: 99999999999999999999}}\n",
         ["99999999999999999999"])
    yaml("unknown length unit", "unit.yaml",
         "reglab: 1\nrefiner: {icp_point_to_point: {max_correspondence_distance: 3furlongs}}\n",
         ["unknown length unit 'furlongs'"])
    yaml("1e9res", "res.yaml",
         "reglab: 1\nrefiner: {icp_point_to_point: {max_correspondence_distance: 1e9res}}\n",
         ["for any cloud resolution"])
    yaml("negative res", "negres.yaml",
         "reglab: 1\nrefiner: {icp_point_to_point: {max_correspondence_distance: -2res}}\n", ["must be positive"])
    yaml("duplicate key", "duplicate.yaml",
         "reglab: 1\nrefiner:\n  icp_point_to_point:\n    max_iterations: 10\n    max_iterations: 20\n",
         ["duplicate key 'max_iterations'", ":5:5"])
    yaml("parameters as a list", "paramlist.yaml", "reglab: 1\nrefiner: {icp_point_to_point: [1, 2]}\n",
         ["must be a map"])
    yaml("preprocess not a list", "preprocess.yaml", "reglab: 1\npreprocess: {voxel_grid: {}}\n"
         "refiner: {icp_point_to_point: {}}\n", ["must be a list"])
    yaml("5 MB file", "huge.yaml", "reglab: 1\n" + "# padding\n" * 520000, ["REGLAB_MAX_YAML_BYTES"])
    yaml("plugin_paths without permission", "paths.yaml", "reglab: 1\nplugin_paths: [lib]\n"
         "refiner: {icp_point_to_point: {}}\n", ["--allow-pipeline-plugin-paths"])

    # ---- transforms: `run --truth BAD` / `--init BAD` ------------------------------
    def transform(name, filename, text, contains=(), flag="--truth"):
        p = c.write(f"transforms/{filename}", text) if text is not None else os.path.join(c.root, "transforms",
                                                                                          filename)
        c.add("transforms", name, ["run", pipeline, "--source", good, "--target", good, flag, p], p, contains)

    transform("missing file", "missing.txt", None, ["no such file"])
    os.makedirs(c.path("transforms/folder.txt", "x"), exist_ok=True)
    transform("directory", "folder.txt", None, ["is a directory"])
    transform("15 numbers", "fifteen.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0\n", ["found 15"])
    transform("17 numbers", "seventeen.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1 5\n", ["found 17"])
    transform("a word", "word.txt", "1 0 0 0\n0 one 0 0\n0 0 1 0\n0 0 0 1\n", ["'one' is not a number", ":2"])
    transform("scaled, not rigid", "scaled.txt", "2 0 0 0\n0 2 0 0\n0 0 2 0\n0 0 0 1\n", ["not a rigid transform"])
    transform("last row wrong", "lastrow.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", ["not a rigid transform"])
    transform("nan", "nan.txt", "1 0 0 nan\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", ["'nan' is not a number"])
    transform("reflection", "mirror.txt", "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", ["not a rigid transform"],
              flag="--init")
    c.add("transforms", "--init with a coarse pipeline",
          ["run", coarse, "--source", good, "--target", good, "--init", identity], identity,
          ["--init is ignored by this pipeline", "ransac"])

    # ---- data blocks: `run --data BAD` ---------------------------------------------
    def data(name, filename, text, contains=(), extra=()):
        p = c.write(f"data/{filename}", text) if text is not None else os.path.join(c.root, "data", filename)
        c.add("data", name, ["run", pipeline, "--data", p] + list(extra), p, contains)

    sim = "source: {kinect2: {mode: simulate, views: 3}}"
    data("missing file", "missing.yaml", None, ["no such file"])
    data("no data block", "nodata.yaml", "reglab: 1\nname: x\n", ["no `data:` block"])
    data("data is a list", "list.yaml", "reglab: 1\ndata: [1, 2]\n", ["must be a map"])
    data("unknown data key", "key.yaml", f"reglab: 1\ndata:\n  {sim}\n  frame: {{source: 1, target: 0}}\n",
         ["unknown data key 'frame'"])
    data("unknown source plugin", "plugin.yaml", "reglab: 1\ndata:\n  source: {kinect3: {}}\n", ["kinect3"])
    data("unknown source parameter", "param.yaml", "reglab: 1\ndata:\n  source: {kinect2: {mode: simulate, "
         "veiws: 3}}\n", ["unknown parameter 'veiws'"])
    data("same frames", "same.yaml", f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: 1, target: 1}}\n",
         ["are the same"])
    data("negative frame", "negative.yaml", f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: -1, target: 0}}\n",
         ["not '-1'"])
    data("frame index out of range", "overflow.yaml",
         f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: 99999999999999999999, target: 0}}\n",
         ["99999999999999999999"])
    data("frame 99999", "far.yaml", f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: 99999, target: 0}}\n",
         ["over the limit", "REGLAB_MAX_FRAME_INDEX"])
    data("frame beyond the source", "beyond.yaml", f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: 5, target: 0}}\n",
         ["frame 5 does not exist"])
    data("duplicate key", "duplicate.yaml", f"reglab: 1\ndata:\n  {sim}\n  {sim}\n", ["duplicate key 'source'"])
    both = c.write("data/ok.yaml", f"reglab: 1\ndata:\n  {sim}\n  frames: {{source: 1, target: 0}}\n")
    c.add("data", "--data and --source", ["run", pipeline, "--data", both, "--source", good], "--data",
          ["alternatives"])

    # ---- plugins -------------------------------------------------------------------
    c.add("plugins", "unknown plugin name", ["plugins", "ransack"], "ransack", ["did you mean 'ransac'"])
    c.add("plugins", "unknown kind", ["plugins", "--kind", "matcher"], "matcher", ["unknown plugin kind"])
    empty_dir = c.path("plugins/empty/.keep")
    c.add("plugins", "--plugin-path does not swallow the name",
          ["plugins", "--plugin-path", os.path.dirname(empty_dir), "ransack"], "ransack", ["no plugin named"])
    not_plugin = c.write("plugins/fake/libreglab_fake.so", b"\x7fELF not really")
    c.add("plugins", "a pipeline naming a plugin found nowhere",
          ["--plugin-path", os.path.dirname(not_plugin), "validate",
           c.write("plugins/fake.yaml", "reglab: 1\nrefiner: {fake: {}}\n")], "fake.yaml",
          ["'fake'", "libreglab_fake.so skipped: cannot be loaded"], warnings=1)
    c.add("plugins", "detector given an aligner", ["validate", c.write(
        "plugins/wrongkind.yaml", "reglab: 1\ndetector: {ransac: {}}\ndescriptor: {fpfh: {}}\naligner: {ransac: {}}\n")],
        "wrongkind.yaml", ["ransac"])
    c.add("plugins", "coarse pipeline missing its aligner", ["validate", c.write(
        "plugins/noaligner.yaml", "reglab: 1\ndetector: {iss3d: {}}\ndescriptor: {fpfh: {}}\n")],
        "noaligner.yaml", ["aligner"])

    # ---- outputs: `run -o BAD` -----------------------------------------------------
    def output(name, out, contains=(), names=None, setup=None):
        c.add("outputs", name, ["run", pipeline, "--source", good, "--target", good, "-o", out], names or out,
              contains)

    out_file = c.write("outputs/a_file", "not a folder\n")
    output("-o is a file", out_file, ["not a directory"])
    output("-o inside a file", os.path.join(out_file, "sub"), ["cannot create the output folder"])
    output("-o not writable", "/proc/reglab-cannot-write-here", ["cannot create the output folder"])
    d = c.path("outputs/dir_result/result.json/x")
    output("result.json is a directory", os.path.dirname(os.path.dirname(d)), ["is a directory"],
           names=os.path.dirname(d))
    d = c.path("outputs/link_aligned/.keep")
    os.symlink(good, os.path.join(os.path.dirname(d), "aligned_source.ply"))
    output("aligned_source.ply is a symlink", os.path.dirname(d), ["symbolic link"],
           names=os.path.join(os.path.dirname(d), "aligned_source.ply"))
    d = c.path("outputs/link_merged/.keep")
    os.symlink("/nonexistent/target", os.path.join(os.path.dirname(d), "merged.ply"))
    output("merged.ply is a dangling symlink", os.path.dirname(d), ["symbolic link"],
           names=os.path.join(os.path.dirname(d), "merged.ply"))
    d = c.path("outputs/fifo/.keep")
    os.mkfifo(os.path.join(os.path.dirname(d), "result.json"))
    output("result.json is a FIFO", os.path.dirname(d), ["not a regular file"],
           names=os.path.join(os.path.dirname(d), "result.json"))
    # documented outcome: a non-UTF-8 pipeline name still gives valid JSON (U+FFFD), exit 0
    latin1 = c.write("outputs/latin1.yaml", b"reglab: 1\nname: caf\xe9\nrefiner:\n"
                     b"  icp_point_to_point: {max_correspondence_distance: 2cm, max_iterations: 20}\n")
    out = c.path("outputs/latin1_out/.keep")
    c.add("outputs", "non-UTF-8 pipeline name", ["run", latin1, "--source", good, "--target", good, "-o",
                                                 os.path.dirname(out), "--json"], None, [], exit_code=0,
          check={"json_file": os.path.join(os.path.dirname(out), "result.json"), "pipeline": "caf\ufffd"})
    c.add("outputs", "simulate over the free space",
          ["simulate", "--views", "100000", "-o", os.path.dirname(c.path("outputs/sim/.keep"))],
          os.path.dirname(c.path("outputs/sim/.keep")), ["100000 frames need about", "GB free"])
    c.add("outputs", "simulate -o is a file", ["simulate", "--views", "2", "-o", out_file], out_file,
          ["not a directory"])

    # ---- command line --------------------------------------------------------------
    c.add("arguments", "unknown option", ["run", pipeline, "--sorce", good], "--sorce", ["fix:"])
    # the pipeline is optional (the built-in default); the clouds are not
    c.add("arguments", "missing clouds", ["run"], "--source", ["--data DATA.yaml"])
    c.add("arguments", "views is a word", ["simulate", "--views", "many", "-o", root], "many", [])
    c.add("arguments", "views out of range", ["simulate", "--views", "99999999999", "-o", root], "99999999999", [])
    c.add("arguments", "unknown command", ["regster"], "regster", ["the commands are"])
    c.add("arguments", "unknown command after a global option", ["-v", "simulat"], "simulat",
          ["did you mean 'simulate'"])

    with open(os.path.join(root, "cases.json"), "w") as f:
        json.dump(c.cases, f, indent=1)
    return c.cases


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    cases = generate(sys.argv[1])
    areas = {}
    for case in cases:
        areas[case["area"]] = areas.get(case["area"], 0) + 1
    print(f"{len(cases)} cases: " + ", ".join(f"{a} {n}" for a, n in areas.items()))

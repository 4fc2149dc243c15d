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
import stat
import struct
import subprocess
import sys
import zlib


REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))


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

    def add(self, area, name, args, names, contains=(), exit_code=2, check=None, warnings=0, lacks=(),
            cpu_s=5.0, rss_mb=300, finding=None):
        """names: text the one error message must contain (the culprit);
        contains: further text; lacks: text stderr must not hold; check: an
        extra assertion run.py knows; warnings: `[warning]` lines the case
        documents besides the error. cpu_s, rss_mb: bounds on the command's
        CPU time (user + system, so a loaded machine does not fail it) and peak
        memory; the defaults catch the regressions of issue 16 (21-45 s of CPU
        for an alias bomb, 8.5 GB for a PNG header, 378 MB and 5.5 s for a
        3-point cloud) with room for a slow machine: these cases measure well
        under 1 s and 150 MB. finding: the issue finding a case covers."""
        self.cases.append({"area": area, "name": name, "args": args, "names": names,
                           "contains": list(contains), "lacks": list(lacks), "exit": exit_code, "check": check,
                           "warnings": warnings, "cpu_s": cpu_s, "rss_mb": rss_mb, "finding": finding})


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


# ---- issue 16: generated classes ---------------------------------------------------------------

TWO_64 = str(2 ** 64)


def png_bytes(width, height, bit_depth, colour_type, rows=None):
    """A PNG with this IHDR; `rows` (raw scanlines, filter byte included) or a few zero bytes."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    idat = zlib.compress(rows if rows is not None else bytes(64))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def depth_png(width, height):
    """A valid 16-bit grey depth image, every pixel 1.5 m (1500 mm)."""
    row = b"\x00" + struct.pack(">H", 1500) * width
    return png_bytes(width, height, 16, 0, row * height)


def jpeg_bytes(width, height):
    """A baseline grey JPEG header declaring width x height, then one block of data:
    libjpeg reads the header (the size) before any pixel."""
    def seg(marker, data):
        return b"\xff" + bytes([marker]) + struct.pack(">H", len(data) + 2) + data
    dqt = seg(0xDB, b"\x00" + bytes([1] * 64))
    sof = seg(0xC0, struct.pack(">BHHB", 8, height, width, 1) + b"\x01\x11\x00")
    one_code = bytes([1] + [0] * 15) + b"\x00"  # one 1-bit code: DC category 0 / AC end of block
    dht = seg(0xC4, b"\x00" + one_code) + seg(0xC4, b"\x10" + one_code)
    sos = seg(0xDA, b"\x01\x01\x00\x00\x3f\x00")
    return b"\xff\xd8" + dqt + sof + dht + sos + b"\x3f" + b"\xff\xd9"


def redwood_folder(c, rel, depth, colour=None, colour_ext=".png"):
    """A Redwood replay folder of two frames (depth/ and optionally color/) and the
    data block that reads it."""
    d = os.path.dirname(c.path(f"{rel}/depth/.keep"))
    for i, data in enumerate(depth):
        c.write(f"{rel}/depth/{i:06d}.png", data)
    for i, data in enumerate(colour or []):
        c.write(f"{rel}/color/{i:06d}{colour_ext}", data)
    return c.write(f"{rel}/data.yaml", f"reglab: 1\ndata:\n  source: {{kinect2: {{mode: replay, path: {os.path.dirname(d)}, "
                   "format: redwood}}\n  frames: {source: 1, target: 0}\n")


def header_cases(c, pipeline, good):
    """Sizes declared in the headers of every format reglab reads: PCD, PLY, depth
    and colour PNG, JPEG. Each is refused from the header, before allocating."""
    def cloud(name, filename, data, contains):
        p = c.write(f"headers/{filename}", data)
        c.add("headers", name, ["run", pipeline, "--source", p, "--target", good], p, contains)

    for width, height in [(2 ** 32, 1), (1, 2 ** 32), (2 ** 31, 2 ** 31), (10 ** 6, 10 ** 6)]:
        cloud(f"PCD WIDTH {width} HEIGHT {height}", f"w{width}_h{height}.pcd",
              pcd(width=width, height=height, data="binary", rows=[]), ["REGLAB_MAX_POINTS"])
    for points in [TWO_64, "-1", "99999999999999999999"]:
        cloud(f"PCD POINTS {points}", f"points_{points.replace('-', 'minus')}.pcd",
              pcd(width=1, points=points, data="binary", rows=[]), ["POINTS"])
    for n in [2 ** 31, 2 ** 32, 2 ** 63 - 1, TWO_64, "-1"]:
        cloud(f"PLY vertex count {n}", f"vertex_{str(n).replace('-', 'minus')}.ply",
              ply("binary_little_endian", n, [("float", a) for a in "xyz"]), ["vertex"])
        cloud(f"PLY face count {n}", f"face_{str(n).replace('-', 'minus')}.ply",
              ply("binary_little_endian", 1, [("float", a) for a in "xyz"], struct.pack("<3f", 1, 2, 3),
                  extra=f"element face {n}\nproperty list uchar int vertex_indices\n"), ["face"])
    good_depth = depth_png(512, 424)
    # libpng itself refuses a side over 1,000,000 pixels ("Invalid IHDR data"); under that, our pixel limit
    def expected(w, h):
        return ["Invalid IHDR data"] if max(w, h) > 10 ** 6 else ["header declares", "REGLAB_MAX_IMAGE_PIXELS"]

    for w, h in [(65535, 65535), (10 ** 6, 10 ** 6), (10 ** 6, 51), (2 ** 31 - 1, 1), (1, 2 ** 31 - 1), (7072, 7072)]:
        data = redwood_folder(c, f"headers/depth_{w}x{h}", [png_bytes(w, h, 16, 0), good_depth])
        c.add("headers", f"depth PNG declaring {w} x {h}", ["run", pipeline, "--data", data],
              os.path.join(c.root, f"headers/depth_{w}x{h}/depth/000000.png"), expected(w, h),
              lacks=["libpng error"], finding="PNG 65535^2")
    for w, h in [(65535, 65535), (2 ** 31 - 1, 1)]:
        data = redwood_folder(c, f"headers/colour_{w}x{h}", [good_depth, good_depth],
                              [png_bytes(w, h, 8, 2), png_bytes(w, h, 8, 2)])
        c.add("headers", f"colour PNG declaring {w} x {h}", ["run", pipeline, "--data", data],
              os.path.join(c.root, f"headers/colour_{w}x{h}/color/00000"), expected(w, h), lacks=["libpng error"])
    data = redwood_folder(c, "headers/jpeg_65500", [good_depth, good_depth],
                          [jpeg_bytes(65500, 65500), jpeg_bytes(65500, 65500)], ".jpg")
    c.add("headers", "JPEG declaring 65500 x 65500", ["run", pipeline, "--data", data],
          os.path.join(c.root, "headers/jpeg_65500/color/00000"), ["header declares"])
    data = redwood_folder(c, "headers/depth_truncated", [png_bytes(512, 424, 16, 0), good_depth])
    c.add("headers", "depth PNG with too little data", ["run", pipeline, "--data", data],
          os.path.join(c.root, "headers/depth_truncated/depth/000000.png"), ["corrupt or truncated"],
          lacks=["libpng error"])


def alias_bomb(levels, width, leaf="x"):
    """YAML of `levels` anchors, each a list of `width` aliases of the one before:
    width^levels values once expanded, a few hundred bytes written."""
    lines = [f"a0: &a0 [{leaf}]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return lines


def alias_cases(c, pipeline, good):
    """Alias depth (levels of 10) and width (aliases of one big anchor) in each
    kind of YAML file: pipeline and study (validate), data (run --data). Under
    the limit the document is read and refused for its unknown key; over it,
    for the expansion, and never after seconds of walking it."""
    def kinds(name, body, contains):
        def indented(n):
            return "".join(" " * n + line + "\n" for line in body)
        p = c.write(f"aliases/{name}_pipeline.yaml", "reglab: 1\nrefiner: {icp_point_to_point: {}}\nbomb:\n" +
                    indented(2))
        c.add("aliases", f"{name} in a pipeline", ["validate", p], p, contains, finding="alias bomb")
        p = c.write(f"aliases/{name}_data.yaml", "reglab: 1\ndata:\n  source: {kinect2: {mode: simulate, views: 3}}\n"
                    "  bomb:\n" + indented(4))
        c.add("aliases", f"{name} in a data block", ["run", pipeline, "--data", p], p, contains, finding="alias bomb")
        p = c.write(f"aliases/{name}_study.yaml", "reglab: 1\nstudy: s\nkind: repeatability\nbomb:\n" +
                    indented(2) + "data:\n  - {files: {paths: [" + good + "]}, pairs: moved_copy}\n"
                    "matrix: {base: " + pipeline + "}\n")
        c.add("aliases", f"{name} in a study", ["validate", p], p, contains, finding="alias bomb")

    def verdict(added):  # values the aliases add: reglab refuses more than 100000
        return ["expand to more than 100000"] if added > 100000 else ["'bomb'"]

    for levels in [2, 4, 5, 6, 9, 10, 12, 30]:
        size, added = 2, 0  # a0 is a list of one value: 2 nodes
        for _ in range(levels):
            added += 10 * size
            size = 1 + 10 * size
        kinds(f"depth{levels}", alias_bomb(levels, 10), verdict(added))
    for width in [10, 99, 100, 1000]:
        big = "[" + ", ".join(["1"] * 1000) + "]"  # 1001 nodes
        body = [f"big: &big {big}", "uses: [" + ", ".join(["*big"] * width) + "]"]
        kinds(f"width{width}", body, verdict(1001 * width))
    # the case: a bomb as a study's description (free text) ran the study
    p = c.write("aliases/description_study.yaml", "reglab: 1\nstudy: s\nkind: repeatability\n" +
                "\n".join(alias_bomb(9, 10)) + "\ndescription: *a9\ndata:\n  - {files: {paths: [" + good +
                "]}, pairs: moved_copy}\nmatrix: {base: " + pipeline + "}\n")
    c.add("aliases", "bomb as a study's description", ["validate", p], p, ["expand to more than 100000"],
          finding="alias bomb in description")
    p = c.write("aliases/self.yaml", "reglab: 1\nrefiner: &r {icp_point_to_point: {max_iterations: *r}}\n")
    c.add("aliases", "an alias inside its own anchor", ["validate", p], p, ["refers to a node that contains it"])


def read_only_folder(path):
    """A folder no one may create files in: mode 555, and for root (who ignores
    modes) the immutable attribute, which generate() lifts before deleting."""
    os.makedirs(path, exist_ok=True)
    os.chmod(path, stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP | stat.S_IROTH | stat.S_IXOTH)
    if os.geteuid() == 0:
        subprocess.run(["chattr", "+i", path], check=True)
    return path


def release_read_only(root):
    if os.path.exists(root) and os.geteuid() == 0:
        subprocess.run(["chattr", "-R", "-i", root], stderr=subprocess.DEVNULL, check=False)
    for dirpath, dirnames, _ in os.walk(root):
        for d in dirnames:
            os.chmod(os.path.join(dirpath, d), 0o755)


def output_cases(c, commands):
    """Every output path of every subcommand: -o empty, a file, under a file, a
    dangling link, a read-only folder, and an output file inside it that is a
    folder or a dangling link. One message form for all (prepare_output_dir)."""
    a_file = c.write("outputs_all/a_file", "not a folder\n")
    for cmd, (args, outputs) in commands.items():
        base = f"outputs_all/{cmd}"
        dangling = c.path(f"{base}/dangling")
        os.symlink(os.path.join(c.root, "nowhere", cmd), dangling)
        readonly = read_only_folder(c.path(f"{base}/readonly/.none")[:-len("/.none")])
        for kind, out, names, contains in [
                ("-o empty", "", "-o", ["-o is empty"]),
                ("-o is a file", a_file, a_file, ["not a directory"]),
                ("-o under a file", os.path.join(a_file, "sub"), os.path.join(a_file, "sub"),
                 ["cannot create the output folder", "is a file, not a folder"]),
                ("-o a dangling symlink", dangling, dangling, ["symbolic link to a missing folder"]),
                ("-o a read-only folder", readonly, readonly, ["cannot write in the output folder"])]:
            c.add("outputs", f"{cmd}: {kind}", args + ["-o", out], names, contains, finding="study/merge -o")
        folder_out = os.path.dirname(c.path(f"{base}/folder_out/{outputs[0]}/.keep"))
        c.add("outputs", f"{cmd}: {outputs[0]} is a folder", args + ["-o", os.path.dirname(folder_out)], folder_out,
              ["is a directory"])
        d = os.path.dirname(c.path(f"{base}/link_out/.keep"))
        os.symlink("/nonexistent/target", os.path.join(d, outputs[-1]))
        c.add("outputs", f"{cmd}: {outputs[-1]} is a dangling symlink", args + ["-o", d], os.path.join(d, outputs[-1]),
              ["symbolic link"])


def number_cases(c, commands, under_file):
    """Every numeric option at 0, -1, its maximum + 1 and 2^64 (and 2^63, the
    first value a signed 64-bit integer cannot hold). A valid value goes on to
    the bad -o the command also has, which proves it was accepted."""
    for option, lo, hi, args in commands:
        for v in sorted({0, -1, hi + 1, 2 ** 63, 2 ** 64, lo}):
            ok = lo <= v <= hi
            name = f"{args[0] if args[0] != option else 'global'} {option} {v}"
            full = [a if a != "VALUE" else str(v) for a in args]
            if ok:
                c.add("numbers", name, full, under_file, ["cannot create the output folder"])
            else:
                c.add("numbers", name, full, option, ["out of range", f"[{lo}, {hi}]"], finding="numeric options")


def study_cases(c, pipeline, good, pts):
    """Study files, their stores and merges: what the issue found on those paths."""
    def study_text(data="  - {files: {paths: [" + good + "]}, pairs: moved_copy}\n", extra=""):
        return (f"reglab: 1\nstudy: s\nkind: repeatability\n{extra}data:\n{data}"
                f"transforms:\n  - {{rotate: {{axis: [x], degrees: [5]}}}}\nmatrix: {{base: {pipeline}}}\n")
    p = c.write("studies/lable.yaml", study_text("  - {files: {paths: [" + good + "]}, pairs: moved_copy, lable: a}\n"))
    c.add("studies", "misspelt data key beside a source", ["validate", p], p,
          ["unknown data key or source plugin 'lable'", "did you mean 'label'"], lacks=["names two sources"],
          finding="lable")
    p = c.write("studies/datamap.yaml", study_text("  files: {paths: [" + good + "]}\n  pairs: moved_copy\n"))
    c.add("studies", "data written as a map", ["validate", p], p, ["`data` must be a list"],
          lacks=["has no data"], finding="data map")
    p = c.write("studies/description_map.yaml", study_text(extra="description: {a: 1}\n"))
    c.add("studies", "description is a map", ["validate", p], p, ["`description` must be a single value"])
    # stores that are not ones: resume into them, merge them
    for name, data in [("garbage", b"this is not SQLite at all\n" * 200),
                       ("truncated", None)]:
        d = os.path.dirname(c.path(f"studies/store_{name}/.keep"))
        db = os.path.join(d, "results.sqlite")
        if data is None:
            make_store(db)
            with open(db, "r+b") as f:
                f.truncate(os.path.getsize(db) // 2)
        else:
            with open(db, "wb") as f:
                f.write(data)
        p = c.write(f"studies/{name}.yaml", study_text())
        c.add("studies", f"--resume on a {name} results.sqlite", ["study", p, "-o", d, "--resume"], db,
              ["is damaged or not a study's results store"], lacks=["reglab: failed"], finding="corrupt store")
        c.add("studies", f"merge of a {name} results.sqlite", ["merge", d, "-o", os.path.join(c.root, "studies",
                                                                                           f"merged_{name}")],
              db, ["is damaged or not a study's results store"], lacks=["reglab: failed"], finding="corrupt store")
    d = os.path.dirname(c.path("studies/store_empty/.keep"))
    open(os.path.join(d, "results.sqlite"), "wb").close()
    c.add("studies", "merge of an empty results.sqlite", ["merge", d, "-o", os.path.join(c.root, "studies", "m_e")],
          os.path.join(d, "results.sqlite"), ["records no study"])
    d = os.path.dirname(c.path("studies/resume_readonly/.keep"))
    make_store(os.path.join(d, "results.sqlite"))
    read_only_folder(d)
    c.add("studies", "--resume in a read-only folder", ["study", c.write("studies/ro.yaml", study_text()), "-o", d,
                                                        "--resume"], d, ["cannot write in the output folder"],
          lacks=["unable to open database file"], finding="read-only resume")
    # documented outcome: exit 1. Every cell fails (a 2-point cloud: the normals need 3); the merge of that
    # shard then holds no successful cell. The merge case reads the study case's output (cases run in order).
    two = c.write("studies/two.pcd", pcd(rows=xyz_rows(pts[:2])))
    failing = c.write("studies/allfail.yaml", study_text("  - {files: {paths: [" + two + "]}, pairs: moved_copy}\n"))
    out = os.path.join(c.root, "studies", "allfail_out")
    c.add("studies", "a study whose every cell fails", ["study", failing, "-o", out], None,
          ["reglab: failed: every cell of study 's' failed", "manifest.json"], exit_code=1, finding="all cells failed")
    c.add("studies", "a merge with no successful cell", ["merge", out, "-o", os.path.join(c.root, "studies", "m_f")],
          None, ["reglab: failed: the merge holds no successful cell"], exit_code=1, finding="empty merge")
    for shard in ["0/0", "-1/4", "4/4", f"{2 ** 64}/4", f"0/{2 ** 64}", "1", "a/b"]:
        c.add("numbers", f"study --shard {shard}", ["study", c.write("studies/shard.yaml", study_text()), "-o",
                                                      os.path.join(c.root, "studies", "shard_out"), "--shard", shard],
              "--shard", ["is not I/N"])


def xyz_rows(points):
    return [f"{x} {y} {z}" for x, y, z in points]


def make_store(db):
    """An SQLite file of many pages (so that half of it is a malformed database)."""
    import sqlite3
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    con.execute("CREATE TABLE filler (n INTEGER PRIMARY KEY, text TEXT)")
    con.execute("INSERT INTO meta VALUES ('study_hash', 'x')")
    con.executemany("INSERT INTO filler VALUES (?, ?)", [(i, "x" * 200) for i in range(2000)])
    con.commit()
    con.close()


def finding_cases(c, pipeline, good, pts):
    """The other findings of issue 16, one case each."""
    xyz = [f"{x} {y} {z}" for x, y, z in pts]
    for name, row in [("words", "foo bar baz"), ("names", "x y z")]:
        p = c.write(f"clouds/ply_{name}.ply", ply("ascii", len(xyz) + 1, [("float", a) for a in "xyz"],
                                                   ("\n".join(xyz[:5] + [row] + xyz[5:]) + "\n").encode()))
        c.add("clouds", f"PLY ASCII row of {name}", ["run", pipeline, "--source", p, "--target", good], f"{p}:13:1",
              [f"'{row.split()[0]}' is not a number"], finding="PLY row")
    p = c.write("clouds/ply_short_row.ply", ply("ascii", 2, [("float", a) for a in "xyz"],
                                                   b"1.0000 2.0000 3.0000\n4.0000 5.0000\n"))
    c.add("clouds", "PLY ASCII row of 2 values", ["run", pipeline, "--source", p, "--target", good], f"{p}:9",
          ["row has 2 values"])
    p = c.write("clouds/ply_few_rows.ply", ply("ascii", 20, [("float", a) for a in "xyz"],
                                               ("\n".join(xyz[:10]) + "\n").encode()))
    c.add("clouds", "PLY ASCII fewer rows than vertices", ["run", pipeline, "--source", p, "--target", good], p,
          ["has 10 rows of element 'vertex'"])
    p = c.write("clouds/ply_extra_rows.ply", ply("ascii", 3, [("float", a) for a in "xyz"],
                                                 ("\n".join(xyz[:10]) + "\n").encode()))
    c.add("clouds", "PLY ASCII more rows than vertices", ["run", pipeline, "--source", p, "--target", good], p,
          ["more rows than"])
    # one far point: a valid cloud; the voxel grid hashes its voxels instead of refusing it (exit 2 at the
    # pipeline's line, naming no cloud). Documented outcome: the refinement runs from the identity, which is
    # the right answer, and ICP's degeneracy check finds rotations the pairs hardly constrain (the eigenvalue
    # ratio is relative to the far point's lever arm): the verdict is weak (issue 19.3), exit 0 with the
    # warning naming the motion, beside the warning that the resolution (2.4 m) dwarfs the correspondence
    # distance, and the warning that names the frame, its one far point and the extent of the others.
    voxel = c.write("good/voxel.yaml", "reglab: 1\nname: voxel\npreprocess:\n  - voxel_grid: {leaf: 1cm}\nrefiner:\n"
                    "  icp_point_to_point: {max_correspondence_distance: 2cm, max_iterations: 20}\n")
    far = c.write("clouds/far_point.pcd", pcd(rows=xyz + ["1000 1000 1000"]))
    c.add("clouds", "one point 1.7 km away", ["run", voxel, "--source", far, "--target", good], None,
          ["fitness:     0.9973", "verdict:     weak", "weak registration: the data hardly constrain rotation",
           "below the cloud resolution", "frame 'far_point': 1 of", "points lie far outside the others",
           "remove them in preprocess"], exit_code=0, lacks=["too small for a cloud"], finding="far outlier")
    # documented outcome: exit 1, failed at once (it took 100 s and 6 GB against a real capture with paper-best:
    # the pair's resolution, the mean of both sides', set metre radii for the capture's features)
    three = c.write("clouds/three.pcd", pcd(rows=["0 0 0", "1 0 0", "0 1 0"]))
    capture = os.path.join(REPO, "data", "pcl-pairwise", "capture0001.pcd")
    for name, pipe in [("default", []), ("paper-best", [os.path.join(REPO, "pipelines", "paper-best.yaml")])]:
        c.add("clouds", f"a 3-point source, {name} pipeline", ["run"] + pipe + ["--source", three, "--target", capture],
              None, ["the source has 3 points after preprocessing; registration needs at least 6"], exit_code=1,
              finding="3-point source")
    c.add("yaml", "validate a .pcd cloud", ["validate", good], good, ["is a point cloud (.pcd), not a YAML file"],
          finding="validate .pcd")
    c.add("outputs", "simulate -o under /proc", ["simulate", "--views", "2", "-o", "/proc/reglab-x"], "/proc/reglab-x",
          ["cannot create the output folder", "'/proc' does not let us create a folder"], lacks=["GB free"],
          finding="simulate /proc")
    c.add("plugins", "--plugin-path of a missing folder", ["--plugin-path", os.path.join(c.root, "nowhere"), "plugins"],
          os.path.join(c.root, "nowhere"), ["no such folder"], finding="plugin-path")
    c.add("plugins", "--plugin-path of a file", ["plugins", "--plugin-path", good], good, ["is a file, not a folder"],
          finding="plugin-path")


def generate(root):
    release_read_only(root)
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

    # ---- issue 16 ------------------------------------------------------------------
    finding_cases(c, pipeline, good, pts)
    header_cases(c, pipeline, good)
    alias_cases(c, pipeline, good)
    sim_data = c.write("good/sim3.yaml", "reglab: 1\ndata:\n  source: {kinect2: {mode: simulate, views: 3}}\n")
    study = c.write("good/study.yaml", "reglab: 1\nstudy: s\nkind: repeatability\ndata:\n  - {files: {paths: [" +
                    good + "]}, pairs: moved_copy}\ntransforms:\n  - {rotate: {axis: [x], degrees: [5]}}\n"
                    "matrix: {base: " + coarse + "}\n")
    output_cases(c, {
        "run": (["run", pipeline, "--source", good, "--target", good], ["aligned_source.ply", "merged.ply", "result.json"]),
        "reconstruct": (["reconstruct", pipeline, "--data", sim_data], ["trajectory.tum", "model_top.png"]),
        "study": (["study", study], ["results.sqlite", "report.md"]),
        "merge": (["merge", os.path.join(root, "no_shard")], ["results.sqlite", "report.md"]),
        "simulate": (["simulate", "--views", "2"], ["rgb.txt", "intrinsics.yaml"]),
    })
    under_file = os.path.join(c.write("numbers/a_file", "x\n"), "sub")
    run_args = ["run", pipeline, "--source", good, "--target", good, "-o", under_file]
    number_cases(c, [
        ("--threads", 0, 4096, ["--threads", "VALUE"] + run_args),
        ("--threads", 0, 4096, ["reconstruct", pipeline, "--data", sim_data, "-o", under_file, "--threads", "VALUE"]),
        ("--max-frames", 0, 10 ** 9, ["reconstruct", pipeline, "--data", sim_data, "-o", under_file, "--max-frames",
                                      "VALUE"]),
        ("--jobs", 1, 4096, ["study", study, "-o", under_file, "--jobs", "VALUE"]),
        ("--views", 1, 100000, ["simulate", "--views", "VALUE", "-o", under_file]),
        ("--seed", 0, 9 * 10 ** 15, ["simulate", "--seed", "VALUE", "-o", under_file]),
    ], under_file)
    c.add("numbers", "simulate --seed 99999999999999999999", ["simulate", "--seed", "99999999999999999999", "-o",
                                                               under_file], "--seed", ["out of range"],
          lacks=["9223372036854775807"], finding="seed")
    study_cases(c, coarse, good, pts)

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

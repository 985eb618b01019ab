"""Bad input, one case each (docs/bad-inputs.md): the program exits non-zero, the
message names the file and the field (or option), and no output is left behind: no file, no
temporary, no new folder. `python tests/python/test_bad_inputs.py [grin]` prints the table of
docs/bad-inputs.md from a run of every case."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

BALL = {
    "units": "mm",
    "bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]},
    "media": {"glass": {"type": "homogeneous", "n": 1.5}},
    "medium": {"type": "homogeneous", "n": 1.0},
    "objects": [{"name": "ball", "shape": {"type": "sphere", "radius": 5}, "inside": "glass"},
                {"name": "screen", "surface": "receiver",
                 "shape": {"type": "disk", "center": [0, 0, 9], "normal": [0, 0, -1], "radius": 6}}],
    "seeds": [{"type": "grid", "center": [0, 0, -9], "direction": [0, 0, 1], "u": [1, 0, 0],
               "width": 6, "nx": 5}],
}
LIT = dict(BALL, sources=[{"type": "beam", "center": [0, 0, -9], "direction": [0, 0, 1],
                           "radius": 3, "power": 1}],
           receivers=[{"object": "screen", "normal": [0, 0, -1], "size": [8, 8], "pixels": [8, 8]}])


def with_(base, path, value):
    """A deep copy of `base` with the value at `path` (a list of keys and indices) replaced."""
    s = json.loads(json.dumps(base))
    d = s
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return s


def deep(n):
    return "[" * n + "]" * n


def png(width, height, rows=None):
    """A grey 8-bit PNG (rows: bytes per row; default a ramp)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    rows = rows or [bytes((x * 7 + y * 3) % 256 for x in range(width)) for y in range(height)]
    raw = b"".join(b"\x00" + r for r in rows)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def png_header_only(width, height):
    """A PNG whose header declares width x height and whose data is one empty row."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(b"\x00")) + chunk(b"IEND", b""))


def exr(width, height, channels):
    """An uncompressed scanline EXR of FLOAT channels {name: (height, width) array} (the layout
    of the OpenEXR file format: header attributes, the line offset table, one line a block)."""
    import struct

    import numpy as np

    def attr(name, kind, value):
        return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value
    names = sorted(channels)
    chlist = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for n in names) + b"\0"
    box = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    header = (b"\x76\x2f\x31\x01" + struct.pack("<i", 2) + attr("channels", "chlist", chlist) +
              attr("compression", "compression", b"\0") + attr("dataWindow", "box2i", box) +
              attr("displayWindow", "box2i", box) + attr("lineOrder", "lineOrder", b"\0") +
              attr("pixelAspectRatio", "float", struct.pack("<f", 1)) +
              attr("screenWindowCenter", "v2f", struct.pack("<ff", 0, 0)) +
              attr("screenWindowWidth", "float", struct.pack("<f", 1)) + b"\0")
    blocks = []
    for y in range(height):
        data = b"".join(np.asarray(channels[n], dtype="<f4")[y].tobytes() for n in names)
        blocks.append(struct.pack("<ii", y, len(data)) + data)
    at = len(header) + 8 * height
    offsets = b""
    for b in blocks:
        offsets += struct.pack("<Q", at)
        at += len(b)
    return header + offsets + b"".join(blocks)


def flow_scene(**schlieren):
    """The ball scene seen by grin schlieren (a beam along z), with these "schlieren" fields."""
    s = {k: v for k, v in BALL.items() if k != "seeds"}
    s["objects"] = BALL["objects"][:1]  # the glass ball, no screen
    s["schlieren"] = dict({"beam": {"pixels": [8, 8]}}, **schlieren)
    return s


GOOD_PNG = png(16, 16)
LIT_CAMERA = dict(LIT, cameras=[{"name": "cam", "position": [0, -7, 0], "look_at": [0, 0, 0], "up": [0, 0, 1],
                                 "resolution": [8, 8]}])


# Each case: id -> (files to write {name: text or bytes}, command after "grin" ({d} is the
# case's folder), words the message must hold, outputs that must not exist afterwards).
CASES = {
    # JSON itself
    "deep-array": ({"s.json": deep(100000)}, "trace {d}/s.json -o {d}/o.vtp",
                   ["s.json", "nested deeper than 64"], ["o.vtp", "o.png"]),
    "deep-description": ({"s.json": '{"description": ' + deep(100000) + "}"},
                         "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/description", "nested deeper"], ["o.vtp"]),
    "number-overflow": ({"s.json": json.dumps(BALL).replace('"radius": 5', '"radius": 1e400')},
                        "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/shape/radius", "1e400"], ["o.vtp"]),
    "duplicate-key": ({"s.json": json.dumps(BALL).replace('"units": "mm"', '"units": "mm", "units": "m"')},
                      "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/units", "duplicate key"], ["o.vtp"]),
    "seed-2^64-1": ({"s.json": json.dumps(BALL).replace('"units"', '"seed": 18446744073709551615, "units"')},
                    "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/seed", "18446744073709551615"], ["o.vtp"]),
    "not-json": ({"s.json": "{ nope"}, "trace {d}/s.json -o {d}/o.vtp", ["s.json", "not valid JSON"], ["o.vtp"]),
    # the scene file itself
    "scene-missing": ({}, "trace {d}/none.json -o {d}/o.vtp", ["none.json", "no such file"], ["o.vtp"]),
    "scene-is-folder": ({"f/x": ""}, "trace {d}/f -o {d}/o.vtp", ["/f", "is a folder"], ["o.vtp"]),
    "scene-dev-zero": ({}, "trace /dev/zero -o {d}/o.vtp", ["/dev/zero", "larger than 64 MB"], ["o.vtp"]),
    # geometry
    "cell-1e-12": ({"s.json": json.dumps(dict(BALL, geometry={"cell": 1e-12}))},
                   "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/geometry/cell", "overflow"], ["o.vtp"]),
    "cell-1e-4": ({"s.json": json.dumps(dict(BALL, geometry={"cell": 1e-4}))},
                  "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/geometry/cell", "larger"], ["o.vtp"]),
    "mesh-is-folder": ({"m/x": "", "s.json": json.dumps(with_(BALL, ["objects", 0], {
                            "name": "ball", "mesh": {"file": "m"}, "inside": "glass"}))},
                       "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "is a folder"], ["o.vtp"]),
    # .vdb media (good.vdb is made by grin convert in the fixture)
    "vdb-truncated": ({"s.json": json.dumps(dict(BALL, medium={"type": "vdb", "file": "cut.vdb"}))},
                      "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/medium/file", "cut.vdb", "truncated"], ["o.vtp"]),
    "vdb-metadata-length": ({"s.json": json.dumps(dict(BALL, medium={"type": "vdb", "file": "long.vdb"}))},
                            "trace {d}/s.json -o {d}/o.vtp",
                            ["s.json", "/medium/file", "long.vdb", "declares 4026531840 bytes"], ["o.vtp"]),
    "vdb-8-bytes": ({"s.json": json.dumps(dict(BALL, medium={"type": "vdb", "file": "eight.vdb"}))},
                    "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/medium/file", "eight.vdb", "truncated"], ["o.vtp"]),
    "vdb-is-folder": ({"v.vdb/x": "", "s.json": json.dumps(dict(BALL, medium={"type": "vdb", "file": "v.vdb"}))},
                      "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/medium/file", "is a folder"], ["o.vtp"]),
    # outputs
    "png-equals-vtp": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/x.vtp --png {d}/x.vtp",
                       ["x.vtp", "named twice"], ["x.vtp"]),
    "output-is-scene": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/s.json --overwrite",
                        ["s.json", "is an input"], ["s.png"]),
    "output-is-folder": ({"o.vtp/x": "", "s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp",
                         ["o.vtp", "is a folder"], ["o.png"]),
    "png-in-proc": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/p.vtp --png /proc/p.png",
                    ["/proc/p.png", "cannot create"], ["p.vtp"]),
    "new-folder-refused": ({"s.json": json.dumps(BALL), "new/x.png": ""},
                           "trace {d}/s.json -o {d}/a/b/x.vtp --png {d}/new/x.png",
                           ["new/x.png", "exists"], ["a", "a/b/x.vtp"]),
    "render-into-proc": ({"s.json": json.dumps(LIT)}, "render {d}/s.json -o /proc/out --photons 100",
                         ["/proc/out"], []),
    "render-output-is-file": ({"s.json": json.dumps(LIT), "out": "mine"}, "render {d}/s.json -o {d}/out --photons 100",
                              ["out", "not a folder"], []),
    "compare-bad-png": ({}, "compare {d}/a.exr {d}/a.exr --json {d}/c.json --png /proc/c.png",
                        ["/proc/c.png"], ["c.json"]),
    "compare-json-is-input": ({}, "compare {d}/a.exr {d}/b.exr --json {d}/b.exr --overwrite",
                              ["b.exr", "is an input"], []),
    "convert-onto-input": ({"s.json": json.dumps(BALL)}, "convert {d}/good.vdb -o {d}/good.vdb --overwrite",
                           ["good.vdb"], []),
    # memory and sizes
    "receiver-16384-pixels": ({"s.json": json.dumps(with_(LIT, ["receivers", 0, "pixels"], [16384, 16384]))},
                              "render {d}/s.json -o {d}/out --photons 100", ["s.json", "/receivers/0/pixels", "--max-memory"],
                              ["out"]),
    "fan-1e8-rays": ({"s.json": json.dumps(dict(BALL, seeds=[{"type": "fan", "origin": [0, 0, -9], "direction": [0, 0, 1],
                                                              "half_angle_deg": 1, "count": 100000000}]))},
                     "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/seeds/0/count"], ["o.vtp"]),
    "max-steps-1e12": ({"s.json": json.dumps(dict(BALL, integrator={"step": 1e-9, "max_steps": 1000000000000}))},
                       "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/integrator/step", "--max-memory"], ["o.vtp"]),
    "sphere-1e5-segments": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                                 "generate": "sphere", "radius": 5, "rings": 100000, "segments": 100000}}))},
                            "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/segments"], ["o.vtp"]),
    "convert-voxel-1e-3": ({}, "convert " + str(ROOT / "data/scenes/fiber_led.json") + " -o {d}/f.vdb --voxel-size 1e-3",
                           ["--voxel-size", "--max-memory"], ["f.vdb"]),
    "convert-voxel-size-two": ({}, "convert " + str(ROOT / "data/scenes/fiber_led.json") + " -o {d}/f.vdb --voxel-size 0.1 0.2",
                               ["--voxel-size", "three", "got 2"], ["f.vdb"]),
    # nonsense numbers
    "step-1e-300": ({"s.json": json.dumps(dict(BALL, integrator={"step": 1e-300}))},
                    "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/integrator/step", "below"], ["o.vtp"]),
    "step-1e300": ({"s.json": json.dumps(dict(BALL, integrator={"step": 1e300}))},
                   "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/integrator/step", "longer"], ["o.vtp"]),
    "scale-1e300": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                         "generate": "sphere", "radius": 5, "scale": 1e300}}))},
                    "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/scale"], ["o.vtp"]),
    "cylinder-radius-1e-300": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                                    "generate": "cylinder", "radius": 1e-300, "length": 2}}))},
                               "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/generate", "degenerate"], ["o.vtp"]),
    # lenses: caps that cross, a cap that cannot reach the diameter, a radius of 0 (flat is null)
    "lens-too-thin": ({"s.json": json.dumps(with_(BALL, ["objects", 0, "shape"], {
                          "type": "lens", "r1": 10, "r2": -10, "thickness": 2, "diameter": 12}))},
                      "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/shape", "too small for their sags"], ["o.vtp"]),
    "lens-diameter-beyond-cap": ({"s.json": json.dumps(with_(BALL, ["objects", 0, "shape"], {
                                     "type": "lens", "r1": 5, "r2": None, "thickness": 6, "diameter": 12}))},
                                 "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/shape", "reaches only a diameter of 10"], ["o.vtp"]),
    "lens-radius-0": ({"s.json": json.dumps(with_(BALL, ["objects", 0, "shape"], {
                          "type": "lens", "r1": 0, "r2": None, "thickness": 2, "diameter": 8}))},
                      "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/shape/r1", "null"], ["o.vtp"]),
    "mesh-crease-without-smooth": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                                       "generate": "sphere", "radius": 5, "crease_angle": 20}}))},
                                   "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/crease_angle", "smooth"], ["o.vtp"]),
    "dispersion-per-coefficient-not-parabolic": ({"s.json": json.dumps(dict(BALL, medium={
                                                     "type": "homogeneous", "n": 1, "dispersion": {"g": {"law": "cauchy", "B": 0.01}}}))},
                                                 "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/medium/dispersion", "parabolic"], ["o.vtp"]),
    "dispersion-g-negative": ({"s.json": json.dumps(dict(BALL, medium={
                                  "type": "parabolic", "n0": 1.5, "g": 0.01, "dispersion": {"g": {"law": "cauchy", "B": -0.1}}}))},
                              "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/medium/dispersion/g", "< 0"], ["o.vtp"]),
    "mesh-inward": ({"in.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n",
                     "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "in.obj"}}))},
                    "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh", "wound inward"], ["o.vtp"]),
    "mesh-open": ({"open.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n",
                   "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "open.obj"}}))},
                  "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh", "not closed"], ["o.vtp"]),
    # a PLY that fails one of Assimp's internal checks (Debian's Assimp aborted the process there)
    "mesh-assimp-check": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "assimp_check_fails.ply").read_text(),
                           "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                          "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "internal check failed"], ["o.vtp"]),
    # "end_header" inside a word: Assimp's PLY reader never returned on it (found by fuzzing)
    "mesh-ply-end-header-word": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_end_header_not_a_word.ply").read_bytes(),
                                  "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                 "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "no end_header line"], ["o.vtp"]),
    # "end_header" as the file's last bytes, after two properties of unknown types: Assimp never returned (fuzzing)
    "mesh-ply-end-header-at-end-of-file": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_end_header_at_end_of_file.ply").read_bytes(),
                                            "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                           "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "no end_header line"], ["o.vtp"]),
    # "end_header" after "\r\r": Assimp's line reader skipped it to the next \n and never returned (found by fuzzing)
    "mesh-ply-end-header-after-cr": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_end_header_after_cr.ply").read_bytes(),
                                      "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                     "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "no end_header line"], ["o.vtp"]),
    # "end_header" then a vertical tab: Assimp's PLY reader never returned on it (found by fuzzing)
    "mesh-ply-end-header-vertical-tab": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_end_header_vertical_tab.ply").read_bytes(),
                                          "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                         "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "no end_header line"], ["o.vtp"]),
    # the magic word in mixed case ("plY") and no end_header line: Assimp never returned (found by fuzzing)
    "mesh-ply-magic-mixed-case": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_magic_mixed_case.ply").read_bytes(),
                                   "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                  "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "no end_header line"], ["o.vtp"]),
    # a face naming vertex 10 of 6: Assimp's triangulation crashed (SIGSEGV) on it (found by fuzzing)
    "mesh-face-index-out-of-range": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_face_index_out_of_range.ply").read_bytes(),
                                      "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                     "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "out of range"], ["o.vtp"]),
    # a second face element longer than the first: Assimp wrote past its face array, SIGSEGV (found by fuzzing)
    "mesh-ply-two-face-elements": ({"bad.ply": (pathlib.Path(__file__).parents[1] / "data" / "ply_two_face_elements.ply").read_bytes(),
                                    "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "bad.ply"}}))},
                                   "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/file", "bad.ply", "second face element"], ["o.vtp"]),
    "power-overflow": ({"s.json": json.dumps(dict(LIT, sources=[LIT["sources"][0] | {"power": 1.7e308}] * 2))},
                       "render {d}/s.json -o {d}/out", ["s.json", "/sources/1/power"], ["out"]),
    "receiver-size-1e-300": ({"s.json": json.dumps(with_(LIT, ["receivers", 0, "size"], [1e-300, 8]))},
                             "render {d}/s.json -o {d}/out", ["s.json", "/receivers/0/size/0"], ["out"]),
    "led-radius-1e300": ({"s.json": json.dumps(dict(LIT, sources=[{"type": "led", "center": [0, 0, -9], "normal": [0, 0, 1],
                                                                  "radius": 1e300, "power": 1}]))},
                         "render {d}/s.json -o {d}/out", ["s.json", "/sources/0/radius"], ["out"]),
    "convert-min-index-1e300": ({}, "convert " + str(ROOT / "data/scenes/fiber_led.json") +
                                " -o {d}/f.vdb --voxel-size 0.1 --min-index 1e300", ["--min-index", "got 1e+300"], ["f.vdb"]),
    "convert-min-index-negative": ({}, "convert " + str(ROOT / "data/scenes/fiber_led.json") +
                                   " -o {d}/f.vdb --voxel-size 0.1 --min-index -1",
                                   ["--min-index", "must be a finite number >= 0, got -1"], ["f.vdb"]),
    "convert-input-is-folder": ({"x.vti/y": ""}, "convert {d}/x.vti -o {d}/x.vdb -K 1", ["x.vti", "is a folder"], ["x.vdb"]),
    # the ball scene: only its ambient medium (homogeneous, n = 1) would be voxelized
    "convert-ambient-homogeneous": ({"s.json": json.dumps(BALL)}, "convert {d}/s.json -o {d}/b.vdb --voxel-size 1",
                                    ["s.json", "/medium", "homogeneous", "media inside objects"], ["b.vdb"]),
    # options
    "step-nan": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --step nan", ["--step", "nan"], ["o.vtp"]),
    "seed-2^63": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --seed 9223372036854775808",
                  ["--seed", "9223372036854775808"], ["o.vtp"]),
    "photons-0": ({"s.json": json.dumps(LIT)}, "render {d}/s.json -o {d}/out --photons 0", ["--photons", "at least 1"], ["out"]),
    "K-nan": ({}, "convert {d}/x.vti -o {d}/x.vdb -K nan", ["--gladstone-dale", "nan"], ["x.vdb"]),
    "convert-wavelength-nan": ({}, "convert {d}/x.vti -o {d}/x.vdb --wavelength nan", ["--wavelength", "nan"], ["x.vdb"]),
    "convert-K-and-wavelength": ({}, "convert {d}/x.vti -o {d}/x.vdb -K 2.26e-4 --wavelength 532",
                                 ["--gladstone-dale", "--wavelength"], ["x.vdb"]),
    # VTK's reason routed into grin's message (grin_vtk/messages.h)
    "vti-truncated": ({"x.vti": '<?xml version="1.0"?>\n<VTKFile type="ImageData" version="0.1">\n'
                                '<ImageData WholeExtent="0 3 0 3 0 3" Origin="0 0 0" Spacing="1 1 1">\n'
                                '<Piece Extent="0 3 0 3 0 3"><PointData><DataArray type="Float32" Name="n" '
                                'format="ascii">1 2 3'},
                      "convert {d}/x.vti -o {d}/x.vdb -K 1",
                      ["x.vti", "not a readable .vti file", "VTK: vtkXMLDataParser", "line 4"], ["x.vdb"]),
    "unknown-command": ({}, "foo", ["foo"], []),
    # Inputs that once crashed, hung, replaced a non-file or passed nonsense without an error.
    # A BOS pattern cut after 80 bytes: libpng's error inside VTK's reader crashed the process.
    "bos-pattern-truncated": ({"p.png": GOOD_PNG[:80],
                               "s.json": json.dumps(flow_scene(bos={"pattern": "p.png"}))},
                              "schlieren {d}/s.json -o {d}/out", ["p.png", "not a readable PNG"], ["out"]),
    "bos-pattern-huge-header": ({"p.png": png_header_only(100000, 100000),
                                 "s.json": json.dumps(flow_scene(bos={"pattern": "p.png"}))},
                                "schlieren {d}/s.json -o {d}/out", ["s.json", "/schlieren/bos/pattern", "--max-memory"], ["out"]),
    "bos-pattern-is-folder": ({"p.png/x": "", "s.json": json.dumps(flow_scene(bos={"pattern": "p.png"}))},
                              "schlieren {d}/s.json -o {d}/out", ["p.png", "is a folder"], ["out"]),
    "schlieren-beam-16384": ({"s.json": json.dumps(flow_scene(beam={"pixels": [16384, 16384]}))},
                             "schlieren {d}/s.json -o {d}/out", ["s.json", "/schlieren/beam/pixels", "--max-memory"], ["out"]),
    "schlieren-beam-points-out": ({"s.json": json.dumps(flow_scene(beam={"center": [0, 0, -10], "direction": [0, 0, -1]}))},
                                  "schlieren {d}/s.json -o {d}/out", ["s.json", "/schlieren/beam/direction", "points out"], ["out"]),
    "schlieren-every-ray-lost": ({"s.json": json.dumps(with_(flow_scene(beam={"pixels": [4, 4], "size": [2, 2]}),
                                                             ["objects", 0, "surface"], "absorber"))},
                                 "schlieren {d}/s.json -o {d}/out", ["s.json", "every one of the beam's 16 rays was lost"], ["out"]),
    "schlieren-step-tiny": ({"s.json": json.dumps(flow_scene())}, "schlieren {d}/s.json -o {d}/out --step 1e-300",
                            ["--step", "below"], ["out"]),
    "photons-2^63-1": ({"s.json": json.dumps(LIT)}, "render {d}/s.json -o {d}/out --photons 9223372036854775807",
                       ["--photons", "at most 1000000000000000"], ["out"]),
    # 1e30 W on pixels of 1 nm^2: the EXR's floats were inf wherever lit.
    "source-1e30-W-in-nm": ({"s.json": json.dumps(dict(with_(LIT, ["sources", 0, "power"], 1e30), units="nm"))},
                            "render {d}/s.json -o {d}/out", ["s.json", "/sources", "32-bit floats"], ["out"]),
    "receiver-normal-in-plane": ({"s.json": json.dumps(with_(LIT, ["receivers", 0, "normal"], [1, 0, 0]))},
                                 "render {d}/s.json -o {d}/out", ["s.json", "/receivers/0/normal", "lies in the plane"], ["out"]),
    "receiver-name-300": ({"s.json": json.dumps(with_(LIT, ["receivers", 0, "name"], "r" * 300))},
                          "render {d}/s.json -o {d}/out --photons 100", ["rrrr.exr", "too long"], ["out"]),
    "camera-outside-bounds": ({"s.json": json.dumps(with_(LIT_CAMERA, ["cameras", 0, "position"], [0, -70, 0]))},
                              "render {d}/s.json -o {d}/out", ["s.json", "/cameras/0/position", "outside /bounds"], ["out"]),
    "thin-lens-aperture-1e300": ({"s.json": json.dumps(with_(LIT_CAMERA, ["cameras", 0], dict(
                                     LIT_CAMERA["cameras"][0], type="thin_lens", aperture=1e300)))},
                                 "render {d}/s.json -o {d}/out", ["s.json", "/cameras/0/aperture", "outside /bounds"], ["out"]),
    "quality-nan": ({"s.json": json.dumps(LIT_CAMERA)}, "render {d}/s.json -o {d}/out --quality nan",
                    ["--quality", "nan"], ["out"]),
    "time-budget-nan": ({"s.json": json.dumps(LIT_CAMERA)}, "render {d}/s.json -o {d}/out --time-budget nan",
                        ["--time-budget", "nan"], ["out"]),
    "passes-with-quality": ({"s.json": json.dumps(LIT_CAMERA)}, "render {d}/s.json -o {d}/out --passes 2 --quality 0.1",
                            ["--passes", "--quality"], ["out"]),
    "threads-negative": ({"s.json": json.dumps(LIT)}, "render {d}/s.json -o {d}/out --threads -1",
                         ["--threads", "from 0 to 2147483647, got -1"], ["out"]),
    "png-and-no-png": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --png {d}/x.png --no-png",
                       ["--no-png", "--png"], ["o.vtp", "x.png"]),
    "png-plane-unknown": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --png-plane xx",
                          ["--png-plane", "xx"], ["o.vtp", "o.png"]),
    "png-plane-and-no-png": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --png-plane yz --no-png",
                             ["--png-plane", "--no-png"], ["o.vtp"]),
    "schlieren-fringe-spacing-0": ({"s.json": json.dumps(flow_scene(interferogram={"fringe_spacing": 0}))},
                                   "schlieren {d}/s.json -o {d}/out",
                                   ["s.json", "/schlieren/interferogram/fringe_spacing", "> 0"], ["out"]),
    "step-denormal": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --step 4.9e-324",
                      ["--step", "below"], ["o.vtp"]),
    "output-names-a-folder": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/newdir/",
                              ["newdir/", "names a folder"], ["newdir"]),
    "mesh-file-and-generate": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                                    "file": "m.obj", "generate": "sphere", "radius": 5}}))},
                               "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/generate", "not both"], ["o.vtp"]),
    "sphere-with-length": ({"s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {
                                "generate": "sphere", "radius": 5, "length": 3}}))},
                           "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh/length", "does not belong"], ["o.vtp"]),
    "duplicate-object-names": ({"s.json": json.dumps(with_(BALL, ["objects", 1, "name"], "ball"))},
                               "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/1/name", "another object"], ["o.vtp"]),
    # two triangles back to back: closed and consistently wound, but no solid to be inside of
    "mesh-zero-volume": ({"flat.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n",
                          "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "flat.obj"}}))},
                         "trace {d}/s.json -o {d}/o.vtp", ["s.json", "/objects/0/mesh", "encloses no volume"], ["o.vtp"]),
    "mesh-ply-4e9-vertices": ({"big.ply": "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\n"
                                          "property float y\nproperty float z\nelement face 1\n"
                                          "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                               "s.json": json.dumps(with_(BALL, ["objects", 0], {"name": "ball", "inside": "glass", "mesh": {"file": "big.ply"}}))},
                              "trace {d}/s.json -o {d}/o.vtp", ["s.json", "big.ply", "declares 4000000000", "bytes can hold"], ["o.vtp"]),
    "compare-inf": ({"i.exr": exr(2, 2, {"irradiance": [[1, float("inf")], [1, 1]], "sigma": [[0.1] * 2] * 2})},
                    "compare {d}/i.exr {d}/i.exr --json {d}/c.json", ["i.exr", "1 of 4 pixels", "not finite"], ["c.json"]),
    "compare-all-nan": ({"n.exr": exr(2, 2, {"irradiance": [[float("nan")] * 2] * 2, "sigma": [[float("nan")] * 2] * 2})},
                        "compare {d}/n.exr {d}/n.exr", ["n.exr", "4 of 4 pixels", "not finite"], []),
    "compare-zero-reference": ({"z.exr": exr(2, 2, {"irradiance": [[0] * 2] * 2, "sigma": [[0] * 2] * 2})},
                               "compare {d}/z.exr {d}/z.exr", ["z.exr", "every pixel is 0"], []),
}


@pytest.fixture(scope="module")
def vdb_bytes(tmp_path_factory, grin_exe):
    """A small valid .vdb (the ball scene's ambient medium voxelized) and a render's EXR."""
    d = tmp_path_factory.mktemp("vdb")
    scene = d / "m.json"
    scene.write_text(json.dumps(dict(BALL, medium={"type": "parabolic", "n0": 1.5, "g": 0.01})))
    subprocess.run([grin_exe, "convert", scene, "-o", d / "good.vdb", "--voxel-size", "1", "-q"], check=True)
    lit = d / "lit.json"
    lit.write_text(json.dumps(LIT))
    subprocess.run([grin_exe, "render", lit, "-o", d / "r", "--photons", "1000", "-q"], check=True)
    return (d / "good.vdb").read_bytes(), (d / "r" / "screen.exr").read_bytes()


def prepare(d, files, vdb_bytes):
    good, exr = vdb_bytes
    (d / "good.vdb").write_bytes(good)
    (d / "cut.vdb").write_bytes(good[: len(good) // 2])
    (d / "eight.vdb").write_bytes(good[:8])
    # A metadata name that declares 3.75 GiB (OpenVDB 10 allocated it before reading it).
    name = b"\x10\x00\x00\x00file_compression"
    assert name in good
    (d / "long.vdb").write_bytes(good.replace(name, b"\x00\x00\x00\xf0" + name[4:], 1))
    (d / "a.exr").write_bytes(exr)
    (d / "b.exr").write_bytes(exr)
    for name, text in files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(text) if isinstance(text, bytes) else p.write_text(text)


def listing(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def run_case(grin_exe, d, case, vdb_bytes):
    files, command, words, absent = CASES[case]
    prepare(d, files, vdb_bytes)
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    args = [a.format(d=d) for a in command.split()]
    r = subprocess.run([grin_exe] + args, capture_output=True, text=True, timeout=120)
    return r, before, words, absent


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(tmp_path, grin_exe, vdb_bytes, case):
    d = tmp_path / "case"
    d.mkdir()
    r, before, words, absent = run_case(grin_exe, d, case, vdb_bytes)
    message = r.stderr.strip()
    assert r.returncode not in (0, -11, -6, 134, 139), (r.returncode, message)  # failed, and cleanly
    assert message.startswith("grin: error: "), message
    assert len(message.splitlines()) == 1, message  # one line: no VTK log before it
    for w in words:
        assert w in message, (w, message)
    for name in absent:
        assert not (d / name).exists(), name
    # Nothing given was changed, and nothing new was left (no temporaries, no folders).
    for p, content in before.items():
        assert p.read_bytes() == content, p
    allowed = set(before) | {q for p in before for q in p.parents if d in q.parents}
    left = set(d.rglob("*")) - allowed
    assert not left, sorted(map(str, left))


def cpu_seconds(pid):
    """User and system CPU time of a running process, from /proc."""
    try:
        fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_interrupted_render_leaves_nothing(tmp_path, grin_exe):
    """SIGINT or SIGTERM while photons are traced: no temporaries, no half set, no new folder."""
    scene = tmp_path / "s.json"
    scene.write_text(json.dumps(LIT))
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = tmp_path / f"out{int(sig)}"
        p = subprocess.Popen([grin_exe, "render", scene, "-o", out, "--photons", "100000000", "-q"],
                             stderr=subprocess.PIPE)
        # The outputs are checked before the work and made only when written: nothing exists
        # while photons are traced. Wait until they are (a second of CPU; loading takes less).
        for _ in range(600):
            if cpu_seconds(p.pid) >= 1.0 or p.poll() is not None:
                break
            time.sleep(0.05)
        assert p.poll() is None and cpu_seconds(p.pid) >= 1.0, "the run never started its work"
        assert not out.exists(), "made during the work: " + listing(out)
        p.send_signal(sig)
        p.wait(timeout=30)
        assert p.returncode == -sig
        assert not out.exists(), listing(out)


def table(grin_exe):
    """The markdown table of docs/bad-inputs.md, from a run of every case."""
    import tempfile
    with tempfile.TemporaryDirectory() as t:
        t = pathlib.Path(t)
        d0 = t / "fixture"
        d0.mkdir()
        scene = d0 / "m.json"
        scene.write_text(json.dumps(dict(BALL, medium={"type": "parabolic", "n0": 1.5, "g": 0.01})))
        subprocess.run([grin_exe, "convert", scene, "-o", d0 / "good.vdb", "--voxel-size", "1", "-q"], check=True)
        (d0 / "lit.json").write_text(json.dumps(LIT))
        subprocess.run([grin_exe, "render", d0 / "lit.json", "-o", d0 / "r", "--photons", "1000", "-q"], check=True)
        vb = ((d0 / "good.vdb").read_bytes(), (d0 / "r" / "screen.exr").read_bytes())
        print("| case | command | exit | message |")
        print("|---|---|---|---|")
        for case in sorted(CASES):
            d = t / case
            d.mkdir()
            r, _, _, _ = run_case(grin_exe, d, case, vb)
            msg = r.stderr.strip().replace(str(d) + "/", "").replace(str(d), ".").replace("|", "\\|")
            cmd = CASES[case][1].replace("{d}/", "").replace("{d}", ".")
            print(f"| {case} | `grin {cmd}` | {r.returncode} | {msg} |")


if __name__ == "__main__":
    table(sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "build" / "bin" / "grin"))


def test_progress_into_a_pipe_is_a_few_whole_lines(tmp_path, grin_exe):
    """Progress on stderr that is not a terminal: whole lines, one per tenth (a log reads line by line)."""
    scene = tmp_path / "s.json"
    scene.write_text(json.dumps(dict(BALL, seeds=[{"type": "grid", "center": [0, 0, -9], "direction": [0, 0, 1],
                                                   "u": [1, 0, 0], "width": 6, "nx": 2000}])))
    r = subprocess.run([grin_exe, "trace", scene, "-o", tmp_path / "o.vtp"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr
    lines = [l for l in r.stderr.splitlines() if "tracing" in l]
    assert 1 <= len(lines) <= 10, r.stderr
    assert lines[-1].strip() == "tracing 2000 / 2000 rays"


# ---- inputs the table's harness cannot state --------------------------

def grin_run(grin_exe, *args, timeout=120):
    return subprocess.run([str(grin_exe), *map(os.fsdecode, args)], capture_output=True, text=True, timeout=timeout)


def test_compare_refuses_a_fifo_instead_of_blocking(tmp_path, grin_exe, vdb_bytes):
    """A FIFO as an input blocked the reader for ever; it is refused as the other loaders do."""
    (tmp_path / "b.exr").write_bytes(vdb_bytes[1])
    os.mkfifo(tmp_path / "f.exr")
    r = grin_run(grin_exe, "compare", tmp_path / "f.exr", tmp_path / "b.exr", timeout=60)
    assert r.returncode == 1, r.stderr
    assert "f.exr: is not a regular file" in r.stderr, r.stderr


def test_overwrite_replaces_only_regular_files(tmp_path, grin_exe, vdb_bytes):
    """--overwrite renames the result over its target: a FIFO, a device or a link to /dev/null
    in that place would have become a regular file. Every command refuses them, and leaves them."""
    import stat
    (tmp_path / "s.json").write_text(json.dumps(BALL))
    (tmp_path / "lit.json").write_text(json.dumps(LIT))
    (tmp_path / "f.json").write_text(json.dumps(flow_scene()))
    (tmp_path / "a.exr").write_bytes(vdb_bytes[1])
    os.mkfifo(tmp_path / "fifo.vtp")
    os.symlink("/dev/null", tmp_path / "null.vtp")
    targets = ["fifo.vtp", "null.vtp"]
    try:
        os.mknod(tmp_path / "dev.vtp", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        targets.append("dev.vtp")
    except (PermissionError, OSError):
        pass  # not root: the FIFO and the link stand for devices
    for t in targets:
        p = tmp_path / t
        kind = os.lstat(p).st_mode
        for cmd in (["trace", tmp_path / "s.json", "-o", p, "--no-png"],
                    ["trace", tmp_path / "s.json", "-o", tmp_path / "x.vtp", "--png", p],
                    ["compare", tmp_path / "a.exr", tmp_path / "a.exr", "--json", p]):
            r = grin_run(grin_exe, *cmd, "--overwrite")
            assert r.returncode == 1, (cmd, r.stderr)
            assert "is not a regular file" in r.stderr and t in r.stderr, r.stderr
            assert os.lstat(p).st_mode == kind, (cmd, "replaced")
        assert not (tmp_path / "x.vtp").exists()
    # A folder's outputs: one of them a FIFO.
    for cmd, out, name in ((["render", tmp_path / "lit.json", "--photons", "100"], "r", "screen.exr"),
                           (["schlieren", tmp_path / "f.json"], "sch", "summary.json")):
        (tmp_path / out).mkdir()
        os.mkfifo(tmp_path / out / name)
        r = grin_run(grin_exe, *cmd, "-o", tmp_path / out, "--overwrite")
        assert r.returncode == 1 and "is not a regular file" in r.stderr, r.stderr
        assert stat.S_ISFIFO(os.lstat(tmp_path / out / name).st_mode)
        assert os.listdir(tmp_path / out) == [name]


def test_empty_names_are_refused(tmp_path, grin_exe):
    """'' given to an option is not the option left out ("-o ''" was a filesystem error)."""
    (tmp_path / "s.json").write_text(json.dumps(BALL))
    (tmp_path / "lit.json").write_text(json.dumps(LIT))
    for args, option in ((["trace", tmp_path / "s.json", "-o", ""], "-o"),
                         (["trace", tmp_path / "s.json", "-o", tmp_path / "o.vtp", "--integrator", ""], "--integrator"),
                         (["render", tmp_path / "lit.json", "-o", ""], "-o")):
        r = grin_run(grin_exe, *args)
        assert r.returncode != 0 and r.stderr.startswith(f"grin: error: {option}: an empty name"), r.stderr
    assert sorted(os.listdir(tmp_path)) == ["lit.json", "s.json"]


def test_a_name_that_is_not_utf8_is_written(tmp_path, grin_exe):
    """summary.json names the scene: a path with the byte 0xFF failed after all the work (JSON
    holds UTF-8) and lost every output. The name is written with U+FFFD instead."""
    d = os.fsencode(tmp_path) + b"/sc\xff"
    os.mkdir(d)
    scene = d + b"/lit.json"
    with open(scene, "w") as f:
        f.write(json.dumps(LIT))
    r = subprocess.run([grin_exe.encode() if isinstance(grin_exe, str) else os.fsencode(grin_exe),
                        b"render", scene, b"-o", d + b"/out", b"--photons", b"100", b"-q"], capture_output=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads(open(d + b"/out/summary.json", encoding="utf-8").read())
    assert summary["scene"].endswith("sc\ufffd/lit.json")


def test_spectrum_weights_are_relative_even_near_the_largest_double(tmp_path, grin_exe):
    """Weights [1e308, 1e308] are the spectrum [1, 1]: their sum overflowed and every photon
    carried 0 W. The images are bitwise those of [1, 1]."""
    spectra = {"big": [1e308, 1e308], "one": [1, 1]}
    for name, w in spectra.items():
        s = with_(LIT, ["sources", 0, "spectrum"], {"wavelengths": [500, 600], "weights": w})
        (tmp_path / f"{name}.json").write_text(json.dumps(s))
        r = grin_run(grin_exe, "render", tmp_path / f"{name}.json", "-o", tmp_path / name, "--photons", "2000", "-q")
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "big" / "screen.exr").read_bytes() == (tmp_path / "one" / "screen.exr").read_bytes()
    budget = json.loads((tmp_path / "big" / "summary.json").read_text())["energy_budget_total"]
    assert budget["emitted_W"] == pytest.approx(1, rel=1e-12) and budget["received_W"] > 0


def test_schlieren_needs_no_seeds(tmp_path, grin_exe):
    """grin schlieren makes its rays from the beam: a scene without "schlieren" and "seeds" is
    imaged with the default beam (it asked for "seeds")."""
    s = {k: v for k, v in BALL.items() if k != "seeds"}
    s["objects"] = BALL["objects"][:1]
    (tmp_path / "s.json").write_text(json.dumps(s))
    r = grin_run(grin_exe, "schlieren", tmp_path / "s.json", "-o", tmp_path / "out", "-q")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "summary.json").is_file()


# ---- the Python module --------------------------------------------------------------------------

def test_python_arguments_out_of_range_are_named():
    import grin
    import numpy as np
    scene = grin.Scene.from_json(json.dumps(LIT))
    # 2^63 - 1 photons overflowed the split over sources and traced one photon.
    with pytest.raises(ValueError, match=r"photons: must be between 1 and 1000000000000000"):
        grin.render(scene, 2**63 - 1)
    with pytest.raises(ValueError, match=r"seed: must be between 0 and 9223372036854775807, got 1267650600228229401496703205376"):
        grin.render(scene, 100, seed=2**100)
    with pytest.raises(ValueError, match=r"random_seed: must be between"):
        grin.Scene.from_json(json.dumps(BALL), random_seed=2**100)
    # The CLI refuses a step below 1e-12 of the box's diagonal; so does trace().
    with pytest.raises(ValueError, match=r"step: a step of 1e-300 is below"):
        grin.Scene.from_json(json.dumps(BALL)).trace(step=1e-300)
    # NaN was taken as "not given" (the grid's edge value).
    with pytest.raises(ValueError, match=r"background: must be a finite number"):
        grin.Medium.from_array(np.ones((4, 4, 4)), background=float("nan"))


def test_python_scene_path_with_a_nul_byte_is_named_whole(tmp_path):
    import grin
    with pytest.raises(grin.GrinError, match=r"a\\0b.json: the scene file's path holds a NUL byte"):
        grin.Scene.load("a\x00b.json")


def test_direction_of_huge_components_is_a_direction():
    """[1e200, 1e200, 0] has a length that overflows: it was normalised to zero (an invalid
    seed). It is the direction [1, 1, 0]."""
    import grin
    import numpy as np
    rays = {"type": "rays", "rays": [{"origin": [0, 0, -9], "direction": [1e200, 1e200, 0]},
                                     {"origin": [0, 0, -9], "direction": [1, 1, 0]}]}
    scene = grin.Scene.from_json(json.dumps(dict(BALL, seeds=[rays])))
    d = scene.seeds[1]
    assert np.all(np.isfinite(d))
    assert np.allclose(d[0] / np.linalg.norm(d[0]), d[1] / np.linalg.norm(d[1]), rtol=0, atol=1e-15)


SHARE_SCRIPT = r"""
import sys, grin
scene = grin.Scene.load(sys.argv[1])

class Share:
    rank, ranks = 0, 2
    def allgather(self, mine):
        return [bytes(mine), b"\x00\x00"]   # a second process's message that means nothing
    def gather(self, mine):
        return [bytes(mine), bytes(mine)]

try:
    grin.render(scene, 2000, threads=1, share=Share())
except grin.GrinError as e:
    print(e)
    sys.exit(3)
"""


def test_a_share_message_of_the_wrong_length_is_an_error():
    """A message longer than its status byte, where only the status travels, was never consumed:
    the run spun for ever. It is an error naming the process (run apart: a regression hangs)."""
    r = subprocess.run([sys.executable, "-c", SHARE_SCRIPT, str(ROOT / "data" / "scenes" / "stepped_fiber_led.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 3, (r.returncode, r.stdout, r.stderr)
    assert "process 1 sent 2 bytes" in r.stdout, r.stdout


def media_scene(n):
    media = {f"m{k}": {"type": "homogeneous", "n": 1 + k * 1e-7} for k in range(n)}
    objects = [{"name": "ball", "shape": {"type": "sphere", "radius": 1}, "inside": f"m{n - 1}"}]
    return json.dumps({"bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]}, "media": media,
                       "medium": {"type": "homogeneous", "n": 1}, "objects": objects,
                       "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -1.5], "direction": [0, 0, 1]}]}]})


def test_loading_is_near_linear_in_the_number_of_media():
    """Each medium's name was searched for in a list of all before it: 400 k media took 79 s.
    Eight times the media must take well under the 64 times a quadratic load would (about 10 on
    a quiet machine). Counted in this process's CPU time, best of five, so that other work on the
    host does not decide it."""
    import grin
    small, large = media_scene(10000), media_scene(80000)

    def seconds(text):
        best = float("inf")
        for _ in range(5):
            t = time.process_time()
            grin.Scene.from_json(text)
            best = min(best, time.process_time() - t)
        return best
    ratio = seconds(large) / seconds(small)
    assert ratio < 24, ratio


MEMORY_SCRIPT = r"""
import resource, sys, numpy as np, grin
n = int(sys.argv[1])
v = np.full((n, n, n), 1.0003, dtype=np.float32)
v[n // 4:3 * n // 4, n // 4:3 * n // 4, n // 4:3 * n // 4] = 1.001
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
grin.Medium.from_array(v, spacing=0.01)
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024 / v.size)
"""


def test_from_array_makes_few_copies_of_the_block():
    """The block in float64 (8 bytes a voxel) is needed once, and the index once more for the
    grid's build; the index also went through two more copies on the way (31 bytes a voxel in
    all: 4.35 GB for a float32 array of 500^3). At most 24 bytes a voxel above the input now."""
    r = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, "200"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    per_voxel = float(r.stdout)
    assert per_voxel < 24, per_voxel

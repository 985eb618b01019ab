"""Bad input, one case each (docs/bad-inputs.md, issue 12): the program exits non-zero, the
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
                                " -o {d}/f.vdb --voxel-size 0.1 --min-index 1e300", ["--min-index"], ["f.vdb"]),
    # options
    "step-nan": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --step nan", ["--step", "nan"], ["o.vtp"]),
    "seed-2^63": ({"s.json": json.dumps(BALL)}, "trace {d}/s.json -o {d}/o.vtp --seed 9223372036854775808",
                  ["--seed", "9223372036854775808"], ["o.vtp"]),
    "photons-0": ({"s.json": json.dumps(LIT)}, "render {d}/s.json -o {d}/out --photons 0", ["--photons", "at least 1"], ["out"]),
    "K-nan": ({}, "convert {d}/x.vti -o {d}/x.vdb -K nan", ["--gladstone-dale", "nan"], ["x.vdb"]),
    # VTK's reason routed into grin's message (grin_vtk/messages.h)
    "vti-truncated": ({"x.vti": '<?xml version="1.0"?>\n<VTKFile type="ImageData" version="0.1">\n'
                                '<ImageData WholeExtent="0 3 0 3 0 3" Origin="0 0 0" Spacing="1 1 1">\n'
                                '<Piece Extent="0 3 0 3 0 3"><PointData><DataArray type="Float32" Name="n" '
                                'format="ascii">1 2 3'},
                      "convert {d}/x.vti -o {d}/x.vdb -K 1",
                      ["x.vti", "not a readable .vti file", "VTK: vtkXMLDataParser", "line 4"], ["x.vdb"]),
    "unknown-command": ({}, "foo", ["foo"], []),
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
    """Progress on stderr that is not a terminal: whole lines, one per tenth (issue 12, item 12)."""
    scene = tmp_path / "s.json"
    scene.write_text(json.dumps(dict(BALL, seeds=[{"type": "grid", "center": [0, 0, -9], "direction": [0, 0, 1],
                                                   "u": [1, 0, 0], "width": 6, "nx": 2000}])))
    r = subprocess.run([grin_exe, "trace", scene, "-o", tmp_path / "o.vtp"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr
    lines = [l for l in r.stderr.splitlines() if "tracing" in l]
    assert 1 <= len(lines) <= 10, r.stderr
    assert lines[-1].strip() == "tracing 2000 / 2000 rays"

"""The arc length along a traced path is never shorter than its chords.

An arc is at least as long as its chord. Two things bound how well the traced path can show
it: the arc length is integrated to fourth order beside the step, so on a step of a weakly curved
ray (where arc and chord differ by less than 1e-10 of the step) its truncation error may exceed
the difference; and a landing step onto the box can be shorter than one unit in the last place
of the accumulated arc length (1e-13 mm at s ~ 12 mm), so that s's own rounding decides how much
of it is booked. A field that bends towards the background in the last voxels before a face
(a grid whose stencil reads the background there) shows shortfalls a thousand times larger.
"""

# The integrator's error on the arc length of one step, relative to the step, at these steps.
ARC_TOLERANCE = 1e-9

import numpy as np

import grin


def _shortfalls(paths):
    worst = 0.0
    for k in range(len(paths.offsets) - 1):
        a, b = paths.offsets[k], paths.offsets[k + 1]
        chord = np.linalg.norm(np.diff(paths.points[a:b], axis=0), axis=1)
        ds = np.diff(paths.s[a:b])
        # Rounding of s at each end of the step: half an ulp each, and the chord's own.
        allowed = ARC_TOLERANCE * chord + np.spacing(np.abs(paths.s[a + 1:b])) + np.spacing(chord)
        worst = max(worst, float(np.max((chord - ds) / allowed, initial=0.0)))
    return worst


def test_arc_length_is_not_shorter_than_the_chord_analytic_fiber():
    paths = grin.Scene.load("data/scenes/fiber.json").trace()
    assert _shortfalls(paths) <= 1.0


def _grid_paths(edge):
    # A parabolic index block (linear edge layer): rays cross the whole block and land on the box
    # that coincides with its last points.
    h = 0.05
    z, y, x = np.meshgrid(*(np.arange(0, 1 + h / 2, h),) * 3, indexing="ij")
    n = 1.5 - 0.02 * ((x - 0.5) ** 2 + (y - 0.5) ** 2)
    field = grin.Medium.from_array(n, spacing=h, interpolation="tricubic", edge=edge)
    scene = grin.Scene.from_json({"medium": "field", "bounds": {"min": [0, 0, 0], "max": [1, 1, 1]},
                                  "integrator": {"type": "sharma", "step": h / 10}},
                                 media={"field": field}, seeds_given=True)
    o = np.array([[0.2 + 0.06 * i, 0.3 + 0.05 * i, 0.0] for i in range(8)])
    d = np.tile([0.05, -0.03, 1.0], (8, 1))
    return grin.trace(scene, o, d, integrator="sharma")


def test_arc_length_is_not_shorter_than_the_chord_on_a_grid_near_its_faces():
    assert _shortfalls(_grid_paths("linear")) <= 1.0
    # The control: with the background read beyond the faces the last steps fall short by
    # about 5e-7 of their length (so the check above can fail).
    assert _shortfalls(_grid_paths("background")) > 100

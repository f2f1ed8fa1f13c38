"""graspsim from Python: validate robotic grasps in simulation.

Settle a suite's scene, render it, detect grasps on the image (the built-ins or your own
function), try grasps in physics, and run whole suites into the same report.json, MCAP and
review page as the ``graspsim`` command line::

    import graspsim
    suite = graspsim.Suite("scenes/default.toml")
    scene = suite.settle(0)
    frame = scene.render()                 # frame.rgb, frame.depth: numpy arrays
    rects = graspsim.detect(frame, detector="antipodal", top_k=3)
    outcome = scene.try_grasp(rects[0], samples=16)
    report = graspsim.run(suite, detector=my_function)   # my_function(frame) -> rectangles

Paths (suites, models, grippers) are relative to the working folder, as on the command line.
"""

from ._graspsim import (
    Error,
    Frame,
    Outcome,
    Recording,
    Rectangle,
    Scene,
    Suite,
    __version__,
    detect,
    merge,
    run,
    trials,
)

# What differs between two runs that found the same: how long things took, how they were called,
# where they wrote, and which shard a report was.
_TIMINGS = ("detect_ms", "trial_ms", "wall_ms", "mean_detect_ms", "mean_trial_ms", "millis")
_PLACES = ("command_line", "recording", "recordings", "shard")


def without_timings(report, ignore=("detector",)):
    """A report (or any part of one) less its timings, command line, output paths and shard, so
    that two runs that found the same compare equal: `without_timings(a) == without_timings(b)`.
    `ignore` drops more top-level keys (by default the detector's name, so that a function and
    the same detector run as an external process compare)."""

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in _TIMINGS}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    drop = set(_PLACES) | set(ignore)
    if isinstance(report, dict):
        report = {k: v for k, v in report.items() if k not in drop}
    return strip(report)


__all__ = [
    "Error",
    "Frame",
    "Outcome",
    "Recording",
    "Rectangle",
    "Scene",
    "Suite",
    "__version__",
    "detect",
    "merge",
    "run",
    "trials",
    "without_timings",
]

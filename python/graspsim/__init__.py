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
]

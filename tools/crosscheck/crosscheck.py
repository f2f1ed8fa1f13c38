#!/usr/bin/env python3
"""Cross-check graspsim's grasp trial against PyBullet on the same objects and the same grasps.

    python tools/crosscheck/crosscheck.py --graspsim target/release/graspsim --out logs/crosscheck

Steps (all written under --out):
 1. objects.jsonl: our own objects (procedural families, scenes/objects meshes and URDFs, and
    scanned-looking blob meshes and multi-part URDFs made here); `graspsim trials --geometry`
    exports each object's collision geometry as graspsim built it.
 2. PyBullet settles each object from graspsim's initial pose: its resting pose.
 3. trials.jsonl: six world grasps per object (centred across the narrow axis, rotated 45 and 90
    degrees, off-centre 1 and 2 cm, tight opening) at that resting pose; graspsim runs them
    (`graspsim trials`, settled in place) and says which fingertip height its rule chose.
 4. PyBullet runs the same grasps with the same protocol and the same fingertip heights.
 5. With --mujoco, MuJoCo (the `mujoco` package) runs them too: a second reference that shares
    no code with Bullet (tools/crosscheck/mujoco_side.py).
 With --hand CONFIG (a graspsim gripper config, e.g. robots/robotiq_2f85_ros.toml) graspsim runs the
    grasps with that hand and both references load its URDF themselves (tools/crosscheck/urdf_hand.py):
    mimic joints geared (PyBullet) or tied by equalities (MuJoCo) to their finger's driven joint.
 6. report.json / report.md: agreement, Cohen's kappa with a bootstrap interval over objects,
    the confusion matrix, agreement per grasp kind, every disagreement, trials per CPU-second;
    with MuJoCo, each pair of simulators and graspsim against the grasps both references agree on.

pybullet_data's own objects are deliberately not used: they stay an independent check.
"""

import argparse
import json
import math
import os
import random
import subprocess
import sys
import time

import numpy as np
import pybullet as pb

import urdf_hand

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# The protocol (graspsim's default [trial] table; robots/parallel_jaw.toml).
DT = 1.0 / 240.0
PREGRASP_M = 0.10
DESCEND_MPS = 0.1
APPROACH_FORCE_N = 1.0
APPROACH_MOVE_M = 0.005
GRIP_SETTLE_S = 0.3
LIFT_M = 0.2
LIFT_S = 1.0
HOLD_S = 1.0
SUCCESS_LIFT_M = 0.10
MAX_FORCE_N = 40.0
CLOSING_MPS = 0.1
TRAVEL_M = 0.04          # per finger, q = 0 open .. 0.04 closed
MAX_OPENING_M = 0.08
TIP_BELOW_TCP_M = 0.015  # fingertips below the TCP
TCP_IN_PALM = np.array([0.0, 0.0, -0.05])
TABLE = dict(size=(0.6, 0.6), thickness=0.04)
FINGER_FRICTION = 1.0
OBJECT_FRICTION = 1.0
TABLE_FRICTION = 0.8
# rapier combines two frictions by their average, Bullet by their product, MuJoCo by their
# maximum (or the geom of higher priority's): the table's 0.8 meets objects of friction 1.0 as 0.9
# in graspsim, so the references' table gets 0.9.
TABLE_FRICTION_COMBINED = 0.9


def pair_frictions(mu):
    """The coefficients graspsim's average rule gives an object of friction `mu` against the pads
    and against the table; each reference is set so that its own rule gives the same pairs."""
    return (FINGER_FRICTION + mu) / 2.0, (TABLE_FRICTION + mu) / 2.0
# Bullet pads every convex shape with a collision margin (about 1 mm here: a lying cylinder rests
# 0.9 mm high). The reference runs with PyBullet's own margin, as its users run it;
# CROSSCHECK_PYBULLET_MARGIN sets another for the sensitivity study in docs/physics.md.
_margin = os.environ.get("CROSSCHECK_PYBULLET_MARGIN")
MARGIN = {} if _margin is None else {"collisionMargin": float(_margin)}
SOLVER_ITERATIONS = int(os.environ.get("CROSSCHECK_PYBULLET_ITERATIONS", "150"))
# Whose moments of inertia PyBullet's bodies take (`--pybullet-inertia`; see Bullet.add_object).
INERTIA = "bullet"
# Whether PyBullet's object hulls are shrunk by Bullet's margin (`--pybullet-hulls`; see
# Bullet.add_object and docs/physics.md's "Tried and not kept").
HULLS = "padded"

# A hand from its URDF (`--hand`; tools/crosscheck/urdf_hand.py). Each moving joint carries
# graspsim's armature (its model of a linkage's motor and gears, gripper::ARMATURE_KGM2) in
# MuJoCo, whose position actuators there are soft enough for a 1/240 s step with that inertia
# (on the 2F-85 the motor limit, not the gain, sets the grip but on narrow objects; on the 2F-140
# the gain does: docs/physics.md).
URDF_HAND = None
URDF_HAND_PLAN = None
ARMATURE_KGM2 = 1e-4
HAND_KP = 10.0
HAND_KV = 0.2

KINDS = ["centred", "rotated-45", "rotated-90", "off-centre-1cm", "off-centre-2cm", "tight"]


# --------------------------------------------------------------------------- objects of our own

def blob_obj(path, rng, radius, bumps, n_sub=3, squash=(1.0, 1.0, 1.0)):
    """A scanned-looking closed mesh: an icosphere pushed in and out by smooth random bumps."""
    t = (1.0 + 5 ** 0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
             (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    verts = [np.array(v, float) / np.linalg.norm(v) for v in verts]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(n_sub):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]
        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    dirs = [rng.normal(size=3) for _ in range(bumps)]
    dirs = [d / np.linalg.norm(d) for d in dirs]
    amps = [rng.uniform(-0.25, 0.3) for _ in range(bumps)]
    out = []
    for v in verts:
        r = 1.0 + sum(a * math.exp(-8.0 * (1.0 - float(v @ d))) for a, d in zip(amps, dirs))
        out.append(v * r * radius * np.array(squash))
    with open(path, "w") as f:
        f.write("# scanned-looking blob made by tools/crosscheck/crosscheck.py\n")
        for v in out:
            f.write("v %.6f %.6f %.6f\n" % tuple(v))
        for a, b, c in faces:
            f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))


def box_obj(path, size, offset=(0, 0, 0)):
    hx, hy, hz = (s / 2 for s in size)
    vs = [(x, y, z) for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]
    fs = [(1, 3, 2), (2, 3, 4), (5, 6, 7), (6, 8, 7), (1, 2, 5), (2, 6, 5), (3, 7, 4), (4, 7, 8),
          (1, 5, 3), (3, 5, 7), (2, 4, 6), (4, 8, 6)]
    with open(path, "w") as f:
        for v in vs:
            f.write("v %.6f %.6f %.6f\n" % tuple(a + b for a, b in zip(v, offset)))
        for a in fs:
            f.write("f %d %d %d\n" % a)


def obj_volume_centroid(path):
    """A closed OBJ mesh's volume and centroid (signed tetrahedra from the origin)."""
    vs, fs = [], []
    with open(path) as f:
        for line in f:
            t = line.split()
            if t and t[0] == "v":
                vs.append([float(x) for x in t[1:4]])
            elif t and t[0] == "f":
                fs.append([int(x.split("/")[0]) - 1 for x in t[1:]])
    v = np.array(vs)
    vol, c = 0.0, np.zeros(3)
    for face in fs:
        for k in range(1, len(face) - 1):
            a, b, d = v[face[0]], v[face[k]], v[face[k + 1]]
            dv = float(a @ np.cross(b, d)) / 6.0
            vol += dv
            c += dv * (a + b + d) / 4.0
    # Faces wound inwards give a negative volume and the same centroid.
    return abs(vol), c / vol


def urdf(path, name, mass, parts):
    """parts: (mesh file name, xyz, rpy). graspsim takes an `<inertial>` as written, so it states
    the centre of mass where the parts' volumes put it (their overlaps counted twice, as a
    compound's mass properties count them) and no tensor (graspsim then takes the geometry's)."""
    cols = "".join(
        '<collision><origin xyz="%g %g %g" rpy="%g %g %g"/><geometry><mesh filename="%s"/></geometry></collision>'
        % (*xyz, *rpy, m) for m, xyz, rpy in parts)
    total, moment = 0.0, np.zeros(3)
    for m, xyz, rpy in parts:
        vol, c = obj_volume_centroid(os.path.join(os.path.dirname(path), m))
        q = pb.getQuaternionFromEuler(rpy)
        total += vol
        moment += vol * (np.array(xyz) + rotate(q, c))
    com = moment / total
    with open(path, "w") as f:
        f.write('<?xml version="1.0"?>\n<robot name="%s"><link name="%s">'
                '<inertial><origin xyz="%.6f %.6f %.6f"/><mass value="%g"/>'
                '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>'
                '%s</link></robot>\n' % (name, name, *com, mass, cols))


def draw_properties(lines, set_seed):
    """`--properties`: every object's mass (log-uniform 0.03–1 kg) and friction (0.3–1.0) drawn,
    every other one marked for a centre of mass moved up to 2 cm (placed once its shape is known,
    `com_offsets`), and four thin parts added (0.8–2.2 mm)."""
    rng = np.random.default_rng(17 + 1000 * set_seed)
    thin = [("thin-card", {"shape": "box", "size_m": [0.0856, 0.054, 0.0008]}),
            ("thin-plate", {"shape": "box", "size_m": [0.06, 0.02, 0.0015]}),
            ("thin-coin", {"shape": "cylinder", "radius_m": 0.0129, "height_m": 0.0022}),
            ("thin-disc", {"shape": "cylinder", "radius_m": 0.02, "height_m": 0.001})]
    lines = lines + [{"id": i, "object": o} for i, o in thin]
    for k, l in enumerate(lines):
        l["mass_kg"] = round(float(math.exp(rng.uniform(math.log(0.03), math.log(1.0)))), 4)
        l["friction"] = round(float(rng.uniform(0.3, 1.0)), 3)
        if k % 2 == 1 and not l["id"].startswith("thin"):
            l["com_draw"] = [float(x) for x in rng.normal(size=3)] + [float(rng.uniform(0.005, 0.02))]
    return lines


def com_offsets(lines, geometry_dir):
    """Turns each line's `com_draw` (a direction and a distance) into a `com_offset_m` that keeps
    the centre of mass inside the middle 75 % of the object's bounds (a rigid body's centre of
    mass lies inside its hull; graspsim refuses one outside its bounds)."""
    for l in lines:
        draw = l.pop("com_draw", None)
        if draw is None:
            continue
        with open(os.path.join(geometry_dir, l["id"] + ".json")) as f:
            geo = json.load(f)
        pts = []
        for p in geo["parts"]:
            if p["kind"] == "hull":
                pts.extend(p["points_m"])
            elif p["kind"] == "ball":
                c, r = np.array(p["center_m"]), p["radius_m"]
                pts.extend([c - r, c + r])
            else:
                for e in (p["a_m"], p["b_m"]):
                    pts.extend([np.array(e) - p["radius_m"], np.array(e) + p["radius_m"]])
        pts = np.array(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.75
        com = np.array(geo["center_of_mass_m"])
        d = np.array(draw[:3]) / max(1e-9, np.linalg.norm(draw[:3]))
        t = draw[3]
        for ax in range(3):
            if abs(d[ax]) > 1e-9:
                bound = (mid[ax] + math.copysign(half[ax], d[ax]) - com[ax]) / d[ax]
                t = min(t, max(0.0, bound))
        l["com_offset_m"] = [round(float(v), 5) for v in d * t]
    return lines


def stratum(mass_kg, friction):
    m = "< 0.1 kg" if mass_kg < 0.1 else ("0.1–0.3 kg" if mass_kg < 0.3 else "≥ 0.3 kg")
    f = "μ < 0.5" if friction < 0.5 else ("μ 0.5–0.75" if friction < 0.75 else "μ ≥ 0.75")
    return m, f


def make_objects(out, small, set_seed=0):
    """The object lines (without grasps). Paths are relative to `out`. `set_seed` 0 is the set the
    docs/physics.md reports; another draws new family instances and new scanned blobs and multi-part URDFs
    (the bundled meshes and object URDFs stay), to check a setting chosen on set 0 elsewhere."""
    odir = os.path.join(out, "objects")
    os.makedirs(odir, exist_ok=True)
    rng = np.random.default_rng(7 + 1000 * set_seed)
    lines = []
    families = [("boxes", 8), ("cylinders", 8), ("polyhedra", 8), ("compounds", 8), ("blobs", 8),
                ("prisms", 6), ("spheres", 4)]
    if small:
        families = [("boxes", 2), ("cylinders", 2), ("polyhedra", 2), ("compounds", 2),
                    ("blobs", 1), ("prisms", 1)]
    for fam, n in families:
        for k in range(n):
            lines.append({"id": f"{fam}-{k}", "family": fam, "seed": 9000 + 100 * set_seed + k,
                          "friction": OBJECT_FRICTION})
    meshes = ["bottle", "vase", "pear", "mug", "banana", "ring", "star", "cross", "hammer"]
    if small:
        meshes = ["pear", "mug"]
    rel = os.path.relpath(os.path.join(ROOT, "scenes", "objects"), out)
    for m in meshes:
        lines.append({"id": f"mesh-{m}", "object": {"shape": "mesh", "path": f"{rel}/{m}.obj"},
                      "mass_kg": 0.1, "friction": OBJECT_FRICTION})
    urdfs = [] if small else ["can", "mug", "tee", "dumbbell"]
    for u in urdfs:
        lines.append({"id": f"urdf-{u}", "object": {"shape": "urdf", "path": f"{rel}/urdf/{u}.urdf"},
                      "friction": OBJECT_FRICTION})
    # Scanned-looking blobs through an object URDF, convex-decomposed, 0.1 kg: the case where
    # fingers used to close through the object.
    n_blobs = 2 if small else 10
    for k in range(n_blobs):
        r = float(rng.uniform(0.018, 0.032))
        squash = (1.0, float(rng.uniform(0.6, 1.0)), float(rng.uniform(0.6, 1.0)))
        blob_obj(os.path.join(odir, f"blob{k}.obj"), rng, r, bumps=int(rng.integers(3, 7)), squash=squash)
        urdf(os.path.join(odir, f"blob{k}.urdf"), f"blob{k}", 0.1, [(f"blob{k}.obj", (0, 0, 0), (0, 0, 0))])
        lines.append({"id": f"scan-blob-{k}", "object": {"shape": "urdf", "path": f"objects/blob{k}.urdf",
                                                         "collision": "vhacd"},
                      "friction": OBJECT_FRICTION})
    # Multi-part URDFs: several mesh <collision> elements, with origins.
    n_multi = 1 if small else 4
    for k in range(n_multi):
        a = f"multi{k}_a.obj"
        b = f"multi{k}_b.obj"
        blob_obj(os.path.join(odir, a), rng, float(rng.uniform(0.018, 0.025)), bumps=3, n_sub=2)
        box_obj(os.path.join(odir, b), (float(rng.uniform(0.05, 0.09)), 0.02, 0.02))
        parts = [(a, (0.0, 0.0, 0.0), (0, 0, 0)), (b, (0.04, 0.0, -0.005), (0, 0, float(rng.uniform(-0.4, 0.4))))]
        if k % 2:
            parts.append((a, (-0.03, 0.0, 0.0), (0, 0, 0)))
        urdf(os.path.join(odir, f"multi{k}.urdf"), f"multi{k}", 0.1 + 0.05 * k, parts)
        lines.append({"id": f"multi-part-{k}", "object": {"shape": "urdf", "path": f"objects/multi{k}.urdf",
                                                          "collision": "parts"},
                      "friction": OBJECT_FRICTION})
    return lines


# --------------------------------------------------------------------------------- PyBullet side

def quat_mul(a, b):
    return pb.multiplyTransforms([0, 0, 0], a, [0, 0, 0], b)[1]


def rotate(q, v):
    return np.array(pb.multiplyTransforms([0, 0, 0], q, list(v), [0, 0, 0, 1])[0])


# The collision margin Bullet gives a convex hull (and keeps on a multi-body's links).
BULLET_HULL_MARGIN_M = 0.001

# A part thinner than this (the fingertips' clearance above the table, metres) is simulated in
# PyBullet with a collision margin of THIN_MARGIN_M instead of Bullet's default.
THIN_M = 0.003
THIN_MARGIN_M = 0.0001


def thinnest_m(geo):
    """The smallest side of the box around an object's exported hull points, balls and capsules
    (in the body frame: a part lying flat has its thickness there)."""
    pts = []
    for p in geo["parts"]:
        if p["kind"] == "hull":
            pts += p["points_m"]
        elif p["kind"] == "ball":
            r = p["radius_m"]
            pts += [[c + s * r for c, s in zip(p["center_m"], d)] for d in ([1, 1, 1], [-1, -1, -1])]
        elif p["kind"] == "capsule":
            r = p["radius_m"]
            for e in (p["a_m"], p["b_m"]):
                pts += [[c + s * r for c in e] for s in (1, -1)]
    a = np.array(pts)
    return float((a.max(axis=0) - a.min(axis=0)).min())


def shrunk_or_as_is(points, by):
    """A hull's points with every face moved in by `by`, or as they are where the hull is too
    thin for that (a sliver of a decomposed part)."""
    try:
        inner = urdf_hand.shrunk_hull(points, by)
    except Exception:  # scipy's Qhull refuses an empty or degenerate intersection
        return points
    return inner if len(inner) >= 4 and np.all(np.isfinite(inner)) else points


# A resting pose PyBullet reaches can be a balance no real object keeps: a blob dropped straight
# lands on one vertex with its centre of mass exactly above it and stays there (measured: four of
# set 0's blobs, their support one vertex, "at rest" by velocity), and a finger's first touch
# then topples it in one simulator and not the other (MuJoCo called every grasp of three of them
# an approach collision). Such an object is tilted by this much and settled again, about each
# horizontal axis in turn, until it rests on a face (or it is left out).
BALANCE_TILT_DEG = 3.0
SUPPORT_TOLERANCE_M = 0.0005
# The product of the support's spreads along and across itself (a rectangle's is a quarter of its
# area): below this, a point or a line.
MIN_SUPPORT_SPREAD_M2 = 1e-6


def balanced_on_a_point(geo, pose):
    """Whether the object at `pose` stands on a hull's single vertex or edge: the hull vertices
    within SUPPORT_TOLERANCE_M of its lowest point are a point or a line (MIN_SUPPORT_SPREAD_M2). Balls and
    capsules at the bottom rest on a point by their nature and are not balanced."""
    q, t = pose["orientation"], np.array(pose["position_m"])
    hull, lows = [], []
    for p in geo["parts"]:
        if p["kind"] == "hull":
            hull += [rotate(q, np.array(v)) + t for v in p["points_m"]]
        else:
            ends = [p["center_m"]] if p["kind"] == "ball" else [p["a_m"], p["b_m"]]
            lows.append(min((rotate(q, np.array(e)) + t)[2] for e in ends) - p["radius_m"])
    if not hull:
        return False
    hull = np.array(hull)
    zmin = hull[:, 2].min()
    if lows and min(lows) < zmin + SUPPORT_TOLERANCE_M:
        return False
    support = hull[hull[:, 2] < zmin + SUPPORT_TOLERANCE_M][:, :2]
    if len(support) < 3:
        return True
    s = np.linalg.svd(support - support.mean(axis=0), compute_uv=False)
    return float(s[0] * s[1]) / len(support) < MIN_SUPPORT_SPREAD_M2


class Bullet:
    def __init__(self):
        self.cid = pb.connect(pb.DIRECT)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=SOLVER_ITERATIONS,
                                     physicsClientId=self.cid)

    def reset_world(self):
        c = self.cid
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=SOLVER_ITERATIONS,
                                     physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        sx, sy = TABLE["size"]
        t = TABLE["thickness"]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, t / 2], physicsClientId=c)
        self.table = pb.createMultiBody(0, col, basePosition=[0, 0, -t / 2], physicsClientId=c)
        pb.changeDynamics(self.table, -1, lateralFriction=TABLE_FRICTION_COMBINED,
                          physicsClientId=c, **MARGIN)

    def add_object(self, geo, body_pose):
        """The object from graspsim's exported geometry. PyBullet's base frame is its inertial
        frame, so the parts are placed in it and the body's pose is converted both ways. With
        `INERTIA` "bullet" (the default, as docs/physics.md's figures were measured) the frame is
        the centre of mass on the body's axes, the mass spread over the parts and the moments
        Bullet's own estimate from each part's bounding box; with "graspsim" it takes graspsim's
        principal moments and axes (a URDF's stated tensor, the hull's exact one)."""
        c = self.cid
        com = np.array(geo["center_of_mass_m"])
        exact = INERTIA == "graspsim"
        frame = list(geo["inertia_frame"]) if exact else [0, 0, 0, 1]
        frame_inv = pb.invertTransform([0, 0, 0], frame)[1]

        def local(v):
            return rotate(frame_inv, np.array(v) - com)

        poss = []
        types, radii, lengths, verts_list, orns = [], [], [], [], []
        # Bullet pads a hull with its collision margin all round, graspsim's hulls have none. With
        # "shrunk" each hull is shrunk by the margin so that both simulate the same surface (as
        # the hands' hulls are in urdf_hand), unless the part is thinner than the fingertips'
        # clearance above the table (its margin is cut instead, below) or too thin to shrink.
        # The default keeps PyBullet's hulls as its users get them, padded.
        thin = not MARGIN and thinnest_m(geo) < THIN_M
        shrink = HULLS == "shrunk" and not MARGIN and not thin
        for p in geo["parts"]:
            if p["kind"] == "hull":
                pts = [local(v).tolist() for v in p["points_m"]]
                if shrink:
                    pts = shrunk_or_as_is(np.array(pts), BULLET_HULL_MARGIN_M).tolist()
                types.append(pb.GEOM_MESH)
                verts_list.append(pts)
                radii.append(0)
                lengths.append(0)
                poss.append([0, 0, 0])
                orns.append([0, 0, 0, 1])
            elif p["kind"] == "ball":
                types.append(pb.GEOM_SPHERE)
                verts_list.append([])
                radii.append(p["radius_m"])
                lengths.append(0)
                poss.append(local(p["center_m"]).tolist())
                orns.append([0, 0, 0, 1])
            elif p["kind"] == "capsule":
                a, b = local(p["a_m"]), local(p["b_m"])
                axis = b - a
                length = float(np.linalg.norm(axis))
                z = np.array([0, 0, 1.0])
                v = np.cross(z, axis / max(length, 1e-9))
                s = np.linalg.norm(v)
                if s < 1e-9:
                    q = [0, 0, 0, 1] if axis[2] >= 0 else [1, 0, 0, 0]
                else:
                    ang = math.atan2(s, float(z @ (axis / length)))
                    v = v / s
                    q = [*(v * math.sin(ang / 2)), math.cos(ang / 2)]
                types.append(pb.GEOM_CAPSULE)
                verts_list.append([])
                radii.append(p["radius_m"])
                lengths.append(length)
                poss.append(((a + b) / 2).tolist())
                orns.append(q)
        col_ids = []
        for i, ty in enumerate(types):
            if ty == pb.GEOM_MESH:
                col_ids.append(pb.createCollisionShape(pb.GEOM_MESH, vertices=verts_list[i],
                                                       collisionFramePosition=poss[i],
                                                       collisionFrameOrientation=orns[i], physicsClientId=c))
            elif ty == pb.GEOM_SPHERE:
                col_ids.append(pb.createCollisionShape(pb.GEOM_SPHERE, radius=radii[i],
                                                       collisionFramePosition=poss[i], physicsClientId=c))
            else:
                col_ids.append(pb.createCollisionShape(pb.GEOM_CAPSULE, radius=radii[i], height=lengths[i],
                                                       collisionFramePosition=poss[i],
                                                       collisionFrameOrientation=orns[i], physicsClientId=c))
        # One multi-body: the first part is the base, the rest are fixed links (a compound). With
        # graspsim's moments the base carries the whole mass and the links only their shapes (a
        # milligram each: Featherstone's fixed joints pass their contacts to the whole body).
        base = col_ids[0]
        n = len(col_ids) - 1
        m = geo["mass_kg"]
        base_mass, link_mass = (m, 1e-6) if exact else (m / len(col_ids), m / len(col_ids))
        body = pb.createMultiBody(
            baseMass=base_mass, baseCollisionShapeIndex=base,
            linkMasses=[link_mass] * n, linkCollisionShapeIndices=col_ids[1:],
            linkVisualShapeIndices=[-1] * n, linkPositions=[[0, 0, 0]] * n,
            linkOrientations=[[0, 0, 0, 1]] * n, linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n, linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=c)
        if exact:
            pb.changeDynamics(body, -1, localInertiaDiagonal=list(geo["principal_inertia_kgm2"]),
                              physicsClientId=c)
        # Bullet multiplies: pads of 1.0 meet the object at its own coefficient, so that is the
        # pads' pair, and the table's is divided by it.
        finger_pair, table_pair = pair_frictions(geo["friction"])
        # On a part thinner than the fingertips' clearance above the table the padding decides
        # the grasp (a 2.2 mm coin, padded, stands above a 3 mm fingertip and is pinched), so thin
        # parts get a margin of 0.1 mm: both sides then simulate the same thickness.
        margin = {"collisionMargin": THIN_MARGIN_M} if thin else MARGIN
        for link in range(-1, n):
            pb.changeDynamics(body, link, lateralFriction=finger_pair,
                              physicsClientId=c, **margin)
        pb.changeDynamics(self.table, -1, lateralFriction=table_pair / finger_pair,
                          physicsClientId=c, **MARGIN)
        self.com = com
        self.frame = frame
        self.frame_inv = frame_inv
        self.obj = body
        self.set_body_pose(body_pose)
        return body

    def set_body_pose(self, pose):
        """pose: graspsim body frame (position, quaternion xyzw)."""
        q = pose["orientation"]
        pos = np.array(pose["position_m"]) + rotate(q, self.com)
        pb.resetBasePositionAndOrientation(self.obj, pos.tolist(), quat_mul(q, self.frame),
                                           physicsClientId=self.cid)
        pb.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)

    def body_pose(self):
        pos, q_inertial = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
        q = quat_mul(q_inertial, self.frame_inv)
        return {"position_m": (np.array(pos) - rotate(q, self.com)).tolist(), "orientation": list(q)}

    def tilt(self, axis, degrees):
        """Turns the resting object about a horizontal axis through the table point under its
        centre of mass (the bottom of its bounding box), so that it does not sink into the table."""
        pos, q = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
        parts = range(-1, pb.getNumJoints(self.obj, physicsClientId=self.cid))
        bottom = min(pb.getAABB(self.obj, k, physicsClientId=self.cid)[0][2] for k in parts)
        pivot = np.array([pos[0], pos[1], bottom])
        half = math.radians(degrees) / 2
        r = [*(np.array(axis, dtype=float) * math.sin(half)), math.cos(half)]
        new_pos = pivot + rotate(r, np.array(pos) - pivot)
        pb.resetBasePositionAndOrientation(self.obj, new_pos.tolist(), quat_mul(r, q), physicsClientId=self.cid)
        pb.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)

    def rest(self, geo):
        """Settles the object just added to a resting pose it keeps: (that pose, whether there
        is one). Balanced on a point (`balanced_on_a_point`), it is tilted off it and settled
        again; at rest, it must stay within 2 mm for as long as a trial's approach takes."""
        at_rest = self.settle()
        rest = self.body_pose()
        for axis in ([1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]):
            if not balanced_on_a_point(geo, rest):
                break
            self.tilt(axis, BALANCE_TILT_DEG)
            # Off its point it may roll a while before a face comes down, and the fall can leave
            # it turning slowly about the vertical for ever (measured: 0.09 rad/s on one contact
            # point; Bullet has no spinning friction unless asked): up to three settles, the
            # velocity cleared between them.
            for _ in range(3):
                at_rest = self.settle()
                if at_rest:
                    break
                pb.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)
            rest = self.body_pose()
        at_rest = at_rest and not balanced_on_a_point(geo, rest)
        for _ in range(round(1.5 / DT)):
            pb.stepSimulation(physicsClientId=self.cid)
        drift = np.linalg.norm(np.array(self.body_pose()["position_m"]) - np.array(rest["position_m"]))
        # PyBullet's own settling may never end (its lying prisms start rolling by themselves and
        # roll off the table): then there is no resting pose to compare at.
        return rest, at_rest and drift <= 0.002 and rest["position_m"][2] >= -0.005

    def settle(self, max_s=5.0, quiet_s=0.25):
        quiet = 0
        prev = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
        for _ in range(int(max_s / DT)):
            pb.stepSimulation(physicsClientId=self.cid)
            now = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)
            lin = np.linalg.norm(np.array(now[0]) - np.array(prev[0])) / DT
            dq = quat_mul(now[1], pb.invertTransform([0, 0, 0], prev[1])[1])
            ang = 2 * math.asin(min(1.0, float(np.linalg.norm(dq[:3])))) / DT
            prev = now
            quiet = quiet + 1 if lin < 0.005 and ang < 0.05 else 0
            if quiet >= quiet_s / DT:
                return True
        return False

    def contact_force(self, link=None):
        kw = {} if link is None else {"linkIndexA": link}
        pts = pb.getContactPoints(bodyA=self.hand, bodyB=self.obj, physicsClientId=self.cid, **kw)
        return sum(p[9] for p in pts)

    def touching(self, link):
        return len(pb.getContactPoints(bodyA=self.hand, bodyB=self.obj, linkIndexA=link,
                                       physicsClientId=self.cid)) > 0

    # ------------------------------------------------ a hand from its URDF (urdf_hand.run_protocol)

    def spawn_hand(self, pos, quat, plan):
        """The description loaded with its base at the palm link's pose, every mimic joint
        geared to its finger's driven joint, the driven joints position-controlled at the motor
        limit, the other joints' default motors off."""
        c, hand = self.cid, self.urdf_hand
        self.hand, idx = hand.bullet_body(pb, c, pos, quat, BULLET_HULL_MARGIN_M, self.hand_dir)
        for link in range(-1, pb.getNumJoints(self.hand, physicsClientId=c)):
            pb.changeDynamics(self.hand, link, lateralFriction=FINGER_FRICTION, physicsClientId=c)
        for name, q in hand.initial_q(plan).items():
            pb.resetJointState(self.hand, idx[name], q, physicsClientId=c)
            if name not in plan["finger_joints"]:
                pb.setJointMotorControl2(self.hand, idx[name], pb.VELOCITY_CONTROL, force=0, physicsClientId=c)
        for name, driven, ratio in hand.couplings(plan["finger_joints"]):
            g = pb.createConstraint(self.hand, idx[driven], self.hand, idx[name], pb.JOINT_GEAR, [0, 1, 0],
                                    [0, 0, 0], [0, 0, 0], physicsClientId=c)
            pb.changeConstraint(g, gearRatio=-ratio, maxForce=1000, erp=1, physicsClientId=c)
        self.finger_idx = [idx[j] for j in plan["finger_joints"]]
        # Each pad is its joint's link and the links welded to it.
        link_of = {j["child"]: idx[j["name"]] for j in hand.joints if j["name"] in idx}
        self.pad_links = [[link_of[l] for l in hand.welded(hand.by_name[j]["child"])] for j in plan["pad_joints"]]
        self.max_force = plan["max_force"]
        self.set_finger_targets(plan["open_q"])
        # The constraint holds the base's link frame (Bullet's base frame is its centre of mass).
        info = pb.getDynamicsInfo(self.hand, -1, physicsClientId=c)
        link_in_com = pb.invertTransform(info[3], info[4])
        self.hand_cons = pb.createConstraint(self.hand, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], link_in_com[0],
                                             list(pos), parentFrameOrientation=link_in_com[1],
                                             childFrameOrientation=list(quat), physicsClientId=c)

    def hand_step(self, pos, quat):
        pb.changeConstraint(self.hand_cons, list(pos), jointChildFrameOrientation=list(quat), maxForce=2000,
                            physicsClientId=self.cid)
        pb.stepSimulation(physicsClientId=self.cid)

    def set_finger_targets(self, q):
        for j, qj in zip(self.finger_idx, q):
            pb.setJointMotorControl2(self.hand, j, pb.POSITION_CONTROL, targetPosition=float(qj),
                                     force=self.max_force, physicsClientId=self.cid)

    def hand_object_force(self):
        return self.contact_force()

    def pad_forces(self):
        return [sum(self.contact_force(l) for l in pad) for pad in self.pad_links]

    def pad_touch(self):
        return [any(self.touching(l) for l in pad) for pad in self.pad_links]

    def obj_pos(self):
        return np.array(pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.cid)[0])

    def finger_q(self):
        return [pb.getJointState(self.hand, j, physicsClientId=self.cid)[0] for j in self.finger_idx]

    def trial(self, grasp):
        """One grasp, graspsim's protocol; returns (success, reason, figures)."""
        c = self.cid
        yaw = math.radians(grasp["yaw_deg"])
        q = pb.getQuaternionFromEuler([0, 0, yaw])
        tip_z = grasp["fingertip_z_m"]
        tcp_z = tip_z + TIP_BELOW_TCP_M
        x, y = grasp["x_m"], grasp["y_m"]

        def palm_pos(z):
            return (np.array([x, y, z]) - rotate(q, TCP_IN_PALM)).tolist()
        pre_z = tcp_z + PREGRASP_M
        self.hand = pb.loadURDF(os.path.join(ROOT, "robots", "parallel_jaw.urdf"), palm_pos(pre_z), q,
                                physicsClientId=c)
        for link in (-1, 0, 1):
            pb.changeDynamics(self.hand, link, lateralFriction=FINGER_FRICTION,
                              physicsClientId=c, **MARGIN)
        cons = pb.createConstraint(self.hand, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                   palm_pos(pre_z), childFrameOrientation=q, physicsClientId=c)

        def move(z):
            pb.changeConstraint(cons, palm_pos(z), jointChildFrameOrientation=q, maxForce=2000,
                                physicsClientId=c)
        opening = min(max(grasp["opening_m"], 0.0), MAX_OPENING_M)
        q_open = (MAX_OPENING_M - opening) / 2.0

        def fingers(qf):
            for j in (0, 1):
                pb.setJointMotorControl2(self.hand, j, pb.POSITION_CONTROL, targetPosition=qf,
                                         force=MAX_FORCE_N, physicsClientId=c)
        for j in (0, 1):
            pb.resetJointState(self.hand, j, 0.0, physicsClientId=c)
        fingers(q_open)
        start = np.array(pb.getBasePositionAndOrientation(self.obj, physicsClientId=c)[0])
        for _ in range(round(0.3 / DT)):
            move(pre_z)
            pb.stepSimulation(physicsClientId=c)
        n = round(PREGRASP_M / DESCEND_MPS / DT)
        for k in range(1, n + 1):
            move(pre_z - PREGRASP_M * k / n)
            pb.stepSimulation(physicsClientId=c)
            moved = np.linalg.norm(np.array(pb.getBasePositionAndOrientation(self.obj, physicsClientId=c)[0]) - start)
            if self.contact_force() > APPROACH_FORCE_N or moved > APPROACH_MOVE_M:
                return False, "approach_collision", {}
        n = max(1, round((TRAVEL_M - q_open) / CLOSING_MPS / DT))
        for k in range(1, n + 1):
            fingers(q_open + (TRAVEL_M - q_open) * k / n)
            move(tcp_z)
            pb.stepSimulation(physicsClientId=c)
        for _ in range(round(GRIP_SETTLE_S / DT)):
            move(tcp_z)
            pb.stepSimulation(physicsClientId=c)
        if not (self.touching(0) or self.touching(1)):
            return False, "empty", {}
        z0 = pb.getBasePositionAndOrientation(self.obj, physicsClientId=c)[0][2]
        n = round(LIFT_S / DT)
        peak = 0.0
        for k in range(1, n + 1):
            move(tcp_z + LIFT_M * k / n)
            pb.stepSimulation(physicsClientId=c)
            peak = max(peak, self.contact_force(0), self.contact_force(1))
        for _ in range(round(HOLD_S / DT)):
            move(tcp_z + LIFT_M)
            pb.stepSimulation(physicsClientId=c)
            peak = max(peak, self.contact_force(0), self.contact_force(1))
        lift = pb.getBasePositionAndOrientation(self.obj, physicsClientId=c)[0][2] - z0
        ok = lift >= SUCCESS_LIFT_M and self.touching(0) and self.touching(1)
        return ok, ("held" if ok else "slipped"), {"lift_m": lift, "peak_finger_force_n": peak}


# ------------------------------------------------------------------------------------ grasps

def footprint_points(geo, pose):
    pts = []
    for p in geo["parts"]:
        if p["kind"] == "hull":
            pts += p["points_m"]
        else:
            cs = [p["center_m"]] if p["kind"] == "ball" else [p["a_m"], p["b_m"]]
            r = p["radius_m"]
            for cpt in cs:
                for a in np.linspace(0, 2 * math.pi, 16, endpoint=False):
                    for e in (-0.7, 0.0, 0.7):
                        pts.append([cpt[0] + r * math.cos(a) * math.cos(e), cpt[1] + r * math.sin(a) * math.cos(e),
                                    cpt[2] + r * math.sin(e)])
    q = pose["orientation"]
    world = np.array([rotate(q, v) for v in pts]) + np.array(pose["position_m"])
    return world[:, :2]


def make_grasps(geo, pose):
    xy = footprint_points(geo, pose)
    mean = xy.mean(axis=0)
    cov = np.cov((xy - mean).T)
    w, v = np.linalg.eigh(cov)
    narrow = v[:, 0]
    yaw0 = math.degrees(math.atan2(narrow[1], narrow[0]))

    def extent(deg):
        d = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        s = (xy - mean) @ d
        return float(s.max() - s.min()), float((s.max() + s.min()) / 2)

    def wrap(a):
        return (a + 90.0) % 180.0 - 90.0
    e0, c0 = extent(yaw0)
    perp = np.array([-math.sin(math.radians(yaw0)), math.cos(math.radians(yaw0))])
    _, cp = extent(yaw0 + 90)
    centre = mean + np.array([math.cos(math.radians(yaw0)), math.sin(math.radians(yaw0))]) * c0 + perp * cp
    grasps = []

    def g(kind, c, yaw, opening):
        grasps.append({"x_m": float(c[0]), "y_m": float(c[1]), "yaw_deg": float(wrap(yaw)),
                       "opening_m": float(min(opening, MAX_OPENING_M)), "kind": kind})
    g("centred", centre, yaw0, e0 + 0.02)
    g("rotated-45", centre, yaw0 + 45, extent(yaw0 + 45)[0] + 0.02)
    g("rotated-90", centre, yaw0 + 90, extent(yaw0 + 90)[0] + 0.02)
    g("off-centre-1cm", centre + perp * 0.01, yaw0, e0 + 0.02)
    g("off-centre-2cm", centre + perp * 0.02, yaw0, e0 + 0.02)
    g("tight", centre, yaw0, e0 + 0.004)
    return grasps


# ------------------------------------------------------------------------------------ report

def kappa(pairs):
    n = len(pairs)
    if n == 0:
        return float("nan")
    po = sum(a == b for a, b in pairs) / n
    pa = sum(a for a, _ in pairs) / n
    pb_ = sum(b for _, b in pairs) / n
    pe = pa * pb_ + (1 - pa) * (1 - pb_)
    return (po - pe) / (1 - pe) if pe < 1 else 1.0


def at_graspsim_heights(trials, gs_rows):
    """Each object's grasps, at the fingertip heights graspsim's rule chose, in graspsim's order."""
    rows = iter(gs_rows)
    out = []
    for t, geo in trials:
        grasps = []
        for k, g in enumerate(t["grasps"]):
            row = next(rows)
            assert row["id"] == t["id"] and row["grasp_index"] == k
            grasps.append(dict(g, fingertip_z_m=row["grasp"]["fingertip_z_m"]))
            if URDF_HAND is not None:
                grasps[-1]["hand"] = row["hand"]
        out.append((t, geo, grasps))
    return out


def pair_stats(rows_a, rows_b, ids):
    """Agreement and κ (with a bootstrap interval over objects) of two simulators' verdicts."""
    pairs = [(bool(a["success"]), bool(b["success"])) for a, b in zip(rows_a, rows_b)]
    by_id = {}
    for i, pp in zip(ids, pairs):
        by_id.setdefault(i, []).append(pp)
    rng = random.Random(0)
    keys = sorted(by_id)
    boots = []
    for _ in range(1000):
        sample = [pp for i in (rng.choice(keys) for _ in keys) for pp in by_id[i]]
        boots.append(kappa(sample))
    boots = sorted(x for x in boots if not math.isnan(x))
    n = max(1, len(pairs))
    return {"grasps": len(pairs), "agreement_pct": 100 * sum(a == b for a, b in pairs) / n,
            "kappa": kappa(pairs),
            "kappa_95ci": [boots[int(0.025 * len(boots))], boots[int(0.975 * len(boots)) - 1]] if boots else None,
            "held_pct": [100 * sum(a for a, _ in pairs) / n, 100 * sum(b for _, b in pairs) / n]}


def mujoco_report(gs_rows, pb_rows, mj_rows, mj_cpu_s):
    """The three-way comparison: each pair, and graspsim on the grasps both references agree on."""
    ids = [g["id"] for g in gs_rows]
    consensus = [k for k, (p, m) in enumerate(zip(pb_rows, mj_rows)) if bool(p["success"]) == bool(m["success"])]
    pick = lambda rows: [rows[k] for k in consensus]
    fams = {}
    for g, p, m in zip(gs_rows, pb_rows, mj_rows):
        f = fams.setdefault(g["id"].rsplit("-", 1)[0], [0, 0, 0, 0])
        f[0] += 1
        f[1] += bool(g["success"]) == bool(p["success"])
        f[2] += bool(g["success"]) == bool(m["success"])
        f[3] += bool(p["success"]) == bool(m["success"])
    return {
        "graspsim_vs_mujoco": pair_stats(gs_rows, mj_rows, ids),
        "pybullet_vs_mujoco": pair_stats(pb_rows, mj_rows, ids),
        "graspsim_vs_consensus": pair_stats(pick(gs_rows), pick(pb_rows), [ids[k] for k in consensus]),
        "consensus_grasps": len(consensus),
        "mujoco_reasons": count(m["reason"] for m in mj_rows),
        "mujoco_trials_per_cpu_s": len(mj_rows) / mj_cpu_s if mj_cpu_s > 0 else float("nan"),
        "per_family_agreement_pct": {f: {"grasps": v[0], "graspsim_pybullet": 100 * v[1] / v[0],
                                         "graspsim_mujoco": 100 * v[2] / v[0], "pybullet_mujoco": 100 * v[3] / v[0]}
                                     for f, v in fams.items()},
        "three_way": [{"id": g["id"], "kind": g.get("kind"), "graspsim": g["outcome"]["reason"],
                       "pybullet": p["reason"], "mujoco": m["reason"]}
                      for g, p, m in zip(gs_rows, pb_rows, mj_rows)
                      if len({bool(g["success"]), bool(p["success"]), bool(m["success"])}) > 1],
    }


def strata_report(gs_rows, pb_rows, mj_rows, out):
    """Agreement per stratum of the object's mass and friction (as graspsim simulated them):
    with PyBullet, and with both references where they agree."""
    props = {}
    for g in gs_rows:
        if g["id"] not in props:
            with open(os.path.join(out, "geometry", g["id"] + ".json")) as f:
                geo = json.load(f)
            props[g["id"]] = stratum(geo["mass_kg"], geo["friction"])
    cells = {}
    for k, (g, p) in enumerate(zip(gs_rows, pb_rows)):
        c = cells.setdefault(props[g["id"]], {"grasps": 0, "agree": 0, "objects": set(), "consensus": 0,
                                              "consensus_agree": 0})
        a, b = bool(g["success"]), bool(p["success"])
        c["grasps"] += 1
        c["agree"] += a == b
        c["objects"].add(g["id"])
        if mj_rows is not None and b == bool(mj_rows[k]["success"]):
            c["consensus"] += 1
            c["consensus_agree"] += a == b
    out_cells = []
    for (m, f), c in sorted(cells.items()):
        out_cells.append({"mass": m, "friction": f, "objects": len(c["objects"]), "grasps": c["grasps"],
                          "agreement_pct": 100 * c["agree"] / c["grasps"],
                          "consensus_grasps": c["consensus"],
                          "consensus_agreement_pct": (100 * c["consensus_agree"] / c["consensus"]
                                                      if c["consensus"] else None)})
    return out_cells


def report(gs_rows, pb_rows, gs_cpu_s, pb_cpu_s, out, unrested, mj=None, strata=None):
    by_id = {}
    pairs = []
    kinds = {}
    disagreements = []
    for g, p in zip(gs_rows, pb_rows):
        a, b = bool(g["success"]), bool(p["success"])
        pairs.append((a, b))
        by_id.setdefault(g["id"], []).append((a, b))
        kinds.setdefault(g.get("kind") or "?", []).append((a, b))
        if a != b:
            disagreements.append({"id": g["id"], "kind": g.get("kind"), "graspsim": g["outcome"]["reason"],
                                  "pybullet": p["reason"], "grasp": g["grasp"],
                                  "graspsim_peak_force_n": g["outcome"]["peak_grip_force_n"],
                                  "pybullet_figures": p.get("figures", {})})
    n = len(pairs)
    ids = sorted(by_id)
    stats = pair_stats(gs_rows, pb_rows, [g["id"] for g in gs_rows])
    agree = stats["agreement_pct"] / 100
    k = stats["kappa"]
    lo, hi = stats["kappa_95ci"]
    conf = {"both_held": sum(a and b for a, b in pairs), "graspsim_only": sum(a and not b for a, b in pairs),
            "pybullet_only": sum(b and not a for a, b in pairs), "both_failed": sum(not a and not b for a, b in pairs)}
    settle = {}
    for g in gs_rows:
        settle[g["id"]] = (g["settle"]["moved_mm"], g["settle"]["turned_deg"])
    moved = sorted(v[0] for v in settle.values())
    turned = sorted(v[1] for v in settle.values())
    rep = {
        "grasps": n, "objects": len(ids),
        "agreement_pct": 100 * agree, "kappa": k, "kappa_95ci": [lo, hi],
        "confusion": conf,
        "success_pct": {"graspsim": 100 * sum(a for a, _ in pairs) / n, "pybullet": 100 * sum(b for _, b in pairs) / n},
        "per_kind": {kk: {"grasps": len(v), "agreement_pct": 100 * sum(a == b for a, b in v) / len(v),
                          "graspsim_pct": 100 * sum(a for a, _ in v) / len(v),
                          "pybullet_pct": 100 * sum(b for _, b in v) / len(v)} for kk, v in kinds.items()},
        "trials_per_cpu_s": {"graspsim": n / gs_cpu_s, "pybullet": n / pb_cpu_s},
        "speed_ratio": (n / gs_cpu_s) / (n / pb_cpu_s),
        "settle_in_place": {"max_moved_mm": moved[-1], "max_turned_deg": turned[-1],
                            "objects_over_2mm_or_2deg": sum(1 for m, t in settle.values() if m > 2 or t > 2)},
        "graspsim_reasons": count(g["outcome"]["reason"] for g in gs_rows),
        "pybullet_reasons": count(p["reason"] for p in pb_rows),
        "graspsim_peak_finger_force_n_max": max(g["outcome"]["peak_grip_force_n"] for g in gs_rows),
        # The bound: a finger's peak contact force within 1.5 × its motor's limit.
        # (Not counted with --hand: a linkage's limit at the pads varies over its stroke.)
        "graspsim_trials_over_1_5x_force_limit": None if URDF_HAND is not None else sum(
            1 for g in gs_rows if g["outcome"]["peak_grip_force_n"] > 1.5 * MAX_FORCE_N),
        # The same bound on the push along the closing axis (what the motor works against).
        "graspsim_trials_squeeze_over_1_5x_force_limit": None if URDF_HAND is not None else sum(
            1 for g in gs_rows if g["outcome"].get("peak_squeeze_force_n", 0.0) > 1.5 * MAX_FORCE_N),
        "left_out_never_at_rest_in_pybullet": unrested,
        "disagreements": disagreements,
    }
    if mj is not None:
        rep["mujoco"] = mj
    if strata is not None:
        rep["strata"] = strata
    with open(os.path.join(out, "report.json"), "w") as f:
        json.dump(rep, f, indent=1)
    lines = [
        "| grasps | objects | agreement | Cohen's κ (95 % CI over objects) | graspsim held | PyBullet held | trials / CPU-s graspsim | PyBullet | ratio |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| {n} | {len(ids)} | {100 * agree:.1f} % | {k:.3f} ({lo:.2f}–{hi:.2f}) | {rep['success_pct']['graspsim']:.1f} % | "
        f"{rep['success_pct']['pybullet']:.1f} % | {n / gs_cpu_s:.1f} | {n / pb_cpu_s:.1f} | {rep['speed_ratio']:.1f}× |",
        "",
        "| grasp kind | grasps | agreement | graspsim held | PyBullet held |",
        "|---|---|---|---|---|",
    ]
    for kk in KINDS:
        if kk in rep["per_kind"]:
            v = rep["per_kind"][kk]
            lines.append(f"| {kk} | {v['grasps']} | {v['agreement_pct']:.1f} % | {v['graspsim_pct']:.1f} % | {v['pybullet_pct']:.1f} % |")
    lines += ["", f"confusion: {conf}", f"settled in place: {rep['settle_in_place']}",
              f"graspsim reasons: {rep['graspsim_reasons']}", f"PyBullet reasons: {rep['pybullet_reasons']}",
              (f"graspsim trials whose peak finger force exceeds 1.5 × {MAX_FORCE_N:g} N: "
               f"{rep['graspsim_trials_over_1_5x_force_limit']} of {n} "
               f"(along the closing axis: {rep['graspsim_trials_squeeze_over_1_5x_force_limit']})")
              if URDF_HAND is None else f"graspsim's highest peak pad force: "
              f"{rep['graspsim_peak_finger_force_n_max']:.0f} N",
              f"left out (never at rest in PyBullet): {unrested}", "", "disagreements:"]
    for d in disagreements:
        lines.append(f"- {d['id']} {d['kind']}: graspsim {d['graspsim']}, PyBullet {d['pybullet']}")
    if mj is not None:
        row = lambda name, st: (f"| {name} | {st['grasps']} | {st['agreement_pct']:.1f} % | {st['kappa']:.3f} "
                                f"({st['kappa_95ci'][0]:.2f}–{st['kappa_95ci'][1]:.2f}) |")
        lines += ["", "MuJoCo (a second reference):", "",
                  "| simulators | grasps | agreement | Cohen's κ (95 % CI over objects) |", "|---|---|---|---|",
                  row("graspsim – PyBullet", pair_stats(gs_rows, pb_rows, [g["id"] for g in gs_rows])),
                  row("graspsim – MuJoCo", mj["graspsim_vs_mujoco"]),
                  row("PyBullet – MuJoCo", mj["pybullet_vs_mujoco"]),
                  row("graspsim – both references, where they agree", mj["graspsim_vs_consensus"]),
                  "", f"MuJoCo held {mj['graspsim_vs_mujoco']['held_pct'][1]:.1f} %, "
                  f"{mj['mujoco_trials_per_cpu_s']:.1f} trials / CPU-s; reasons {mj['mujoco_reasons']}",
                  "", "| family | grasps | graspsim–PyBullet | graspsim–MuJoCo | PyBullet–MuJoCo |", "|---|---|---|---|---|"]
        for f, v in mj["per_family_agreement_pct"].items():
            lines.append(f"| {f} | {v['grasps']} | {v['graspsim_pybullet']:.0f} % | {v['graspsim_mujoco']:.0f} % | "
                         f"{v['pybullet_mujoco']:.0f} % |")
        lines += ["", "where the three differ (graspsim / PyBullet / MuJoCo):"]
        for d in mj["three_way"]:
            lines.append(f"- {d['id']} {d['kind']}: {d['graspsim']} / {d['pybullet']} / {d['mujoco']}")
    if strata is not None:
        lines += ["", "By the object's mass and friction:", "",
                  "| mass | friction | objects | grasps | graspsim–PyBullet | graspsim – both references where they agree |",
                  "|---|---|---|---|---|---|"]
        for c in strata:
            cons = ("-" if c["consensus_agreement_pct"] is None
                    else f"{c['consensus_agreement_pct']:.1f} % of {c['consensus_grasps']}")
            lines.append(f"| {c['mass']} | {c['friction']} | {c['objects']} | {c['grasps']} | "
                         f"{c['agreement_pct']:.1f} % | {cons} |")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines[:12]))
    return rep


def count(it):
    out = {}
    for x in it:
        out[x] = out.get(x, 0) + 1
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--graspsim", default=os.path.join(ROOT, "target", "release", "graspsim"))
    ap.add_argument("--out", default=os.path.join(ROOT, "logs", "crosscheck"))
    ap.add_argument("--small", action="store_true", help="a quick set (CI): 15 objects, 90 grasps")
    ap.add_argument("--suite", help="graspsim takes its physics and protocol from this suite")
    ap.add_argument("--set-seed", type=int, default=0,
                    help="0: the object set docs/physics.md reports; another: new family instances, blobs and "
                         "multi-part URDFs (a held-out set for settings chosen on set 0)")
    ap.add_argument("--reuse-trials", action="store_true",
                    help="keep OUT/trials.jsonl (resting poses and grasps) from an earlier run")
    ap.add_argument("--reuse-pybullet", action="store_true",
                    help="keep OUT/pybullet.jsonl from an earlier run on the same trials (graspsim side only)")
    ap.add_argument("--mujoco", action="store_true",
                    help="run the same grasps in MuJoCo too (needs the mujoco package): a second reference")
    ap.add_argument("--reuse-mujoco", action="store_true",
                    help="keep OUT/mujoco.jsonl from an earlier run on the same trials")
    ap.add_argument("--min-agreement", type=float, default=None,
                    help="exit 1 when agreement (%%) falls below this")
    ap.add_argument("--pybullet-inertia", choices=["bullet", "graspsim"], default="bullet",
                    help="PyBullet's moments of inertia: Bullet's own estimate from each part's bounding box "
                         "(as docs/physics.md's figures were measured) or graspsim's exact ones")
    ap.add_argument("--pybullet-hulls", choices=["padded", "shrunk"], default="padded",
                    help="PyBullet's object hulls: as given, padded by Bullet's 1 mm collision margin (as "
                         "docs/physics.md's figures were measured), or shrunk by it so that hull and margin "
                         "are graspsim's surface")
    ap.add_argument("--min-kappa", type=float, default=None, help="exit 1 when κ falls below this")
    ap.add_argument("--properties", action="store_true",
                    help="draw every object's mass (0.03–1 kg) and friction (0.3–1.0), move every other "
                         "one's centre of mass up to 2 cm, add thin parts; report agreement per stratum")
    ap.add_argument("--hand", help="a graspsim gripper config (e.g. robots/robotiq_2f85_ros.toml): graspsim runs "
                                   "the grasps with it, and both references load its URDF themselves "
                                   "(tools/crosscheck/urdf_hand.py); default: robots/parallel_jaw.urdf as written here")
    args = ap.parse_args()
    global INERTIA, HULLS, URDF_HAND, URDF_HAND_PLAN
    INERTIA = args.pybullet_inertia
    HULLS = args.pybullet_hulls
    out = os.path.abspath(args.out)
    hand_args = []
    if args.hand:
        import tomllib
        with open(args.hand, "rb") as f:
            config = tomllib.load(f)
        URDF_HAND = urdf_hand.UrdfHand(os.path.join(os.path.dirname(os.path.abspath(args.hand)), config["urdf"]),
                                       config["palm_link"])
        hand_args = ["--gripper", os.path.abspath(args.hand)]
    os.makedirs(os.path.join(out, "geometry"), exist_ok=True)

    lines = make_objects(out, args.small, args.set_seed)
    if args.properties:
        lines = draw_properties(lines, args.set_seed)

    def export_geometry():
        with open(os.path.join(out, "objects.jsonl"), "w") as f:
            for l in lines:
                f.write(json.dumps({k: v for k, v in l.items() if k != "com_draw"}) + "\n")
        subprocess.run([args.graspsim, "trials", os.path.join(out, "objects.jsonl"), "--geometry",
                        os.path.join(out, "geometry"), "--out", os.path.join(out, "objects.out.jsonl")],
                       check=True, cwd=ROOT)

    export_geometry()
    if any("com_draw" in l for l in lines):
        # The offsets need the shapes' bounds, which the first export gave.
        lines = com_offsets(lines, os.path.join(out, "geometry"))
        export_geometry()

    sim = Bullet()
    if URDF_HAND is not None:
        sim.urdf_hand = URDF_HAND
        sim.hand_dir = os.path.join(out, "pybullet-hand")  # the copy of the description it loads
        urdf_hand.P.update({k: v for k, v in globals().items() if k.isupper()})
    trials = []
    unrested = []
    trials_path = os.path.join(out, "trials.jsonl")
    if args.reuse_trials and os.path.exists(trials_path):
        # The resting poses and grasps of an earlier run (to vary one simulator's settings alone).
        with open(trials_path) as f:
            for x in f:
                t = json.loads(x)
                with open(os.path.join(out, "geometry", t["id"] + ".json")) as g:
                    trials.append((t, json.load(g)))
        with open(os.path.join(out, "unrested.json")) as f:
            unrested = json.load(f)
        lines = []
    for l in lines:
        with open(os.path.join(out, "geometry", l["id"] + ".json")) as f:
            geo = json.load(f)
        sim.reset_world()
        sim.add_object(geo, geo["initial_pose"])
        rest, at_rest = sim.rest(geo)
        if not at_rest:
            unrested.append(l["id"])
            continue
        t = dict(l)
        t["pose"] = rest
        t["settle"] = "in_place"
        t["grasps"] = make_grasps(geo, rest)
        trials.append((t, geo))
    if lines:
        with open(trials_path, "w") as f:
            for t, _ in trials:
                f.write(json.dumps(t) + "\n")
        with open(os.path.join(out, "unrested.json"), "w") as f:
            json.dump(unrested, f)

    gs_out = os.path.join(out, "graspsim.jsonl")
    extra = ["--suite", os.path.abspath(args.suite)] if args.suite else []
    subprocess.run([args.graspsim, "trials", os.path.join(out, "trials.jsonl"), "--jobs", "1", "--out", gs_out]
                   + extra + hand_args, check=True, cwd=ROOT)
    with open(gs_out) as f:
        gs_rows = [json.loads(x) for x in f if x.strip()]
    if URDF_HAND is not None:
        URDF_HAND_PLAN = gs_rows[0]["hand"]
    gs_cpu = sum(r["outcome"]["wall_ms"] for r in gs_rows) / 1000.0

    pb_rows = []
    pb_cpu = 0.0
    pb_path = os.path.join(out, "pybullet.jsonl")
    if args.reuse_pybullet and os.path.exists(pb_path):
        with open(pb_path) as f:
            pb_rows = [json.loads(x) for x in f if x.strip()]
        pb_cpu = pb_rows[0].get("cpu_s_total", float("nan"))
        trials = []
    for t, geo, grasps in at_graspsim_heights(trials, gs_rows):
        sim.reset_world()
        sim.add_object(geo, t["pose"])
        sim.settle()
        state = pb.saveState(physicsClientId=sim.cid)
        for k, grasp in enumerate(grasps):
            c0 = time.process_time()
            pb.restoreState(stateId=state, physicsClientId=sim.cid)
            if URDF_HAND is None:
                ok, reason, fig = sim.trial(grasp)
            else:
                ok, reason, fig = urdf_hand.run_protocol(sim, grasp, grasp["hand"])
            pb.removeBody(sim.hand, physicsClientId=sim.cid)
            pb_cpu += time.process_time() - c0
            pb_rows.append({"id": t["id"], "grasp_index": k, "kind": grasp["kind"], "success": ok, "reason": reason,
                            "figures": fig})
        pb.removeState(state, physicsClientId=sim.cid)
    if trials:
        pb_rows[0]["cpu_s_total"] = pb_cpu
        with open(pb_path, "w") as f:
            for r in pb_rows:
                f.write(json.dumps(r) + "\n")
    mj = None
    if args.mujoco:
        mj_path = os.path.join(out, "mujoco.jsonl")
        if args.reuse_mujoco and os.path.exists(mj_path):
            with open(mj_path) as f:
                mj_rows = [json.loads(x) for x in f if x.strip()]
            mj_cpu = mj_rows[0].get("cpu_s_total", float("nan"))
        else:
            import mujoco_side
            with open(trials_path) as f:
                all_trials = []
                for x in f:
                    t = json.loads(x)
                    with open(os.path.join(out, "geometry", t["id"] + ".json")) as g:
                        all_trials.append((t, json.load(g)))
            proto = {k: v for k, v in globals().items() if k.isupper()}
            mj_rows, mj_cpu = mujoco_side.run(at_graspsim_heights(all_trials, gs_rows), proto)
            mj_rows[0]["cpu_s_total"] = mj_cpu
            with open(mj_path, "w") as f:
                for r in mj_rows:
                    f.write(json.dumps(r) + "\n")
        mj = mujoco_report(gs_rows, pb_rows, mj_rows, mj_cpu)
    strata = strata_report(gs_rows, pb_rows, mj_rows if args.mujoco else None, out) if args.properties else None
    rep = report(gs_rows, pb_rows, gs_cpu, pb_cpu, out, unrested, mj, strata)
    bad = []
    if args.min_agreement is not None and rep["agreement_pct"] < args.min_agreement:
        bad.append(f"agreement {rep['agreement_pct']:.1f} % < {args.min_agreement} %")
    if args.min_kappa is not None and rep["kappa"] < args.min_kappa:
        bad.append(f"kappa {rep['kappa']:.3f} < {args.min_kappa}")
    if bad:
        print("crosscheck FAILED: " + "; ".join(bad), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()

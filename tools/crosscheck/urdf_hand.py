"""A hand from its own URDF in both references: the cross-check with linkage hands (the real
Robotiq 2F-85, `--hand robots/robotiq_2f85_ros.toml`).

The references read the description themselves: links, joints, collision meshes (each mesh one
convex hull, as graspsim's default "hull" and as both references collide meshes) and inertials.
A URDF's `<mimic>` joints become each reference's own coupling: in PyBullet a gear constraint
(`JOINT_GEAR`) per mimic joint, in MuJoCo a joint equality (`polycoef`). The loop a 2F-85 finger
closes (inner knuckle to fingertip) needs no further joint there: on the stroke the mimics state,
the gears hold the same one-degree-of-freedom motion and pass the same work.

What graspsim decides and the references take as given (`graspsim trials` writes it per grasp, in
`hand`): where the palm link is at the grasp height, the fingers' driven joints, their values
opened for the grasp and closed, the closing speed and the motor limit. As in graspsim, each
finger's driven joint has a motor of its own (the partner's target by its mimic), and each other
mimic joint follows its own finger's driven joint. graspsim's trial protocol, one copy for both
references: `run_protocol`.
"""

import math
import os
import xml.etree.ElementTree as ET

import numpy as np

P = {}


def _vec(s, n=3, default=0.0):
    if s is None:
        return [default] * n
    return [float(x) for x in s.split()]


class UrdfHand:
    def __init__(self, urdf_path, palm_link):
        """`palm_link`: the link the config names, the hand's root here as in graspsim (links
        above it, a ROS "world" and the 2F-140's turned mounting link, are left out: graspsim
        gives the palm link's own pose)."""
        self.path = os.path.abspath(urdf_path)
        # package:// paths resolve against the URDF's own folder's ancestors (graspsim's default).
        search_dirs, d = [], os.path.dirname(self.path)
        while d != os.path.dirname(d):
            search_dirs.append(d)
            d = os.path.dirname(d)
        self.search_dirs = search_dirs
        root = ET.parse(self.path).getroot()
        self.links = {}
        for l in root.findall("link"):
            cols = []
            for c in l.findall("collision"):
                o = c.find("origin")
                frame = {"xyz": _vec(None if o is None else o.get("xyz")),
                         "rpy": _vec(None if o is None else o.get("rpy"))}
                m, box = c.find("geometry/mesh"), c.find("geometry/box")
                if m is not None:
                    cols.append({"file": self._resolve(m.get("filename"), search_dirs),
                                 "scale": _vec(m.get("scale"), default=1.0), **frame})
                elif box is not None:
                    # A box (the 2F-140's pads): its sides as written.
                    cols.append({"box": _vec(box.get("size")), **frame})
                else:
                    raise ValueError(f"{urdf_path}: link {l.get('name')}: only mesh and box collisions are read here")
            inertial = None
            i = l.find("inertial")
            if i is not None:
                o = i.find("origin")
                t = i.find("inertia")
                inertial = {"xyz": _vec(None if o is None else o.get("xyz")),
                            "rpy": _vec(None if o is None else o.get("rpy")),
                            "mass": float(i.find("mass").get("value")),
                            "inertia": [float(t.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]}
            self.links[l.get("name")] = {"collisions": cols, "inertial": inertial}
        self.joints = []
        for j in root.findall("joint"):
            o = j.find("origin")
            lim = j.find("limit")
            mim = j.find("mimic")
            self.joints.append({
                "name": j.get("name"), "type": j.get("type"),
                "parent": j.find("parent").get("link"), "child": j.find("child").get("link"),
                "xyz": _vec(None if o is None else o.get("xyz")),
                "rpy": _vec(None if o is None else o.get("rpy")),
                "axis": [1.0, 0.0, 0.0] if j.find("axis") is None else _vec(j.find("axis").get("xyz")),
                "limit": None if lim is None else (float(lim.get("lower", 0)), float(lim.get("upper", 0))),
                "mimic": None if mim is None else (mim.get("joint"), float(mim.get("multiplier", 1.0)),
                                                   float(mim.get("offset", 0.0))),
            })
        children = {j["child"] for j in self.joints}
        roots = [n for n in self.links if n not in children]
        if len(roots) != 1:
            raise ValueError(f"{urdf_path}: {len(roots)} root links")
        if palm_link not in self.links:
            raise ValueError(f"{urdf_path}: no link {palm_link}")
        self.root = palm_link
        self.by_name = {j["name"]: j for j in self.joints}
        self._written = set()  # the PyBullet copies written (bullet_body)

    @staticmethod
    def _resolve(uri, search_dirs):
        rel = uri[len("package://"):] if uri.startswith("package://") else uri
        for d in search_dirs:
            p = os.path.join(d, rel)
            if os.path.exists(p):
                return os.path.abspath(p)
        raise FileNotFoundError(f"mesh {uri} not found under {search_dirs}")

    def couplings(self, finger_joints):
        """Each mimic joint that is not a driven one, with the driven joint of its own finger and
        the ratio q_joint = ratio × q_driven (from both joints' mimics of their common leader)."""
        mult = {}
        for j in self.joints:
            if j["mimic"] is not None:
                lead, k, off = j["mimic"]
                if abs(off) > 1e-12:
                    raise ValueError(f"joint {j['name']}: mimic offsets are not supported here")
                mult[j["name"]] = (lead, k)
        leader = {mult[f][0] if f in mult else f for f in finger_joints}
        if len(leader) != 1:
            raise ValueError("the two finger joints do not mimic one leader")
        leader = leader.pop()
        k_of = lambda name: 1.0 if name == leader else mult[name][1]
        side = self._sides(finger_joints)
        out = []
        for name, (lead, k) in mult.items():
            if name in finger_joints:
                continue
            if lead != leader:
                raise ValueError(f"joint {name} mimics {lead}, not the hand's leader {leader}")
            f = side[name]
            out.append((name, finger_joints[f], k / k_of(finger_joints[f])))
        return out

    def _sides(self, finger_joints):
        """Which finger each joint belongs to: the one whose driven joint it hangs below, else (a
        joint on the palm, like an inner knuckle) the one whose driven joint lies nearer."""
        below = {}
        for f, fj in enumerate(finger_joints):
            stack = [self.by_name[fj]["child"]]
            while stack:
                link = stack.pop()
                for j in self.joints:
                    if j["parent"] == link:
                        below[j["name"]] = f
                        stack.append(j["child"])
        for j in self.joints:
            if j["name"] not in below and j["mimic"] is not None and j["name"] not in finger_joints:
                d = [np.linalg.norm(np.array(j["xyz"]) - np.array(self.by_name[fj]["xyz"])) for fj in finger_joints]
                below[j["name"]] = int(np.argmin(d))
        return below

    def welded(self, link):
        """`link` and the links fixed to it (the 2F-140's pad boxes hang from its inner fingers on
        fixed joints): one rigid body, which graspsim merges and each reference keeps apart."""
        out = [link]
        for j in self.joints:
            if j["parent"] == link and j["type"] == "fixed":
                out += self.welded(j["child"])
        return out

    def initial_q(self, plan):
        """Every moving joint's value with the fingers opened as `plan` says."""
        q = dict(zip(plan["finger_joints"], plan["open_q"]))
        for name, driven, ratio in self.couplings(plan["finger_joints"]):
            q[name] = ratio * q[driven]
        return q

    # ------------------------------------------------------------------------------ PyBullet

    def bullet_body(self, pb, cid, pos, quat, margin, workdir):
        """The description loaded by PyBullet's own URDF reader (so that its joints keep their
        limits: a multi-body built with createMultiBody has none, and measured, a 2F-85 finger
        pushed by an object then swung up to 0.17 rad past its open limit while the other closed
        fully), from a copy written to `workdir` that differs in three things:
        - it starts at the palm link (graspsim gives that link's pose; links above it, a ROS
          "world" and the 2F-140's turned mount, are left out);
        - each mesh is its convex hull shrunk by Bullet's collision margin (`margin`), written as
          OBJ, so that hull and margin together are the mesh's surface. Bullet pads every hull
          with its margin (1 mm), and changeDynamics sets it on a multi-body's base only, not its
          links (measured: the 2F-85's pads' gap read 83.0 mm where the description has 85.0,
          and the "tight" grasps' 2 mm a side became approach collisions);
        - a link without an inertial gets a gram (Bullet's default, a kilogram, would weigh the
          2F-140's pads down).
        Masses are the URDF's, the moments Bullet's own estimate from the shapes (its URDF
        reader's default). The copy is written once per folder. Returns the body and each
        joint's index."""
        path = os.path.join(workdir, "hand.urdf")
        if path not in self._written:
            self._write_bullet_copy(workdir, path, margin)
            self._written.add(path)
        body = pb.loadURDF(path, list(pos), list(quat), physicsClientId=cid)
        idx = {pb.getJointInfo(body, k, physicsClientId=cid)[1].decode(): k
               for k in range(pb.getNumJoints(body, physicsClientId=cid))}
        return body, idx

    def _write_bullet_copy(self, workdir, path, margin):
        os.makedirs(workdir, exist_ok=True)
        keep, stack = {self.root}, [self.root]
        while stack:
            link = stack.pop()
            for j in self.joints:
                if j["parent"] == link:
                    keep.add(j["child"])
                    stack.append(j["child"])
        root = ET.parse(self.path).getroot()
        for el in list(root):
            if el.tag == "link" and el.get("name") not in keep:
                root.remove(el)
            elif el.tag == "joint" and el.find("child").get("link") not in keep - {self.root}:
                root.remove(el)
            elif el.tag not in ("link", "joint"):
                root.remove(el)
        written = {}
        for l in root.findall("link"):
            for v in l.findall("visual"):
                l.remove(v)
            # The collisions as __init__ read them (mesh files resolved, scales parsed), in order.
            for c, parsed in zip(l.findall("collision"), self.links[l.get("name")]["collisions"]):
                m = c.find("geometry/mesh")
                if m is None:
                    continue
                key = (parsed["file"], tuple(parsed["scale"]))
                if key not in written:
                    pts = shrunk_hull(stl_points(parsed["file"]) * np.array(parsed["scale"]), margin)
                    written[key] = os.path.join(workdir, f"hull{len(written)}.obj")
                    write_obj(written[key], pts)
                m.set("filename", written[key])
                m.attrib.pop("scale", None)
            if l.find("inertial") is None:
                i = ET.SubElement(l, "inertial")
                ET.SubElement(i, "mass", value="0.001")
                ET.SubElement(i, "inertia", ixx="1e-9", iyy="1e-9", izz="1e-9", ixy="0", ixz="0", iyz="0")
        ET.ElementTree(root).write(path)

    # -------------------------------------------------------------------------------- MuJoCo

    def mjcf(self, plan, pad_friction, solref):
        """(assets, the hand's body tree, equalities, actuators, each pad's body names) for MuJoCo:
        bodies nested as the URDF's joints nest links, hinge and slide joints, a mesh asset per
        collision mesh, the links' inertials, an equality per mimic joint relative to its finger's
        driven joint, a position actuator on each driven joint at the motor limit."""
        assets, seen = [], {}

        def mesh_name(c):
            key = (c["file"], tuple(c["scale"]))
            if key not in seen:
                seen[key] = f"hm{len(seen)}"
                assets.append(f'<mesh name="{seen[key]}" file="{c["file"]}" scale="{_f(c["scale"])}"/>')
            return seen[key]

        def quat(rpy):
            r, p, y = rpy
            cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                                      math.cos(y / 2), math.sin(y / 2))
            return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                    cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]

        def link_xml(name):
            l = self.links[name]
            out = []
            i = l["inertial"]
            if i is not None and i["mass"] > 0:
                ixx, iyy, izz, ixy, ixz, iyz = i["inertia"]
                # The tensor is given in the inertial origin's frame: turned into the link's.
                t = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
                r = rpy_matrix(i["rpy"])
                t = r @ t @ r.T
                out.append(f'<inertial pos="{_f(i["xyz"])}" mass="{i["mass"]:.9g}" '
                           f'fullinertia="{_f([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])}"/>')
            for c in l["collisions"]:
                shape = (f'type="box" size="{_f([x / 2 for x in c["box"]])}"' if "box" in c
                         else f'type="mesh" mesh="{mesh_name(c)}"')
                out.append(f'<geom {shape} pos="{_f(c["xyz"])}" quat="{_f(quat(c["rpy"]))}" '
                           f'class="urdfhand" name="g-{name}-{len(out)}"/>')
            for j in self.joints:
                if j["parent"] != name:
                    continue
                body = [f'<body name="{j["child"]}" pos="{_f(j["xyz"])}" quat="{_f(quat(j["rpy"]))}">']
                if j["type"] in ("revolute", "continuous", "prismatic"):
                    kind = "slide" if j["type"] == "prismatic" else "hinge"
                    rng = f' range="{j["limit"][0]:.9g} {j["limit"][1]:.9g}" limited="true"' if j["limit"] else ""
                    body.append(f'<joint name="{j["name"]}" type="{kind}" axis="{_f(j["axis"])}"{rng} '
                                f'armature="{P["ARMATURE_KGM2"]:.9g}"/>')
                body.append(link_xml(j["child"]))
                body.append("</body>")
                out.append("".join(body))
            return "".join(out)

        tree = link_xml(self.root)
        eqs = "".join(f'<joint joint1="{name}" joint2="{driven}" polycoef="0 {ratio:.9g} 0 0 0" solref="{solref:.9g} 1"/>'
                      for name, driven, ratio in self.couplings(plan["finger_joints"]))
        acts = ""
        for fj in plan["finger_joints"]:
            lo, hi = self.by_name[fj]["limit"]
            f = plan["max_force"]
            acts += (f'<position name="{fj}" joint="{fj}" kp="{P["HAND_KP"]:.9g}" kv="{P["HAND_KV"]:.9g}" '
                     f'forcerange="-{f:.9g} {f:.9g}" forcelimited="true" ctrlrange="{lo:.9g} {hi:.9g}" ctrllimited="true"/>')
        pads = [self.welded(self.by_name[j]["child"]) for j in plan["pad_joints"]]
        default = f'<default class="urdfhand"><geom friction="{pad_friction:.9g} 0.005 0.0001" density="0" contype="1" conaffinity="2"/></default>'
        return "".join(assets), tree, eqs, acts, pads, default


def write_obj(path, points):
    """A convex point set as an OBJ of its hull's triangles."""
    from scipy.spatial import ConvexHull
    hull = ConvexHull(points)
    with open(path, "w") as f:
        for p in points:
            f.write(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n")
        for t in hull.simplices:
            f.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")


def stl_points(path):
    """An STL file's distinct vertices (binary or ASCII)."""
    with open(path, "rb") as f:
        data = f.read()
    n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else 0
    if len(data) == 84 + 50 * n:
        tri = np.frombuffer(data[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
        pts = tri["v"].reshape(-1, 3).astype(float)
    else:
        pts = np.array([[float(x) for x in line.split()[1:4]] for line in data.decode().splitlines()
                        if line.strip().startswith("vertex")])
    return np.unique(pts, axis=0)


def shrunk_hull(points, by):
    """The vertices of the convex hull of `points` with every face moved in by `by` metres."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection
    hull = ConvexHull(points)
    eq = hull.equations.copy()  # n·x + d <= 0 inside
    eq[:, 3] += by
    inside = points[hull.vertices].mean(axis=0)
    return HalfspaceIntersection(eq, inside).intersections


def rpy_matrix(rpy):
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _f(v):
    return " ".join(f"{x:.9g}" for x in v)


def run_protocol(sim, grasp, plan):
    """graspsim's trial, step by step, on `sim` (a reference with the hand loaded): the palm
    link placed where graspsim put it, the pre-grasp, the descent with its approach check, the
    fingers' targets ramped closed at the closing speed, the grip settled, the lift and the hold.
    Returns (success, reason, figures)."""
    dt = P["DT"]
    pose = plan["palm_link_pose"]
    at = np.array(pose["position_m"])
    quat = pose["orientation"]
    pre = P["PREGRASP_M"]
    sim.spawn_hand(at + [0, 0, pre], quat, plan)
    start = sim.obj_pos()
    for _ in range(round(0.3 / dt)):
        sim.hand_step(at + [0, 0, pre], quat)
    n = round(pre / P["DESCEND_MPS"] / dt)
    for k in range(1, n + 1):
        sim.hand_step(at + [0, 0, pre * (1 - k / n)], quat)
        if sim.hand_object_force() > P["APPROACH_FORCE_N"] or np.linalg.norm(sim.obj_pos() - start) > P["APPROACH_MOVE_M"]:
            return False, "approach_collision", {}
    q0, q1 = np.array(plan["open_q"]), np.array(plan["closed_q"])
    n = max(1, round(abs(q1[0] - q0[0]) / plan["closing_speed"] / dt))
    for k in range(1, n + 1):
        sim.set_finger_targets(q0 + (q1 - q0) * k / n)
        sim.hand_step(at, quat)
    sim.set_finger_targets(q1)
    for _ in range(round(P["GRIP_SETTLE_S"] / dt)):
        sim.hand_step(at, quat)
    if not any(sim.pad_touch()):
        return False, "empty", {}
    z0 = sim.obj_pos()[2]
    n = round(P["LIFT_S"] / dt)
    peak = 0.0
    for k in range(1, n + 1):
        sim.hand_step(at + [0, 0, P["LIFT_M"] * k / n], quat)
        peak = max(peak, *sim.pad_forces())
    for _ in range(round(P["HOLD_S"] / dt)):
        sim.hand_step(at + [0, 0, P["LIFT_M"]], quat)
        peak = max(peak, *sim.pad_forces())
    lift = float(sim.obj_pos()[2] - z0)
    ok = bool(lift >= P["SUCCESS_LIFT_M"] and all(sim.pad_touch()))
    return ok, ("held" if ok else "slipped"), {"lift_m": lift, "peak_finger_force_n": float(peak),
                                               "closing_q": [float(x) for x in sim.finger_q()]}

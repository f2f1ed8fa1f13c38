"""The cross-check's second reference: the same objects, grasps and protocol in MuJoCo.

MuJoCo shares no code with Bullet or rapier: soft constraints solved by Newton's method instead of
an impulse solver, elliptic friction cones, its own convex-hull collision (MPR/GJK with multiple
contact points per pair). Where PyBullet and MuJoCo agree with each other and graspsim does not,
graspsim is the outlier; where graspsim sides with one of them, the reference is split.

Built from graspsim's exported geometry (`graspsim trials --geometry`): one convex hull per part
(MuJoCo takes the hull of a vertex-only mesh), balls and capsules as such, the body's mass,
centre of mass and principal inertia as graspsim computed them. The hand is robots/parallel_jaw.urdf
written out by hand: a palm welded to a target moved pose by pose (as PyBullet's palm follows a fixed constraint),
two fingers on slide joints driven by position actuators (kp 5000, kv 50, the config's motor)
whose force is limited to 40 N.
"""

import math
import os
import time

import mujoco
import numpy as np

import urdf_hand

# Filled in from crosscheck.py (one protocol, one place).
P = {}

FINGER_HALF = (0.005, 0.01, 0.025)
PALM_HALF = (0.06, 0.02, 0.015)
FINGER_JOINT_X = 0.045
FINGER_JOINT_Z = -0.015


# MuJoCo's default contact time constant (0.02 s) is meant for 2 ms steps; at 1/240 s it lets a
# 0.1 kg object sink 0.5 mm, enough for the pear (a 4 mm foot under a centre of mass 39 mm up)
# to rock off its foot where the other two simulators keep it standing. The stiffest MuJoCo
# allows at this step is twice the step.
SOLREF_S = float(os.environ.get("CROSSCHECK_MUJOCO_SOLREF", "0.0084"))

# MuJoCo's friction is a soft constraint too, and with impratio 1 a gripped object creeps out of
# a 40 N grip that holds it in the other two; MuJoCo's documentation recommends elliptic cones
# with a large impratio for grasping.
IMPRATIO = float(os.environ.get("CROSSCHECK_MUJOCO_IMPRATIO", "10"))


def _f(v):
    return " ".join(f"{x:.9g}" for x in v)


def _xyzw_to_wxyz(q):
    return [q[3], q[0], q[1], q[2]]


class Mujoco:
    """One model per object (hand and table included); trials restore the settled state."""

    def __init__(self, proto):
        P.update(proto)
        self.model = None

    def build(self, geo, body_pose):
        assets = []
        geoms = []
        for i, p in enumerate(geo["parts"]):
            if p["kind"] == "hull":
                name = f"part{i}"
                assets.append(f'<mesh name="{name}" vertex="{_f(np.ravel(p["points_m"]))}"/>')
                geoms.append(f'<geom type="mesh" mesh="{name}" class="obj"/>')
            elif p["kind"] == "ball":
                geoms.append(f'<geom type="sphere" size="{p["radius_m"]:.9g}" pos="{_f(p["center_m"])}" class="obj"/>')
            elif p["kind"] == "capsule":
                geoms.append(f'<geom type="capsule" size="{p["radius_m"]:.9g}" '
                             f'fromto="{_f(list(p["a_m"]) + list(p["b_m"]))}" class="obj"/>')
        inertia = geo["principal_inertia_kgm2"]
        sx, sy = P["TABLE"]["size"]
        t = P["TABLE"]["thickness"]
        fh, ph = FINGER_HALF, PALM_HALF
        hand = P.get("URDF_HAND")
        # The table's priority makes its friction the pair's (MuJoCo otherwise takes the larger of
        # two geoms' frictions): what rapier's average of 0.8 and the object's gives (0.9 for an
        # object of 1.0). Pads and object both carry the pads' pair, so the larger is that.
        mu = geo["friction"]
        finger_pair = (P["FINGER_FRICTION"] + mu) / 2.0
        table_pair = (P["TABLE_FRICTION"] + mu) / 2.0
        if hand is None:
            hand_bodies = f"""
    <body name="palm" pos="0 0 2">
      <freejoint name="palm"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="6e-4 1e-4 6e-4"/>
      <geom name="palm" type="box" size="{_f(ph)}" class="hand"/>
      <body name="left" pos="{-FINGER_JOINT_X} 0 {FINGER_JOINT_Z}">
        <joint name="left" type="slide" axis="1 0 0" range="0 {P['TRAVEL_M']:.9g}" limited="true"/>
        <inertial pos="0 0 -0.025" mass="0.05" diaginertia="1.2e-5 1.1e-5 2e-6"/>
        <geom name="left" type="box" size="{_f(fh)}" pos="0 0 -0.025" class="hand"/>
      </body>
      <body name="right" pos="{FINGER_JOINT_X} 0 {FINGER_JOINT_Z}">
        <joint name="right" type="slide" axis="-1 0 0" range="0 {P['TRAVEL_M']:.9g}" limited="true"/>
        <inertial pos="0 0 -0.025" mass="0.05" diaginertia="1.2e-5 1.1e-5 2e-6"/>
        <geom name="right" type="box" size="{_f(fh)}" pos="0 0 -0.025" class="hand"/>
      </body>
    </body>"""
            hand_contact = '<contact><exclude body1="left" body2="right"/></contact>'
            hand_eqs, hand_assets, hand_default = "", "", ""
            hand_acts = f"""
    <position name="left" joint="left" kp="5000" kv="50" forcerange="-{P['MAX_FORCE_N']:.9g} {P['MAX_FORCE_N']:.9g}"
              forcelimited="true" ctrlrange="0 {P['TRAVEL_M']:.9g}" ctrllimited="true"/>
    <position name="right" joint="right" kp="5000" kv="50" forcerange="-{P['MAX_FORCE_N']:.9g} {P['MAX_FORCE_N']:.9g}"
              forcelimited="true" ctrlrange="0 {P['TRAVEL_M']:.9g}" ctrllimited="true"/>
  """
        else:
            hand_assets, tree, hand_eqs, hand_acts, pads, hand_default = hand.mjcf(
                P["URDF_HAND_PLAN"], finger_pair, SOLREF_S)
            hand_bodies = (f'    <body name="palm" pos="0 0 2"><freejoint name="palm"/>'
                           f'<inertial pos="0 0 0" mass="0.001" diaginertia="1e-7 1e-7 1e-7"/>'
                           f'<body name="{hand.root}">{tree}</body></body>')
            hand_contact = ""
        xml = f"""
<mujoco model="crosscheck">
  <compiler angle="radian"/>
  <option timestep="{P['DT']:.9g}" cone="elliptic" impratio="{IMPRATIO:.9g}" integrator="implicitfast" gravity="0 0 -9.81">
    <flag multiccd="enable"/>
  </option>
  <default>
    <geom solref="{SOLREF_S:.9g} 1"/>
    <default class="obj"><geom friction="{finger_pair:.9g} 0.005 0.0001" density="0"/></default>
    <default class="hand"><geom friction="{finger_pair:.9g} 0.005 0.0001" density="0"/></default>
    {hand_default}
  </default>
  <asset>{''.join(assets)}{hand_assets}</asset>
  <worldbody>
    <geom name="table" type="box" size="{sx / 2:.9g} {sy / 2:.9g} {t / 2:.9g}" pos="0 0 {-t / 2:.9g}"
          friction="{table_pair:.9g} 0.005 0.0001" priority="1"/>
    <body name="object" pos="{_f(body_pose['position_m'])}" quat="{_f(_xyzw_to_wxyz(body_pose['orientation']))}">
      <freejoint name="object"/>
      <inertial pos="{_f(geo['center_of_mass_m'])}" quat="{_f(_xyzw_to_wxyz(geo['inertia_frame']))}"
                mass="{geo['mass_kg']:.9g}" diaginertia="{_f(inertia)}"/>
      {''.join(geoms)}
    </body>
    <body name="target" mocap="true" pos="0 0 2"/>
{hand_bodies}
  </worldbody>
  {hand_contact}
  <!-- The palm follows its target through a stiff weld, as PyBullet's palm follows a fixed
       constraint: a teleported (mocap) palm would carry no velocity, and friction would not lift. -->
  <equality><weld body1="palm" body2="target" solref="0.01 1"/>{hand_eqs}</equality>
  <actuator>{hand_acts}</actuator>
</mujoco>"""
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.obj_body = m.body("object").id
        self.obj_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.obj_body}
        if hand is None:
            self.finger_geoms = [{m.geom("left").id}, {m.geom("right").id}]
            self.hand_geoms = set.union(*self.finger_geoms) | {m.geom("palm").id}
        else:
            palm_tree = m.body("palm").id
            in_hand = lambda b: b == palm_tree or (b != 0 and in_hand(m.body_parentid[b]))
            self.hand_geoms = {g for g in range(m.ngeom) if in_hand(m.geom_bodyid[g])}
            pad_bodies = [{m.body(b).id for b in pad} for pad in pads]
            self.finger_geoms = [{g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies} for bodies in pad_bodies]
            plan = P["URDF_HAND_PLAN"]
            self.finger_act = [m.actuator(j).id for j in plan["finger_joints"]]
        self.qadr = m.jnt_qposadr[m.joint("object").id]
        self.palm_mocap = m.body_mocapid[m.body("target").id]
        self.palm_q = m.jnt_qposadr[m.joint("palm").id]
        self.palm_v = m.jnt_dofadr[m.joint("palm").id]
        # The hand waits far above the table while the object settles.
        self.data.mocap_pos[self.palm_mocap] = [0, 0, 2.0]
        mujoco.mj_forward(m, self.data)

    def obj_pos(self):
        return np.array(self.data.qpos[self.qadr:self.qadr + 3])

    def body_pose(self):
        q = self.data.qpos[self.qadr + 3:self.qadr + 7]
        return {"position_m": self.obj_pos().tolist(), "orientation": [q[1], q[2], q[3], q[0]]}

    def settle(self, max_s=5.0, quiet_s=0.25):
        m, d = self.model, self.data
        dt = P["DT"]
        quiet = 0
        prev_p = self.obj_pos()
        prev_q = np.array(d.qpos[self.qadr + 3:self.qadr + 7])
        for _ in range(int(max_s / dt)):
            mujoco.mj_step(m, d)
            p = self.obj_pos()
            q = np.array(d.qpos[self.qadr + 3:self.qadr + 7])
            lin = np.linalg.norm(p - prev_p) / dt
            dq = np.zeros(4)
            mujoco.mju_mulQuat(dq, q, np.array([prev_q[0], -prev_q[1], -prev_q[2], -prev_q[3]]))
            ang = 2 * math.asin(min(1.0, float(np.linalg.norm(dq[1:])))) / dt
            prev_p, prev_q = p, q
            quiet = quiet + 1 if lin < 0.005 and ang < 0.05 else 0
            if quiet >= quiet_s / dt:
                return True
        return False

    def save(self):
        d = self.data
        return (d.time, d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(),
                d.mocap_pos.copy(), d.mocap_quat.copy(), d.qacc_warmstart.copy())

    def restore(self, s):
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.time = s[0]
        d.qpos[:] = s[1]
        d.qvel[:] = s[2]
        d.act[:] = s[3]
        d.ctrl[:] = s[4]
        d.mocap_pos[:] = s[5]
        d.mocap_quat[:] = s[6]
        d.qacc_warmstart[:] = s[7]
        mujoco.mj_forward(self.model, d)

    def _forces(self):
        """Normal force on each finger from the object, and the hand's total (N)."""
        m, d = self.model, self.data
        per = [0.0, 0.0]
        total = 0.0
        touch = [False, False]
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            a, b = c.geom1, c.geom2
            if not ((a in self.hand_geoms and b in self.obj_geoms) or (b in self.hand_geoms and a in self.obj_geoms)):
                continue
            if c.dist > 0:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            total += f6[0]
            for k, gs in enumerate(self.finger_geoms):
                if a in gs or b in gs:
                    per[k] += f6[0]
                    touch[k] = True
        return per, total, touch

    # ------------------------------------------------ a hand from its URDF (urdf_hand.run_protocol)

    def spawn_hand(self, pos, quat_xyzw, plan):
        m, d = self.model, self.data
        quat = _xyzw_to_wxyz(quat_xyzw)
        for name, q in P["URDF_HAND"].initial_q(plan).items():
            j = m.joint(name).id
            d.qpos[m.jnt_qposadr[j]] = q
            d.qvel[m.jnt_dofadr[j]] = 0.0
        self.set_finger_targets(plan["open_q"])
        d.mocap_pos[self.palm_mocap] = pos
        d.mocap_quat[self.palm_mocap] = quat
        d.qpos[self.palm_q:self.palm_q + 3] = pos
        d.qpos[self.palm_q + 3:self.palm_q + 7] = quat
        d.qvel[self.palm_v:self.palm_v + 6] = 0.0
        mujoco.mj_forward(m, d)

    def hand_step(self, pos, quat_xyzw):
        self.data.mocap_pos[self.palm_mocap] = pos
        self.data.mocap_quat[self.palm_mocap] = _xyzw_to_wxyz(quat_xyzw)
        mujoco.mj_step(self.model, self.data)

    def set_finger_targets(self, q):
        for a, qa in zip(self.finger_act, q):
            self.data.ctrl[a] = qa

    def hand_object_force(self):
        return self._forces()[1]

    def pad_forces(self):
        return self._forces()[0]

    def pad_touch(self):
        return self._forces()[2]

    def finger_q(self):
        m = self.model
        return [self.data.qpos[m.jnt_qposadr[m.joint(j).id]] for j in P["URDF_HAND_PLAN"]["finger_joints"]]

    def trial(self, grasp):
        m, d = self.model, self.data
        dt = P["DT"]
        yaw = math.radians(grasp["yaw_deg"])
        quat = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
        c, s = math.cos(yaw), math.sin(yaw)
        tcp = np.array(P["TCP_IN_PALM"])
        tcp_w = np.array([c * tcp[0] - s * tcp[1], s * tcp[0] + c * tcp[1], tcp[2]])
        tcp_z = grasp["fingertip_z_m"] + P["TIP_BELOW_TCP_M"]
        x, y = grasp["x_m"], grasp["y_m"]

        def move(z):
            d.mocap_pos[self.palm_mocap] = np.array([x, y, z]) - tcp_w
            d.mocap_quat[self.palm_mocap] = quat

        opening = min(max(grasp["opening_m"], 0.0), P["MAX_OPENING_M"])
        q_open = (P["MAX_OPENING_M"] - opening) / 2.0
        pre_z = tcp_z + P["PREGRASP_M"]
        jl, jr = m.jnt_qposadr[m.joint("left").id], m.jnt_qposadr[m.joint("right").id]
        d.qpos[jl] = d.qpos[jr] = 0.0
        d.qvel[m.jnt_dofadr[m.joint("left").id]] = d.qvel[m.jnt_dofadr[m.joint("right").id]] = 0.0
        d.ctrl[:] = q_open
        move(pre_z)
        d.qpos[self.palm_q:self.palm_q + 3] = d.mocap_pos[self.palm_mocap]
        d.qpos[self.palm_q + 3:self.palm_q + 7] = quat
        d.qvel[self.palm_v:self.palm_v + 6] = 0.0
        mujoco.mj_forward(m, d)
        start = self.obj_pos()
        for _ in range(round(0.3 / dt)):
            move(pre_z)
            mujoco.mj_step(m, d)
        n = round(P["PREGRASP_M"] / P["DESCEND_MPS"] / dt)
        for k in range(1, n + 1):
            move(pre_z - P["PREGRASP_M"] * k / n)
            mujoco.mj_step(m, d)
            _, total, _ = self._forces()
            if total > P["APPROACH_FORCE_N"] or np.linalg.norm(self.obj_pos() - start) > P["APPROACH_MOVE_M"]:
                return False, "approach_collision", {}
        n = max(1, round((P["TRAVEL_M"] - q_open) / P["CLOSING_MPS"] / dt))
        for k in range(1, n + 1):
            d.ctrl[:] = q_open + (P["TRAVEL_M"] - q_open) * k / n
            move(tcp_z)
            mujoco.mj_step(m, d)
        for _ in range(round(P["GRIP_SETTLE_S"] / dt)):
            move(tcp_z)
            mujoco.mj_step(m, d)
        _, _, touch = self._forces()
        if not (touch[0] or touch[1]):
            return False, "empty", {}
        z0 = self.obj_pos()[2]
        n = round(P["LIFT_S"] / dt)
        peak = 0.0
        for k in range(1, n + 1):
            move(tcp_z + P["LIFT_M"] * k / n)
            mujoco.mj_step(m, d)
            peak = max(peak, *self._forces()[0])
        for _ in range(round(P["HOLD_S"] / dt)):
            move(tcp_z + P["LIFT_M"])
            mujoco.mj_step(m, d)
            peak = max(peak, *self._forces()[0])
        lift = self.obj_pos()[2] - z0
        _, _, touch = self._forces()
        ok = bool(lift >= P["SUCCESS_LIFT_M"] and touch[0] and touch[1])
        return ok, ("held" if ok else "slipped"), {"lift_m": float(lift), "peak_finger_force_n": float(peak)}


def run(objects, proto):
    """MuJoCo's rows for `objects` — (trial line, geometry, grasps at graspsim's fingertip heights),
    as crosscheck.py builds them — and its CPU seconds."""
    sim = Mujoco(proto)
    rows = []
    cpu = 0.0
    for t, geo, grasps in objects:
        sim.build(geo, t["pose"])
        at_rest = sim.settle()
        state = sim.save()
        for k, grasp in enumerate(grasps):
            c0 = time.process_time()
            sim.restore(state)
            if "hand" in grasp:
                ok, reason, fig = urdf_hand.run_protocol(sim, grasp, grasp["hand"])
            else:
                ok, reason, fig = sim.trial(grasp)
            cpu += time.process_time() - c0
            rows.append({"id": t["id"], "grasp_index": k, "kind": grasp["kind"], "success": ok, "reason": reason,
                         "figures": fig, "settled": bool(at_rest)})
    return rows, cpu

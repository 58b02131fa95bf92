#!/usr/bin/env python3
"""Writes robots/iiwa14/iiwa14.urdf, robots/gripper/parallel_gripper.urdf,
robots/iiwa14_gripper.urdf and robots/iiwa14_gripper140.urdf, and the robot profiles beside the
two arm + gripper URDFs (*.profile.toml), from the tables below (standard library only).

Every link's inertia is computed from its collision primitives as solids of uniform density
scaled to the link's mass (overlaps counted twice: a small over-estimate of the spread).
The arm's links are drawn with Drake's visual meshes (robots/iiwa14/meshes/visual, in the link
frames, with Drake's material per mesh); the primitives stay their collision shapes. The
flange plate and the gripper are drawn as the primitives they are simulated as.
Run from the repository root: python3 robots/tools/make_urdfs.py
"""
import math
import os

PI = math.pi
ORANGE = "Orange"
GREY = "Grey"
DARK = "DarkGrey"
SILVER = "Silver"
BLACK = "Black"
MATERIALS = {
    ORANGE: (1.0, 0.4235, 0.0392, 1.0),
    GREY: (0.62, 0.62, 0.64, 1.0),
    DARK: (0.25, 0.25, 0.27, 1.0),
    SILVER: (0.75, 0.75, 0.77, 1.0),
    BLACK: (0.05, 0.05, 0.05, 1.0),
}
ALONG_Y = (PI / 2, 0.0, 0.0)  # rotates a z-axis cylinder onto the y axis
R0 = (0.0, 0.0, 0.0)

# name: (mass_kg, [(kind, dims, xyz, rpy, colour, collides)])
# cylinder dims = (radius, length); box dims = (x, y, z); sphere dims = (radius,)
ARM_LINKS = {
    "iiwa_link_0": (5.0, [
        ("cylinder", (0.121, 0.1575), (0, 0, 0.07875), R0, DARK, True),
        ("box", (0.05, 0.09, 0.09), (-0.111, 0, 0.06), R0, DARK, True),
    ]),
    "iiwa_link_1": (5.76, [
        ("cylinder", (0.0855, 0.2025), (0, 0, 0.10125), R0, GREY, True),
        ("cylinder", (0.0855, 0.2012), (0, -0.0151, 0.2025), ALONG_Y, GREY, True),
    ]),
    "iiwa_link_2": (6.35, [
        ("cylinder", (0.085, 0.1523), (0, 0, 0.00815), R0, GREY, True),
        ("cylinder", (0.068, 0.2045), (0, 0.10225, 0), ALONG_Y, GREY, True),
        ("box", (0.16, 0.222, 0.107), (0, 0.026, 0.0785), R0, ORANGE, True),  # motor cover
    ]),
    "iiwa_link_3": (3.5, [
        ("cylinder", (0.068, 0.2155), (0, 0, 0.10775), R0, GREY, True),
        ("cylinder", (0.068, 0.1826), (0, 0.0233, 0.2155), ALONG_Y, GREY, True),
        ("cylinder", (0.0685, 0.033), (0, 0, 0.0165), R0, SILVER, False),
    ]),
    "iiwa_link_4": (3.5, [
        ("cylinder", (0.068, 0.1497), (0, 0, 0.00685), R0, GREY, True),
        ("cylinder", (0.068, 0.1845), (0, 0.09225, 0), ALONG_Y, GREY, True),
        ("box", (0.1242, 0.194, 0.0849), (0, 0.0302, 0.07215), R0, ORANGE, True),  # motor cover
    ]),
    "iiwa_link_5": (3.5, [
        ("cylinder", (0.068, 0.2155), (0, 0, 0.10775), R0, GREY, True),
        ("cylinder", (0.0515, 0.167), (0, 0.0155, 0.2155), ALONG_Y, GREY, True),
        ("cylinder", (0.0685, 0.033), (0, 0, 0.0165), R0, SILVER, False),
    ]),
    "iiwa_link_6": (1.8, [
        ("cylinder", (0.066, 0.1376), (0, 0, -0.0019), R0, ORANGE, True),
        ("cylinder", (0.052, 0.1675), (0, -0.00275, 0), ALONG_Y, GREY, True),
    ]),
    "iiwa_link_7": (1.2, [
        ("cylinder", (0.052, 0.0449), (0, 0, 0.01255), R0, GREY, True),
    ]),
    # ISO 9409-1-50 style mounting plate (aluminium, 0.08 m x 0.01 m: 0.136 kg).
    "iiwa_flange": (0.136, [
        ("cylinder", (0.04, 0.01), (0, 0, -0.005), R0, SILVER, True),
    ]),
}

# Drake's visual meshes of each arm link (files in robots/iiwa14/meshes/visual, link frame,
# zero origin) with the material Drake's OBJ-based URDF gives each.
ARM_VISUAL_MESHES = {
    "iiwa_link_0": [("link_0", GREY)],
    "iiwa_link_1": [("link_1", GREY)],
    "iiwa_link_2": [("link_2_orange", ORANGE), ("link_2_grey", GREY)],
    "iiwa_link_3": [("link_3", GREY), ("band", SILVER), ("kuka", BLACK)],
    "iiwa_link_4": [("link_4_orange", ORANGE), ("link_4_grey", GREY)],
    "iiwa_link_5": [("link_5", GREY), ("band", SILVER), ("kuka", BLACK)],
    "iiwa_link_6": [("link_6_orange", ORANGE), ("link_6_grey", GREY)],
    "iiwa_link_7": [("link_7", GREY)],
}

#        name, xyz, rpy, limit, velocity, effort, parent, child
ARM_JOINTS = [
    ("iiwa_joint_1", (0, 0, 0.1575), (0, 0, 0), 2.96706, 1.48353, 320),
    ("iiwa_joint_2", (0, 0, 0.2025), (PI / 2, 0, PI), 2.09440, 1.48353, 320),
    ("iiwa_joint_3", (0, 0.2045, 0), (PI / 2, 0, PI), 2.96706, 1.74533, 176),
    ("iiwa_joint_4", (0, 0, 0.2155), (PI / 2, 0, 0), 2.09440, 1.30900, 176),
    ("iiwa_joint_5", (0, 0.1845, 0), (-PI / 2, PI, 0), 2.96706, 2.26893, 110),
    ("iiwa_joint_6", (0, 0, 0.2155), (PI / 2, 0, 0), 2.09440, 2.35619, 40),
    ("iiwa_joint_7", (0, 0.081, 0), (-PI / 2, PI, 0), 3.05433, 2.35619, 40),
]

# Gripper (Robotiq 2F-85-like): palm 0.08 m tall, fingers 0.05 m, 0.0425 m travel each.
PALM_H = 0.08
FINGER = [
    ("box", (0.022, 0.012, 0.05), (0, 0.010, 0.025), R0, DARK, True),
]
PAD = ("box", (0.022, 0.004, 0.04), (0, 0.002, 0.03), R0, BLACK, True)  # pad z 0.01..0.05: flush with the fingertip
PAD_COLLISION = "pad"
TCP_Z = PALM_H + PAD[2][2]  # pad centre height: 0.11 m from the palm's mounting face


def gripper_links(palm_box, palm_kg, finger_kg):
    """palm_box: the palm body's (x, y, z) size; 0.068 m tall on a 0.012 m coupling."""
    return {
        "gripper_base": (palm_kg, [
            ("cylinder", (0.0375, 0.012), (0, 0, 0.006), R0, DARK, True),
            ("box", palm_box, (0, 0, 0.046), R0, DARK, True),
        ]),
        "gripper_finger_left": (finger_kg, FINGER + [PAD]),
        "gripper_finger_right": (finger_kg, FINGER + [PAD]),
    }


# The grippers: name -> (palm box, palm kg, finger kg, travel per finger m, finger velocity m/s,
# finger effort N). "2f85": Robotiq 2F-85-like (85 mm stroke, 0.9 kg; here 1.0 kg).
# "2f140": Robotiq 2F-140-like (140 mm stroke, about 1.0 kg, grip force 10 to 125 N, from
# Robotiq's 2F-140 product sheet): the same fingers on a palm 0.16 m wide (an assumption, so
# that the palm spans the open fingers as on the 2F-85), 0.07 m travel each.
GRIPPERS = {
    "2f85": ((0.06, 0.09, 0.068), 0.7, 0.15, 0.0425, 0.1, 100.0),
    "2f140": ((0.06, 0.16, 0.068), 0.75, 0.15, 0.07, 0.1, 125.0),
}
GRIPPER_LINKS = gripper_links(*GRIPPERS["2f85"][:3])


def rot(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def solid(kind, dims):
    """(volume, diagonal inertia per unit mass) in the shape frame."""
    if kind == "cylinder":
        r, h = dims
        i = (3 * r * r + h * h) / 12
        return PI * r * r * h, (i, i, r * r / 2)
    if kind == "box":
        x, y, z = dims
        return x * y * z, ((y * y + z * z) / 12, (x * x + z * z) / 12, (x * x + y * y) / 12)
    if kind == "sphere":
        (r,) = dims
        return 4 / 3 * PI * r ** 3, (0.4 * r * r,) * 3
    raise ValueError(kind)


def inertia(mass, shapes):
    parts = [(solid(k, d), xyz, rpy) for (k, d, xyz, rpy, _c, col) in shapes if col]
    vol = sum(v for (v, _), _, _ in parts)
    com = [sum(v * xyz[a] for (v, _), xyz, _ in parts) / vol for a in range(3)]
    tensor = [[0.0] * 3 for _ in range(3)]
    for (v, diag), xyz, rpy in parts:
        m = mass * v / vol
        rm = rot(rpy)
        d = [xyz[a] - com[a] for a in range(3)]
        dd = sum(x * x for x in d)
        for a in range(3):
            for b in range(3):
                local = sum(rm[a][k] * m * diag[k] * rm[b][k] for k in range(3))
                tensor[a][b] += local + m * ((dd if a == b else 0.0) - d[a] * d[b])
    return com, tensor


def f(x):
    s = f"{x:.6g}"
    return "0" if s in ("-0", "0") else s


def v3(v, fmt=f):
    return " ".join(fmt(x) for x in v)


def exact(x):
    s = f"{x:.16g}"
    return "0" if s in ("-0", "0") else s


def origin(xyz, rpy):
    # Full precision: FK must match the reference model to 1e-6 (pi/2 needs all its digits).
    return f'<origin xyz="{v3(xyz, exact)}" rpy="{v3(rpy, exact)}"/>'


def geometry(kind, dims):
    if kind == "cylinder":
        return f'<cylinder radius="{f(dims[0])}" length="{f(dims[1])}"/>'
    if kind == "box":
        return f'<box size="{v3(dims)}"/>'
    return f'<sphere radius="{f(dims[0])}"/>'


def link_xml(name, mass, shapes, pad_names=False, meshes=None):
    """meshes: [(path, material)] drawn instead of the primitives (None: the primitives)."""
    com, t = inertia(mass, shapes)
    out = [f'  <link name="{name}">', "    <inertial>", f"      {origin(com, R0)}",
           f'      <mass value="{f(mass)}"/>',
           f'      <inertia ixx="{f(t[0][0])}" ixy="{f(t[0][1])}" ixz="{f(t[0][2])}" '
           f'iyy="{f(t[1][1])}" iyz="{f(t[1][2])}" izz="{f(t[2][2])}"/>', "    </inertial>"]
    if meshes is None:
        for kind, dims, xyz, rpy, colour, _ in shapes:
            out += ["    <visual>", f"      {origin(xyz, rpy)}", f"      <geometry>{geometry(kind, dims)}</geometry>",
                    f'      <material name="{colour}"/>', "    </visual>"]
    else:
        for path, colour in meshes:
            out += ["    <visual>", f"      {origin((0, 0, 0), R0)}",
                    f'      <geometry><mesh filename="{path}"/></geometry>',
                    f'      <material name="{colour}"/>', "    </visual>"]
    for shape in shapes:
        kind, dims, xyz, rpy, _c, collides = shape
        if not collides:
            continue
        label = f' name="{PAD_COLLISION}"' if pad_names and shape is PAD else ""
        out += [f"    <collision{label}>", f"      {origin(xyz, rpy)}",
                f"      <geometry>{geometry(kind, dims)}</geometry>", "    </collision>"]
    out.append("  </link>")
    return out


def joint_xml(name, kind, parent, child, xyz, rpy, axis=None, limit=None, mimic=None):
    out = [f'  <joint name="{name}" type="{kind}">', f'    <parent link="{parent}"/>',
           f'    <child link="{child}"/>', f"    {origin(xyz, rpy)}"]
    if axis:
        out.append(f'    <axis xyz="{v3(axis)}"/>')
    if limit:
        lo, hi, vel, eff = limit
        out.append(f'    <limit lower="{f(lo)}" upper="{f(hi)}" velocity="{f(vel)}" effort="{f(eff)}"/>')
    if mimic:
        out.append(f'    <mimic joint="{mimic}" multiplier="1" offset="0"/>')
    out.append("  </joint>")
    return out


def materials_xml():
    return [f'  <material name="{n}"><color rgba="{" ".join(f(x) for x in c)}"/></material>'
            for n, c in MATERIALS.items()]


def arm_body(mesh_dir):
    """mesh_dir: the visual meshes' folder relative to the URDF being written."""
    def meshes(link):
        return [(f"{mesh_dir}/{stem}.obj", colour) for stem, colour in ARM_VISUAL_MESHES[link]]

    out = ['  <link name="base"/>']
    out += joint_xml("iiwa_base_joint", "fixed", "base", "iiwa_link_0", (0, 0, 0), R0)
    out += link_xml("iiwa_link_0", *ARM_LINKS["iiwa_link_0"], meshes=meshes("iiwa_link_0"))
    for i, (name, xyz, rpy, lim, vel, eff) in enumerate(ARM_JOINTS):
        parent, child = f"iiwa_link_{i}", f"iiwa_link_{i + 1}"
        out += joint_xml(name, "revolute", parent, child, xyz, rpy, (0, 0, 1), (-lim, lim, vel, eff))
        out += link_xml(child, *ARM_LINKS[child], meshes=meshes(child))
    out += joint_xml("iiwa_joint_flange", "fixed", "iiwa_link_7", "iiwa_flange", (0, 0, 0.045), R0)
    out += link_xml("iiwa_flange", *ARM_LINKS["iiwa_flange"])
    return out


def gripper_body(kind="2f85"):
    palm_box, palm_kg, finger_kg, travel, vel, eff = GRIPPERS[kind]
    links = gripper_links(palm_box, palm_kg, finger_kg)
    out = link_xml("gripper_base", *links["gripper_base"])
    for side, yaw, mimic in (("left", 0.0, None), ("right", PI, "gripper_finger_left_joint")):
        child = f"gripper_finger_{side}"
        out += joint_xml(f"{child}_joint", "prismatic", "gripper_base", child, (0, 0, PALM_H), (0, 0, yaw),
                         (0, 1, 0), (0.0, travel, vel, eff), mimic)
        out += link_xml(child, *links[child], pad_names=True)
    out += joint_xml("gripper_tcp_joint", "fixed", "gripper_base", "gripper_tcp", (0, 0, TCP_Z), R0)
    out.append('  <link name="gripper_tcp"/>')
    return out


HEADER = "<?xml version=\"1.0\"?>\n<!-- Generated by robots/tools/make_urdfs.py: edit that script, not this file. {what} See robots/README.md for sources. -->\n"


def write(path, name, what, body):
    text = HEADER.format(what=what) + f'<robot name="{name}">\n' + "\n".join(materials_xml() + body) + "\n</robot>\n"
    with open(path, "w") as fh:
        fh.write(text)


PROFILE = """# Robot profile of {urdf}: generated by robots/tools/make_urdfs.py from the same tables
# (edit that script, not this file). See robots/README.md ("Robot profiles").
flange_link = "iiwa_flange"
tcp_link = "gripper_tcp"
pad_collision = "{pad}"
finger_links = ["gripper_finger_left", "gripper_finger_right"]

# In the TCP frame (z along the approach, y along the finger motion), metres.
[gripper]
stroke_m = {stroke}
finger_width_m = {finger_w}
finger_thickness_m = {finger_t}
tip_z_m = {tip_z}
pad_half_length_m = {pad_half}
palm_z_m = {palm_z}
palm_half_xy_m = [{palm_x}, {palm_y}]
"""


def write_profile(path, urdf, kind):
    """The profile beside `urdf`: link names and the gripper's geometry in the TCP frame."""
    palm_box, _, _, travel, _, _ = GRIPPERS[kind]
    finger = FINGER[0]
    text = PROFILE.format(
        urdf=urdf, pad=PAD_COLLISION, stroke=f(2 * travel), finger_w=f(finger[1][0]),
        finger_t=f(finger[1][1]), tip_z=f(PALM_H + finger[1][2] - TCP_Z),
        pad_half=f(PAD[1][2] / 2), palm_z=f(PALM_H - TCP_Z), palm_x=f(palm_box[0] / 2),
        palm_y=f(palm_box[1] / 2))
    with open(path, "w") as fh:
        fh.write(text)


def main():
    write("robots/iiwa14/iiwa14.urdf", "iiwa14",
          "KUKA LBR iiwa 14 R820: Drake's visual meshes, primitive collisions; frames base, iiwa_link_0..7, iiwa_flange.",
          arm_body("meshes/visual"))
    write("robots/gripper/parallel_gripper.urdf", "parallel_gripper",
          "Parallel-jaw gripper (Robotiq 2F-85-like); frames gripper_base (mounting face), gripper_tcp.",
          gripper_body())
    mount = joint_xml("gripper_mount_joint", "fixed", "iiwa_flange", "gripper_base", (0, 0, 0), R0)
    write("robots/iiwa14_gripper.urdf", "iiwa14_gripper",
          "The iiwa14 arm with the parallel gripper on iiwa_flange.",
          arm_body("iiwa14/meshes/visual") + mount + gripper_body())
    write_profile("robots/iiwa14_gripper.profile.toml", "iiwa14_gripper.urdf", "2f85")
    write("robots/iiwa14_gripper140.urdf", "iiwa14_gripper140",
          "The iiwa14 arm with a wider parallel gripper (Robotiq 2F-140-like, 140 mm stroke) on iiwa_flange.",
          arm_body("iiwa14/meshes/visual") + mount + gripper_body("2f140"))
    write_profile("robots/iiwa14_gripper140.profile.toml", "iiwa14_gripper140.urdf", "2f140")


if __name__ == "__main__":
    main()

"""Write `assets/irb1300_suction.urdf`: an IRB 1300-11/0.9-like arm with the 9-cup tool.

    python assets/make_arm_urdf.py

Built from primitive shapes. Kinematics follow ABB's convention: at zero the upper arm
stands vertical and the forearm points forward along the base's x axis; axis 2 and 3
turn about y, positive forward and down. Axis ranges are the IRB 1300-11/0.9's (ABB's data sheet);
link lengths give a 0.9 m reach to the wrist; masses are plausible for an 11 kg-class arm.
The tool frame `tool0` sits at the centre of the cup lips with z along the approach axis.
"""

from __future__ import annotations

from math import radians
from pathlib import Path

BASE_HEIGHT = 0.30  # axis 2 above the mounting plane
UPPER_ARM = 0.42  # axis 2 -> axis 3
FOREARM_RISE = 0.04  # axis 3 -> forearm axis
FOREARM = 0.46  # axis 3 -> wrist centre (axis 5), along the forearm
WRIST_TO_FLANGE = 0.08
TOOL_LENGTH = 0.15  # flange -> cup lips
CUP_PITCH = 0.040
CUP_RADIUS = 0.012
CUP_LENGTH = 0.03

# name, parent, child, xyz of the joint in the parent frame, axis, lower, upper (deg),
# max speed (deg/s)
JOINTS = [
    ("A1", "base", "link1", (0, 0, 0.12), (0, 0, 1), -180, 180, 230),
    ("A2", "link1", "link2", (0, 0, BASE_HEIGHT - 0.12), (0, 1, 0), -100, 130, 225),
    ("A3", "link2", "link3", (0, 0, UPPER_ARM), (0, 1, 0), -210, 65, 230),
    ("A4", "link3", "link4", (0.16, 0, FOREARM_RISE), (1, 0, 0), -230, 230, 435),
    ("A5", "link4", "link5", (FOREARM - 0.16, 0, 0), (0, 1, 0), -130, 130, 475),
    ("A6", "link5", "link6", (WRIST_TO_FLANGE, 0, 0), (1, 0, 0), -400, 400, 600),
]

# name, mass (kg), shapes: (kind, size, xyz, rpy); cylinder size = (radius, length)
LINKS = {
    "base": (25.0, [("cylinder", (0.10, 0.12), (0, 0, 0.06), (0, 0, 0))]),
    "link1": (14.0, [("cylinder", (0.085, BASE_HEIGHT - 0.12), (0, 0, (BASE_HEIGHT - 0.12) / 2),
                      (0, 0, 0))]),
    "link2": (9.0, [("box", (0.09, 0.10, UPPER_ARM), (0, 0, UPPER_ARM / 2), (0, 0, 0))]),
    "link3": (6.0, [("box", (0.20, 0.10, 0.10), (0.06, 0, FOREARM_RISE / 2), (0, 0, 0))]),
    "link4": (3.5, [("cylinder", (0.04, FOREARM - 0.16), ((FOREARM - 0.16) / 2, 0, 0),
                     (0, radians(90), 0))]),
    "link5": (1.5, [("cylinder", (0.035, 0.07), (0.02, 0, 0), (radians(90), 0, 0))]),
    "link6": (0.3, [("cylinder", (0.032, 0.02), (0.01, 0, 0), (0, radians(90), 0))]),
}


def _inertia(kind: str, size: tuple[float, ...], mass: float) -> tuple[float, float, float]:
    """Principal moments of a solid box or cylinder (cylinder axis along local z)."""
    if kind == "box":
        x, y, z = size
        return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12,
                mass * (x * x + y * y) / 12)
    r, h = size
    side = mass * (3 * r * r + h * h) / 12
    return side, side, mass * r * r / 2


def _geometry(kind: str, size: tuple[float, ...]) -> str:
    if kind == "box":
        return f'<box size="{size[0]:.4f} {size[1]:.4f} {size[2]:.4f}"/>'
    return f'<cylinder radius="{size[0]:.4f}" length="{size[1]:.4f}"/>'


def _link(name: str, mass: float, shapes: list, color: str, collide: bool = True) -> str:
    kind, size, xyz, rpy = shapes[0]
    ixx, iyy, izz = _inertia(kind, size, mass)
    parts = [f'  <link name="{name}">',
             f'    <inertial><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" '
             f'rpy="{rpy[0]:.5f} {rpy[1]:.5f} {rpy[2]:.5f}"/><mass value="{mass}"/>'
             f'<inertia ixx="{ixx:.6f}" iyy="{iyy:.6f}" izz="{izz:.6f}" ixy="0" ixz="0" iyz="0"/>'
             '</inertial>']
    for kind, size, xyz, rpy in shapes:
        origin = (f'<origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" '
                  f'rpy="{rpy[0]:.5f} {rpy[1]:.5f} {rpy[2]:.5f}"/>')
        parts.append(f'    <visual>{origin}<geometry>{_geometry(kind, size)}</geometry>'
                     f'<material name="{color}"/></visual>')
        if collide:
            parts.append(f'    <collision>{origin}<geometry>{_geometry(kind, size)}</geometry>'
                         '</collision>')
    parts.append("  </link>")
    return "\n".join(parts)


def _fixed(name: str, parent: str, child: str, xyz: tuple, rpy: tuple) -> str:
    return (f'  <joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" '
            f'rpy="{rpy[0]:.5f} {rpy[1]:.5f} {rpy[2]:.5f}"/></joint>')


def build() -> str:
    out = ['<?xml version="1.0"?>', '<robot name="irb1300_suction">',
           '  <material name="abb_orange"><color rgba="0.93 0.45 0.10 1"/></material>',
           '  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>',
           '  <material name="cup"><color rgba="0.10 0.10 0.12 1"/></material>']
    for name, (mass, shapes) in LINKS.items():
        out.append(_link(name, mass, shapes, "grey" if name == "base" else "abb_orange"))
    for name, parent, child, xyz, axis, lo, hi, speed in JOINTS:
        out.append(f'  <joint name="{name}" type="revolute"><parent link="{parent}"/>'
                   f'<child link="{child}"/><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>'
                   f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
                   f'<limit lower="{radians(lo):.5f}" upper="{radians(hi):.5f}" '
                   f'effort="200" velocity="{radians(speed):.4f}"/>'
                   '<dynamics damping="1.0" friction="0.1"/></joint>')
    # The tool: adapter and plate along the flange axis (+x of link6), then the cups.
    plate_x = TOOL_LENGTH - CUP_LENGTH - 0.01
    tool_shapes = [("cylinder", (0.03, plate_x), (plate_x / 2, 0, 0), (0, radians(90), 0)),
                   ("box", (0.02, 2 * CUP_PITCH + 0.04, 2 * CUP_PITCH + 0.04),
                    (plate_x + 0.005, 0, 0), (0, 0, 0))]
    out.append(_link("tool", 1.2, tool_shapes, "grey"))
    out.append(_fixed("tool_mount", "link6", "tool", (0, 0, 0), (0, 0, 0)))
    # tool0: z along the approach (= flange x), at the cup lips.
    out.append('  <link name="tool0"><inertial><mass value="0.001"/>'
               '<inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial>'
               '</link>')
    out.append(_fixed("tool0_frame", "tool", "tool0", (TOOL_LENGTH, 0, 0), (0, radians(90), 0)))
    for k in range(9):
        i, j = divmod(k, 3)
        dx, dy = (i - 1) * CUP_PITCH, (j - 1) * CUP_PITCH
        out.append(_link(f"cup{k}", 0.01, [("cylinder", (CUP_RADIUS, CUP_LENGTH),
                                           (0, 0, -CUP_LENGTH / 2), (0, 0, 0))], "cup", False))
        out.append(_fixed(f"cup{k}_mount", "tool0", f"cup{k}", (dx, dy, 0), (0, 0, 0)))
    out.append("</robot>")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    path = Path(__file__).resolve().parent / "irb1300_suction.urdf"
    path.write_text(build())
    print(f"wrote {path}")

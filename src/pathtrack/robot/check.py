"""Check a URDF for what pathtrack needs, reporting everything at once: :func:`check_urdf`.

URDF parsers are lenient where a planner cannot be: Pinocchio's drops a non-numeric
mass (the link loads with mass 0 and the plan is wrong) and accepts a negative one;
yourdfpy loads a truncated file. The checks here read the XML themselves, so each
finding names the link or joint and its line:

errors (the model is wrong, or pathtrack cannot plan with it)
    a value that is not a finite number; a negative mass; an inertia that is not
    positive semi-definite or breaks the triangle inequality; a revolute or prismatic
    joint without ``<limit>``, effort or velocity; a joint that moves no mass (its
    mass matrix is singular); a link or joint that does not exist; whatever
    Pinocchio's parser refuses.
warnings (legal, but suspicious)
    a zero-mass link carried by a moving joint; a continuous joint without a
    velocity limit; a mesh file that is not found (the viewer cannot draw it).

``pathtrack check FILE.urdf`` prints the findings; :func:`pathtrack.robot.load_robot`
refuses a file with errors.
"""

from __future__ import annotations

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from xml.parsers import expat

import numpy as np
import pinocchio as pin

#: Joint types that move (URDF's ``fixed`` does not; ``floating`` and ``planar`` are bases).
MOVING = ("revolute", "continuous", "prismatic")
JOINT_TYPES = (*MOVING, "fixed", "floating", "planar")
#: Tolerance of the inertia checks: relative (URDFs print 4-6 significant digits) and
#: absolute, in kg m^2 (round-off of an inertia that is zero).
INERTIA_RTOL = 1e-6
INERTIA_ATOL = 1e-12
#: Findings that make the model wrong whatever the user does with it: load_robot refuses
#: them. The others (a physically impossible but positive inertia, a missing limit that
#: torque_limits can give, a massless finger to lock) are reported by ``pathtrack check``.
REFUSED_AT_LOAD = frozenset({"xml", "value", "mass", "inertia"})


@dataclasses.dataclass(frozen=True)
class Finding:
    """One problem found in a URDF.

    Attributes:
        severity: ``"error"`` or ``"warning"``.
        message: What is wrong and how to fix it, naming the link or joint.
        line: The line of the element, or None.
        code: What kind of problem: ``"xml"``, ``"value"`` (not a finite number),
            ``"mass"``, ``"inertia"`` (not positive semi-definite), ``"triangle"``,
            ``"structure"`` (names, links, types), ``"limits"``, ``"massless"``,
            ``"parser"`` (Pinocchio's), ``"mesh"``. :data:`REFUSED_AT_LOAD` lists the
            kinds :func:`~pathtrack.robot.load_robot` refuses.
    """

    severity: str
    message: str
    line: int | None = None
    code: str = "structure"

    def format(self, path: str | os.PathLike[str]) -> str:
        """``FILE:LINE: severity: message``, as compilers print."""
        where = f"{path}:{self.line}" if self.line else f"{path}"
        return f"{where}: {self.severity}: {self.message}"


class _Tree:
    """A URDF's XML with the line of each element (expat reports them, ElementTree not)."""

    def __init__(self, text: str) -> None:
        parser = expat.ParserCreate()
        builder = ET.TreeBuilder()
        self.lines: dict[ET.Element, int] = {}

        def start(tag: str, attrs: dict[str, str]) -> None:
            self.lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

        parser.StartElementHandler = start
        parser.EndElementHandler = builder.end
        parser.CharacterDataHandler = builder.data
        parser.Parse(text, True)
        self.root = builder.close()

    def line(self, element: ET.Element | None) -> int | None:
        return None if element is None else self.lines.get(element)


def parse_xml(path: Path) -> tuple[_Tree | None, list[Finding]]:
    """Read and parse ``path``; return the tree, or None and the error."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        return None, [Finding("error", f"cannot read the file: {exc.strerror or exc}",
                              code="xml")]
    try:
        tree = _Tree(text)
    except expat.ExpatError as exc:
        return None, [Finding("error", f"not well-formed XML: {expat.ErrorString(exc.code)} "
                                       f"(column {exc.offset + 1})", exc.lineno, "xml")]
    if tree.root.tag != "robot":
        return None, [Finding("error", f"the root element is <{tree.root.tag}>; a URDF's "
                                       "is <robot>", tree.line(tree.root), "xml")]
    return tree, []


def _numbers(text: str | None, count: int) -> list[float] | None:
    """The ``count`` numbers of an attribute such as ``xyz="0 0 1"``, or None if it is not that."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        return None
    return values if len(values) == count and all(map(math.isfinite, values)) else None


def xml_findings(tree: _Tree) -> list[Finding]:
    """The findings that need only the XML (everything but Pinocchio's parse and M(q))."""
    findings: list[Finding] = []

    def error(message: str, element: ET.Element | None, code: str = "structure") -> None:
        findings.append(Finding("error", message, tree.line(element), code))

    def warn(message: str, element: ET.Element | None, code: str) -> None:
        findings.append(Finding("warning", message, tree.line(element), code))

    def vector(element: ET.Element | None, attr: str, count: int, owner: str) -> None:
        if element is not None and attr in element.attrib and \
                _numbers(element.get(attr), count) is None:
            error(f"{owner}: <{element.tag} {attr}={element.get(attr)!r}> must be {count} "
                  "finite numbers", element, "value")

    links = {}
    mass: dict[str, float] = {}
    for link in tree.root.findall("link"):
        name = link.get("name")
        if not name:
            error("a <link> has no name", link)
            continue
        if name in links:
            error(f"link {name!r} is defined twice", link)
        links[name] = link
        mass[name] = 0.0
        inertial = link.find("inertial")
        if inertial is None:
            continue
        owner = f"link {name!r}"
        vector(inertial.find("origin"), "xyz", 3, owner)
        vector(inertial.find("origin"), "rpy", 3, owner)
        mass_el = inertial.find("mass")
        text = None if mass_el is None else mass_el.get("value")
        value = _number(text)
        if value is None:
            error(f"{owner} has mass {text!r}, not a finite number; fix its <inertial> "
                  "(a parser would load it as 0 kg)", mass_el if mass_el is not None else inertial,
                  "value")
            continue
        if value < 0:
            error(f"{owner} has a negative mass, {text} kg", mass_el, "mass")
            continue
        mass[name] = value
        inertia_el = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        raw = {} if inertia_el is None else {k: inertia_el.get(k, "0") for k in keys}
        values = {k: _number(v) for k, v in raw.items()}
        bad = [k for k, v in values.items() if v is None]
        if bad:
            error(f"{owner} has inertia {', '.join(f'{k}={raw[k]!r}' for k in bad)}, not "
                  "finite numbers; fix its <inertia>", inertia_el, "value")
            continue
        if not values:
            continue
        v = values
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                            [v["ixz"], v["iyz"], v["izz"]]], dtype=float)
        moments = np.linalg.eigvalsh(inertia)
        tol = INERTIA_RTOL * float(np.abs(moments).max()) + INERTIA_ATOL
        if moments[0] < -tol:
            error(f"{owner} has an inertia that is not positive semi-definite (principal "
                  f"moments {_fmt(moments)} kg m^2); check the signs of ixy, ixz, iyz", inertia_el,
                  "inertia")
        elif moments[0] + moments[1] < moments[2] - tol:
            error(f"{owner} has an inertia that breaks the triangle inequality: principal "
                  f"moments {_fmt(moments)} kg m^2, and {moments[0]:.6g} + {moments[1]:.6g} < "
                  f"{moments[2]:.6g}, which no body has", inertia_el, "triangle")

    children: dict[str, list[str]] = {}
    moving: list[tuple[ET.Element, str, str]] = []
    names = set()
    for joint in tree.root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if not name:
            error("a <joint> has no name", joint)
            continue
        owner = f"joint {name!r}"
        if name in names:
            error(f"{owner} is defined twice", joint)
        names.add(name)
        if kind not in JOINT_TYPES:
            error(f"{owner} has type {kind!r}; URDF's types are {list(JOINT_TYPES)}", joint)
            continue
        parent, child = joint.find("parent"), joint.find("child")
        ends = [None if e is None else e.get("link") for e in (parent, child)]
        for role, element, link in zip(("parent", "child"), (parent, child), ends, strict=True):
            if link is None:
                error(f"{owner} has no <{role} link=...>", joint)
            elif link not in links:
                error(f"{owner}: its {role} link {link!r} is not defined", element
                      if element is not None else joint)
        vector(joint.find("origin"), "xyz", 3, owner)
        vector(joint.find("origin"), "rpy", 3, owner)
        if ends[0] in links and ends[1] in links:
            children.setdefault(ends[0], []).append(ends[1])
        if kind not in MOVING:
            continue
        axis = joint.find("axis")
        if axis is not None:
            xyz = _numbers(axis.get("xyz"), 3)
            if xyz is None or not any(xyz):
                error(f"{owner} has axis {axis.get('xyz')!r}; give 3 finite numbers, not all "
                      "zero", axis, "value")
        limit = joint.find("limit")
        if ends[1] in links:
            moving.append((joint, name, ends[1]))
        if limit is None:
            if kind == "continuous":
                error(f"{owner} has no effort limit: pathtrack plans under torque limits; "
                      "add <limit effort=...> (or give torque_limits when loading it)", joint,
                      "limits")
                warn(f"{owner} (continuous) has no velocity limit: the plan bounds its speed "
                     "by torque alone", joint, "limits")
            else:
                error(f"{owner} ({kind}) has no <limit>; URDF requires lower, upper, effort "
                      "and velocity for it", joint, "limits")
            continue
        for attr in ("lower", "upper", "effort", "velocity"):
            if attr in limit.attrib and _number(limit.get(attr)) is None:
                error(f"{owner}: <limit {attr}={limit.get(attr)!r}> is not a finite number",
                      limit, "value")
        effort, velocity = _number(limit.get("effort")), _number(limit.get("velocity"))
        if "effort" not in limit.attrib:
            error(f"{owner} has no effort limit: pathtrack plans under torque limits; add "
                  "effort= to its <limit> (or give torque_limits when loading it)", limit, "limits")
        elif effort is not None and effort <= 0:
            error(f"{owner} has effort limit {limit.get('effort')}: no torque, no motion; give "
                  "a positive effort (or torque_limits when loading it)", limit, "limits")
        if "velocity" not in limit.attrib:
            if kind == "continuous":
                warn(f"{owner} (continuous) has no velocity limit: the plan bounds its speed "
                     "by torque alone", limit, "limits")
            else:
                error(f"{owner} has no velocity limit; URDF requires one for a {kind} joint",
                      limit, "limits")
        elif velocity is not None and velocity <= 0:
            error(f"{owner} has velocity limit {limit.get('velocity')}; it must be positive",
                  limit, "limits")
        lower, upper = _number(limit.get("lower", "0")), _number(limit.get("upper", "0"))
        if kind != "continuous" and lower is not None and upper is not None and lower > upper:
            error(f"{owner} has lower limit {lower:g} above upper limit {upper:g}", limit,
                  "limits")

    def carried(link: str, seen: frozenset[str] = frozenset()) -> float:
        if link in seen:  # a loop: Pinocchio's parse reports it
            return 0.0
        return mass.get(link, 0.0) + sum(carried(c, seen | {link}) for c in children.get(link, []))

    for joint, name, child in moving:
        if carried(child) == 0.0:
            error(f"joint {name!r} moves no mass (link {child!r} and everything it carries "
                  "weigh 0 kg), so the mass matrix is singular; give the link an <inertial>, "
                  "or lock the joint", joint, "massless")
        elif mass.get(child, 0.0) == 0.0:
            warn(f"joint {name!r} carries link {child!r}, which has no mass", joint, "massless")
    return findings


def mesh_findings(tree: _Tree, path: Path, package_dirs: Sequence[Path] = ()) -> list[Finding]:
    """A warning for each ``<mesh filename>`` that is not found (the viewer skips it)."""
    findings = []
    missing: set[str] = set()
    for mesh in tree.root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename in missing or resolve_mesh(filename, path, package_dirs) is not None:
            continue
        missing.add(filename)
        findings.append(Finding("warning", f"mesh {filename!r} not found (looked beside the "
                                           f"URDF and in package folders "
                                           f"{[str(p) for p in package_dirs]})", tree.line(mesh),
                                "mesh"))
    return findings


def resolve_mesh(filename: str, urdf: Path, package_dirs: Sequence[Path] = ()) -> Path | None:
    """The file a URDF mesh name means: ``package://`` in a package folder (or above the
    URDF), ``file://`` or a path relative to the URDF's folder; None if it is not there."""
    if filename.startswith("package://"):
        rest = filename.removeprefix("package://")
        bases = [*package_dirs, *urdf.resolve().parents]
        candidates = [Path(b) / rest for b in bases]
        package, _, inner = rest.partition("/")
        candidates += [p / inner for p in urdf.resolve().parents if p.name == package]
    else:
        name = filename.removeprefix("file://")
        candidates = [Path(name) if os.path.isabs(name) else urdf.parent / name]
    return next((c for c in candidates if c.is_file()), None)


def check_urdf(path: str | os.PathLike[str],
               package_dirs: Sequence[str | os.PathLike[str]] = ()) -> list[Finding]:
    """Check a URDF; return every finding, errors and warnings, in line order.

    Beyond :func:`xml_findings`: Pinocchio's parse of the file, the mass matrix at the
    neutral configuration (positive definite), and the mesh files.
    """
    from pathtrack.exceptions import ModelError
    from pathtrack.robot.loading import parse_urdf

    path = Path(path)
    tree, findings = parse_xml(path)
    if tree is None:
        return findings
    findings = xml_findings(tree)
    if not any(f.severity == "error" for f in findings):
        try:
            model = parse_urdf(path)
        except ModelError as exc:
            findings.append(Finding("error", str(exc).removeprefix(f"URDF {path}").lstrip(": "),
                                    code="parser"))
        else:
            findings += _mass_matrix_findings(model)
    findings += mesh_findings(tree, path, [Path(p) for p in package_dirs])
    return sorted(findings, key=lambda f: (f.line or 0, f.severity))


def _mass_matrix_findings(model: pin.Model) -> list[Finding]:
    """An error if the mass matrix is singular at the neutral configuration."""
    if model.nv == 0:
        return [Finding("error", "the robot has no moving joint", code="massless")]
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    eigenvalues, vectors = np.linalg.eigh(M)
    if eigenvalues[0] > 1e-12 * max(float(eigenvalues[-1]), 1e-300):
        return []
    joint = next(j for j in range(1, model.njoints) if model.joints[j].idx_v <=
                 int(np.argmax(np.abs(vectors[:, 0]))) < model.joints[j].idx_v + model.joints[j].nv)
    return [Finding("error", f"the mass matrix is singular at the neutral configuration "
                             f"(smallest eigenvalue {eigenvalues[0]:.3g}): joint "
                             f"{model.names[joint]!r} moves no inertia; check the inertials "
                             "it carries", code="massless")]


def _number(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"

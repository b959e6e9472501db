"""Run AVL on the wings of the VLM validation tests and write its coefficients to a JSON
file: the lift coefficient of the rectangular AR-10 half wing, or the roll damping
C_lp of a full-span wing.

AVL is Drela & Youngren's vortex lattice code; OptVL (mdolab, `pip install optvl`, in
the `test` extra) ships it compiled with a Python interface. The wings:

* hershey: the OpenVSP V&V suite's "Hershey bar" (examples/airfoil/Hershey_AR10.avl):
  chord 1 m, half span 5 m, flat (no camber: the file's NACA 0012 is symmetric and AVL
  uses only the camber line). Lift: a half model with the symmetry plane at y = 0,
  alpha = 1 deg, M = 0.
* swept: a flat swept tapered wing, half span 5 m, root chord 5/3 m, taper 0.5 (AR 8,
  area 12.5 m^2), 30 deg leading-edge sweep, root leading edge at the origin.

Aileron (`--aileron`): the hershey chord (1 m) on a 10 m half span, full span
(YDUPLICATE), sections at y = 0, 6.2, 8.8 and 10 m with an aileron (hinge at 75 %
chord, antisymmetric) between 6.2 and 8.8 m; each lattice is NC:N1,N2,N3, the spanwise
vortices of the three intervals, cosine in each (Sspace 1) and equal chordwise; written
is Cl per radian of aileron (AVL's Cl at 1 deg, right wing down positive, Sref 20 m^2,
Bref 20 m, alpha 0, M 0).

Roll damping (`--roll-damping WING`): the full span (the half surface mirrored by
YDUPLICATE, no flow symmetry: iYsym 0, so antisymmetric flow is possible), alpha = 0,
M = 0, references Sref = the wing area, Bref = 10 m, moments about the origin; written
is AVL's dCl'/dp' (stability axes, p' = p Bref / 2V, right wing down positive; at alpha
0 the stability axes are the body axes) as "Clp", and dCL/dalpha (/rad) as "CLa".

The tests run this file in a subprocess: OptVL loads a private copy of AVL's shared
library per solver from the temporary directory and puts that directory on sys.path,
which should not happen inside the test process; AVL also writes to stdout.

    python tests/avl_reference.py OUT.json [--roll-damping WING] NC:NS:CSPACE:SSPACE [...]
    python tests/avl_reference.py OUT.json --aileron NC:N1,N2,N3 [...]

NC, NS: chordwise and spanwise vortex counts (NS per half); CSPACE, SSPACE: AVL spacing
codes (1 cosine, 0 or -3 equal, 2 sine: dense at the tip of the half wing).
"""

import json
import math
import sys
import tempfile
from pathlib import Path

#: planforms: (title, Sref, Cref, root section, tip section); sections are AVL's
#: "Xle Yle Zle Chord Ainc"
WINGS = {
    "hershey": ("Hershey bar, AR 10", 10.0, 1.0, "0.0  0.0  0.0  1.0  0.0", "0.0  5.0  0.0  1.0  0.0"),
    "swept": ("Swept tapered wing, AR 8, 30 deg LE sweep, taper 0.5", 12.5,
              2.0 / 3.0 * (5.0 / 3.0) * 1.75 / 1.5,  # mean aerodynamic chord
              f"0.0  0.0  0.0  {5.0 / 3.0!r}  0.0",
              f"{5.0 * math.tan(math.radians(30.0))!r}  5.0  0.0  {5.0 / 6.0!r}  0.0"),
}

GEOMETRY = """{title}
0.0                 ! Mach
{iysym}  0  0.0           ! iYsym iZsym Zsym
{sref!r}  {cref!r}  10.0     ! Sref Cref Bref
0.0   0.0  0.0      ! Xref Yref Zref
SURFACE
Wing
{nc} {cspace} {ns} {sspace}   ! Nchord Cspace Nspan Sspace
{duplicate}SECTION
{root}
SECTION
{tip}
"""


def geometry(wing, nc, ns, cspace, sspace, full_span=False):
    """AVL geometry file text of WINGS[wing]: the half wing with the symmetry plane at
    y = 0 (iYsym 1), or with `full_span` both halves (YDUPLICATE 0, iYsym 0)."""
    title, sref, cref, root, tip = WINGS[wing]
    return GEOMETRY.format(title=title, iysym=0 if full_span else 1, sref=sref, cref=cref, nc=nc, cspace=cspace,
                           ns=ns, sspace=sspace, duplicate="YDUPLICATE\n0.0\n" if full_span else "", root=root,
                           tip=tip)


#: the aileron wing's section stations (m) and the aileron's span, `--aileron`
AILERON_STATIONS = (0.0, 6.2, 8.8, 10.0)


def aileron_geometry(nc, counts):
    """AVL geometry text of the `--aileron` wing with `counts` spanwise vortices per
    interval of AILERON_STATIONS."""
    text = ("Aileron wing\n0.0                 ! Mach\n0  0  0.0           ! iYsym iZsym Zsym\n"
            "20.0  1.0  20.0     ! Sref Cref Bref\n0.0   0.0  0.0      ! Xref Yref Zref\n"
            f"SURFACE\nWing\n{nc} 0.0\nYDUPLICATE\n0.0\n")
    for j, y in enumerate(AILERON_STATIONS):
        text += f"SECTION\n0.0  {y!r}  0.0  1.0  0.0" + (f"  {counts[j]} 1.0\n" if j < len(counts) else "\n")
        if j in (1, 2):
            text += "CONTROL\naileron  1.0  0.75  0.0 0.0 0.0  -1.0\n"
    return text


def aileron_rolling_moment(nc, counts):
    """Cl per radian of aileron of the `--aileron` wing."""
    from optvl import OVLSolver

    clear_stale_library_link()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "wing.avl"
        path.write_text(aileron_geometry(nc, counts))
        solver = OVLSolver(geo_file=str(path))
        solver.set_variable("alpha", 0.0)
        solver.set_control_deflection("aileron", 1.0)
        solver.execute_run()
        return float(solver.get_total_forces()["Cl"]) * 180.0 / math.pi


def clear_stale_library_link():
    """On Linux OptVL links /tmp/optvl.libs to the Fortran runtime it bundles, unless a
    link is there already, and fails on a link that dangles (left by an environment
    since removed, e.g. an earlier CI clone): remove such a link first."""
    link = Path("/tmp/optvl.libs")
    if link.is_symlink() and not link.exists():
        link.unlink()


def _run(text, alpha_deg):
    """AVL on the geometry `text` at alpha (deg): (total forces, stability derivatives)."""
    from optvl import OVLSolver

    clear_stale_library_link()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "wing.avl"
        path.write_text(text)
        solver = OVLSolver(geo_file=str(path))
        solver.set_variable("alpha", alpha_deg)
        solver.execute_run()
        return solver.get_total_forces(), solver.get_stab_derivs()


def lift_coefficient(nc, ns, cspace, sspace, alpha_deg=1.0):
    return float(_run(geometry("hershey", nc, ns, cspace, sspace), alpha_deg)[0]["CL"])


def roll_damping(wing, nc, ns, cspace, sspace):
    """(C_lp, CL_alpha) of the full-span wing at alpha = 0 (see the module docstring)."""
    derivs = _run(geometry(wing, nc, ns, cspace, sspace, full_span=True), 0.0)[1]
    return float(derivs["dCl'/dp'"]), float(derivs["dCL/dalpha"])


def parse_lattice(spec):
    """'NC:NS:CSPACE:SSPACE' -> (int, int, float, float), or a ValueError naming spec."""
    try:
        nc, ns, cspace, sspace = spec.split(":")
        nc, ns, cspace, sspace = int(nc), int(ns), float(cspace), float(sspace)
    except ValueError:
        raise ValueError(f"lattice {spec!r}: expected NC:NS:CSPACE:SSPACE, e.g. 30:20:1:-3") from None
    if nc < 1 or ns < 1:
        raise ValueError(f"lattice {spec!r}: NC and NS must be at least 1")
    return nc, ns, cspace, sspace


def main(argv):
    if len(argv) >= 2 and argv[1] == "--aileron":
        results = []
        for spec in argv[2:]:
            nc, counts = spec.split(":")
            counts = [int(c) for c in counts.split(",")]
            results.append({"nc": int(nc), "counts": counts, "Cl_per_rad": aileron_rolling_moment(int(nc), counts)})
        Path(argv[0]).write_text(json.dumps(results, indent=1))
        return
    wing = None
    if len(argv) >= 2 and argv[1] == "--roll-damping":
        if len(argv) < 3:
            raise SystemExit(__doc__)
        wing = argv[2]
        if wing not in WINGS:
            raise ValueError(f"--roll-damping {wing!r}: expected one of {sorted(WINGS)}")
        argv = argv[:1] + argv[3:]
    if len(argv) < 2:
        raise SystemExit(__doc__)
    out, specs = argv[0], [parse_lattice(spec) for spec in argv[1:]]
    results = []
    for nc, ns, cspace, sspace in specs:
        entry = {"nc": nc, "ns": ns, "cspace": cspace, "sspace": sspace}
        if wing is None:
            entry.update(alpha_deg=1.0, CL=lift_coefficient(nc, ns, cspace, sspace))
        else:
            clp, cla = roll_damping(wing, nc, ns, cspace, sspace)
            entry.update(wing=wing, alpha_deg=0.0, Clp=clp, CLa=cla)
        results.append(entry)
    Path(out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])

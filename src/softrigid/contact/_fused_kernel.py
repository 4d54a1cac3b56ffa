"""The whole evaluation of a contact problem in one compiled (numba) call, and the solver's
compiled linear algebra.

:func:`gauss_solve` is :func:`softrigid.mechanics.driver.gauss_solve` compiled, and
:func:`drive` is :func:`softrigid.mechanics.driver.drive` (interpreted: it calls the contact
problem's Python evaluator) with its scaled norm compiled (0.09 ms a call interpreted, on
~100 unknowns, twice a closing step). The Newton systems of a grasp (~100 unknowns) are
solved on one thread: LAPACK through numpy costs about as much per call at this size when it
runs on one thread, but OpenBLAS's threads make each call wait for a free core on a loaded
machine (17 ms instead of 0.1 ms per solve measured on 2 shared cores), and their summation
order depends on the thread count.

:func:`evaluate_common` is ``ContactProblem._evaluate`` in one call where every candidate is
of the kinds the compiled contacts take whole.
"""

from __future__ import annotations

import math
from types import FunctionType

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from ..mechanics import driver
from ..mechanics.kernels import load_forces as finger_forces  # (its tendon forces: the tension's column)
from ..mechanics.kernels import (
    forward_into,
    mul44,
    statics_member,
    tendon_length_of,
    to_elements,
)
from ._row_kernels import finger_face_contact, solid_on_face_contact

gauss_solve = njit(cache=True)(driver.gauss_solve)
scaled_norm = njit(cache=True)(driver.scaled_norm)
drive = FunctionType(driver.drive.__code__, dict(vars(driver), scaled_norm=scaled_norm), "drive")

FACE_END, ON_FACE = 0, 1  # the kinds of contact evaluate_common takes


@njit(cache=True)
def _contact_out(gap, point_a, point_b, normal, out):
    out[0] = gap
    for i in range(3):
        out[1 + i], out[4 + i], out[7 + i] = point_a[i], point_b[i], normal[i]


@njit(cache=True)
def evaluate_common(x, lam, n_q, q_starts, layouts, reductions, stiffnesses, rest_qs, tensions, gravity, solid_rots,
                    solid_origins, free_index, axis, masses, coms, turn_stiffness, external, moments, pull_solid,
                    pull_dir, pull_disp, pull_index, start_coms, kinds, fingers, elements, offsets, lengths, halves,
                    solid_a, solid_b, prim_kinds, prim_dims, prim_radii, prim_lengths, face_points, face_axes, sides,
                    normals, local_a, start_a, start_b, local_b, tangents, values, rows,
                    tension_index, rest_lengths, travel, out_qe, out_twists, out_bases, out_tips, out_cols,
                    out_contacts, r, a):
    """``ContactProblem._evaluate`` in one call where every candidate is one of the two kinds
    the compiled contacts take whole: ``FACE_END``, an end of a phalanx's line contact on a
    smooth solid, fixed or free (:func:`finger_face_contact`), and ``ON_FACE``, a free smooth
    solid on a fixed box's face (:func:`solid_on_face_contact`). The same
    steps in the same order: the fingers' forward kinematics (``compiled.forward_into``) and
    their elements' spatial Jacobians, the solids' poses from their displacements, each
    contact's measure and rows, each finger's statics with the contacts' forces as dead point
    loads (``compiled.statics_member``), each free solid's weight, external load, pull and
    turn. Writes ``r`` (N,) and ``a`` (N, N) (zeroed first).

    Unknowns ``x`` (N,) and load factor ``lam``; fingers (F): ``q_starts`` (F + 1,) their
    first unknowns, ``layouts``, ``reductions`` ((m, n), or (0, 0)), ``stiffnesses`` (n, n),
    ``rest_qs`` (n,) (tuples of F: their chains' arrays), ``tensions`` (F,) N at ``lam``,
    ``gravity`` (3,) m/s^2. Solids (O): their poses at the step's start ``solid_rots`` (O,
    3, 3), ``solid_origins`` (O, 3), ``free_index`` (O,) (the free solid's index among the
    free, -1 fixed), the plane's unit normal ``axis`` (3,), ``masses`` (O,) kg, centres of
    mass ``coms`` (O, 3) in their frames and ``start_coms`` (O, 3) at the start (palm frame),
    ``turn_stiffness`` (O,) (``TURN_DAMPING`` times the radius of a smooth solid, else 0; m),
    ``external`` (O, 3) N and ``moments`` (O,) N*m at ``lam``; the pull on solid
    ``pull_solid`` (-1: none) along ``pull_dir`` (3,) by ``pull_disp`` (m), its force
    ``x[pull_index]``. Candidates (C): ``kinds`` (C,), the finger ``fingers`` (C,) and
    element ``elements`` (C,) of a face end's phalanx, its frame's ``offsets`` (C, 4, 4) on
    the element's tip, ``lengths`` (C,) and half sizes ``halves`` (C, 3) (m); the solids
    ``solid_a``, ``solid_b`` (C,) (-1: a finger's body); the smooth solid's primitive
    ``prim_kinds`` (C,), ``prim_dims`` (C, 3), ``prim_radii``, ``prim_lengths`` (C,) (m),
    and the candidates' own arrays (``face_points``, ``face_axes``, ``sides``, ``normals``,
    ``local_a``, ``start_a``, ``start_b``, ``local_b``: (C, 3) or (C,); ``tangents`` (C, 2,
    3)); ``values`` (C, 3), ``rows`` (C, 3, n) the contacts' records it writes
    (:func:`._row_kernels.contact_record`: the law's rows are not written here).

    Position control (``tension_index`` >= 0, the one tension's unknown, in ``tensions``
    too): each finger's column of the tension, ``-dl_f/dq`` (the tendon's forces at unit
    tension, ``compiled.load_forces`` without gravity or loads), and the travel's row, the sum of the fingers' tendon
    shortenings from their ``rest_lengths`` (F,) less the motor's ``travel`` (m) at ``lam``.

    Also writes the fingers' kinematics, each finger's rows one after the other (its
    ``KinematicState``'s arrays): element variables ``out_qe`` (sum m,), strains
    ``out_twists`` (sum E, 6), element bases and tips ``out_bases``, ``out_tips`` (sum E, 4,
    4), Jacobian columns ``out_cols`` (6, sum m); and each contact ``out_contacts`` (C, 10):
    its gap, a's and b's points and the normal (m; the contact's ``Proximity``).

    Returns 0 (written), 1 (a contact the interpreted steps must do: rolled off its face, or
    on an edge, a rim or a flat end; ``r`` and ``a`` then mean nothing) or 2 (a contact's
    normal turned by more than 60 degrees: the bodies passed through each other)."""
    n_f = q_starts.shape[0] - 1
    n_o = solid_rots.shape[0]
    n_c = kinds.shape[0]
    n_u = 0
    for i in range(n_o):
        if free_index[i] >= 0:
            n_u += 4
    r[:] = 0.0
    a[:] = 0.0
    # the solids' poses
    rots = np.empty((n_o, 3, 3))
    origins = np.empty((n_o, 3))
    for i in range(n_o):
        k = free_index[i]
        if k < 0:
            rots[i] = solid_rots[i]
            origins[i] = solid_origins[i]
            continue
        u0 = n_q + 4 * k
        x0, x1, x2 = axis[0], axis[1], axis[2]
        s, c = math.sin(x[u0 + 3]), 1.0 - math.cos(x[u0 + 3])
        turn = np.array([[1.0 + c * (x0 * x0 - 1.0), c * x0 * x1 - s * x2, c * x0 * x2 + s * x1],
                         [c * x0 * x1 + s * x2, 1.0 + c * (x1 * x1 - 1.0), c * x1 * x2 - s * x0],
                         [c * x0 * x2 - s * x1, c * x1 * x2 + s * x0, 1.0 + c * (x2 * x2 - 1.0)]])
        for p in range(3):
            for q in range(3):
                rots[i, p, q] = turn[p, 0] * solid_rots[i, 0, q] + turn[p, 1] * solid_rots[i, 1, q] + \
                    turn[p, 2] * solid_rots[i, 2, q]
            origins[i, p] = solid_origins[i, p] + x[u0 + p]
    # the fingers' kinematics: element tips and spatial Jacobian columns, one flat layout
    tip_start = np.zeros(n_f + 1, dtype=np.int64)
    col_start = np.zeros(n_f + 1, dtype=np.int64)
    for f in range(n_f):
        tip_start[f + 1] = tip_start[f] + layouts[f].lengths.shape[0]
        col_start[f + 1] = col_start[f] + layouts[f].dof_element.shape[0]
    tips, cols = out_tips, out_cols
    sv = np.empty(400)
    for f in range(n_f):
        m = layouts[f].dof_element.shape[0]
        qe = out_qe[col_start[f]:col_start[f + 1]]
        to_elements(reductions[f], x[q_starts[f]:q_starts[f + 1]], qe)
        n_el = layouts[f].lengths.shape[0]
        fcols = np.empty((6, m))
        forward_into(layouts[f], qe, out_twists[tip_start[f]:tip_start[f + 1]], out_bases[tip_start[f]:tip_start[f + 1]],
                      tips[tip_start[f]:tip_start[f + 1]], fcols, np.empty((n_el, 8)), sv)
        cols[:, col_start[f]:col_start[f + 1]] = fcols
    # the contacts
    load_count = np.zeros(n_f, dtype=np.int64)
    load_elem = np.empty(n_c, dtype=np.int64)
    load_points = np.empty((n_c, 3))
    load_forces = np.empty((n_c, 3))
    out_a, out_b, out_n = np.empty(3), np.empty(3), np.empty(3)
    rot_a, org_a = np.empty((3, 3)), np.empty(3)
    pose = np.empty((4, 4))
    last_f, last_e = -1, -1
    spatial = np.empty((6, 0))
    base = n_q + n_u
    for c in range(n_c):
        row = base + 3 * c
        mult = x[row:row + 3]
        if kinds[c] == FACE_END:
            f, e, b = fingers[c], elements[c], solid_b[c]
            tip = tips[tip_start[f] + e]
            if f != last_f or e != last_e:  # the element's spatial Jacobian (KinematicState.element_jacobian)
                red = reductions[f]
                dof_element = layouts[f].dof_element
                m = dof_element.shape[0]
                n = q_starts[f + 1] - q_starts[f]
                spatial = np.zeros((6, n))
                for k in range(m):
                    if dof_element[k] <= e:
                        for i in range(6):
                            v = cols[i, col_start[f] + k]
                            if red.shape[0] == 0:
                                spatial[i, k] += v
                            else:
                                for j in range(n):
                                    spatial[i, j] += v * red[k, j]
                last_f, last_e = f, e
            mul44(tip, offsets[c], pose)  # the phalanx's box: on its frame, from 0 to its length along x
            for i in range(3):
                for j in range(3):
                    rot_a[i, j] = pose[i, j]
                org_a[i] = pose[i, 0] * (0.5 * lengths[c]) + pose[i, 3]
            free = free_index[b] >= 0
            ub = n_q + 4 * free_index[b] if free else -1
            load_point, load_force = load_points[c], load_forces[c]
            status, gap = finger_face_contact(
                prim_kinds[c], prim_dims[c], rots[b], origins[b], rot_a, org_a, halves[c], face_points[c],
                face_axes[c], float(sides[c]), normals[c], free, row, q_starts[f], spatial, tip, local_a[c], start_a[c],
                start_b[c], local_b[c], tangents[c], mult, c, values, rows, ub, axis, out_a, out_b,
                out_n, load_point, load_force, r, a)
            _contact_out(gap, out_a, out_b, out_n, out_contacts[c])
            if status == 2:
                return 2
            if status != 0:
                return 1
            load_elem[c] = e
            load_count[f] += 1
        else:
            i, b = solid_a[c], solid_b[c]
            status, gap = solid_on_face_contact(
                prim_kinds[c], prim_dims[c], prim_radii[c], prim_lengths[c], rots[i], origins[i], rots[b], origins[b],
                halves[c], normals[c], row, n_q + 4 * free_index[i], axis, local_a[c], start_a[c], start_b[c],
                local_b[c], tangents[c], mult, c, values, rows, out_a, out_b, out_n, r, a)
            _contact_out(gap, out_a, out_b, out_n, out_contacts[c])
            if status == 2:
                return 2
            if status != 0:
                return 1
    # the fingers: their own forces with the contacts' forces as dead point loads
    for f in range(n_f):
        count = load_count[f]
        elems = np.empty(count, dtype=np.int64)
        points = np.empty((count, 3))
        forces = np.empty((1, count, 3))
        k = 0
        for c in range(n_c):
            if kinds[c] == FACE_END and fingers[c] == f:
                elems[k] = load_elem[c]
                points[k] = load_points[c]
                forces[0, k] = load_forces[c]
                k += 1
        n = q_starts[f + 1] - q_starts[f]
        data = (layouts[f], tensions[f:f + 1], gravity.reshape(1, 3), np.ones((1, n)), elems, points, forces,
                np.zeros((1, count, 3)), np.zeros(count, dtype=np.bool_), reductions[f], stiffnesses[f], rest_qs[f])
        rf, af = np.zeros(n), np.zeros((n, n))
        statics_member(data, 0, np.ascontiguousarray(x[q_starts[f]:q_starts[f + 1]]), 1.0, rf, af)
        s = q_starts[f]
        for i in range(n):
            r[s + i] += rf[i]
            for j in range(n):
                a[s + i, s + j] += af[i, j]
        if tension_index >= 0:  # the differential: the tension's column, the travel's row
            # the tendon's force at unit tension, -dl/dq: the forces alone (no elastic term),
            # without gravity or loads, on the element variables, then by the reduction's transpose
            qe = out_qe[col_start[f]:col_start[f + 1]]
            re = np.zeros(qe.shape[0])
            finger_forces(layouts[f], qe, 1.0, np.zeros(3), np.empty(0, dtype=np.int64), np.empty((0, 3)),
                          np.empty((0, 3)), np.empty((0, 3)), np.zeros(0, dtype=np.bool_), False, re, np.empty((0, 0)))
            red = reductions[f]
            for i in range(n):
                unit = re[i] if red.shape[0] == 0 else 0.0
                for j in range(red.shape[0]):
                    unit += red[j, i] * re[j]
                a[s + i, tension_index] += unit
                a[tension_index, s + i] += unit
            r[tension_index] += rest_lengths[f] - tendon_length_of(layouts[f], qe, tips[tip_start[f]:tip_start[f + 1]],
                                                                  np.empty(3), np.empty(3))
    if tension_index >= 0:
        r[tension_index] -= travel
    # the free solids: weight, external load and pull at the centre of mass, the turn
    for i in range(n_o):
        k = free_index[i]
        if k < 0:
            continue
        cs = n_q + 4 * k
        if turn_stiffness[i] != 0.0:
            pressed = 0.0
            for c in range(n_c):
                if solid_a[c] == i or solid_b[c] == i:
                    pressed += max(x[base + 3 * c], 0.0)
            a[cs + 3, cs + 3] -= turn_stiffness[i] * pressed
        com = np.empty(3)
        arm = np.empty(3)
        load = np.empty(3)
        for p in range(3):
            com[p] = rots[i, p, 0] * coms[i, 0] + rots[i, p, 1] * coms[i, 1] + rots[i, p, 2] * coms[i, 2] + \
                origins[i, p]
            arm[p] = com[p] - origins[i, p]
            load[p] = masses[i] * gravity[p] + external[i, p]
        if pull_solid == i:
            for p in range(3):
                load[p] += x[pull_index] * pull_dir[p]
            turn = axis[0] * (arm[1] * pull_dir[2] - arm[2] * pull_dir[1]) + \
                axis[1] * (arm[2] * pull_dir[0] - arm[0] * pull_dir[2]) + \
                axis[2] * (arm[0] * pull_dir[1] - arm[1] * pull_dir[0])
            for p in range(3):
                a[cs + p, pull_index] += pull_dir[p]
                a[pull_index, cs + p] += pull_dir[p]
            a[cs + 3, pull_index] += turn
            a[pull_index, cs + 3] += turn
            moved = 0.0
            for p in range(3):
                moved += pull_dir[p] * (com[p] - start_coms[i, p])
            r[pull_index] = moved - lam * pull_disp
        for p in range(3):
            r[cs + p] += load[p]
        r[cs + 3] += axis[0] * (arm[1] * load[2] - arm[2] * load[1]) + \
            axis[1] * (arm[2] * load[0] - arm[0] * load[2]) + axis[2] * (arm[0] * load[1] - arm[1] * load[0])
        r[cs + 3] += moments[i]
        w0 = axis[1] * arm[2] - axis[2] * arm[1]  # axis x arm
        w1 = axis[2] * arm[0] - axis[0] * arm[2]
        w2 = axis[0] * arm[1] - axis[1] * arm[0]
        a[cs + 3, cs + 3] += axis[0] * (w1 * load[2] - w2 * load[1]) + axis[1] * (w2 * load[0] - w0 * load[2]) + \
            axis[2] * (w0 * load[1] - w1 * load[0])
    return 0

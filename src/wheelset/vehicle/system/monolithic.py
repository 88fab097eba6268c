"""The monolithic finite-element references of the systems: a closed loop's history, a
hunting system's linear model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import coupled, hunting
from .description import WHEELSET, SystemDescription, recorded_outputs
from .run import History


def monolithic_history(desc: SystemDescription, times: np.ndarray) -> History:
    """The monolithic finite-element reference at ``times`` with the same column names
    as a run (:func:`~.recorded_outputs`), for either cut (the physics is the same; the
    rails, the excitation, are left out)."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    grid = np.concatenate([[0.0], np.asarray(times, float)])
    y = coupled.response(closed, grid)[1:]
    names = closed.system.output_names
    columns, out_names = [], []
    for element, outputs in recorded_outputs(desc).items():
        for n in outputs:
            if element == WHEELSET and n.startswith("F_rail_"):  # the contact inside
                wheel, axis = n[len("F_rail_"):].rsplit("_", 1)
                key = f"{wheel}.F_{axis}"
            elif element == WHEELSET:
                key = n
            elif n.startswith("r_"):  # the rail, the loop's excitation
                continue
            else:
                wheel_or_bearing = element.split("_", 1)[1]
                key = f"{wheel_or_bearing}.{n}"
            columns.append(y[:, names.index(key)])
            out_names.append(f"{element}.{n}")
    return History(np.asarray(times, float), tuple(out_names), np.column_stack(columns))


def hunting_reference(desc: SystemDescription,
                      compressed_axle: bool = True) -> hunting.HuntingSystem:
    """The monolithic hunting model (:mod:`wheelset.vehicle.hunting`, the full
    finite-element wheelset) of a rolling-contact description: the contact on the cone
    with the description's parameters as it computed them (both wheels share them) and
    its primary suspension (both journals share it).

    ``compressed_axle=False`` leaves out the geometric stiffness of the axle between the
    wheels, which the normal loads' lateral parts compress: the model as the
    co-simulation has it (the wheelset FMU is linear about the unloaded axle; the
    rolling contacts carry every other term).

    Raises
    ------
    ValueError
        For a description of another contact model, or whose wheels or journals have
        different parameters.
    """
    if desc.contact_model != "rolling":
        raise ValueError(f"{desc.source}: contact_model {desc.contact_model!r}: the hunting "
                         "reference needs the rolling contact")
    geometry = ("rolling_radius", "semi_distance", "contact_offset", "side")
    contacts = [{k: v for k, v in dataclasses.asdict(c).items() if k not in geometry}
                for c in desc.contacts.values()]
    suspensions = [dataclasses.asdict(s) for s in desc.suspensions.values()]
    for kind, values in (("contact", contacts), ("suspension", suspensions)):
        if any(v != values[0] for v in values):
            raise ValueError(f"{desc.source}: {kind}: the hunting reference needs the same "
                             "parameters at both wheels and both journals")
    c, s = contacts[0], suspensions[0]
    system = hunting.build_system(desc.model, hunting.Contact(
        conicity=c["conicity"], axle_load=c["axle_load"],
        longitudinal_creep=c["longitudinal_creep"], lateral_creep=c["lateral_creep"],
        normal_stiffness=c["normal_stiffness"], on_cone=True,
        contact_angle=c["contact_angle"], spin_creep=c["spin_creep"],
        spin_moment_creep=c["spin_moment_creep"],
        yaw_gravitational_stiffness=c["yaw_gravitational_stiffness"]), hunting.Suspension(
        s["stiffness_x"], s["stiffness_y"], s["stiffness_z"], s["damping_x"], s["damping_y"],
        s["damping_z"]))
    if compressed_axle:
        return system
    load = 0.5 * system.contact.axle_load
    axle = hunting._axle_under_axial_force(system.matrices, system.geometry.wheel_nodes,
                                           -load * math.tan(system.contact.angle))
    return dataclasses.replace(system, K_fixed=(system.K_fixed - axle).tocsr())

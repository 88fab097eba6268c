"""The closed-loop system: description file -> SSP package -> co-simulation run, beside
its monolithic reference.

One idea a module: :mod:`.description` (the description file and the loop's structure),
:mod:`.ssp` (the FMUs and the SSP package), :mod:`.run` (the two masters, libcosim and
fmpy, and the time histories), :mod:`.monolithic` (the finite-element reference on the
same times).  Everything public is importable from ``wheelset.vehicle.system``.
"""

from .description import (CONTACT_MODELS, INTEGER_KEYS, RAIL_CONNECTORS, WHEELSET,
                          RollingGeometry, SystemDescription, SystemDescriptionError,
                          connections, contact_element, elements, load_description,
                          parameter_bindings, parse_description, rail_element,
                          recorded_outputs, rolling_geometry, suspension_element,
                          wheel_element, wheel_elements, cut_problem, rolling_inside)
from .monolithic import (RollingInsideReference, hunting_reference, monolithic_history,
                         rolling_inside_reference)
from .run import (LATERAL, NANOSECONDS, YAW, History, extracted, libcosim_execution,
                  run_fmpy, run_libcosim, wheelset_motion, write_csv)
from .ssp import (BACKENDS, COMPONENT_BACKENDS, NS, SSD, build_component_fmu, build_ssp,
                  build_wheelset_fmu, component_fmu_name, fmu_folder, reduced_model_of,
                  ssd_xml)

__all__ = ["BACKENDS", "COMPONENT_BACKENDS", "CONTACT_MODELS", "History", "INTEGER_KEYS",
           "LATERAL", "NANOSECONDS", "NS", "RAIL_CONNECTORS", "RollingGeometry", "SSD",
           "SystemDescription", "SystemDescriptionError", "WHEELSET", "YAW",
           "build_component_fmu", "build_ssp", "build_wheelset_fmu", "component_fmu_name",
           "connections", "contact_element", "cut_problem", "elements", "extracted",
           "fmu_folder", "hunting_reference", "libcosim_execution", "load_description",
           "monolithic_history", "parameter_bindings", "parse_description", "rail_element",
           "recorded_outputs", "reduced_model_of", "rolling_geometry",
           "rolling_inside", "rolling_inside_reference", "RollingInsideReference",
           "run_fmpy",
           "run_libcosim", "ssd_xml", "suspension_element", "wheel_element", "wheel_elements",
           "wheelset_motion", "write_csv"]

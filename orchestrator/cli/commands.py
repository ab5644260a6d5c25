"""Orchestrator subcommands: ``frb-cosim build`` and ``frb-cosim export-fmu``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "build",
        help="build the FMUs (FloatingRingBearing.fmu, FlexibleRotor.fmu; --me: FloatingRingBearingME.fmu)",
        description="Build the project's FMUs into a directory. An FMU whose package does not "
                    "provide an fmu_interface module yet is skipped.",
    )
    p.add_argument("--out", default="dist", metavar="DIR", help="output directory (default: dist/)")
    p.add_argument("--only", choices=("rotor", "bearing"), help="build only this FMU")
    p.add_argument("--rotor", metavar="FILE", default=None,
                   help="rotor file for FlexibleRotor.fmu: its stations/probes fix the FMU's variables "
                        "and it is shipped as the default rotor file (default: the default turbocharger)")
    p.add_argument("--me", "--fmi3-me", dest="me", action="store_true",
                   help="also build FloatingRingBearingME.fmu: the bearing as an FMI 3.0 Model Exchange FMU "
                        "(pythonfmu3) for hosts with their own stiff integrator (docs/third_party_hosts.md)")
    p.set_defaults(func=cmd_build)

    e = subparsers.add_parser(
        "export-fmu",
        help="the rotor and bearings of a system file as one FMU (Turbocharger.fmu)",
        description="Build one FMI 2.0 co-simulation FMU that contains the rotor and bearing cores of a "
                    "system file, coupled inside as frb-cosim run couples the three FMUs "
                    "(docs/fmu_export.md, 'Turbocharger.fmu').")
    e.add_argument("system_file", nargs="?", default=None,
                   help="system file (default: the embedded default turbocharger run-up)")
    e.add_argument("--out", default=None, metavar="FILE.fmu", help="FMU file (default: ./Turbocharger.fmu)")
    e.set_defaults(func=cmd_export_fmu)


def cmd_build(args: argparse.Namespace) -> int:
    from orchestrator.fmi import FMU_REGISTRY, build_registered

    if args.rotor is not None and args.only == "bearing":
        raise ValueError("--rotor applies to the rotor FMU, not to --only bearing")
    if args.rotor is not None and not Path(args.rotor).is_file():
        raise ValueError(f"rotor file not found: {args.rotor}")
    keys = [args.only] if args.only else list(FMU_REGISTRY)
    built = 0
    for key in keys:
        options = {"rotor_file": args.rotor} if key == "rotor" else {}
        path = build_registered(key, args.out, **options)
        if path is None:
            if args.only:
                raise ValueError(f"the {key} FMU cannot be built yet: {FMU_REGISTRY[key]} does not exist")
            print(f"skipped {key}: {FMU_REGISTRY[key]} does not exist yet", file=sys.stderr)
            continue
        print(path)
        built += 1
    if getattr(args, "me", False):
        from orchestrator.fmi.builder_fmi3 import build_me

        print(build_me("bearing", args.out))
        built += 1
    if built == 0:
        raise ValueError("no FMU was built")
    return 0


def cmd_export_fmu(args: argparse.Namespace) -> int:
    from orchestrator.cosim.fmu_export import export_fmu
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE, load_system_file

    path = Path(args.system_file) if args.system_file else DEFAULT_SYSTEM_FILE
    print(export_fmu(load_system_file(path), args.out))
    return 0

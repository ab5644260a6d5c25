"""``frb-cosim ssp-export`` and ``frb-cosim ssp-import``: a system file to and from SSP 1.0.

``frb-cosim ssp-export [SYSTEM_FILE] --out FILE.ssp [--fmu-dir DIR]`` builds the built-in FMUs
the system needs (as ``frb-cosim run`` does) and writes an SSP archive: SystemStructure.ssd with
every connection after the automatic station/housing wiring, the FMUs under resources/ and one
.ssv parameter set per component (see orchestrator/interop/ssp.py, ssp_import.py and docs/third_party_hosts.md).
Without SYSTEM_FILE it exports the default turbocharger run-up.

``frb-cosim ssp-import FILE.ssp|FILE.ssd --out SYSTEM.toml [--fmu-dir DIR]`` writes a system
file; the FMUs of an archive are extracted to DIR (default ``<SYSTEM stem>_fmus/`` next to it).
"""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    e = subparsers.add_parser(
        "ssp-export", help="export a system file as an SSP archive (.ssp)",
        description="Write the coupled system of a system file as SSP 1.0: SystemStructure.ssd "
                    "(components, connections after the automatic wiring, units, start/stop "
                    "time), the FMUs under resources/ and the parameters as .ssv files.")
    e.add_argument("system_file", nargs="?", default=None,
                   help="system file (TOML); default: the embedded default turbocharger run-up")
    e.add_argument("--out", required=True, metavar="FILE.ssp", help="SSP file to write")
    e.add_argument("--fmu-dir", default=None, metavar="DIR", help="build cache for the built-in FMUs")
    e.set_defaults(func=cmd_export)

    i = subparsers.add_parser(
        "ssp-import", help="import an SSP archive (.ssp) or .ssd as a system file",
        description="Write a system file (TOML) from SSP 1.0: components with their FMUs and "
                    "parameter bindings, connections, start/stop time (and, for files exported by "
                    "frb-cosim, stations, macro step, [master] and [output]).")
    i.add_argument("ssp_file", help=".ssp archive or SystemStructure.ssd")
    i.add_argument("--out", required=True, metavar="SYSTEM.toml", help="system file to write")
    i.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="where to extract the FMUs of an archive (default: <SYSTEM stem>_fmus/)")
    i.set_defaults(func=cmd_import)


def cmd_export(args) -> int:
    from orchestrator.interop.ssp import export_ssp
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE

    path = Path(args.system_file) if args.system_file else DEFAULT_SYSTEM_FILE
    print(export_ssp(path, args.out, fmu_dir=args.fmu_dir))
    return 0


def cmd_import(args) -> int:
    from orchestrator.interop.ssp_import import import_ssp

    print(import_ssp(args.ssp_file, args.out, fmu_dir=args.fmu_dir))
    return 0

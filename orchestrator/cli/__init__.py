"""The ``frb-cosim`` command line: one module per group of subcommands, assembled by
:mod:`.main`.
"""

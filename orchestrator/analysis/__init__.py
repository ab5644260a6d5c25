"""What engineers look at: run-up spectra and classification, linear stability maps, plots and
the HTML report.
"""

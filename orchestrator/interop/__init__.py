"""Exchange with other tools: the coupled system as SSP 1.0 and back.
"""

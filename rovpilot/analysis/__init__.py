"""Offline analysis of recorded runs: tracking metrics from MCAP logs, tables and plots.

``analyze_run(paths)`` streams the log once (bounded memory) and returns a JSON-ready
dict; ``format_table`` renders it for people; ``plots.write_plots`` draws PNGs.
"""

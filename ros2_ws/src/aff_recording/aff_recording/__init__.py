"""
Recording and analysis.

The MCAP recorder node, bag reading and writing, replay, run summaries and the paper-style
figures.

"""

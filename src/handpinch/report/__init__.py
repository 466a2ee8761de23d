"""Reports: tables and figures of an evaluation, and the paper's results reproduced beside ours.

``handpinch.report.figures`` draws the figures (matplotlib Figures, Agg, no pyplot state);
the other modules format tables and write the report folder.
"""

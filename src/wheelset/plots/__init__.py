"""Every figure of the package, and nothing else: one module per topic.

Plotting imports matplotlib with the non-interactive Agg backend, so figures render on
machines without a screen (CI).  Each function writes one PNG atomically and returns
its path.
"""

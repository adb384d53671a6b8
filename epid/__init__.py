"""epid: identify, tune, simulate and export a pneumatic drive fed by two E/P valves.

The method is that of *Control of a pneumatic drive using electronic pressure valves*
(the paper in ``shared/seed/paper.md``). Importing the package is cheap: numpy, scipy,
pandas and matplotlib are imported by the modules that need them.
"""

__version__ = "0.1.0"
